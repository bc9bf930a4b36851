// Face programs: the knitout fragments of code faces, parsed and expanded for
// a placement on the machine (thesis 5.1, 7.3.1).
//
// A fragment line is one knitout operation over placeholders (see CodeFace):
//   knit|tuck|miss D|~D <needle> Y     split D|~D <needle> <needle> Y
//   xfer <needle> <needle>             drop <needle>         in Y / out Y
// with <needle> = n<k> (the face's bed) or o<k> (the other bed). expand()
// turns them into knitout lines for a FacePlacement, adding the rack each
// xfer needs and racking back to 0 at the end of every part, so a face always
// leaves the machine at racking 0.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "core/asm/face_library.hpp"
#include "core/common/expected.hpp"

namespace knitd::stitchmesh {

struct NeedleRef {
  bool opposite = false;  // o<k> rather than n<k>
  int offset = 0;         // k
};

struct FragmentOp {
  std::string op;                  // knit, tuck, miss, split, xfer, drop, in, out
  bool reverse = false;            // ~D rather than D
  std::vector<NeedleRef> needles;  // in the order written
  bool uses_carrier = false;
};

// Parses one fragment line; the error says which token is wrong.
Expected<FragmentOp> parse_fragment_line(std::string_view line);

// Where one face runs. Stitch step k of the face lies at needle
// `needle + k * pitch` on the face's bed, or `needle - k * pitch` when
// `mirrored` (the back layer of a tube, whose outside faces the back).
struct FacePlacement {
  bool front = true;
  int needle = 0;
  int pitch = 1;
  bool mirrored = false;
  std::string carrier = "1";
};

struct ExpandedFace {
  std::vector<std::string> pre, main, post;  // knitout lines
};

// Expands every part of `face` for `where`. Precondition: the face passed
// check_library (its lines parse).
Expected<ExpandedFace> expand(const CodeFace& face, const FacePlacement& where);

// The needle the face's loc `k` lands on, and its bed.
struct PlacedNeedle {
  bool front = true;
  int index = 0;
};
PlacedNeedle place(const FacePlacement& where, NeedleRef ref);

}  // namespace knitd::stitchmesh
