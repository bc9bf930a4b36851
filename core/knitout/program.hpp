// The knitout program model: one Line per line of a knitout file, in order.
//
// A Line holds an optional operation and an optional comment, as the
// specification defines them, so comments, blank lines and `;!source:`
// annotations survive a parse/write round trip. Carrier names are interned
// (CarrierId indexes Program::carrier_names()) and variable-length text lives
// in per-program pools, which keeps a Line small and parsing allocation-free
// on the hot path.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "core/common/big_allocator.hpp"

namespace knitd::knitout {

enum class Bed : std::uint8_t { Front, Back, FrontSlider, BackSlider };

// True for f and fs: the two beds that face each other are front-side and back-side.
inline bool is_front_side(Bed b) { return b == Bed::Front || b == Bed::FrontSlider; }
inline bool is_slider(Bed b) { return b == Bed::FrontSlider || b == Bed::BackSlider; }

struct Needle {
  Bed bed = Bed::Front;
  std::int32_t index = 0;
  friend bool operator==(const Needle&, const Needle&) = default;
};

std::string to_string(Needle n);  // "f12", "bs-3"

enum class Direction : std::uint8_t { None, Plus, Minus };
char to_char(Direction d);  // '+', '-', or '?' for None

enum class OpCode : std::uint8_t {
  None,  // a line with no operation (blank or comment only)
  In,
  Inhook,
  Releasehook,
  Out,
  Outhook,
  Stitch,
  Rack,
  Knit,
  Tuck,
  Split,
  Drop,
  Amiss,
  Xfer,
  Miss,
  Pause,
  XStitchNumber,
  XSpeedNumber,
  XPresserMode,
  XSubRollerNumber,
  XOther,  // any other x-* opcode, kept verbatim
};
constexpr int kOpCodeCount = static_cast<int>(OpCode::XOther) + 1;

// The opcode's spelling in knitout ("knit", "x-stitch-number"); "" for None
// and for XOther (whose name is in Line::extension).
std::string_view opcode_name(OpCode op);
std::optional<OpCode> opcode_from_name(std::string_view name);

enum class PresserMode : std::uint8_t { Off, Auto, On };
std::string_view to_string(PresserMode m);

using CarrierId = std::uint16_t;

// A slice of a per-program pool.
struct PoolRef {
  std::uint32_t offset = 0;
  std::uint32_t size = 0;
};

// One line of a program. Which fields mean something depends on `op`:
//   In..Outhook: carriers            Stitch: value (L), value2 (T)
//   Rack: value (R)                  Knit/Tuck/Miss: dir, needle, carriers
//   Split: dir, needle, needle2, carriers   Drop/Amiss: needle
//   Xfer: needle, needle2            X*Number: value (an integer)
//   XPresserMode: presser            XOther: extension (the line's text up to the comment)
struct Line {
  OpCode op = OpCode::None;
  Direction dir = Direction::None;
  PresserMode presser = PresserMode::Off;
  bool has_comment = false;  // distinguishes "knit + f1 A ;" from "knit + f1 A"
  Needle needle;
  Needle needle2;
  double value = 0.0;
  double value2 = 0.0;
  PoolRef carriers;   // into Program's carrier pool
  PoolRef comment;    // into Program's text pool: what follows ';'
  PoolRef extension;  // into Program's text pool: XOther text
  std::uint32_t line_number = 0;  // 1-based line in the source text; 0 if built in code
};

struct Header {
  std::string name;   // e.g. "Carriers", "Yarn-5", "X-Presser"
  std::string value;  // text after ": "
  friend bool operator==(const Header&, const Header&) = default;
};

// The Carriers header decoded: rails front to back, each a left-to-right list
// of names (one name per rail on single-carrier-rail machines). A ';' inside a
// rail separates its left-side and right-side carriers; `split` is the count
// of names on the left side, or -1 when the rail has no ';'.
struct CarrierRail {
  std::vector<std::string> names;
  int split = -1;
  friend bool operator==(const CarrierRail&, const CarrierRail&) = default;
};

class Program {
 public:
  int version = 2;               // from ";!knitout-N"
  std::vector<Header> headers;   // in file order
  BigVector<Line> lines;         // everything after the header, in file order

  // --- headers ---
  // The value of the first header with this name, if any.
  std::optional<std::string_view> header(std::string_view name) const;
  // Replaces the value of the first header with this name, or appends one.
  void set_header(std::string_view name, std::string_view value);
  // The decoded Carriers header, or nothing if absent.
  std::optional<std::vector<CarrierRail>> carrier_layout() const;

  // --- carriers ---
  // Interns a carrier name (names must not contain ' ', ',' or ';').
  CarrierId intern_carrier(std::string_view name);
  std::optional<CarrierId> find_carrier(std::string_view name) const;
  std::string_view carrier_name(CarrierId id) const { return carrier_names_[id]; }
  std::size_t carrier_count() const { return carrier_names_.size(); }
  std::span<const CarrierId> carriers(const Line& l) const {
    return {carrier_pool_.data() + l.carriers.offset, l.carriers.size};
  }

  // --- text ---
  std::string_view comment(const Line& l) const { return text(l.comment); }
  std::string_view extension(const Line& l) const { return text(l.extension); }
  // The source location of a `;!source:` comment on this line, if any.
  std::optional<std::string_view> source_comment(const Line& l) const;

  // --- building ---
  PoolRef add_carrier_set(std::span<const CarrierId> ids);
  PoolRef add_text(std::string_view s);
  // Appends a line; `carriers` and `comment` are stored in the pools.
  Line& append(Line line, std::span<const CarrierId> carriers = {}, std::string_view comment = {},
               bool has_comment = false);
  void reserve(std::size_t lines, std::size_t text_bytes);

  // Convenience builders for code generation.
  Line& add_knit(Direction d, Needle n, std::span<const CarrierId> cs);
  Line& add_tuck(Direction d, Needle n, std::span<const CarrierId> cs);
  Line& add_miss(Direction d, Needle n, std::span<const CarrierId> cs);
  Line& add_split(Direction d, Needle n, Needle n2, std::span<const CarrierId> cs);
  Line& add_xfer(Needle from, Needle to);
  Line& add_drop(Needle n);
  Line& add_rack(double r);
  Line& add_carrier_op(OpCode op, std::span<const CarrierId> cs);
  Line& add_comment(std::string_view text);

  // Semantic equality: same version, headers and lines (carriers compared by
  // name, text by content; line numbers are not compared).
  friend bool operator==(const Program& a, const Program& b);

 private:
  std::string_view text(PoolRef r) const { return {text_pool_.data() + r.offset, r.size}; }

  std::vector<std::string> carrier_names_;
  BigVector<CarrierId> carrier_pool_;
  std::string text_pool_;
};

// Splits a carrier-set-free Carriers header value into rails; nothing if malformed.
std::optional<std::vector<CarrierRail>> parse_carrier_layout(std::string_view value);

}  // namespace knitd::knitout
