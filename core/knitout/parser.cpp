#include "core/knitout/parser.hpp"

#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>

namespace knitd::knitout {

namespace {

bool is_ws(char c) { return c == ' ' || c == '\t'; }

// Rackings beyond this are refused while parsing: no machine comes close, and
// needle arithmetic on them would overflow.
constexpr double kMaxRacking = 1'000'000;

struct Token {
  std::string_view text;
  std::uint32_t column;  // 1-based
};

// Parses a whole token as a finite decimal number ("+1", "-0.75", "2.5e1").
bool parse_number(std::string_view s, double& out) {
  if (!s.empty() && s.front() == '+') {
    s.remove_prefix(1);
    if (!s.empty() && (s.front() == '-' || s.front() == '+')) return false;
  }
  if (s.empty()) return false;
  // from_chars would accept "inf"/"nan"; knitout numbers are plain decimals.
  char c0 = s.front() == '-' && s.size() > 1 ? s[1] : s.front();
  if (!(c0 >= '0' && c0 <= '9') && c0 != '.') return false;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), out, std::chars_format::general);
  return ec == std::errc() && p == s.data() + s.size() && std::isfinite(out);
}

bool parse_int(std::string_view s, std::int64_t& out) {
  if (!s.empty() && s.front() == '+') {
    s.remove_prefix(1);
    if (!s.empty() && (s.front() == '-' || s.front() == '+')) return false;
  }
  if (s.empty()) return false;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && p == s.data() + s.size();
}

bool parse_needle(std::string_view s, Needle& out) {
  std::size_t k;
  if (s.size() >= 2 && s[0] == 'f' && s[1] == 's') {
    out.bed = Bed::FrontSlider;
    k = 2;
  } else if (s.size() >= 2 && s[0] == 'b' && s[1] == 's') {
    out.bed = Bed::BackSlider;
    k = 2;
  } else if (!s.empty() && s[0] == 'f') {
    out.bed = Bed::Front;
    k = 1;
  } else if (!s.empty() && s[0] == 'b') {
    out.bed = Bed::Back;
    k = 1;
  } else {
    return false;
  }
  s.remove_prefix(k);
  if (s.empty() || s.front() == '+') return false;
  std::int32_t v = 0;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || p != s.data() + s.size()) return false;
  out.index = v;
  return true;
}

class Parser {
 public:
  explicit Parser(std::string_view text) : text_(text) {}

  ParseResult run() {
    // Lines are counted approximately for reserve(): one pass of memchr is cheap.
    std::size_t approx_lines = 1;
    for (const char* p = text_.data(); (p = static_cast<const char*>(
                                            std::memchr(p, '\n', text_.data() + text_.size() - p)));
         ++p)
      ++approx_lines;
    result_.program.reserve(approx_lines, 0);

    std::size_t pos = 0;
    std::uint32_t line_no = 0;
    bool in_header = true;
    bool saw_cr = false;
    while (pos < text_.size() || line_no == 0) {
      std::size_t end = text_.find('\n', pos);
      bool last = end == std::string_view::npos;
      if (last) end = text_.size();
      std::string_view line = text_.substr(pos, end - pos);
      if (!line.empty() && line.back() == '\r') {
        while (!line.empty() && line.back() == '\r') line.remove_suffix(1);
        saw_cr = true;
      }
      ++line_no;
      line_ = line_no;
      if (line_no == 1) {
        magic(line);
      } else if (in_header && header(line)) {
        // consumed as a header
      } else {
        in_header = false;
        operation(line);
      }
      if (last) break;
      pos = end + 1;
      // A final '\n' ends the last line; it does not start an empty one.
      if (pos == text_.size()) break;
    }
    if (saw_cr)
      warn(DiagKind::NonStandardText, 0, "file uses CR or CRLF line endings (knitout uses LF)", 1);
    if (!result_.program.header("Carriers"))
      warn(DiagKind::MissingCarriersHeader, 0, "no ';;Carriers:' header", 1);
    return std::move(result_);
  }

