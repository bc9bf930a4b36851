#include "core/trace/traced_yarn.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <set>

namespace knitd::trace {

char to_char(StitchType t) {
  switch (t) {
    case StitchType::Start: return 's';
    case StitchType::End: return 'e';
    case StitchType::Tuck: return 't';
    case StitchType::Miss: return 'm';
    case StitchType::Knit: return 'k';
    case StitchType::Increase: return 'i';
    case StitchType::Decrease: return 'd';
  }
  return '?';
}

int in_count(StitchType t) {
  return t == StitchType::Start ? 0 : t == StitchType::Decrease ? 2 : 1;
}
int out_count(StitchType t) {
  return t == StitchType::End ? 0 : t == StitchType::Increase ? 2 : 1;
}

namespace {

Error at_line(std::size_t index, const std::string& msg, std::string_view source) {
  Where w;
  w.file = std::string(source);
  w.line = static_cast<std::int64_t>(index + 1);
  return make_error(ErrorCode::InvalidArgument, msg, std::move(w));
}

bool lists(const std::array<std::int32_t, 2>& slots, std::int32_t v) { return slots[0] == v || slots[1] == v; }

std::vector<Error> check_impl(const TracedYarn& t, std::string_view source, bool first_only) {
  std::vector<Error> errors;
  auto add = [&](std::size_t i, const std::string& m) { errors.push_back(at_line(i, m, source)); };
  const auto n = static_cast<std::int64_t>(t.stitches.size());
  std::set<std::uint32_t> finished;
  for (std::size_t i = 0; i < t.stitches.size() && !(first_only && !errors.empty()); ++i) {
    const Stitch& s = t.stitches[i];
    const auto self = static_cast<std::int32_t>(i);
    if (s.yarn == 0) add(i, "yarn ids start at 1");
    if (i > 0 && t.stitches[i - 1].yarn != s.yarn) {
      finished.insert(t.stitches[i - 1].yarn);
      if (finished.count(s.yarn)) add(i, "yarn " + std::to_string(s.yarn) + " continues after another yarn (each yarn must be one block)");
    }
    auto count = [](const std::array<std::int32_t, 2>& a) { return (a[0] != kNone) + (a[1] != kNone); };
    if (count(s.in) != in_count(s.type) || count(s.out) != out_count(s.type) || (s.in[0] == kNone && s.in[1] != kNone) ||
        (s.out[0] == kNone && s.out[1] != kNone)) {
      add(i, std::string("a '") + to_char(s.type) + "' stitch needs " + std::to_string(in_count(s.type)) + " in and " +
                 std::to_string(out_count(s.type)) + " out links, in slot 0 first");
      continue;
    }
    for (std::int32_t a : s.in) {
      if (a == kNone) continue;
      if (a < 0 || a >= self) add(i, "in link " + std::to_string(a) + " must name an earlier stitch");
      else if (!lists(t.stitches[a].out, self))
        add(i, "in link " + std::to_string(a) + ": that stitch does not list this one among its outs");
    }
    for (std::int32_t b : s.out) {
      if (b == kNone) continue;
      if (b <= self || b >= n) add(i, "out link " + std::to_string(b) + " must name a later stitch in the file");
      else if (!lists(t.stitches[b].in, self))
        add(i, "out link " + std::to_string(b) + ": that stitch does not list this one among its ins");
    }
    if (s.in[0] != kNone && s.in[0] == s.in[1]) add(i, "the same in link twice");
    if (s.out[0] != kNone && s.out[0] == s.out[1]) add(i, "the same out link twice");
  }
  return errors;
}

void append_double(std::string& out, double v) {
  if (std::isnan(v)) {
    out += "nan";
    return;
  }
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  out += buf;
}

}  // namespace

std::vector<Error> check(const TracedYarn& t) { return check_impl(t, {}, false); }

std::string write_st(const TracedYarn& t) {
  std::string out;
  out.reserve(t.stitches.size() * 48);
  for (const Stitch& s : t.stitches) {
    out += std::to_string(s.yarn);
    out += ' ';
    out += to_char(s.type);
    out += ' ';
    out += s.dir == StitchDir::Clockwise ? 'c' : 'a';
    for (std::int32_t v : {s.in[0], s.in[1], s.out[0], s.out[1]}) {
      out += ' ';
      out += std::to_string(v);
    }
    for (double c : s.position) {
      out += ' ';
      append_double(out, c);
    }
    out += '\n';
  }
  return out;
}

Expected<TracedYarn> read_st(std::string_view text, std::string_view source) {
  TracedYarn t;
  std::size_t pos = 0, index = 0;
  bool zero_based = false;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(pos, end - pos);
    pos = end + 1;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    std::vector<std::string_view> tok;
    for (std::size_t i = 0; i < line.size();) {
      while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
      std::size_t j = i;
      while (j < line.size() && line[j] != ' ' && line[j] != '\t') ++j;
      if (j > i) tok.emplace_back(line.substr(i, j - i));
      i = j;
    }
    if (tok.empty()) {
      if (pos >= text.size()) break;  // a trailing empty line
      return at_line(index, "empty line (a .st file has one stitch per line)", source);
    }
    if (tok.size() != 10)
      return at_line(index, "expected 10 fields 'yarn type dir in0 in1 out0 out1 x y z', got " + std::to_string(tok.size()),
                     source);
    Stitch s;
    auto integer = [&](std::string_view v, long long& out) {
      auto [p, ec] = std::from_chars(v.data(), v.data() + v.size(), out);
      return ec == std::errc() && p == v.data() + v.size();
    };
    long long yarn = 0;
    if (!integer(tok[0], yarn) || yarn < 0 || yarn > 0xfffffffeLL)
      return at_line(index, "yarn id '" + std::string(tok[0]) + "' is not a non-negative integer", source);
    s.yarn = static_cast<std::uint32_t>(yarn);
    zero_based = zero_based || yarn == 0;
    static const std::string_view kTypes = "setmkid";
    if (tok[1].size() != 1 || kTypes.find(tok[1][0]) == std::string_view::npos)
      return at_line(index, "stitch type '" + std::string(tok[1]) + "' is not one of s e t m k i d", source);
    s.type = static_cast<StitchType>(kTypes.find(tok[1][0]));
    if (tok[2] != "c" && tok[2] != "a")
      return at_line(index, "direction '" + std::string(tok[2]) + "' is not c or a", source);
    s.dir = tok[2] == "c" ? StitchDir::Clockwise : StitchDir::Anticlockwise;
    for (int k = 0; k < 4; ++k) {
      long long v = 0;
      if (!integer(tok[3 + k], v) || v < -1 || v > 0x7fffffffLL)
        return at_line(index, "link '" + std::string(tok[3 + k]) + "' is not a stitch index or -1", source);
      (k < 2 ? s.in[k] : s.out[k - 2]) = static_cast<std::int32_t>(v);
    }
    for (int k = 0; k < 3; ++k) {
      std::string v(tok[7 + k]);
      char* endp = nullptr;
      double d = std::strtod(v.c_str(), &endp);
      if (endp == v.c_str() || *endp != '\0')
        return at_line(index, "coordinate '" + v + "' is not a number", source);
      s.position[k] = d;
    }
    t.stitches.push_back(s);
    ++index;
  }
  // autoknit's scheduler takes any id; its test files number yarns from 0.
  if (zero_based)
    for (auto& st : t.stitches) ++st.yarn;
  auto errors = check_impl(t, source, true);
  if (!errors.empty()) return errors.front();
  return t;
}

}  // namespace knitd::trace
