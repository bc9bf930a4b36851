// Transfer planning: the xfer and rack operations that move the loops of one
// cycle (a tube, loops around both beds) or one sheet (an open row of loops)
// from a START layout to an END layout, as in McCann et al. 2016 "A Compiler
// for 3D Machine Knitting" (thesis 7.2: collapse, shift, expand, roll).
//
// Model. A layout gives, for each loop in yarn (cycle) order, the needle it
// is on: f or b, any index. END may stack loops that are consecutive in cycle
// order on one needle (decreases). Both layouts are at racking 0. The machine
// has sliders (fs, bs) that may hold loops between transfers.
//
// Racking follows the knitout specification: at racking R, back needle n faces
// front needle n+R, so xfer f n -> b (n-R) and b n -> f (n+R), and a loop on a
// back-side needle (b or bs) n sits at horizontal position n+R; a front-side
// loop sits at n. Transfers never move a loop horizontally; only racking does,
// and it moves every back-side loop at once.
//
// Slack (thesis Property 4.1, with k = PlanLimits::slack). For each yarn-wise
// pair of loops (i, i+1), and (last, first) on a cycle, the horizontal
// distance |x_i - x_(i+1)| must stay at most k * max(1, its distance at START)
// after every operation, including the final return to racking 0; so must
// any further pairs the caller names (PlanLimits::also_neighbours). The thesis
// adds 1 for loops on opposite beds; that constant is left out here (as in
// McCann et al.'s planner), because with it k = 1 would forbid any transfer
// that leaves a neighbour on the other bed.
//
// Algorithm. The plan is a sequence of passes (one source side, one racking).
// Each loop's whole story is its set of passes in which it flips sides: its
// needle index changes by -R at an f->b flip and +R at a b->f flip, so which
// flips reach its END needle follows from the rackings alone, and the slack
// between two neighbours follows from their two flip sets and the rackings.
// The planner searches racking sequences with 1, 2, ... passes (depth-first,
// rackings no larger than the longest move plus one, pruned by what each
// pair of neighbours can still reach while keeping slack, and by whether
// every distinct move still has a pass to go on with at the next level), and for each
// complete sequence chooses every loop's flip set by
// dynamic programming around the cycle (fewest transfers, slack kept for
// every pair; a further pair by trying each flip set of its first loop).
// Needles and sliders are then assigned pass by pass (a loop from a slider
// must land on a needle; a loop lands on its END needle on its last flip;
// otherwise a free needle, else a free slider), and the whole plan
// is replayed with every rule checked. The first pass count with a valid plan
// wins, the fewest transfers among those. Collapse/shift/expand and rolls are
// what this finds: e.g. a tube shift collapses the front loops onto the back
// sliders at racking 0, racks, moves both layers to the front side at once,
// and expands the back layer at the other racking.
//
// Limits: the search is exhaustive only up to PlanLimits::max_passes, a
// work budget and rackings of the longest move plus one; yarn carriers and
// tangles beyond slack are not considered.
#pragma once

#include <climits>
#include <cstdint>
#include <map>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "core/common/expected.hpp"
#include "core/knitout/program.hpp"

