#include "core/asm/face_program.hpp"

#include <charconv>
#include <sstream>

namespace knitd::stitchmesh {

namespace {

Expected<NeedleRef> parse_needle(std::string_view tok) {
  if (tok.size() < 2 || (tok[0] != 'n' && tok[0] != 'o'))
    return make_error(ErrorCode::InvalidArgument, "'" + std::string(tok) + "' is not a needle (n<k> or o<k>)");
  NeedleRef r;
  r.opposite = tok[0] == 'o';
  auto [p, ec] = std::from_chars(tok.data() + 1, tok.data() + tok.size(), r.offset);
  if (ec != std::errc{} || p != tok.data() + tok.size() || r.offset < -64 || r.offset > 64)
    return make_error(ErrorCode::InvalidArgument, "'" + std::string(tok) + "': the needle offset must be an integer in [-64, 64]");
  return r;
}

}  // namespace

Expected<FragmentOp> parse_fragment_line(std::string_view line) {
  std::istringstream in{std::string(line)};
  std::vector<std::string> w;
  for (std::string s; in >> s;) w.push_back(s);
  if (w.empty()) return make_error(ErrorCode::InvalidArgument, "empty fragment line");
  FragmentOp op;
  op.op = w[0];
  auto need = [&](std::size_t n) -> Expected<bool> {
    if (w.size() != n)
      return make_error(ErrorCode::InvalidArgument, "'" + op.op + "' takes " + std::to_string(n - 1) + " operands, not " +
                                                        std::to_string(w.size() - 1));
    return true;
  };
  auto dir = [&](const std::string& t) -> Expected<bool> {
    if (t == "D") return false;
    if (t == "~D") return true;
    return make_error(ErrorCode::InvalidArgument, "'" + t + "' is not a direction (D or ~D)");
  };
  auto carrier = [&](const std::string& t) -> Expected<bool> {
    if (t == "Y") return true;
    return make_error(ErrorCode::InvalidArgument, "'" + t + "' is not the yarn placeholder Y");
  };
  auto needle = [&](const std::string& t) -> Expected<bool> {
    auto n = parse_needle(t);
    if (!n) return n.error();
    op.needles.push_back(*n);
    return true;
  };
  std::vector<Expected<bool>> checks;
  if (op.op == "knit" || op.op == "tuck" || op.op == "miss") {
    if (auto c = need(4); !c) return c.error();
    checks = {dir(w[1]), needle(w[2]), carrier(w[3])};
  } else if (op.op == "split") {
    if (auto c = need(5); !c) return c.error();
    checks = {dir(w[1]), needle(w[2]), needle(w[3]), carrier(w[4])};
  } else if (op.op == "xfer") {
    if (auto c = need(3); !c) return c.error();
    checks = {needle(w[1]), needle(w[2])};
  } else if (op.op == "drop") {
    if (auto c = need(2); !c) return c.error();
    checks = {needle(w[1])};
  } else if (op.op == "in" || op.op == "out") {
    if (auto c = need(2); !c) return c.error();
    checks = {carrier(w[1])};
  } else {
    return make_error(ErrorCode::InvalidArgument, "'" + op.op + "' is not a face-program operation");
  }
  for (auto& c : checks)
    if (!c) return c.error();
  if (op.op == "knit" || op.op == "tuck" || op.op == "miss" || op.op == "split") op.reverse = *dir(w[1]);
  op.uses_carrier = op.op != "xfer" && op.op != "drop";
  if ((op.op == "xfer" || op.op == "split") && op.needles[0].opposite == op.needles[1].opposite)
    return make_error(ErrorCode::InvalidArgument, "'" + std::string(line) + "': an " + op.op + " goes to the other bed");
  return op;
}

PlacedNeedle place(const FacePlacement& where, NeedleRef ref) {
  PlacedNeedle p;
  p.front = where.front != ref.opposite;
  p.index = where.needle + (where.mirrored ? -ref.offset : ref.offset) * where.pitch;
  return p;
}

namespace {

std::string needle_name(PlacedNeedle n) { return (n.front ? "f" : "b") + std::to_string(n.index); }

}  // namespace

Expected<ExpandedFace> expand(const CodeFace& face, const FacePlacement& where) {
  // The face's yarn direction in needle terms: rightwards on the outside is
  // towards higher needles unless the placement is mirrored.
  const bool right = face.yarn != YarnDir::Left;
  const bool plus = right != where.mirrored;
  ExpandedFace out;
  auto run = [&](const std::vector<std::string>& src, std::vector<std::string>& dst) -> Expected<bool> {
    int racking = 0;
    for (const auto& line : src) {
      auto op = parse_fragment_line(line);
      if (!op) return make_error(ErrorCode::InvalidArgument, "code face '" + face.key + "': '" + line + "': " + op.error().message);
      const char* d = (plus != op->reverse) ? "+" : "-";
      std::vector<PlacedNeedle> ns;
      for (const auto& r : op->needles) ns.push_back(place(where, r));
      if (op->op == "xfer" || op->op == "split") {
        const PlacedNeedle& f = ns[0].front ? ns[0] : ns[1];
        const PlacedNeedle& b = ns[0].front ? ns[1] : ns[0];
        const int need = f.index - b.index;  // at racking R, b.B faces f.(B+R)
        if (need != racking) {
          dst.push_back("rack " + std::to_string(need));
          racking = need;
        }
      } else if (racking != 0 && op->op != "drop") {
        dst.push_back("rack 0");
        racking = 0;
      }
      std::string text;
      if (op->op == "in" || op->op == "out") text = op->op + " " + where.carrier;
      else if (op->op == "xfer") text = "xfer " + needle_name(ns[0]) + " " + needle_name(ns[1]);
      else if (op->op == "drop") text = "drop " + needle_name(ns[0]);
      else if (op->op == "split")
        text = "split " + std::string(d) + " " + needle_name(ns[0]) + " " + needle_name(ns[1]) + " " + where.carrier;
      else text = op->op + " " + d + " " + needle_name(ns[0]) + " " + where.carrier;
      dst.push_back(std::move(text));
    }
    if (racking != 0) dst.push_back("rack 0");
    return true;
  };
  if (auto r = run(face.pre, out.pre); !r) return r.error();
  if (auto r = run(face.main, out.main); !r) return r.error();
  if (auto r = run(face.post, out.post); !r) return r.error();
  return out;
}

}  // namespace knitd::stitchmesh
