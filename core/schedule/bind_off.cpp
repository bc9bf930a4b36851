#include "core/schedule/bind_off.hpp"

#include <algorithm>
#include <cstdlib>

namespace knitd::schedule {

using knitout::Bed;
using knitout::Needle;

namespace {

std::string xfer(Needle a, Needle b) { return "xfer " + knitout::to_string(a) + " " + knitout::to_string(b); }

// Which way the carriage goes from a to b (across the beds at a tube's
// corner, by the needle numbers).
bool plus_from(Needle a, Needle b) { return b.index != a.index ? b.index > a.index : a.bed == Bed::Back; }

}  // namespace

Needle across(Needle n) { return Needle{n.bed == Bed::Front ? Bed::Back : Bed::Front, n.index}; }

int racking_between(Needle a, Needle b) { return a.bed == Bed::Front ? a.index - b.index : b.index - a.index; }

int move_racking(Needle a, Needle b) { return racking_between(a.bed == b.bed ? across(a) : a, b); }

std::vector<std::string> move_loops_lines(Needle a, Needle b) {
  std::vector<std::string> out;
  if (a.bed == b.bed) {
    out.push_back(xfer(a, across(a)));
    a = across(a);
  }
  const int r = racking_between(a, b);
  if (r != 0) out.push_back("rack " + std::to_string(r));
  out.push_back(xfer(a, b));
  if (r != 0) out.push_back("rack 0");
  return out;
}

double widest_spacing_while_moving(Needle still, Needle a, Needle b) {
  auto x = [](Needle n, int r) { return n.index + (n.bed == Bed::Back ? r : 0); };
  auto spacing = [&](Needle m, int r) {
    return std::abs(x(still, r) - x(m, r)) + (still.bed != m.bed ? 1.0 : 0.0);
  };
  double w = spacing(a, 0);
  if (a.bed == b.bed) {
    a = across(a);
    w = std::max(w, spacing(a, 0));
  }
  const int r = racking_between(a, b);
  return std::max({w, spacing(a, r), spacing(b, r), spacing(b, 0)});
}

bool can_move_loops(Needle a, Needle b, int max_rack) { return std::abs(move_racking(a, b)) <= max_rack; }

ChainBindOff chain_bind_off(std::span<const Needle> loops, Needle from, Needle after, const std::string& carrier, int tail) {
  ChainBindOff c;
  const std::size_t n = loops.size();
  if (n == 0) {
    c.last = after;
    return c;
  }
  auto close = [](Needle a, Needle b) { return std::abs(a.index - b.index) <= 2; };
  std::vector<std::size_t> piece_start(n);
  for (std::size_t i = 0; i < n; ++i) piece_start[i] = i > 0 && close(loops[i - 1], loops[i]) ? piece_start[i - 1] : i;
  // A piece's first loop stays (the step onto it may be long); the others alternate.
  std::vector<Needle> where(n);
  for (std::size_t i = 0; i < n; ++i)
    where[i] = piece_start[i] == i || loops[i].bed != where[i - 1].bed ? loops[i] : across(loops[i]);
  auto put = [&](std::string line, std::size_t loop) {
    c.lines.push_back(std::move(line));
    c.owner.push_back(loop);
  };
  int racking = 0;
  auto rack_to = [&](int r, std::size_t loop) {
    if (r != racking) put("rack " + std::to_string(r), loop);
    racking = r;
  };
  c.knit_at.resize(n);
  auto knit = [&](Needle at, bool plus, std::size_t loop) {
    put(std::string("knit ") + (plus ? "+ " : "- ") + knitout::to_string(at) + " " + carrier, loop);
  };
  for (std::size_t i = 0; i < n; ++i) {
    const Needle here = where[i];
    if (i > 0 && piece_start[i] == i)
      for (auto& l : move_loops_lines(where[i - 1], here)) put(std::move(l), i);
    if (piece_start[i] == i)
      for (std::size_t q = i + 1; q < n && piece_start[q] == i; ++q)
        if (!(where[q] == loops[q])) put(xfer(loops[q], where[q]), q);
    if (i > 0 && piece_start[i] != i) {
      if (where[i - 1].bed != here.bed) {
        rack_to(racking_between(where[i - 1], here), i);
        put(xfer(where[i - 1], here), i);
        rack_to(0, i);  // knit at racking 0, where the yarn's slack was measured
      } else {
        for (auto& l : move_loops_lines(where[i - 1], here)) put(std::move(l), i);
      }
    }
    const Needle next = i + 1 < n ? where[i + 1] : after;
    const bool plus = next.index != here.index ? plus_from(here, next) : plus_from(i > 0 ? where[i - 1] : from, here);
    c.knit_at[i] = c.lines.size();
    knit(here, plus, i);
  }
  c.last = where[n - 1];
  bool plus = !plus_from(n > 1 ? loops[n - 2] : from, c.last);
  for (int t = 0; t < tail; ++t, plus = !plus) {
    c.tail_at.push_back(c.lines.size());
    knit(c.last, plus, n - 1);
  }
  return c;
}

}  // namespace knitd::schedule
