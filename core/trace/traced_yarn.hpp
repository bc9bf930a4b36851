// The traced yarn (thesis 6.1.2): stitches in yarn order, each with its type,
// direction, loop-wise links and position, and the exchange format of
// autoknit's traced-stitches file (.st), so traced work can go to and come
// from autoknit's scheduler.
//
// .st: one stitch per line, `yarn type dir in0 in1 out0 out1 x y z`, single
// spaces, LF after every line, no header. Links are 0-based line numbers of
// the stitches whose loops this one pulls through (in) or that pull through
// its loop (out), -1 when unused; a single link sits in slot 0, slot 1 only
// for the second in of a decrease or the second out of an increase. Ins point
// to earlier lines, outs to later ones, and every link is listed at both
// ends. Yarns are numbered from 1 (read_st also takes a file that numbers
// them from 0, as autoknit's test files do, and counts its ids up by one);
// each yarn's stitches form one block in yarn order. Positions may be `nan`.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "core/common/expected.hpp"

namespace knitd::trace {

enum class StitchType : std::uint8_t {
  Start,     // 's': a new loop with nothing below it; 0 ins, 1 out
  End,       // 'e': the last loop of a column; 1 in, 0 outs
  Tuck,      // 't': at a turn; 1 in, 1 out
  Miss,      // 'm': yarn passes without a loop (a placeholder in the column); 1 in, 1 out
  Knit,      // 'k': 1 in, 1 out
  Increase,  // 'i': a loop two stitches pull through; 1 in, 2 outs
  Decrease,  // 'd': pulled through two loops; 2 ins, 1 out
};

// 'c' clockwise / 'a' anticlockwise, relative to the tube being knit.
enum class StitchDir : std::uint8_t { Clockwise, Anticlockwise };

constexpr std::int32_t kNone = -1;

struct Stitch {
  std::uint32_t yarn = 1;
  StitchType type = StitchType::Knit;
  StitchDir dir = StitchDir::Anticlockwise;
  std::array<std::int32_t, 2> in{kNone, kNone};
  std::array<std::int32_t, 2> out{kNone, kNone};
  std::array<double, 3> position{};  // millimetres; NaN when unknown
};

struct TracedYarn {
  std::vector<Stitch> stitches;  // in yarn order, yarn after yarn
};

char to_char(StitchType t);
int in_count(StitchType t);   // links the type needs in its in slots
int out_count(StitchType t);  // and in its out slots

// Checks the invariants above; errors name the 1-based line (stitch index + 1).
std::vector<Error> check(const TracedYarn& traced);

std::string write_st(const TracedYarn& traced);
// Parses and checks a .st file; the first problem is the error.
Expected<TracedYarn> read_st(std::string_view text, std::string_view source = {});

}  // namespace knitd::trace
