#include "core/knitout/program.hpp"

#include <algorithm>
#include <array>

namespace knitd::knitout {

namespace {
constexpr std::array<std::string_view, kOpCodeCount> kOpNames = {
    "",     "in",    "inhook", "releasehook", "out",   "outhook",         "stitch",
    "rack", "knit",  "tuck",   "split",       "drop",  "amiss",           "xfer",
    "miss", "pause", "x-stitch-number", "x-speed-number", "x-presser-mode",
    "x-sub-roller-number", ""};
}  // namespace

std::string to_string(Needle n) {
  static constexpr std::array<const char*, 4> kPrefix = {"f", "b", "fs", "bs"};
  return kPrefix[static_cast<int>(n.bed)] + std::to_string(n.index);
}

char to_char(Direction d) {
  switch (d) {
    case Direction::Plus: return '+';
    case Direction::Minus: return '-';
    case Direction::None: break;
  }
  return '?';
}

std::string_view opcode_name(OpCode op) { return kOpNames[static_cast<int>(op)]; }

std::optional<OpCode> opcode_from_name(std::string_view name) {
  for (int i = 1; i < kOpCodeCount - 1; ++i)
    if (kOpNames[i] == name) return static_cast<OpCode>(i);
  return std::nullopt;
}

std::string_view to_string(PresserMode m) {
  switch (m) {
    case PresserMode::Off: return "off";
    case PresserMode::Auto: return "auto";
    case PresserMode::On: return "on";
  }
  return "off";
}

std::optional<std::string_view> Program::header(std::string_view name) const {
  for (const Header& h : headers)
    if (h.name == name) return std::string_view(h.value);
  return std::nullopt;
}

void Program::set_header(std::string_view name, std::string_view value) {
  for (Header& h : headers)
    if (h.name == name) {
      h.value = std::string(value);
      return;
    }
  headers.push_back({std::string(name), std::string(value)});
}

std::optional<std::vector<CarrierRail>> parse_carrier_layout(std::string_view value) {
  std::vector<CarrierRail> rails;
  std::size_t i = 0;
  auto is_space = [](char c) { return c == ' ' || c == '\t'; };
  while (i < value.size()) {
    while (i < value.size() && is_space(value[i])) ++i;
    if (i >= value.size()) break;
    std::size_t j = i;
    while (j < value.size() && !is_space(value[j])) ++j;
    std::string_view rail = value.substr(i, j - i);
    CarrierRail r;
    std::size_t start = 0;
    for (std::size_t k = 0; k <= rail.size(); ++k) {
      if (k == rail.size() || rail[k] == ',' || rail[k] == ';') {
        if (k == start) return std::nullopt;  // empty name
        r.names.emplace_back(rail.substr(start, k - start));
        if (k < rail.size() && rail[k] == ';') {
          if (r.split >= 0) return std::nullopt;  // two ';' in one rail
          r.split = static_cast<int>(r.names.size());
        }
        start = k + 1;
      }
    }
    rails.push_back(std::move(r));
    i = j;
  }
  return rails;
}

std::optional<std::vector<CarrierRail>> Program::carrier_layout() const {
  auto v = header("Carriers");
  if (!v) return std::nullopt;
  return parse_carrier_layout(*v);
}

CarrierId Program::intern_carrier(std::string_view name) {
  for (std::size_t i = 0; i < carrier_names_.size(); ++i)
    if (carrier_names_[i] == name) return static_cast<CarrierId>(i);
  carrier_names_.emplace_back(name);
  return static_cast<CarrierId>(carrier_names_.size() - 1);
}

std::optional<CarrierId> Program::find_carrier(std::string_view name) const {
  for (std::size_t i = 0; i < carrier_names_.size(); ++i)
    if (carrier_names_[i] == name) return static_cast<CarrierId>(i);
  return std::nullopt;
}

std::optional<std::string_view> Program::source_comment(const Line& l) const {
  if (!l.has_comment) return std::nullopt;
  std::string_view c = comment(l);
  constexpr std::string_view kTag = "!source:";
  if (c.substr(0, kTag.size()) != kTag) return std::nullopt;
  c.remove_prefix(kTag.size());
  while (!c.empty() && c.front() == ' ') c.remove_prefix(1);
  return c;
}

PoolRef Program::add_carrier_set(std::span<const CarrierId> ids) {
  PoolRef r{static_cast<std::uint32_t>(carrier_pool_.size()), static_cast<std::uint32_t>(ids.size())};
  carrier_pool_.insert(carrier_pool_.end(), ids.begin(), ids.end());
  return r;
}

PoolRef Program::add_text(std::string_view s) {
  PoolRef r{static_cast<std::uint32_t>(text_pool_.size()), static_cast<std::uint32_t>(s.size())};
  text_pool_.append(s);
  return r;
}

Line& Program::append(Line line, std::span<const CarrierId> carriers, std::string_view comment,
                      bool has_comment) {
  line.carriers = carriers.empty() ? PoolRef{} : add_carrier_set(carriers);
  line.has_comment = has_comment || !comment.empty();
  line.comment = comment.empty() ? PoolRef{} : add_text(comment);
  lines.push_back(line);
  return lines.back();
}

void Program::reserve(std::size_t n, std::size_t text_bytes) {
  lines.reserve(n);
  carrier_pool_.reserve(n);
  text_pool_.reserve(text_bytes);
}

namespace {
Line make_line(OpCode op, Direction d = Direction::None, Needle n = {}, Needle n2 = {}) {
  Line l;
  l.op = op;
  l.dir = d;
  l.needle = n;
  l.needle2 = n2;
  return l;
}
}  // namespace

Line& Program::add_knit(Direction d, Needle n, std::span<const CarrierId> cs) {
  return append(make_line(OpCode::Knit, d, n), cs);
}
Line& Program::add_tuck(Direction d, Needle n, std::span<const CarrierId> cs) {
  return append(make_line(OpCode::Tuck, d, n), cs);
}
Line& Program::add_miss(Direction d, Needle n, std::span<const CarrierId> cs) {
  return append(make_line(OpCode::Miss, d, n), cs);
}
Line& Program::add_split(Direction d, Needle n, Needle n2, std::span<const CarrierId> cs) {
  return append(make_line(OpCode::Split, d, n, n2), cs);
}
Line& Program::add_xfer(Needle from, Needle to) {
  return append(make_line(OpCode::Xfer, Direction::None, from, to));
}
Line& Program::add_drop(Needle n) { return append(make_line(OpCode::Drop, Direction::None, n)); }
Line& Program::add_rack(double r) {
  Line l = make_line(OpCode::Rack);
  l.value = r;
  return append(l);
}
Line& Program::add_carrier_op(OpCode op, std::span<const CarrierId> cs) {
  return append(make_line(op), cs);
}
Line& Program::add_comment(std::string_view text) {
  return append(make_line(OpCode::None), {}, text, true);
}

bool operator==(const Program& a, const Program& b) {
  if (a.version != b.version || a.headers != b.headers || a.lines.size() != b.lines.size())
    return false;
  for (std::size_t i = 0; i < a.lines.size(); ++i) {
    const Line& x = a.lines[i];
    const Line& y = b.lines[i];
    if (x.op != y.op || x.dir != y.dir || x.has_comment != y.has_comment) return false;
    if (a.comment(x) != b.comment(y)) return false;
    switch (x.op) {
      case OpCode::XPresserMode:
        if (x.presser != y.presser) return false;
        break;
      case OpCode::XOther:
        if (a.extension(x) != b.extension(y)) return false;
        break;
      default: break;
    }
    if (!(x.needle == y.needle) || !(x.needle2 == y.needle2)) return false;
    if (x.value != y.value || x.value2 != y.value2) return false;
    auto cx = a.carriers(x);
    auto cy = b.carriers(y);
    if (cx.size() != cy.size()) return false;
    for (std::size_t k = 0; k < cx.size(); ++k)
      if (a.carrier_name(cx[k]) != b.carrier_name(cy[k])) return false;
  }
  return true;
}

}  // namespace knitd::knitout
