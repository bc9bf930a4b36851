// Layout changes between courses: moves the planner cannot find in one go
// are made in stages. Every plan is run through the knitout simulator (cast
// on START, then the plan) on the SWG profile: no errors, and each loop ends
// on its END needle.
#include "core/schedule/layout_change.hpp"

#include <gtest/gtest.h>

#include <numeric>
#include <string>
#include <vector>

#include "core/knitout/parser.hpp"
#include "core/knitout/simulator.hpp"
#include "tests/knitout/test_util.hpp"

namespace knitd::schedule {
namespace {

TubeLayout tube(int k, int front, int rotation, int off) {
  TubeLayout L;
  L.k = k;
  L.front = front;
  L.rotation = rotation;
  L.off_front = off;
  L.off_back = off;
  return L;
}

// The compiler's limits on the SWG (racking 8, slack 2 at half gauge), with
// a smaller search budget so a test that gives up does so quickly.
PlanLimits swg_limits() {
  PlanLimits l;
  l.max_racking = 8;
  l.slack = 2;
  l.max_stack = 2;
  l.unit = kPitch;
  l.min_needle = 1;
  l.max_needle = 540;
  l.max_work = 400000;
  return l;
}

void expect_moves(const std::vector<Needle>& from, const std::vector<Needle>& to, const TransferPlan& plan) {
  std::string k = ";!knitout-2\n;;Machine: SWG091N2\n;;Gauge: 15\n;;Carriers: 1 2 3 4 5 6 7 8 9 10\n;;Position: Keep\nin 3\n";
  for (std::size_t i = 0; i < from.size(); ++i) {
    const bool up = i + 1 < from.size() ? from[i + 1].index >= from[i].index : true;
    k += std::string("tuck ") + (up ? "+ " : "- ") + knitout::to_string(from[i]) + " 3\n";
  }
  k += "out 3\n" + to_knitout(plan);
  auto parsed = knitout::parse(k);
  ASSERT_TRUE(parsed.ok());
  const auto sim = knitout::simulate(parsed.program, test::profile("swg091n2"));
  EXPECT_EQ(sim.error_count(), 0u) << test::dump(sim.diagnostics);
  ASSERT_EQ(sim.loops.size(), from.size());
  for (std::size_t i = 0; i < from.size(); ++i) {
    const auto hist = sim.needle_history(sim.loops[i]);
    ASSERT_FALSE(hist.empty());
    EXPECT_EQ(hist.back().needle, to[i]) << "loop " << i << " ends on " << knitout::to_string(hist.back().needle);
  }
}

const auto any_plan = [](const TransferPlan&) { return true; };

// A 40-loop tube that must roll 8 slots round itself (every loop goes round
// a corner or 8 slots along its bed): beyond the planner's search in one go
// and beyond the layer-by-layer stages, but a walk through whole tube
// layouts, one slot per step, gets there.
TEST(LayoutChange, LongRollGoesThroughWholeTubeLayouts) {
  const auto from = needles_of(tube(40, 20, 0, 100));
  const auto to = needles_of(tube(40, 20, 8, 100));
  std::vector<std::size_t> order(from.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  const PlanLimits lim = swg_limits();
  EXPECT_FALSE(plan_cycle_transfers(from, to, lim));
  EXPECT_FALSE(plan_layout_change(from, to, order, true, lim, any_plan, false));
  auto plan = plan_layout_change(from, to, order, true, lim, any_plan);
  ASSERT_TRUE(plan) << plan.error().to_string();
  expect_moves(from, to, *plan);
}

}  // namespace
}  // namespace knitd::schedule