 private:
  void diag(Severity s, DiagKind k, std::uint32_t col, std::string msg, std::uint32_t line = 0) {
    result_.diagnostics.push_back({s, k, line ? line : line_, col, std::move(msg)});
  }
  void error(DiagKind k, std::uint32_t col, std::string msg) {
    diag(Severity::Error, k, col, std::move(msg));
  }
  void warn(DiagKind k, std::uint32_t col, std::string msg, std::uint32_t line = 0) {
    diag(Severity::Warning, k, col, std::move(msg), line);
  }

  void magic(std::string_view line) {
    constexpr std::string_view kMagic = ";!knitout-";
    if (line.substr(0, kMagic.size()) != kMagic) {
      error(DiagKind::MissingMagic, 1, "expected the magic string ';!knitout-2' on the first line");
      // Treat the line as ordinary content so its operation is still checked.
      operation(line);
      return;
    }
    std::string_view rest = line.substr(kMagic.size());
    std::size_t n = 0;
    while (n < rest.size() && rest[n] >= '0' && rest[n] <= '9') ++n;
    std::int64_t v = 0;
    if (n == 0 || !parse_int(rest.substr(0, n), v) || v > std::numeric_limits<int>::max()) {
      error(DiagKind::MissingMagic, static_cast<std::uint32_t>(kMagic.size() + 1),
            "expected a version number after ';!knitout-'");
      return;
    }
    result_.program.version = static_cast<int>(v);
    if (n < rest.size())
      warn(DiagKind::NonStandardText, static_cast<std::uint32_t>(kMagic.size() + n + 1),
           "text after the magic string is ignored");
    if (v > 2)
      warn(DiagKind::NewerVersion, static_cast<std::uint32_t>(kMagic.size() + 1),
           "knitout version " + std::to_string(v) + " is newer than the supported version 2");
  }

  // A header line is ";;NAME: VALUE" with a non-empty NAME free of spaces.
  bool header(std::string_view line) {
    if (line.size() < 2 || line[0] != ';' || line[1] != ';') return false;
    std::size_t sep = line.find(": ", 2);
    if (sep == std::string_view::npos || sep == 2) return false;
    std::string_view name = line.substr(2, sep - 2);
    for (char c : name)
      if (is_ws(c) || c == ';') return false;
    std::string_view value = line.substr(sep + 2);
    Program& p = result_.program;
    const auto col = static_cast<std::uint32_t>(sep + 3);
    if (p.header(name)) warn(DiagKind::DuplicateHeader, 3, "header '" + std::string(name) + "' given twice; the first one counts");
    if (name == "Carriers") {
      auto rails = parse_carrier_layout(value);
      if (!rails || rails->empty()) {
        error(DiagKind::BadHeader, col, "Carriers header must list carrier names, e.g. '1 2 3'");
      } else {
        for (const auto& r : *rails)
          for (const auto& n : r.names) p.intern_carrier(n);
      }
    } else if (name == "Gauge") {
      double g = 0;
      if (!parse_number(value, g) || g <= 0)
        error(DiagKind::BadHeader, col, "Gauge header must be a positive number of needles per inch");
    } else if (name == "Position") {
      if (value != "Left" && value != "Center" && value != "Right" && value != "Keep")
        warn(DiagKind::NonStandardPosition, col,
             "Position '" + std::string(value) + "' is not one of Left, Center, Right, Keep");
    } else if (name == "Machine" || name.substr(0, 5) == "Yarn-") {
      // free text
    } else if (name.substr(0, 2) == "X-") {
      warn(DiagKind::UnsupportedExtension, 3, "extension header '" + std::string(name) + "' is not interpreted (kept)");
    } else {
      warn(DiagKind::UnknownHeader, 3, "header '" + std::string(name) + "' is not in the specification (kept)");
    }
    p.headers.push_back({std::string(name), std::string(value)});
    return true;
  }

