// Layout changes between courses: the xfers and racks that bring a course's
// loops from where the last course left them to the layout chosen for it.
// The transfer planner (transfer_plan.hpp) finds a plan in one go where the
// move is small; bigger moves are made in stages it can each find quickly:
// rolls first, one layer at a time in steps of a few needles, slot by slot
// (built, not searched), and, for a tube that must roll far round itself,
// through whole tube layouts one slot apart.
#pragma once

#include <cstddef>
#include <cstdlib>
#include <cstdint>
#include <functional>
#include <optional>
#include <vector>

#include "core/common/expected.hpp"
#include "core/schedule/transfer_plan.hpp"

namespace knitd::schedule {

constexpr int kPitch = 2;  // half gauge

// Where a course's slots are: a cycle of K slots, F on the front, half gauge
// (the front layer on even front needles, the back layer on odd back ones).
struct TubeLayout {
  int k = 0, front = 0, rotation = 0, off_front = 0, off_back = 0;
  bool rightwards = true;  // the yarn runs + on the front (faces "-r")
  double cost = 0;

  bool on_front(int slot) const { return cycle_pos(slot) < front; }
  int cycle_pos(int slot) const {
    const int q = slot + rotation;
    return q < k ? q : q % k;  // the same, without a division in the common case
  }
  Needle needle(int slot) const {
    const int q = cycle_pos(slot);
    const int back = k - front;
    if (q < front) return {Bed::Front, kPitch * (off_front + (rightwards ? q : front - 1 - q))};
    const int i = q - front;
    return {Bed::Back, kPitch * (off_back + (rightwards ? back - 1 - i : i)) + 1};
  }
};

// Where every slot of a layout is, in slot order.
std::vector<Needle> needles_of(const TubeLayout& layout);

// How far a loop moves from `now` to `target`, as the layout costs count
// it: in slots, a change of bed counting as three.
inline double slot_move_cost(Needle now, Needle target) {
  return std::abs(now.index / kPitch - target.index / kPitch) + (now.bed != target.bed ? 3.0 : 0.0);
}

// At a merge the course takes each branch's loops from where the merged row
// joins the branches (the saddle), but the live cycle holds each branch's
// arc from where the branches touched at their split; columns that wind round
// a branch between split and merge put the two places apart (thesis 4: a
// cycle can be rotated before a merge). Rolling a branch's arc turns it so
// that the course's run through it starts where the arc does: afterwards the
// arc is old[shift], old[shift + 1], ... (shift counted round the arc, the
// shorter way).
struct BranchRoll {
  std::size_t begin = 0, len = 0;  // the arc: cycle positions begin, ... begin + len - 1, cyclically
  int shift = 0;
};

// The rolls a merge course needs, one per branch arc that needs one.
// `live_branch` gives the branch of each loop of the cycle (the yarn that
// made it), `take_pos` the cycle position of each loop the course takes, in
// its order, and `take_branch` their branches. Empty when no roll is needed,
// or when the cycle is not two branch arcs with one run of the course
// through each (the course's order check then says what is wrong).
std::vector<BranchRoll> merge_rolls(const std::vector<std::uint32_t>& live_branch, const std::vector<std::size_t>& take_pos,
                                    const std::vector<std::uint32_t>& take_branch);

// The balanced tube layout (the layers differ by one slot at most) of where.size() slots, one
// loop per slot in cycle order, nearest to `where` and inside `limits`'
// ranges (slid along the bed to fit); nullopt when none fits. A branch rolled before a merge goes to one:
// its part of a wider tube can have corners too far apart for loops made
// side by side to wrap them.
std::optional<TubeLayout> nearest_tube_layout(const std::vector<Needle>& where, bool rightwards, const PlanLimits& limits);

// Plans the move of a cycle's loops from `from` to `to` (in the course's
// order, as plan_cycle_transfers takes them). `order` lists the loop indices
// in the order the loops sit round the tube now (it differs from the
// course's where a decrease takes two loops with an arc of other loops
// between them); `rightwards` is the course's direction (TubeLayout). Every
// plan found is offered to `accept` (the machine's own slack check) before
// it is returned; `staged_roll` false tries only the quick ways (a step
// inside a staged move). Unsupported when no way finds an accepted plan.
// limits.stack_above (leaning decreases) is kept: the move is planned as if
// the order were free, and where the loop meant for the bottom would arrive
// onto the one meant for the top, the top loop first steps out of the way
// (to the free needle or slider facing it) and comes back onto the other
// last. Where that cannot be done, the planner searches for an arrival order.
Expected<TransferPlan> plan_layout_change(const std::vector<Needle>& from, const std::vector<Needle>& to,
                                          const std::vector<std::size_t>& order, bool rightwards,
                                          const PlanLimits& limits,
                                          const std::function<bool(const TransferPlan&)>& accept,
                                          bool staged_roll = true);

}  // namespace knitd::schedule