namespace knitd::schedule {

using knitout::Bed;
using knitout::Needle;

class TransferPlanCache;

struct PlanLimits {
  int max_racking = 4;  // |R| of any transfer, whole needles, >= 0
  int slack = 1;        // k of Property 4.1, >= 1 (2 allows increases)
  int max_stack = 2;    // loops one needle or slider may hold, >= 1
  // Loops on a needle as the machine counts them: loop i stands for held[i]
  // of them (a loop a short row's turn tucked on is two; empty: one each),
  // and no needle of START or END may hold more than max_held. Loops only
  // ever share a needle on the way to sharing it at END, so END bounds
  // every stack of the plan.
  std::vector<int> held;
  int max_held = INT_MAX;
  // The unit distance between neighbouring loops (thesis 4: L needles for L
  // layers; 2 at half gauge): a pair may stretch to slack * max(unit, its START distance).
  int unit = 1;
  bool sliders = true;  // the machine has sliders (fs, bs) the plan may use
  // Slack is measured against this layout instead of START when set (same
  // loops, same order): a move made in stages keeps the first stage's limits.
  std::vector<Needle> slack_reference;
  // Needle indices usable on both beds, inclusive (START and END must lie
  // inside; intermediate needles too).
  int min_needle = -1000000;
  int max_needle = 1000000;
  // Narrower ranges for one bed (its needles and sliders), inclusive: a
  // branch's tube rolled beside another branch's loops must keep to its own
  // side of them on each bed, or its yarn would cross theirs.
  int front_min = -1000000, front_max = 1000000;
  int back_min = -1000000, back_max = 1000000;
  // Stacking order: (lower, upper) pairs of loops. Where END stacks both on
  // one needle, `upper` must lie above `lower` there, i.e. arrive later (a
  // leaning decrease: the loop moved onto its neighbour lies on top). Pairs
  // END does not stack are ignored, so one list may serve a staged move, and
  // so are pairs START already stacks (their order cannot change).
  std::vector<std::pair<int, int>> stack_above;
  // More pairs of loops that keep slack like yarn-wise neighbours: loops a
  // yarn made one after the other that do not sit next to each other in the
  // cycle's order (the yarn ran across an arc of loops left on the needles,
  // say where a tube split). Each pair's horizontal distance stays at most
  // its `reach` (the caller's measure of its slack).
  struct SlackPair {
    int a = 0, b = 0;
    int reach = 1;
  };
  std::vector<SlackPair> also_neighbours;
  int max_passes = 8;             // search depth
  std::int64_t max_work = 5000000;  // search steps before giving up (about a second or two)
  // For a layout change made in stages (layout_change.hpp): the steps for
  // the first one-go try and for each stage (at most max_work).
  std::int64_t quick_work = 200000;
  // Answers already found, by their whole input (not owned; may be null).
  TransferPlanCache* cache = nullptr;
};

// Whether a bed's range is narrowed from its default (a branch beside another).
inline bool bed_range_narrowed(const PlanLimits& l) {
  return l.front_min > -1000000 || l.front_max < 1000000 || l.back_min > -1000000 || l.back_max < 1000000;
}

// Whether a needle or slider lies inside the limits' ranges (both beds' and its own bed's).
inline bool within_limits(const PlanLimits& l, Needle n) {
  const bool front = n.bed == Bed::Front || n.bed == Bed::FrontSlider;
  return n.index >= l.min_needle && n.index <= l.max_needle && n.index >= (front ? l.front_min : l.back_min) &&
         n.index <= (front ? l.front_max : l.back_max);
}

// One xfer, made at racking `racking` (from and to are aligned there).
struct TransferStep {
  Needle from;
  Needle to;
  int racking = 0;
};

struct TransferPlan {
  std::vector<TransferStep> steps;  // in order
  int passes = 0;     // a new pass when racking or source side (f/fs vs b/bs) changes
  int transfers = 0;  // steps.size()
  int racks = 0;      // racking changes, from 0 through the steps and back to 0
};

// Plans by their whole input (START, END, cycle or sheet, every limit), so
// a caller that asks the same again (a layout tried in a second round, the
// stages two routes share) is answered without a second search. The search
// is deterministic, so the answer is the one it would find. Not thread-safe:
// one per compile. Holds at most `capacity` answers (then starts afresh).
class TransferPlanCache {
 public:
  explicit TransferPlanCache(std::size_t capacity = 4096) : capacity_(capacity) {}
  const Expected<TransferPlan>* find(const std::string& key) const;
  void put(std::string key, Expected<TransferPlan> answer);
  std::size_t hits() const { return hits_; }
  std::size_t size() const { return answers_.size(); }

 private:
  std::size_t capacity_;
  mutable std::size_t hits_ = 0;
  std::map<std::string, Expected<TransferPlan>> answers_;
};

// Plans transfers for a cycle: loop i is yarn-wise next to i+1 and the last
// loop to the first.
//   from, to: needle (f or b) of each loop at START and END, same length.
// Preconditions (else an InvalidArgument error naming the loop and needle):
//   no sliders; indices inside [min_needle, max_needle]; loops sharing a START
//   needle are consecutive and share their END needle; loops sharing an END
//   needle are consecutive, at most max_stack and hold at most max_held
//   (counting `held`); END keeps the neighbours'
//   slack; also_neighbours name distinct loops.
// Returns the plan with the fewest passes found (then fewest transfers), or
// an Unsupported error when none exists within the limits (END beyond a
// further pair's reach among them).
Expected<TransferPlan> plan_cycle_transfers(std::span<const Needle> from, std::span<const Needle> to,
                                            const PlanLimits& limits = {});

// The same for a sheet: loop i is yarn-wise next to i+1 only (no wrap).
Expected<TransferPlan> plan_sheet_transfers(std::span<const Needle> from, std::span<const Needle> to,
                                            const PlanLimits& limits = {});

// Passes of a list of steps: a new pass whenever the racking or the source
// side (f/fs vs b/bs) changes between consecutive steps.
int count_transfer_passes(std::span<const TransferStep> steps);

// Whether `plan`, replayed from `from`, leaves every (lower, upper) pair of
// `stack_above` that it stacks on one needle with `upper` above `lower`
// (pairs stacked at `from` already are not judged). Transferred loops land on top of
// the loops already on a needle, in their own order.
bool keeps_stack_order(const TransferPlan& plan, std::span<const Needle> from,
                       std::span<const std::pair<int, int>> stack_above);

// The plan as knitout lines: "rack R" before each step whose racking differs
// from the current one (starting at 0), "xfer a b" per step, and a final
// "rack 0" if needed. No header.
std::string to_knitout(const TransferPlan& plan);

}  // namespace knitd::schedule
