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

// A plan is found for the move with the loops round the tube in course
// order, at the compiler's limits and search budget, and it moves them.
void expect_planned_in_course_order(const std::vector<Needle>& from, const std::vector<Needle>& to) {
  std::vector<std::size_t> order(from.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  PlanLimits lim = swg_limits();
  lim.max_work = 3000000;
  auto plan = plan_layout_change(from, to, order, true, lim, any_plan);
  ASSERT_TRUE(plan) << plan.error().to_string();
  expect_moves(from, to, *plan);
}

// A decrease at a tube's corner whose two loops each hold a short row's
// tuck: four loops, one more than a machine that holds three a needle takes.
// The planner refuses such an END; so must the route built slot by slot,
// which once stacked them (autoknit's split-2-3 test model on the Kniterate:
// the program then failed its proof). With one tuck, three loops: planned.
TEST(LayoutChange, NoRouteStacksMoreLoopsThanANeedleHolds) {
  const std::vector<Needle> from = {{Bed::Front, 10}, {Bed::Front, 12}, {Bed::Front, 14}, {Bed::Front, 16},
                                    {Bed::Back, 17},  {Bed::Back, 15},  {Bed::Back, 13},  {Bed::Back, 11}};
  std::vector<Needle> to = from;
  to[0] = to[1];
  std::vector<std::size_t> order(from.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  PlanLimits lim = swg_limits();
  lim.max_work = lim.quick_work = 1;  // the searches give up: only built routes remain
  lim.held.assign(from.size(), 1);
  lim.held[0] = lim.held[1] = 2;
  lim.max_held = 3;
  EXPECT_FALSE(plan_layout_change(from, to, order, true, lim, any_plan, false));
  lim.held[1] = 1;
  auto plan = plan_layout_change(from, to, order, true, lim, any_plan, false);
  ASSERT_TRUE(plan) << plan.error().to_string();
  expect_moves(from, to, *plan);
}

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

// The same long roll from a tube whose beds hold 22 and 18 loops, its edges
// 5 needles apart (beyond slack 2 at half gauge, but where they were made):
// the walk starts from the nearest whole layout whose edges keep slack (the
// nearest one by distance has the same wide edges), to a balanced tube.
TEST(LayoutChange, LongRollFromATubeWithWideEdges) {
  TubeLayout a = tube(40, 22, 0, 100), b = tube(40, 20, 9, 100);
  a.off_back = 102;
  const auto from = needles_of(a);
  const auto to = needles_of(b);
  std::vector<std::size_t> order(from.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  const PlanLimits lim = swg_limits();
  EXPECT_FALSE(plan_layout_change(from, to, order, true, lim, any_plan, false));
  auto plan = plan_layout_change(from, to, order, true, lim, any_plan);
  ASSERT_TRUE(plan) << plan.error().to_string();
  expect_moves(from, to, *plan);
}

// A 63-loop tube narrowing to 56 slots (the duck's course 47): seven
// decreases on one half of the back, both halves of the back closing in by
// up to four slots, and three corner loops rolling from the front to the
// back. Neither one plan nor the walk through whole 63-slot layouts finds it
// (the last step, all seven decreases at once, is too much); making the
// decreases on the way, one a step, does.
TEST(LayoutChange, NarrowingTubeMakesItsDecreasesOnTheWay) {
  auto needles = [](const std::string& text) {
    std::vector<Needle> v;
    std::size_t p = 0;
    while (p < text.size()) {
      const std::size_t q = std::min(text.find(' ', p), text.size());
      v.push_back({text[p] == 'f' ? Bed::Front : Bed::Back, std::stoi(text.substr(p + 1, q - p - 1))});
      p = q + 1;
    }
    return v;
  };
  std::string from_text, to_text;
  for (int b = 293; b >= 249; b -= 2) from_text += "b" + std::to_string(b) + " ";
  for (int f = 248; f <= 310; f += 2) from_text += "f" + std::to_string(f) + " ";
  for (int b = 309; b >= 295; b -= 2) from_text += "b" + std::to_string(b) + (b > 295 ? " " : "");
  to_text = "b287 b287 b285 b285 b283 b283 b281 b279 b277 b275 b275 b273 b273 b271 b271 b269 b269 b267 b265 b263 b261 b259 "
            "b257 b255 b253 ";
  for (int f = 252; f <= 308; f += 2) to_text += "f" + std::to_string(f) + " ";
  for (int b = 305; b >= 289; b -= 2) to_text += "b" + std::to_string(b) + (b > 289 ? " " : "");
  const auto from = needles(from_text), to = needles(to_text);
  ASSERT_EQ(from.size(), 63u);
  ASSERT_EQ(to.size(), 63u);
  expect_planned_in_course_order(from, to);
}

// Needles in runs along a bed, two apart (half gauge): "f274:318 b321:291".
std::vector<Needle> runs_of(const std::string& text) {
  std::vector<Needle> v;
  std::size_t p = 0;
  while (p < text.size()) {
    const std::size_t q = std::min(text.find(' ', p), text.size());
    const std::size_t colon = text.find(':', p);
    const Bed bed = text[p] == 'f' ? Bed::Front : Bed::Back;
    const int a = std::stoi(text.substr(p + 1, colon - p - 1)), b = std::stoi(text.substr(colon + 1, q - colon - 1));
    for (int i = a;; i += a <= b ? kPitch : -kPitch) {
      v.push_back({bed, i});
      if (i == b) break;
    }
    p = q + 1;
  }
  return v;
}

// A 105-loop tube with two gaps on the back, of 6 and 5 slots, where the
// loops of columns that ended were bound off (spot's course 70): the next
// course closes them while three loops roll round the corners. Too much for
// one plan or for the first step of the walk through whole layouts; closing
// one slot a step, the gaps taken as empty slots of a whole layout, works.
TEST(LayoutChange, TubeClosesTheGapsOfBoundOffColumnsOnTheWay) {
  const auto from = runs_of("f274:318 b321:291 b277:255 b243:205 f206:272");
  const auto to = runs_of("f274:314 b313:291 b287:211 f208:272");
  ASSERT_EQ(from.size(), 105u);
  ASSERT_EQ(to.size(), 105u);
  expect_planned_in_course_order(from, to);
}

// A branch's tube rolled beside another branch's loops keeps to its own side
// of them on each bed: here the other branch holds b13 and up and f12 and up.
// The roll by one slot of a 12-loop tube on f0-f10 / b1-b11 is found, and no
// step puts a loop on either bed beyond needle 11.
TEST(LayoutChange, PerBedRangesKeepARollOnItsOwnSide) {
  const auto from = needles_of(tube(12, 6, 0, 0));
  const auto to = needles_of(tube(12, 6, 1, 0));
  std::vector<std::size_t> order(from.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  PlanLimits lim = swg_limits();
  lim.min_needle = 0;
  lim.front_max = 11;
  lim.back_max = 12;
  auto plan = plan_layout_change(from, to, order, true, lim, any_plan);
  ASSERT_TRUE(plan) << plan.error().to_string();
  for (const auto& st : plan->steps)
    for (Needle n : {st.from, st.to}) EXPECT_TRUE(within_limits(lim, n)) << knitout::to_string(n);
  // Loops on the other branch's side are refused outright (b13-b19 here).
  const auto beyond = needles_of(tube(12, 6, 0, 4));
  const auto refused = plan_cycle_transfers(beyond, beyond, lim);
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().code, ErrorCode::InvalidArgument);
}

// The torus's merge (yarn 2, course 73) in small: the cycle holds branch 1
// at positions 2-5 and branch 2 at 6-9, 0, 1; the merged course takes branch
// 1 in order but runs through branch 2 from position 8, two loops on from the
// start of its arc. Branch 2 must roll by two; branch 1 need not.
TEST(LayoutChange, MergeRollsTurnTheBranchWhoseRunStartsElsewhere) {
  const std::vector<std::uint32_t> live = {2, 2, 1, 1, 1, 1, 2, 2, 2, 2};
  const std::vector<std::size_t> pos = {2, 3, 4, 5, 8, 9, 0, 1, 6, 7};
  const std::vector<std::uint32_t> branch = {1, 1, 1, 1, 2, 2, 2, 2, 2, 2};
  const auto rolls = merge_rolls(live, pos, branch);
  ASSERT_EQ(rolls.size(), 1u);
  EXPECT_EQ(rolls[0].begin, 6u);
  EXPECT_EQ(rolls[0].len, 6u);
  EXPECT_EQ(rolls[0].shift, 2);
  // Loops the course leaves at the seam may take the arc's start: position 6
  // left, the run from 7 on needs no roll.
  EXPECT_TRUE(merge_rolls(live, {2, 3, 4, 5, 7, 8, 9, 0, 1}, {1, 1, 1, 1, 2, 2, 2, 2, 2}).empty());
  // A course that takes the cycle in order needs none either.
  EXPECT_TRUE(merge_rolls(live, {2, 3, 4, 5, 6, 7, 8, 9, 0, 1}, branch).empty());
  // The shorter way round: starting five on in a six-loop arc is one back.
  const auto back = merge_rolls(live, {2, 3, 4, 5, 1, 6, 7, 8, 9, 0}, branch);
  ASSERT_EQ(back.size(), 1u);
  EXPECT_EQ(back[0].shift, -1);
}

// The whole tube layout a rolled branch goes to is balanced and slides along
// the bed to keep inside its side: 12 loops on f8-f22 / b9-b15 (8 and 4)
// beside a branch from b17 and f24 on become 6 and 6 with no back needle
// beyond b16.
TEST(LayoutChange, BranchTubeLayoutIsBalancedAndInside) {
  const auto from = needles_of(tube(12, 8, 0, 4));
  PlanLimits lim = swg_limits();
  lim.min_needle = 0;
  lim.back_max = 16;
  lim.front_max = 23;
  const auto t = nearest_tube_layout(from, true, lim);
  ASSERT_TRUE(t);
  EXPECT_EQ(t->front, 6);
  for (Needle n : needles_of(*t)) EXPECT_TRUE(within_limits(lim, n)) << knitout::to_string(n);
}

}  // namespace
}  // namespace knitd::schedule