  void operation(std::string_view line) {
    Line out;
    out.line_number = line_;
    std::string_view comment;
    bool has_comment = false;
    std::size_t semi = line.find(';');
    std::string_view body = line;
    if (semi != std::string_view::npos) {
      comment = line.substr(semi + 1);
      has_comment = true;
      body = line.substr(0, semi);
    }
    tokens_.clear();
    carriers_.clear();
    for (std::size_t i = 0; i < body.size();) {
      while (i < body.size() && is_ws(body[i])) ++i;
      if (i >= body.size()) break;
      std::size_t j = i;
      while (j < body.size() && !is_ws(body[j])) ++j;
      tokens_.push_back({body.substr(i, j - i), static_cast<std::uint32_t>(i + 1)});
      i = j;
    }
    if (!tokens_.empty() && !op(out, body)) return;  // error already reported; line dropped
    result_.program.append(out, carriers_, comment, has_comment);
  }

  bool need(std::size_t n, std::string_view what) {
    if (tokens_.size() > n) return true;
    const Token& last = tokens_.back();
    error(DiagKind::MissingArgument, static_cast<std::uint32_t>(last.column + last.text.size()),
          std::string(tokens_[0].text) + ": missing " + std::string(what));
    return false;
  }
  bool no_more(std::size_t n) {
    if (tokens_.size() <= n) return true;
    error(DiagKind::ExtraArgument, tokens_[n].column,
          std::string(tokens_[0].text) + ": unexpected '" + std::string(tokens_[n].text) + "'");
    return false;
  }
  bool direction(std::size_t i, Direction& d) {
    if (!need(i, "direction ('+' or '-')")) return false;
    std::string_view t = tokens_[i].text;
    if (t == "+") d = Direction::Plus;
    else if (t == "-") d = Direction::Minus;
    else {
      error(DiagKind::BadDirection, tokens_[i].column,
            "expected direction '+' or '-', got '" + std::string(t) + "'");
      return false;
    }
    return true;
  }
  bool needle(std::size_t i, Needle& n) {
    if (!need(i, "needle")) return false;
    if (!parse_needle(tokens_[i].text, n)) {
      error(DiagKind::BadNeedle, tokens_[i].column,
            "expected a needle (f, b, fs or bs followed by an integer, e.g. f12, b-3), got '" +
                std::string(tokens_[i].text) + "'");
      return false;
    }
    return true;
  }
  bool number(std::size_t i, double& v, std::string_view what) {
    if (!need(i, what)) return false;
    if (!parse_number(tokens_[i].text, v)) {
      error(DiagKind::BadNumber, tokens_[i].column,
            "expected " + std::string(what) + " (a number), got '" + std::string(tokens_[i].text) + "'");
      return false;
    }
    return true;
  }
  // Carrier set from token i to the end of the line.
  bool carrier_set(std::size_t i) {
    Program& p = result_.program;
    for (; i < tokens_.size(); ++i) {
      std::string_view name = tokens_[i].text;
      if (name.find(',') != std::string_view::npos) {
        error(DiagKind::BadCarrierName, tokens_[i].column,
              "carrier name '" + std::string(name) + "' contains ','");
        return false;
      }
      CarrierId id = p.intern_carrier(name);
      for (CarrierId c : carriers_)
        if (c == id) {
          error(DiagKind::DuplicateCarrier, tokens_[i].column,
                "carrier '" + std::string(name) + "' appears twice in the carrier set");
          return false;
        }
      carriers_.push_back(id);
    }
    return true;
  }
  bool nonempty_carrier_set(std::size_t i) {
    if (!need(i, "carrier set")) return false;
    return carrier_set(i);
  }
  bool extension_int(std::size_t i, double& v, std::int64_t lo, std::int64_t hi) {
    if (!need(i, "value")) return false;
    std::int64_t n = 0;
    if (!parse_int(tokens_[i].text, n)) {
      error(DiagKind::BadNumber, tokens_[i].column,
            std::string(tokens_[0].text) + ": expected an integer, got '" + std::string(tokens_[i].text) + "'");
      return false;
    }
    if (n < lo || n > hi) {
      error(DiagKind::BadExtensionValue, tokens_[i].column,
            std::string(tokens_[0].text) + ": " + std::to_string(n) + " is outside " +
                std::to_string(lo) + ".." + std::to_string(hi));
      return false;
    }
    v = static_cast<double>(n);
    return no_more(i + 1);
  }

