// The transfer planner: the six reference cases, random layouts, bad input.
// Every plan is run through the knitout simulator (cast on the START layout,
// then the plan) and checked independently of the planner: no simulator
// errors, each loop ends on its END needle, slack and stacking kept after
// every operation, and the pass and transfer counts the planner reports.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "core/knitout/machine_profile.hpp"
#include "core/knitout/parser.hpp"
#include "core/knitout/simulator.hpp"
#include "core/schedule/transfer_plan.hpp"

namespace knitd::schedule {
namespace {

using Layout = std::vector<Needle>;

Layout tube(int front, int back, int base) {
  Layout l;
  for (int i = 0; i < front; ++i) l.push_back({Bed::Front, base + i});
  for (int i = back - 1; i >= 0; --i) l.push_back({Bed::Back, base + i});
  return l;
}
Layout tube(int w, int base) { return tube(w, w, base); }
Layout sheet(int w, int base) {
  Layout l;
  for (int i = 0; i < w; ++i) l.push_back({Bed::Front, base + i});
  return l;
}
Layout shifted(Layout l, int s) {
  for (auto& n : l) n.index += s;
  return l;
}
// A 2x10 tube narrowed to 2x8 by a decrease at each corner: loops 0, 9, 10
// and 19 stack onto their neighbours inside.
Layout narrowed_at_corners(const Layout& from) {
  Layout to = from;
  to[0] = from[1];
  to[9] = from[8];
  to[10] = from[11];
  to[19] = from[18];
  return to;
}
Layout rolled(const Layout& l, int by) {
  Layout out(l.size());
  const int n = static_cast<int>(l.size());
  for (int i = 0; i < n; ++i) out[i] = l[((i + by) % n + n) % n];
  return out;
}

// A machine like the ideal one but with racking limit `rack`, sliders and a stacking limit.
knitout::MachineProfile machine(int rack, int stack) {
  std::string json = R"({"name": "xfer-test", "gauge": 15, "needles": null,
    "racking": {"max": )" + std::to_string(rack) +
                     R"(, "fractions": [0.25]}, "max_loops_per_needle": )" + std::to_string(stack) +
                     R"(, "carriers": "any", "hook": false, "sliders": true})";
  auto p = knitout::parse_machine_profile(json, "xfer-test");
  EXPECT_TRUE(p.has_value()) << (p ? "" : p.error().to_string());
  return p ? *p : knitout::MachineProfile{};
}

// Cast on one loop per START entry (in yarn order), then the plan.
std::string program(const Layout& from, const TransferPlan& plan, bool swg) {
  std::string k = ";!knitout-2\n";
  k += swg ? ";;Machine: SWG091N2\n;;Gauge: 15\n;;Carriers: 1 2 3 4 5 6 7 8 9 10\n;;Position: Keep\n"
           : ";;Carriers: A\n";
  const std::string c = swg ? "3" : "A";
  k += "in " + c + "\n";
  for (std::size_t i = 0; i < from.size(); ++i) {
    const bool up = i + 1 < from.size() ? from[i + 1].index >= from[i].index : true;
    k += std::string("tuck ") + (up ? "+ " : "- ") + knitout::to_string(from[i]) + " " + c + "\n";
  }
  k += "out " + c + "\n";
  k += to_knitout(plan);
  return k;
}

bool front_side(Bed b) { return knitout::is_front_side(b); }

// Replays the plan step by step without the planner's code: alignment,
// slack after every rack and xfer, stacking, passes; returns the final needles.
void replay(const Layout& from, const Layout& to, const TransferPlan& plan, const PlanLimits& lim, bool cycle) {
  const int n = static_cast<int>(from.size());
  std::vector<Needle> at = from;
  auto on = [&](Needle nd) {
    std::vector<int> r;
    for (int i = 0; i < n; ++i)
      if (at[i] == nd) r.push_back(i);
    return r;
  };
  int racking = 0;
  auto check_slack = [&](const std::string& when) {
    const int pairs = cycle ? n : n - 1;
    for (int i = 0; i < pairs; ++i) {
      const int j = (i + 1) % n;
      const int allowed = lim.slack * std::max(1, std::abs(from[i].index - from[j].index));
      const int xi = at[i].index + (front_side(at[i].bed) ? 0 : racking);
      const int xj = at[j].index + (front_side(at[j].bed) ? 0 : racking);
      ASSERT_LE(std::abs(xi - xj), allowed) << "loops " << i << " and " << j << " " << when;
    }
  };
  int passes = 0;
  for (std::size_t k = 0; k < plan.steps.size(); ++k) {
    const TransferStep& s = plan.steps[k];
    SCOPED_TRACE("step " + std::to_string(k) + ": xfer " + knitout::to_string(s.from) + " " +
                 knitout::to_string(s.to) + " at racking " + std::to_string(s.racking));
    ASSERT_LE(std::abs(s.racking), lim.max_racking);
    if (k == 0 || s.racking != plan.steps[k - 1].racking ||
        front_side(s.from.bed) != front_side(plan.steps[k - 1].from.bed))
      ++passes;
    if (s.racking != racking) {
      racking = s.racking;
      check_slack("after rack " + std::to_string(racking));
    }
    ASSERT_NE(front_side(s.from.bed), front_side(s.to.bed));
    ASSERT_FALSE(knitout::is_slider(s.from.bed) && knitout::is_slider(s.to.bed));
    const Needle f = front_side(s.from.bed) ? s.from : s.to;
    const Needle b = front_side(s.from.bed) ? s.to : s.from;
    ASSERT_EQ(f.index, b.index + s.racking) << "not aligned";
    auto moving = on(s.from);
    ASSERT_FALSE(moving.empty()) << "xfer from an empty needle";
    for (int i : moving) at[i] = s.to;
    ASSERT_LE(on(s.to).size(), static_cast<std::size_t>(lim.max_stack)) << "stacking limit";
    check_slack("after the xfer");
  }
  racking = 0;
  check_slack("after the final rack 0");
  EXPECT_EQ(passes, plan.passes);
  EXPECT_EQ(static_cast<int>(plan.steps.size()), plan.transfers);
  for (int i = 0; i < n; ++i) EXPECT_EQ(at[i], to[i]) << "loop " << i << " ends on " << knitout::to_string(at[i]);
}

// Runs the START cast-on and the plan in the simulator and checks the outcome.
void simulate_plan(const Layout& from, const Layout& to, const TransferPlan& plan, const PlanLimits& lim, bool swg) {
  SCOPED_TRACE(swg ? "on swg091n2" : "on a racking-" + std::to_string(lim.max_racking) + " machine");
  const std::string text = program(from, plan, swg);
  auto parsed = knitout::parse(text);
  ASSERT_TRUE(parsed.ok()) << text;
  knitout::MachineProfile prof = swg ? *knitout::builtin_profile("swg091n2") : machine(lim.max_racking, lim.max_stack);
  if (swg) prof.max_loops_per_needle = std::min(prof.max_loops_per_needle, lim.max_stack);
  knitout::SimulationOptions opt;
  // The simulator counts +1 across beds and k times the made distance;
  // k = slack + 1 there is implied by slack k here (the replay checks k exactly).
  opt.slack_factor = lim.slack + 1;
  knitout::Simulation sim = knitout::simulate(parsed.program, prof, opt);
  std::string errors;
  for (const auto& d : sim.diagnostics)
    if (d.severity == knitout::Severity::Error) errors += knitout::format(d) + "\n";
  EXPECT_EQ(sim.error_count(), 0u) << errors << text;
  ASSERT_EQ(sim.loops.size(), from.size());
  for (std::size_t i = 0; i < from.size(); ++i) {
    const auto& loop = sim.loops[i];
    EXPECT_EQ(loop.fate, knitout::LoopFate::OnNeedle) << "loop " << i;
    auto hist = sim.needle_history(loop);
    ASSERT_FALSE(hist.empty());
    EXPECT_EQ(hist.front().needle, from[i]) << "loop " << i;
    EXPECT_EQ(hist.back().needle, to[i]) << "loop " << i << " ends on " << knitout::to_string(hist.back().needle);
  }
  EXPECT_EQ(sim.stats.transfer_passes, static_cast<std::uint64_t>(plan.passes));
  EXPECT_EQ(sim.stats.transfers, static_cast<std::uint64_t>(plan.transfers));
  // The simulator counts racks that an operation uses, so not the closing "rack 0".
  const int closing = !plan.steps.empty() && plan.steps.back().racking != 0 ? 1 : 0;
  EXPECT_EQ(sim.stats.racks, static_cast<std::uint64_t>(plan.racks - closing));
  EXPECT_LE(sim.stats.max_racking, lim.max_racking);
}

// Plans, then checks the plan by replay and in the simulator. Returns the plan.
TransferPlan check(const Layout& from, const Layout& to, const PlanLimits& lim, bool cycle, bool also_swg = false) {
  auto r = cycle ? plan_cycle_transfers(from, to, lim) : plan_sheet_transfers(from, to, lim);
  EXPECT_TRUE(r.has_value()) << (r ? "" : r.error().to_string());
  if (!r) return {};
  replay(from, to, *r, lim, cycle);
  simulate_plan(from, to, *r, lim, false);
  if (also_swg) simulate_plan(from, to, *r, lim, true);
  return *r;
}

PlanLimits limits(int rack) {
  PlanLimits l;
  l.max_racking = rack;
  return l;
}

// ------------------------------------------------------------------ references
// autoknit's planner on these cases: see bench/transfer_bench.cpp.
TEST(TransferReference, Sheet20ShiftPlus7) {
  TransferPlan p = check(sheet(20, 10), shifted(sheet(20, 10), 7), limits(4), false, true);
  EXPECT_LE(p.passes, 2);
  EXPECT_LE(p.transfers, 40);
}

TEST(TransferReference, Tube2x10ShiftPlus3) {
  TransferPlan p = check(tube(10, 10), shifted(tube(10, 10), 3), limits(4), true, true);
  EXPECT_LE(p.passes, 3);
  EXPECT_LE(p.transfers, 40);
}

TEST(TransferReference, Tube2x10ShiftPlus7) {
  TransferPlan p = check(tube(10, 10), shifted(tube(10, 10), 7), limits(4), true, true);
  EXPECT_LE(p.passes, 4);  // autoknit: 5 passes, 80 transfers
  EXPECT_LE(p.transfers, 60);
}

TEST(TransferReference, Tube2x10ShiftPlus3AtRacking1) {
  TransferPlan p = check(tube(10, 10), shifted(tube(10, 10), 3), limits(1), true, true);
  EXPECT_LE(p.passes, 5);  // autoknit: 7 passes, 120 transfers
  EXPECT_LE(p.transfers, 80);
}

TEST(TransferReference, Tube2x10NarrowedTo2x8) {
  const Layout from = tube(10, 10), to = narrowed_at_corners(from);
  TransferPlan p = check(from, to, limits(4), true, true);
  EXPECT_LE(p.passes, 5);  // autoknit: 7 passes, 38 transfers
  EXPECT_LE(p.transfers, 8);
}

TEST(TransferReference, Tube2x10RolledByOne) {
  TransferPlan p = check(tube(10, 10), rolled(tube(10, 10), 1), limits(4), true, true);
  EXPECT_LE(p.passes, 3);  // autoknit: 6 passes, 82 transfers
  EXPECT_LE(p.transfers, 40);
}

// The loops on `n` at the end of the plan, bottom to top, from the simulator
// (loop ids are START indices: the cast-on makes them in order).
std::vector<int> simulated_stack(const Layout& from, const TransferPlan& plan, Needle n) {
  auto parsed = knitout::parse(program(from, plan, false));
  EXPECT_TRUE(parsed.ok());
  const knitout::Simulation sim = knitout::simulate(parsed.program, machine(4, 2), {});
  for (const auto& [needle, loops] : sim.final_needles)
    if (needle == n) return std::vector<int>(loops.begin(), loops.end());
  return {};
}

// Leaning decreases: every choice of which loop lies on top at each of the
// four corners of a narrowing tube, and at a sheet's decrease, is planned,
// and the simulator's stacks agree with the rules.
TEST(TransferPlan, StackOrderOfLeaningDecreases) {
  const Layout from = tube(10, 10), to = narrowed_at_corners(from);
  const std::pair<int, int> corners[4] = {{0, 1}, {8, 9}, {10, 11}, {18, 19}};
  for (int mask = 0; mask < 16; ++mask) {
    SCOPED_TRACE("mask " + std::to_string(mask));
    PlanLimits lim = limits(4);
    for (int c = 0; c < 4; ++c) {
      auto [a, b] = corners[c];
      lim.stack_above.push_back(mask >> c & 1 ? std::pair{a, b} : std::pair{b, a});
    }
    const TransferPlan p = check(from, to, lim, true);
    EXPECT_TRUE(keeps_stack_order(p, from, lim.stack_above));
    for (const auto& [lo, hi] : lim.stack_above)
      EXPECT_EQ(simulated_stack(from, p, to[lo]), (std::vector<int>{lo, hi})) << lo << " under " << hi;
    EXPECT_LE(p.passes, 6);
  }
  // A sheet: loops 3 and 4 of 8 stacked on f3 or on f4, each order (the
  // loop that stays must go over and come back to lie on top).
  for (int onto : {3, 4})
    for (bool four_on_top : {false, true}) {
      Layout sto = sheet(8, 0);
      sto[3] = sto[4] = {Bed::Front, onto};
      PlanLimits lim = limits(4);
      lim.slack = 2;  // the loop beyond the moved one is two needles off at END
      lim.stack_above = {four_on_top ? std::pair{3, 4} : std::pair{4, 3}};
      const TransferPlan p = check(sheet(8, 0), sto, lim, false);
      const std::vector<int> want = four_on_top ? std::vector<int>{3, 4} : std::vector<int>{4, 3};
      EXPECT_EQ(simulated_stack(sheet(8, 0), p, sto[3]), want) << "onto f" << onto;
    }
  // keeps_stack_order sees a wrong order, and ignores loops that do not share a needle.
  Layout sto = sheet(4, 0);
  sto[2] = sto[1];
  PlanLimits two = limits(4);
  two.slack = 2;
  const TransferPlan p = check(sheet(4, 0), sto, two, false);  // no rule: the planner's choice
  const auto stack = simulated_stack(sheet(4, 0), p, sto[1]);
  ASSERT_EQ(stack.size(), 2u);
  const bool two_on_top = stack == std::vector<int>{1, 2};
  EXPECT_EQ(keeps_stack_order(p, sheet(4, 0), std::vector<std::pair<int, int>>{{1, 2}, {0, 3}}), two_on_top);
  EXPECT_EQ(keeps_stack_order(p, sheet(4, 0), std::vector<std::pair<int, int>>{{2, 1}, {0, 3}}), !two_on_top);
}

// ------------------------------------------------------------------ small cases
// The torus at 180 mm, before a merge: a branch tube at half gauge (19
// loops on odd back needles, 18 on even front ones) shifts its back layer a
// slot left while the front needles right of it hold the other branch
// (front range ends at 267). Every racking a slot's move needs (up to 3)
// puts the rightmost back loop on a front needle or slider of the other
// branch; a racking of 4 crosses it to f267, between them. Once the search
// stopped at racking 3, and compile could not merge the torus at 180 or 220 mm.
TEST(TransferPlan, BesideAnotherBranchALoopCrossesPastItsEdge) {
  Layout from, to;
  for (int n = 271; n >= 235; n -= 2) from.push_back({Bed::Back, n}), to.push_back({Bed::Back, n - 2});
  for (int n = 232; n <= 266; n += 2) from.push_back({Bed::Front, n}), to.push_back({Bed::Front, n});
  PlanLimits lim = limits(8);
  lim.slack = 2;
  lim.unit = 2;
  lim.front_max = 267;
  lim.back_max = 272;
  TransferPlan p = check(from, to, lim, true);
  for (const auto& st : p.steps) {
    EXPECT_TRUE(within_limits(lim, st.from)) << knitout::to_string(st.from);
    EXPECT_TRUE(within_limits(lim, st.to)) << knitout::to_string(st.to);
  }
  EXPECT_LE(p.passes, 3);
  EXPECT_EQ(p.transfers, 38);  // each back loop across and back
}

TEST(TransferPlan, NothingToDo) {
  auto p = plan_cycle_transfers(tube(5, 0), tube(5, 0), limits(4));
  ASSERT_TRUE(p.has_value());
  EXPECT_TRUE(p->steps.empty());
  EXPECT_EQ(p->passes, 0);
  auto e = plan_sheet_transfers(Layout{}, Layout{}, limits(4));
  ASSERT_TRUE(e.has_value());
  EXPECT_TRUE(e->steps.empty());
  EXPECT_EQ(to_knitout(*e), "");
}

TEST(TransferPlan, OneLoop) {
  check({{Bed::Front, 3}}, {{Bed::Front, 5}}, limits(4), false);
  check({{Bed::Front, 3}}, {{Bed::Back, 3}}, limits(4), true);
}

TEST(TransferPlan, HalfGaugeTubeShift) {
  // Front loops on even needles, back loops on odd ones.
  Layout from;
  for (int i = 0; i < 6; ++i) from.push_back({Bed::Front, 2 * i});
  for (int i = 5; i >= 0; --i) from.push_back({Bed::Back, 2 * i + 1});
  check(from, shifted(from, 2), limits(4), true);
  check(from, shifted(from, -5), limits(4), true);
}

// A course's half-gauge tube opening out for increases, as the bunny's
// compile at 150 mm asks on the SWG-like machine: the search gave up on it
// within the budget of a first try (150,000 steps) until it looked a pass
// ahead before judging the pairs.
TEST(TransferPlan, HalfGaugeIncreasesWithinTheFirstTrysBudget) {
  const Layout from = {{Bed::Front, 266}, {Bed::Front, 268}, {Bed::Front, 270}, {Bed::Front, 272}, {Bed::Front, 274},
                       {Bed::Front, 276}, {Bed::Back, 273},  {Bed::Back, 271},  {Bed::Back, 269},  {Bed::Back, 267}};
  const Layout to = {{Bed::Front, 264}, {Bed::Front, 268}, {Bed::Front, 270}, {Bed::Front, 274}, {Bed::Front, 278},
                     {Bed::Front, 280}, {Bed::Back, 275},  {Bed::Back, 273},  {Bed::Back, 269},  {Bed::Back, 265}};
  PlanLimits lim = limits(8);
  lim.slack = 2;
  lim.unit = 2;
  lim.max_held = 4;
  lim.min_needle = 1;
  lim.max_needle = 540;
  lim.slack_reference = from;
  lim.max_work = 150000;
  const TransferPlan p = check(from, to, lim, true);
  EXPECT_GT(p.transfers, 0);
  EXPECT_LE(p.passes, 5);
}

// The largest horizontal distance between loops a and b over the plan's
// steps (every rack and xfer) and at its end, replayed here.
int widest(const Layout& from, const TransferPlan& plan, int a, int b) {
  Layout at = from;
  int racking = 0;
  auto x = [&](Needle n) { return n.index + (front_side(n.bed) ? 0 : racking); };
  int w = std::abs(x(at[a]) - x(at[b]));
  for (const auto& s : plan.steps) {
    racking = s.racking;
    for (auto& n : at)
      if (n == s.from) n = s.to;
    w = std::max(w, std::abs(x(at[a]) - x(at[b])));
  }
  racking = 0;
  return std::max(w, std::abs(x(at[a]) - x(at[b])));
}

TEST(TransferPlan, FurtherPairsKeepTheirReach) {
  // A 2x6 tube rolled by one slot. Loops 5 (f15) and 11 (b10) are not
  // neighbours round the tube; say a yarn ran from one to the other (5 apart).
  const Layout from = tube(6, 10), to = rolled(from, 1);
  PlanLimits lim = limits(4);
  auto plain = plan_cycle_transfers(from, to, lim);
  ASSERT_TRUE(plain.has_value()) << plain.error().to_string();
  EXPECT_GT(widest(from, *plain, 5, 11), 5) << "the case no longer needs the pair";
  lim.also_neighbours = {{5, 11, 5}};
  const TransferPlan kept = check(from, to, lim, true, true);
  EXPECT_LE(widest(from, kept, 5, 11), 5);
  // The pair named the other way round: alike.
  lim.also_neighbours = {{11, 5, 5}};
  EXPECT_LE(widest(from, check(from, to, lim, true), 5, 11), 5);
}

TEST(TransferPlan, CacheAnswersTheSameInputWithTheSamePlan) {
  TransferPlanCache cache;
  PlanLimits lim = limits(4);
  lim.cache = &cache;
  const Layout from = tube(10, 10), to = shifted(from, 3);
  auto first = plan_cycle_transfers(from, to, lim);
  ASSERT_TRUE(first.has_value());
  EXPECT_EQ(cache.hits(), 0u);
  auto again = plan_cycle_transfers(from, to, lim);
  ASSERT_TRUE(again.has_value());
  EXPECT_EQ(cache.hits(), 1u);
  EXPECT_EQ(to_knitout(*again), to_knitout(*first));
  // Any other input is planned afresh: another budget, another END, a sheet.
  lim.max_work = 1000;
  (void)plan_cycle_transfers(from, to, lim);
  (void)plan_cycle_transfers(from, shifted(from, 2), lim);
  (void)plan_sheet_transfers(from, to, lim);
  EXPECT_EQ(cache.hits(), 1u);
  EXPECT_EQ(cache.size(), 4u);
  // Errors are remembered too.
  lim.max_racking = 0;
  EXPECT_FALSE(plan_cycle_transfers(from, to, lim).has_value());
  EXPECT_FALSE(plan_cycle_transfers(from, to, lim).has_value());
  EXPECT_EQ(cache.hits(), 2u);
  // Without a cache, the same plan.
  lim = limits(4);
  EXPECT_EQ(to_knitout(*plan_cycle_transfers(from, to, lim)), to_knitout(*first));
}

TEST(TransferPlan, KnitoutText) {
  auto p = plan_sheet_transfers(sheet(2, 0), shifted(sheet(2, 0), 1), limits(4));
  ASSERT_TRUE(p.has_value());
  const std::string k = to_knitout(*p);
  EXPECT_NE(k.find("xfer f0 b"), std::string::npos) << k;
  EXPECT_EQ(k.substr(k.size() - 7), "rack 0\n") << k;
}

// ------------------------------------------------------------------ random layouts
struct Rng {  // a fixed generator, so failures reproduce everywhere
  std::uint64_t s;
  int below(int n) {
    s = s * 6364136223846793005ull + 1442695040888963407ull;
    return static_cast<int>((s >> 33) % static_cast<std::uint64_t>(n));
  }
  int range(int lo, int hi) { return lo + below(hi - lo + 1); }
};

// Whether every yarn-wise pair of `to` is within slack 1 of its START
// distance and no needle holds more than two loops.
bool keeps_slack(const Layout& from, const Layout& to) {
  const int n = static_cast<int>(from.size());
  for (int i = 0; i < n; ++i) {
    if (std::count(to.begin(), to.end(), to[i]) > 2) return false;
    const int j = (i + 1) % n;
    if (std::abs(to[i].index - to[j].index) > std::max(1, std::abs(from[i].index - from[j].index))) return false;
  }
  return true;
}

// Stacks the edge loops of a tube with `front` + `back` loops onto their
// neighbours, on a random subset of the four edges (skipping an edge whose
// decrease would break slack: the edge of the narrower layer of an odd tube).
Layout decrease_edges(const Layout& from, int front, int back, Rng& rng) {
  Layout to = from;
  const int n = front + back;
  auto maybe = [&](bool possible, int loop, int onto) {
    if (!possible || !rng.below(2)) return;
    Needle old = to[loop];
    to[loop] = from[onto];
    if (!keeps_slack(from, to)) to[loop] = old;
  };
  maybe(front >= 3, 0, 1);
  maybe(front >= 3, front - 1, front - 2);
  maybe(back >= 3, front, front + 1);
  maybe(back >= 3, n - 1, n - 2);
  return to;
}

TEST(TransferRandom, Tubes) {
  Rng rng{20240611};
  for (int trial = 0; trial < 200; ++trial) {
    const int n = rng.range(4, 40);
    const int front = (n + rng.below(2)) / 2, back = n - front;
    const Layout from = tube(front, back, 20);
    PlanLimits lim = limits(rng.range(1, 4));
    Layout to;
    std::string what;
    switch (rng.below(4)) {
      case 0: {
        int s = rng.range(-3 * lim.max_racking, 3 * lim.max_racking);
        to = shifted(from, s);
        what = "shift " + std::to_string(s);
        break;
      }
      case 1: {
        // Rolls by 2 need racking 2 or more within the pass limit.
        int by = rng.range(1, lim.max_racking >= 2 ? 2 : 1) * (rng.below(2) ? 1 : -1);
        int s = rng.range(-lim.max_racking, lim.max_racking);
        to = shifted(rolled(from, by), s);
        what = "roll " + std::to_string(by) + " shift " + std::to_string(s);
        break;
      }
      case 2:
        to = decrease_edges(from, front, back, rng);
        what = "decrease";
        break;
      default: {
        int s = rng.range(-lim.max_racking, lim.max_racking);
        to = shifted(decrease_edges(from, front, back, rng), s);
        what = "decrease shift " + std::to_string(s);
        break;
      }
    }
    SCOPED_TRACE("trial " + std::to_string(trial) + ": tube " + std::to_string(front) + "+" + std::to_string(back) +
                 ", " + what + ", racking limit " + std::to_string(lim.max_racking));
    check(from, to, lim, true);
    if (HasFatalFailure()) return;
  }
}

TEST(TransferRandom, Sheets) {
  Rng rng{7};
  for (int trial = 0; trial < 100; ++trial) {
    const int n = rng.range(2, 40);
    const Layout from = sheet(n, 5);
    PlanLimits lim = limits(rng.range(1, 4));
    Layout to = shifted(from, rng.range(-2 * lim.max_racking, 2 * lim.max_racking));
    if (n >= 3 && rng.below(2)) to[0] = to[1];
    if (n >= 3 && rng.below(2)) to[n - 1] = to[n - 2];
    SCOPED_TRACE("trial " + std::to_string(trial) + ": sheet of " + std::to_string(n) + ", racking limit " +
                 std::to_string(lim.max_racking));
    check(from, to, lim, false);
    if (HasFatalFailure()) return;
  }
}

TEST(TransferRandom, IncreasesWithSlackTwo) {
  // Edge loops of a sheet moved one needle outwards (room for a new loop): needs k = 2.
  for (int n : {3, 8, 21}) {
    const Layout from = sheet(n, 10);
    Layout to = from;
    to[0].index -= 1;
    to[n - 1].index += 1;
    PlanLimits lim = limits(4);
    lim.slack = 2;
    check(from, to, lim, false);
    lim.slack = 1;
    auto r = plan_sheet_transfers(from, to, lim);
    ASSERT_FALSE(r.has_value());
    EXPECT_NE(r.error().message.find("slack 1 allows 1"), std::string::npos) << r.error().message;
  }
}

// ------------------------------------------------------------------ bad input
std::string error_of(const Expected<TransferPlan>& r) {
  EXPECT_FALSE(r.has_value());
  return r ? "" : r.error().message;
}

TEST(TransferErrors, MismatchedSizes) {
  auto r = plan_cycle_transfers(tube(3, 0), sheet(2, 0), limits(4));
  EXPECT_EQ(error_of(r), "START has 6 loops but END has 2");
  EXPECT_EQ(r.error().code, ErrorCode::InvalidArgument);
}

TEST(TransferErrors, ImpossibleRacking) {
  auto r = plan_cycle_transfers(tube(4, 0), shifted(tube(4, 0), 2), limits(0));
  const std::string m = error_of(r);
  EXPECT_EQ(r.error().code, ErrorCode::Unsupported);
  EXPECT_NE(m.find("racking limit 0"), std::string::npos) << m;
  EXPECT_NE(m.find("loop 0 (f0 -> f2)"), std::string::npos) << m;
  EXPECT_NE(error_of(plan_sheet_transfers(sheet(2, 0), sheet(2, 0), limits(-1))).find("racking limit -1"),
            std::string::npos);
  EXPECT_NE(error_of(plan_sheet_transfers(sheet(2, 0), sheet(2, 0), limits(1000))).find("outside 0..64"),
            std::string::npos);
}

TEST(TransferErrors, OutOfRange) {
  PlanLimits lim = limits(4);
  lim.min_needle = 1;
  lim.max_needle = 540;
  std::string m = error_of(plan_sheet_transfers(sheet(3, 0), sheet(3, 1), lim));
  EXPECT_NE(m.find("START puts loop 0 on f0, outside the needle range [1, 540]"), std::string::npos) << m;
  m = error_of(plan_sheet_transfers(sheet(3, 530), shifted(sheet(3, 530), 9), lim));
  EXPECT_NE(m.find("END puts loop 2 on f541"), std::string::npos) << m;
  // In range at both ends, but no room to pass through: the tube needs the bed edge.
  lim.min_needle = 0;
  lim.max_needle = 3;
  auto r = plan_cycle_transfers(tube(2, 0), shifted(tube(2, 0), 2), lim);
  if (r) replay(tube(2, 0), shifted(tube(2, 0), 2), *r, lim, true);  // a plan, if any, stays valid
  m = error_of(plan_sheet_transfers(Layout{{Bed::Front, 2000000}}, Layout{{Bed::Front, 0}}, limits(4)));
  EXPECT_NE(m.find("outside the needle range"), std::string::npos) << m;
}

TEST(TransferErrors, Sliders) {
  std::string m = error_of(plan_sheet_transfers(Layout{{Bed::FrontSlider, 1}}, Layout{{Bed::Front, 1}}, limits(4)));
  EXPECT_NE(m.find("START puts loop 0 on slider fs1"), std::string::npos) << m;
}

TEST(TransferErrors, FurtherPairs) {
  PlanLimits lim = limits(4);
  lim.also_neighbours = {{0, 7, 1}};
  EXPECT_NE(error_of(plan_cycle_transfers(tube(3, 0), tube(3, 0), lim)).find("names loops 0 and 7 of 6"),
            std::string::npos);
  // END beyond a further pair's reach: no plan (not bad input), so a caller
  // trying layouts goes on to the next.
  lim.also_neighbours = {{0, 2, 1}};
  auto r = plan_cycle_transfers(tube(3, 0), shifted(tube(3, 0), 1), lim);
  EXPECT_EQ(error_of(r), "END puts loops 0 and 2 2 needles apart (f1, f3); that pair's reach is 1");
  EXPECT_EQ(r.error().code, ErrorCode::Unsupported);
}

TEST(TransferErrors, SlackAtEnd) {
  Layout to = sheet(4, 0);
  to[3].index = 5;
  std::string m = error_of(plan_sheet_transfers(sheet(4, 0), to, limits(4)));
  EXPECT_EQ(m, "END puts loops 2 and 3 3 needles apart (f2, f5); slack 1 allows 1");
  PlanLimits lim = limits(4);
  lim.slack = 0;
  EXPECT_NE(error_of(plan_sheet_transfers(sheet(4, 0), sheet(4, 0), lim)).find("slack 0"), std::string::npos);
}

TEST(TransferErrors, Stacks) {
  // START stack that would have to part.
  Layout from = {{Bed::Front, 0}, {Bed::Front, 0}, {Bed::Front, 1}};
  Layout to = {{Bed::Front, 0}, {Bed::Front, 1}, {Bed::Front, 2}};
  EXPECT_EQ(error_of(plan_sheet_transfers(from, to, limits(4))),
            "loops 0 and 1 share f0 at START but go to f0 and f1 at END; stacked loops cannot be parted");
  // Too many loops on one END needle.
  from = sheet(3, 0);
  to = {{Bed::Front, 1}, {Bed::Front, 1}, {Bed::Front, 1}};
  EXPECT_EQ(error_of(plan_sheet_transfers(from, to, limits(4))), "END stacks 3 loops on f1; the limit is 2");
  // Loops stacked at END that are not yarn-wise neighbours.
  from = tube(3, 0);
  to = from;
  to[0] = from[5];  // f0 onto b0: neighbours round the cycle, fine
  EXPECT_TRUE(plan_cycle_transfers(from, to, limits(4)).has_value());
  EXPECT_NE(error_of(plan_sheet_transfers(from, to, limits(4))).find("not consecutive in yarn order"),
            std::string::npos);
  PlanLimits lim = limits(4);
  lim.max_stack = 0;
  EXPECT_NE(error_of(plan_sheet_transfers(from, from, lim)).find("stacking limit 0"), std::string::npos);
}

// Loops as the machine counts them: a loop a short row's turn tucked on
// holds two on its needle. Two such loops decreased onto one needle are
// four, beyond a limit of three: refused, naming the needle. One of them
// and a plain loop (three) is planned.
TEST(TransferErrors, LoopsHeldCountTowardsTheNeedleLimit) {
  const Layout from = sheet(4, 10);
  Layout to = from;
  to[2] = to[1], to[3].index = 12;  // loops 1 and 2 onto f11
  PlanLimits lim = limits(4);
  lim.max_held = 3;
  lim.held = {1, 2, 2, 1};
  EXPECT_EQ(error_of(plan_sheet_transfers(from, to, lim)),
            "END stacks 4 loops on f11 (loops 1-2 with what they hold, say a short row's tuck); the machine holds 3");
  lim.held = {1, 1, 2, 1};
  TransferPlan p = check(from, to, lim, false, true);
  EXPECT_GE(p.transfers, 1);
  lim.held = {1, 2};
  EXPECT_NE(error_of(plan_sheet_transfers(from, to, lim)).find("held has 2 entries for 4 loops"), std::string::npos);
}

TEST(TransferErrors, StackOrder) {
  PlanLimits lim = limits(4);
  lim.stack_above = {{0, 7}};
  EXPECT_EQ(error_of(plan_sheet_transfers(sheet(4, 0), sheet(4, 0), lim)), "stacking order names loops 0 and 7 of 4");
  // Stacked at START: their order is what it was, so the rule is not theirs to keep.
  Layout from = {{Bed::Front, 0}, {Bed::Front, 0}, {Bed::Front, 2}};
  for (const auto& rule : {std::pair{1, 0}, std::pair{0, 1}}) {
    lim.stack_above = {rule};
    auto r = plan_sheet_transfers(from, shifted(from, 2), lim);
    ASSERT_TRUE(r) << r.error().to_string();
    EXPECT_TRUE(keeps_stack_order(*r, from, lim.stack_above));
  }
}

TEST(TransferErrors, PassLimit) {
  PlanLimits lim = limits(1);
  lim.max_passes = 2;
  std::string m = error_of(plan_cycle_transfers(tube(10, 10), shifted(tube(10, 10), 3), lim));
  EXPECT_NE(m.find("no transfer plan within 2 passes at racking limit 1"), std::string::npos) << m;
}

}  // namespace
}  // namespace knitd::schedule
