// Chain bind-off: securing loops that no stitch takes (thesis 6.1.1's
// bind-off rows: the tops of columns that end inside the fabric, or a yarn's
// last loops) with the yarn, as a hand knitter does. Each ended loop is
// knit, and its new loop moved onto the next ended loop, which is knit
// through both. The caller holds the chain's last loop: a stitch knits
// through it, or a tail of stitches on its needle is dropped and tied off.
//
// Free functions over needles; the scheduler (compile.hpp) decides which
// loops to bind off and checks the result in its proof.
#pragma once

#include <cstddef>
#include <span>
#include <string>
#include <vector>

#include "core/knitout/program.hpp"

namespace knitd::schedule {

// The needle facing `n` on the other bed at racking 0.
knitout::Needle across(knitout::Needle n);

// The racking at which a transfer between `a` and `b` (on opposite beds)
// is straight across: back needle n faces front needle n + racking.
int racking_between(knitout::Needle a, knitout::Needle b);

// The racking move_loops_lines(a, b) transfers at (0: straight across).
int move_racking(knitout::Needle a, knitout::Needle b);

// The knitout lines that move the loops on `a` onto `b` (front or back
// needles), at racking 0 before and after: one transfer across the beds, or
// two through the needle across from `a` when both are on one bed (half
// gauge keeps that needle free).
std::vector<std::string> move_loops_lines(knitout::Needle a, knitout::Needle b);

// The widest spacing (needles apart, +1 across the beds, as the slack rule
// measures) between a loop that stays on `still` and the loops
// move_loops_lines(a, b) moves, over its steps and rackings.
double widest_spacing_while_moving(knitout::Needle still, knitout::Needle a, knitout::Needle b);

// Whether move_loops_lines(a, b) stays within racking `max_rack`.
bool can_move_loops(knitout::Needle a, knitout::Needle b, int max_rack);

struct ChainBindOff {
  std::vector<std::string> lines;    // knitout, racking 0 at the end
  std::vector<std::size_t> owner;    // per line: the index of the loop it works on
  std::vector<std::size_t> knit_at;  // per loop: the index in `lines` of the knit that binds it off
  std::vector<std::size_t> tail_at;  // per tail stitch: the index in `lines` of its knit
  knitout::Needle last;              // where the chain's last loop (or the tail's) is
};

// Binds off `loops` (needles, in yarn order) with `carrier`, the yarn's last
// stitch being at `from`; `after` is where the chain's last loop goes next
// (its own needle for a tail), which sets the direction of the last knit.
// With `tail` > 0 the chain's last loop is knit `tail` more times on its
// needle, each through the one before, in alternate directions (a tail to
// drop and tie off by hand where the yarn ends).
//
// The run is cut where two loops lie more than one slot (2 needles) apart.
// In each piece the loops after the first are set on alternate beds (every
// other one straight across, in one pass), so that each chain step inside a
// piece is a single transfer across the beds; onto a piece's first loop a
// step takes one or two transfers, made before that piece's loops go
// across, so that no loop waits across a big rack. Racks are undone before
// each knit.
//
// Preconditions: consecutive loops within can_move_loops of each other; the
// needle across each loop is free.
ChainBindOff chain_bind_off(std::span<const knitout::Needle> loops, knitout::Needle from, knitout::Needle after,
                            const std::string& carrier, int tail = 0);

}  // namespace knitd::schedule