  bool op(Line& out, std::string_view body) {
    std::string_view name = tokens_[0].text;
    auto code = opcode_from_name(name);
    if (!code) {
      if (name.size() >= 2 && name[0] == 'x' && name[1] == '-') {
        out.op = OpCode::XOther;
        // Keep the operation text from the opcode to its last token.
        const Token& last = tokens_.back();
        std::string_view text = body.substr(tokens_[0].column - 1,
                                            last.column - tokens_[0].column + last.text.size());
        out.extension = result_.program.add_text(text);
        warn(DiagKind::UnsupportedExtension, tokens_[0].column,
             "extension '" + std::string(name) + "' is not interpreted (kept)");
        return true;
      }
      error(DiagKind::UnknownOperation, tokens_[0].column, "unknown operation '" + std::string(name) + "'");
      return false;
    }
    out.op = *code;
    switch (*code) {
      case OpCode::Knit:
      case OpCode::Tuck:
      case OpCode::Miss:
        return direction(1, out.dir) && needle(2, out.needle) && carrier_set(3);
      case OpCode::Split:
        return direction(1, out.dir) && needle(2, out.needle) && needle(3, out.needle2) && carrier_set(4);
      case OpCode::Drop:
      case OpCode::Amiss:
        if (!needle(1, out.needle)) return false;
        if (tokens_.size() > 2) {
          error(DiagKind::CarriersNotAllowed, tokens_[2].column,
                std::string(name) + " takes a needle only, no carriers (got '" + std::string(tokens_[2].text) + "')");
          return false;
        }
        return true;
      case OpCode::Xfer:
        if (!needle(1, out.needle) || !needle(2, out.needle2)) return false;
        if (tokens_.size() > 3) {
          error(DiagKind::CarriersNotAllowed, tokens_[3].column,
                "xfer takes two needles only, no carriers (got '" + std::string(tokens_[3].text) + "')");
          return false;
        }
        return true;
      case OpCode::In:
      case OpCode::Inhook:
      case OpCode::Releasehook:
      case OpCode::Out:
      case OpCode::Outhook:
        return nonempty_carrier_set(1);
      case OpCode::Stitch:
        return number(1, out.value, "loop stitch value L") && number(2, out.value2, "transfer stitch value T") &&
               no_more(3);
      case OpCode::Rack:
        if (!number(1, out.value, "racking value") || !no_more(2)) return false;
        if (std::fabs(out.value) > kMaxRacking) {
          error(DiagKind::BadNumber, tokens_[1].column,
                "racking " + std::string(tokens_[1].text) + " is out of range (no machine racks by more than " +
                    std::to_string(static_cast<int>(kMaxRacking)) + " needles)");
          return false;
        }
        return true;
      case OpCode::Pause:
        return no_more(1);
      case OpCode::XStitchNumber:
        return extension_int(1, out.value, 0, std::numeric_limits<std::int32_t>::max());
      case OpCode::XSpeedNumber:
        return extension_int(1, out.value, 0, 15);
      case OpCode::XSubRollerNumber:
        return extension_int(1, out.value, 0, 31);
      case OpCode::XPresserMode: {
        if (!need(1, "mode (off, auto or on)")) return false;
        std::string_view m = tokens_[1].text;
        if (m == "off") out.presser = PresserMode::Off;
        else if (m == "auto") out.presser = PresserMode::Auto;
        else if (m == "on") out.presser = PresserMode::On;
        else {
          error(DiagKind::BadExtensionValue, tokens_[1].column,
                "x-presser-mode: expected off, auto or on, got '" + std::string(m) + "'");
          return false;
        }
        return no_more(2);
      }
      case OpCode::None:
      case OpCode::XOther:
        break;
    }
    return true;
  }

