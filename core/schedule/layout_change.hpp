// Layout changes between courses: the xfers and racks that bring a course's
// loops from where the last course left them to the layout chosen for it.
// The transfer planner (transfer_plan.hpp) finds a plan in one go where the
// move is small; bigger moves are made in stages it can each find quickly:
// rolls first, one layer at a time in steps of a few needles, slot by slot
// (built, not searched), and, for a tube that must roll far round itself,
// through whole tube layouts one slot apart.
#pragma once

#include <cstddef>
#include <functional>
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
  int cycle_pos(int slot) const { return (slot + rotation) % k; }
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

// Plans the move of a cycle's loops from `from` to `to` (in the course's
// order, as plan_cycle_transfers takes them). `order` lists the loop indices
// in the order the loops sit round the tube now (it differs from the
// course's where a decrease takes two loops with an arc of other loops
// between them); `rightwards` is the course's direction (TubeLayout). Every
// plan found is offered to `accept` (the machine's own slack check) before
// it is returned; `staged_roll` false tries only the quick ways (a step
// inside a staged move). Unsupported when no way finds an accepted plan.
Expected<TransferPlan> plan_layout_change(const std::vector<Needle>& from, const std::vector<Needle>& to,
                                          const std::vector<std::size_t>& order, bool rightwards,
                                          const PlanLimits& limits,
                                          const std::function<bool(const TransferPlan&)>& accept,
                                          bool staged_roll = true);

}  // namespace knitd::schedule