  std::string_view text_;
  ParseResult result_;
  std::uint32_t line_ = 0;
  std::vector<Token> tokens_;
  std::vector<CarrierId> carriers_;
};

void append_number(std::string& out, double v) {
  char buf[64];
  auto [p, ec] = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, p);
}

void append_needle(std::string& out, Needle n) {
  switch (n.bed) {
    case Bed::Front: out += 'f'; break;
    case Bed::Back: out += 'b'; break;
    case Bed::FrontSlider: out += "fs"; break;
    case Bed::BackSlider: out += "bs"; break;
  }
  char buf[16];
  auto [p, ec] = std::to_chars(buf, buf + sizeof buf, n.index);
  out.append(buf, p);
}

}  // namespace

ParseResult parse(std::string_view text) { return Parser(text).run(); }

Expected<Program> parse_program(std::string_view text, std::string_view file_name) {
  ParseResult r = parse(text);
  for (const Diagnostic& d : r.diagnostics)
    if (d.severity == Severity::Error)
      return make_error(ErrorCode::InvalidArgument, d.message,
                        Where{std::string(file_name), d.line, d.column});
  return std::move(r.program);
}

std::string write(const Program& p) {
  std::string out;
  out.reserve(p.lines.size() * 16 + 256);
  out += ";!knitout-";
  out += std::to_string(p.version);
  out += '\n';
  for (const Header& h : p.headers) {
    out += ";;";
    out += h.name;
    out += ": ";
    out += h.value;
    out += '\n';
  }
  for (const Line& l : p.lines) {
    bool has_op = l.op != OpCode::None;
    if (has_op) {
      if (l.op == OpCode::XOther) {
        out += p.extension(l);
      } else {
        out += opcode_name(l.op);
        switch (l.op) {
          case OpCode::Knit:
          case OpCode::Tuck:
          case OpCode::Miss:
          case OpCode::Split:
            out += ' ';
            out += to_char(l.dir);
            out += ' ';
            append_needle(out, l.needle);
            if (l.op == OpCode::Split) {
              out += ' ';
              append_needle(out, l.needle2);
            }
            break;
          case OpCode::Drop:
          case OpCode::Amiss:
            out += ' ';
            append_needle(out, l.needle);
            break;
          case OpCode::Xfer:
            out += ' ';
            append_needle(out, l.needle);
            out += ' ';
            append_needle(out, l.needle2);
            break;
          case OpCode::Stitch:
            out += ' ';
            append_number(out, l.value);
            out += ' ';
            append_number(out, l.value2);
            break;
          case OpCode::Rack:
            out += ' ';
            append_number(out, l.value);
            break;
          case OpCode::XStitchNumber:
          case OpCode::XSpeedNumber:
          case OpCode::XSubRollerNumber:
            // Integers, read back as integers: never "1e+05", which to_chars(double) may choose.
            out += ' ';
            out += std::to_string(static_cast<std::int64_t>(l.value));
            break;
          case OpCode::XPresserMode:
            out += ' ';
            out += to_string(l.presser);
            break;
          default: break;
        }
        for (CarrierId c : p.carriers(l)) {
          out += ' ';
          out += p.carrier_name(c);
        }
      }
    }
    if (l.has_comment) {
      if (has_op) out += ' ';
      out += ';';
      out += p.comment(l);
    }
    out += '\n';
  }
  return out;
}

}  // namespace knitd::knitout
