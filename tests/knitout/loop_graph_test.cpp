// The simulator's loop graph (loops, parents, fates, needle history) and its
// statistics (passes, racks, yarn, machine time).
#include <algorithm>
#include <cmath>
#include <limits>

#include "tests/knitout/test_util.hpp"

namespace knitd::knitout {
namespace {

using test::dump;
using test::has;

std::vector<LoopId> parents_of(const Simulation& s, LoopId id) {
  auto p = s.parents(s.loops.at(id));
  return {p.begin(), p.end()};
}

std::vector<std::string> yarn_names(const Simulation& s, LoopId id) {
  std::vector<std::string> out;
  for (CarrierId c : s.yarns(s.loops.at(id))) out.push_back(s.carrier_names.at(c));
  return out;
}

// The loops on needle n at the end of the program (bottom to top).
std::vector<LoopId> loops_on(const Simulation& s, Needle n) {
  for (const auto& [needle, loops] : s.final_needles)
    if (needle == n) return loops;
  return {};
}

std::vector<std::pair<Needle, std::uint32_t>> history(const Simulation& s, LoopId id) {
  std::vector<std::pair<Needle, std::uint32_t>> out;
  for (const NeedleVisit& v : s.needle_history(s.loops.at(id))) out.emplace_back(v.needle, v.line);
  return out;
}

constexpr Needle F(int i) { return {Bed::Front, i}; }
constexpr Needle B(int i) { return {Bed::Back, i}; }

// --------------------------------------------------------------------------- tube
// Three rounds of a tube on f1 f2 (moving +) and b2 b1 (moving -):
//   line 4 + 4r + j knits round r (0-based) on needle j of {f1, f2, b2, b1}.
class TubeTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string text = ";!knitout-2\n;;Carriers: A\nin A\n";
    for (int r = 0; r < 3; ++r) text += "knit + f1 A\nknit + f2 A\nknit - b2 A\nknit - b1 A\n";
    text += "out A\n";
    sim = test::run(text);
  }
  static std::uint32_t line_of(int round, int j) { return static_cast<std::uint32_t>(4 + 4 * round + j); }
  static LoopId id_of(int round, int j) { return static_cast<LoopId>(4 * round + j); }

  const std::array<Needle, 4> needles{F(1), F(2), B(2), B(1)};
  Simulation sim;
};

TEST_F(TubeTest, TwelveLoops) {
  EXPECT_TRUE(sim.ok()) << dump(sim.diagnostics);
  ASSERT_EQ(sim.loops.size(), 12u);
  EXPECT_EQ(sim.stats.loops_formed, 12u);
  EXPECT_EQ(sim.stats.loops_left, 4u);
  EXPECT_EQ(sim.stats.loops_dropped, 0u);
  for (LoopId i = 0; i < 12; ++i) {
    EXPECT_EQ(sim.loops[i].id, i);
    EXPECT_EQ(sim.loops[i].made_by, OpCode::Knit);
  }
  // Only the first round knits on empty needles; the end leaves 4 loops on.
  for (int j = 0; j < 4; ++j) EXPECT_TRUE(has(sim.diagnostics, DiagKind::KnitEmptyNeedle, line_of(0, j)));
  EXPECT_EQ(sim.warning_count(), 5u) << dump(sim.diagnostics);
  EXPECT_TRUE(has(sim.diagnostics, DiagKind::LoopsLeftOnNeedles, 16));
}

TEST_F(TubeTest, EachLoopIsPulledThroughTheOneBelow) {
  ASSERT_EQ(sim.loops.size(), 12u);
  for (int r = 0; r < 3; ++r)
    for (int j = 0; j < 4; ++j) {
      SCOPED_TRACE("round " + std::to_string(r) + " needle " + to_string(needles[j]));
      const Loop& l = sim.loops[id_of(r, j)];
      EXPECT_EQ(l.line, line_of(r, j));
      EXPECT_EQ(l.dir, j < 2 ? Direction::Plus : Direction::Minus);
      if (r == 0) {
        EXPECT_TRUE(parents_of(sim, l.id).empty());
      } else {
        EXPECT_EQ(parents_of(sim, l.id), std::vector<LoopId>{id_of(r - 1, j)});
      }
      if (r < 2) {
        EXPECT_EQ(l.fate, LoopFate::KnitThrough);
        EXPECT_EQ(l.child, id_of(r + 1, j));
        EXPECT_EQ(l.end_line, line_of(r + 1, j));
      } else {
        EXPECT_EQ(l.fate, LoopFate::OnNeedle);
        EXPECT_EQ(l.child, kNoLoop);
        EXPECT_EQ(l.end_line, 0u);
      }
      // Knit loops never move: one visit, on their own needle.
      using H = std::vector<std::pair<Needle, std::uint32_t>>;
      EXPECT_EQ(history(sim, l.id), (H{{needles[j], line_of(r, j)}}));
    }
}

TEST_F(TubeTest, LoopIdsFollowTheYarn) {
  ASSERT_EQ(sim.loops.size(), 12u);
  for (LoopId i = 0; i < 12; ++i) {
    EXPECT_EQ(yarn_names(sim, i), std::vector<std::string>{"A"});
    if (i > 0) {
      EXPECT_LT(sim.loops[i - 1].line, sim.loops[i].line);
    }
  }
}

TEST_F(TubeTest, FinalNeedlesHoldTheLastRound) {
  ASSERT_EQ(sim.final_needles.size(), 4u);
  for (int j = 0; j < 4; ++j) EXPECT_EQ(loops_on(sim, needles[j]), std::vector<LoopId>{id_of(2, j)});
}

TEST_F(TubeTest, TwoKnitPassesPerRound) {
  EXPECT_EQ(sim.stats.knit_passes, 6u);
  EXPECT_EQ(sim.stats.passes, 6u);
  EXPECT_EQ(sim.stats.transfer_passes, 0u);
  EXPECT_EQ(sim.stats.carriers_used, 1u);
  EXPECT_EQ(sim.stats.op_counts[static_cast<int>(OpCode::Knit)], 12u);
  EXPECT_EQ(sim.stats.min_needle, 1);
  EXPECT_EQ(sim.stats.max_needle, 2);
}

// --------------------------------------------------------------------------- moves
TEST(LoopGraph, DecreaseStacksTwoLoops) {
  Simulation s = test::run(
      ";!knitout-2\n;;Carriers: A\n"
      "in A\n"            // 3
      "tuck + f1 A\n"     // 4  loop 0
      "tuck + f2 A\n"     // 5  loop 1
      "xfer f1 b1\n"      // 6
      "rack 1\n"          // 7  b1 now faces f2
      "xfer b1 f2\n"      // 8  f2: loop 1, loop 0
      "rack 0\n"          // 9
      "knit - f2 A\n"     // 10 loop 2 through both
      "out A\n");         // 11
  EXPECT_TRUE(s.ok()) << dump(s.diagnostics);
  ASSERT_EQ(s.loops.size(), 3u);
  EXPECT_EQ(s.loops[0].made_by, OpCode::Tuck);
  EXPECT_EQ(parents_of(s, 2), (std::vector<LoopId>{1, 0}));
  for (LoopId p : {0u, 1u}) {
    EXPECT_EQ(s.loops[p].fate, LoopFate::KnitThrough);
    EXPECT_EQ(s.loops[p].child, 2u);
    EXPECT_EQ(s.loops[p].end_line, 10u);
  }
  using H = std::vector<std::pair<Needle, std::uint32_t>>;
  EXPECT_EQ(history(s, 0), (H{{F(1), 4}, {B(1), 6}, {F(2), 8}}));
  EXPECT_EQ(history(s, 1), (H{{F(2), 5}}));
  ASSERT_EQ(s.final_needles.size(), 1u);
  EXPECT_EQ(loops_on(s, F(2)), std::vector<LoopId>{2});
  EXPECT_EQ(s.stats.transfers, 2u);
  EXPECT_EQ(s.stats.loops_transferred, 2u);
}

TEST(LoopGraph, TransferKeepsLoopIds) {
  const std::string text = ";!knitout-2\n;;Carriers: A\nin A\ntuck + f1 A\nout A\nxfer f1 b1\n";
  Simulation s = test::run(text);
  EXPECT_TRUE(s.ok()) << dump(s.diagnostics);
  ASSERT_EQ(s.loops.size(), 1u);
  EXPECT_EQ(s.stats.loops_formed, 1u);
  ASSERT_EQ(s.final_needles.size(), 1u);
  EXPECT_EQ(s.final_needles[0].first, B(1));
  EXPECT_EQ(s.final_needles[0].second, std::vector<LoopId>{0});
  using H = std::vector<std::pair<Needle, std::uint32_t>>;
  EXPECT_EQ(history(s, 0), (H{{F(1), 4}, {B(1), 6}}));
  EXPECT_EQ(s.loops[0].fate, LoopFate::OnNeedle);
  EXPECT_EQ(s.stats.transfers, 1u);
  EXPECT_EQ(s.stats.loops_transferred, 1u);

  // Without history tracking the graph is the same, only the visits are gone.
  SimulationOptions no_history;
  no_history.track_history = false;
  Simulation q = simulate(test::parse_ok(text), test::profile("ideal"), no_history);
  EXPECT_TRUE(q.needle_history(q.loops.at(0)).empty());
  EXPECT_EQ(q.final_needles, s.final_needles);
}

TEST(LoopGraph, TransferOfAnEmptyNeedleMovesNothing) {
  Simulation s = test::run(";!knitout-2\n;;Carriers: A\nxfer f1 b1\n");
  EXPECT_TRUE(s.diagnostics.empty()) << dump(s.diagnostics);
  EXPECT_EQ(s.stats.transfers, 1u);
  EXPECT_EQ(s.stats.loops_transferred, 0u);
  EXPECT_TRUE(s.final_needles.empty());
}

TEST(LoopGraph, SplitMovesTheOldLoopsAcross) {
  Simulation s = test::run(
      ";!knitout-2\n;;Carriers: A\n"
      "in A\n"                 // 3
      "tuck + f1 A\n"          // 4 loop 0
      "tuck + f1 A\n"          // 5 loop 1
      "split + f1 b1 A\n"      // 6 loop 2 on f1; loops 0, 1 to b1
      "out A\n");              // 7
  EXPECT_TRUE(s.ok()) << dump(s.diagnostics);
  ASSERT_EQ(s.loops.size(), 3u);
  EXPECT_EQ(s.loops[2].made_by, OpCode::Split);
  EXPECT_EQ(parents_of(s, 2), (std::vector<LoopId>{0, 1}));
  EXPECT_EQ(loops_on(s, F(1)), std::vector<LoopId>{2});
  EXPECT_EQ(loops_on(s, B(1)), (std::vector<LoopId>{0, 1}));
  for (LoopId p : {0u, 1u}) {
    // Still held (on b1), but something was pulled through it.
    EXPECT_EQ(s.loops[p].fate, LoopFate::OnNeedle);
    EXPECT_EQ(s.loops[p].child, 2u);
  }
  using H = std::vector<std::pair<Needle, std::uint32_t>>;
  EXPECT_EQ(history(s, 0), (H{{F(1), 4}, {B(1), 6}}));
  EXPECT_EQ(history(s, 2), (H{{F(1), 6}}));
  EXPECT_EQ(s.stats.loops_left, 3u);
  // A split with carriers forms a loop; it is not a transfer.
  EXPECT_EQ(s.stats.transfers, 0u);
  EXPECT_EQ(s.stats.loops_formed, 3u);
}

TEST(LoopGraph, SplitWithoutCarriersIsATransfer) {
  Simulation s = test::run(";!knitout-2\n;;Carriers: A\nin A\ntuck + f1 A\nout A\nsplit + f1 b1\n");
  EXPECT_TRUE(s.ok()) << dump(s.diagnostics);
  EXPECT_EQ(s.loops.size(), 1u);
  EXPECT_EQ(loops_on(s, B(1)), std::vector<LoopId>{0});
  EXPECT_EQ(s.stats.transfers, 1u);
  EXPECT_EQ(s.stats.transfer_passes, 1u);
}

TEST(LoopGraph, DropsAndKnitsWithoutCarriers) {
  Simulation s = test::run(
      ";!knitout-2\n;;Carriers: A\nin A\n"
      "tuck + f1 A\n"   // 4 loop 0
      "tuck + f2 A\n"   // 5 loop 1
      "out A\n"
      "drop f1\n"       // 7
      "knit + f2\n"     // 8: a knit with no carriers drops
      "tuck + f3\n");   // 9: a tuck with no carriers is an amiss
  EXPECT_TRUE(s.diagnostics.empty()) << dump(s.diagnostics);
  ASSERT_EQ(s.loops.size(), 2u);
  EXPECT_EQ(s.loops[0].fate, LoopFate::Dropped);
  EXPECT_EQ(s.loops[0].end_line, 7u);
  EXPECT_EQ(s.loops[1].fate, LoopFate::Dropped);
  EXPECT_EQ(s.loops[1].end_line, 8u);
  EXPECT_EQ(s.loops[1].child, kNoLoop);
  EXPECT_EQ(s.stats.loops_dropped, 2u);
  EXPECT_EQ(s.stats.loops_left, 0u);
  EXPECT_TRUE(s.final_needles.empty());
  EXPECT_EQ(s.stats.drop_passes, 1u);  // f1, f2, f3: no needle twice
}

TEST(LoopGraph, TuckAddsALoopWithoutParents) {
  Simulation s = test::run(";!knitout-2\n;;Carriers: A\nin A\ntuck + f1 A\ntuck + f1 A\nknit + f1 A\nout A\n");
  ASSERT_EQ(s.loops.size(), 3u);
  EXPECT_TRUE(parents_of(s, 1).empty());
  EXPECT_EQ(s.loops[0].fate, LoopFate::KnitThrough);
  EXPECT_EQ(parents_of(s, 2), (std::vector<LoopId>{0, 1}));
  EXPECT_EQ(loops_on(s, F(1)), std::vector<LoopId>{2});
}

// --------------------------------------------------------------------------- statistics
// A profile with round timing figures, so the expected values are exact sums.
MachineProfile timing_profile() {
  MachineProfile p;
  p.name = "timing-test";
  p.gauge = 10;  // pitch 2.54 mm
  p.max_racking = std::numeric_limits<double>::infinity();
  p.any_racking_fraction = true;
  p.any_carriers = true;
  p.has_hook = true;
  p.has_sliders = true;
  p.timing.knit_pass_seconds = 1.5;
  p.timing.transfer_pass_seconds = 2.25;
  p.timing.needle_seconds = 0.125;
  p.timing.rack_seconds = 0.75;
  p.timing.carrier_seconds = 3;
  p.timing.pause_seconds = 7;
  p.yarn.knit_loop_pitches = 4;
  p.yarn.tuck_loop_pitches = 2.5;
  return p;
}

TEST(Statistics, OneDirectionRowIsOneKnitPass) {
  std::string text = ";!knitout-2\n;;Carriers: A\nin A\n";
  for (int i = 1; i <= 10; ++i) text += "tuck + f" + std::to_string(i) + " A\n";
  for (int i = 10; i >= 1; --i) text += "knit - f" + std::to_string(i) + " A\n";
  text += "out A\n";
  Simulation s = test::run(text);
  EXPECT_TRUE(s.diagnostics.size() == 1 && has(s.diagnostics, DiagKind::LoopsLeftOnNeedles, 24)) << dump(s.diagnostics);
  EXPECT_EQ(s.stats.knit_passes, 2u);
  EXPECT_EQ(s.stats.passes, 2u);
  EXPECT_EQ(s.stats.loops_formed, 20u);
  EXPECT_EQ(s.stats.operations, 22u);
  EXPECT_EQ(s.stats.lines, 22u);
}

TEST(Statistics, KnitPassBoundaries) {
  const std::string head = ";!knitout-2\n;;Carriers: A B\nin A\nin B\n";
  auto knit_passes = [&](const std::string& body) { return test::run(head + body).stats.knit_passes; };
  // The same needle twice in one direction: two passes.
  EXPECT_EQ(knit_passes("knit + f1 A\nknit + f1 A\n"), 2u);
  // The other bed at the same position may be revisited in the pass.
  EXPECT_EQ(knit_passes("knit + f1 A\nknit + b1 A\nknit + f2 A\nknit + b2 A\n"), 1u);
  // Moving against the pass direction starts a new one.
  EXPECT_EQ(knit_passes("knit + f2 A\nknit + f1 A\n"), 2u);
  // So does a change of direction or of carrier set.
  EXPECT_EQ(knit_passes("knit + f1 A\nknit - f2 A\n"), 2u);
  EXPECT_EQ(knit_passes("knit + f1 A\nknit + f2 B\n"), 2u);
  EXPECT_EQ(knit_passes("knit + f1 A B\nknit + f2 A B\n"), 1u);
  // Misses are part of the pass; a carrier operation ends it.
  EXPECT_EQ(knit_passes("knit + f1 A\nmiss + f2 A\nknit + f3 A\n"), 1u);
  EXPECT_EQ(knit_passes("knit + f1 A\nout B\nknit + f3 A\n"), 2u);
  // As do stitch settings and extensions.
  EXPECT_EQ(knit_passes("knit + f1 A\nx-stitch-number 5\nknit + f3 A\n"), 2u);
}

TEST(Statistics, TransferPasses) {
  std::string text = ";!knitout-2\n;;Carriers: A\nin A\n";
  for (int i = 1; i <= 10; ++i) text += "tuck + f" + std::to_string(i) + " A\n";
  text += "out A\n";
  for (int i = 1; i <= 10; ++i) text += "xfer f" + std::to_string(i) + " b" + std::to_string(i) + "\n";
  Simulation one = test::run(text);
  EXPECT_EQ(one.stats.transfer_passes, 1u);
  EXPECT_EQ(one.stats.transfers, 10u);
  EXPECT_EQ(one.stats.loops_transferred, 10u);
  EXPECT_EQ(one.stats.passes, 2u);  // the tucks and the transfers

  // Back again is the other side: a second pass. At a new racking: a third.
  text += "xfer b1 f1\nxfer b2 f2\nrack 1\nxfer b3 f4\n";
  Simulation three = test::run(text);
  EXPECT_EQ(three.stats.transfer_passes, 3u);
  EXPECT_EQ(three.stats.racks, 1u);
  EXPECT_EQ(three.stats.max_racking, 1);
  EXPECT_TRUE(three.ok()) << dump(three.diagnostics);
}

TEST(Statistics, RacksCountOnlyWhenUsed) {
  const std::string head = ";!knitout-2\n;;Carriers: A\n";
  auto racks = [&](const std::string& body) { return test::run(head + body).stats; };
  EXPECT_EQ(racks("rack 1\nrack 0\ndrop f1\n").racks, 0u);
  EXPECT_EQ(racks("rack 1\nrack 0\ndrop f1\n").max_racking, 0);
  EXPECT_EQ(racks("rack 2\ndrop f1\n").racks, 1u);
  EXPECT_EQ(racks("rack 2\ndrop f1\nrack 2\ndrop f2\n").racks, 1u);
  EXPECT_EQ(racks("rack 2\ndrop f1\nrack -3\ndrop f2\nrack 0\n").racks, 2u);
  EXPECT_EQ(racks("rack 2\ndrop f1\nrack -3\ndrop f2\nrack 0\n").max_racking, 3);
  // A rack ends the drop pass even when it does not change the racking.
  EXPECT_EQ(racks("drop f1\nrack 0\ndrop f2\n").drop_passes, 2u);
  EXPECT_EQ(racks("drop f1\ndrop f2\ndrop f1\n").drop_passes, 2u);
}

// The worked example for machine time and yarn, on timing_profile():
//   3  in A                carrier op
//   4  tuck + f1 A         knit pass, positions 1..3
//   5  tuck + f2 A
//   6  tuck + f3 A
//   7  xfer f1 b1          transfer pass from the front, positions 1..2
//   8  xfer f2 b2
//   9  rack 1
//  10  xfer b2 f3          rack; transfer pass from the back, b2 at position 3
//  11  rack 0
//  12  out A               carrier op
//  13  pause
//  14  drop f3             rack back to 0; drop pass, positions 3..1
//  15  drop b1
const char* kTimingProgram =
    ";!knitout-2\n;;Carriers: A\nin A\ntuck + f1 A\ntuck + f2 A\ntuck + f3 A\nxfer f1 b1\nxfer f2 b2\n"
    "rack 1\nxfer b2 f3\nrack 0\nout A\npause\ndrop f3\ndrop b1\n";

TEST(Statistics, PassesAndRacksOfTheWorkedExample) {
  Simulation s = simulate(test::parse_ok(kTimingProgram), timing_profile());
  EXPECT_TRUE(s.diagnostics.empty()) << dump(s.diagnostics);
  EXPECT_EQ(s.stats.knit_passes, 1u);
  EXPECT_EQ(s.stats.transfer_passes, 2u);
  EXPECT_EQ(s.stats.drop_passes, 1u);
  EXPECT_EQ(s.stats.passes, 4u);
  EXPECT_EQ(s.stats.racks, 2u);
  EXPECT_EQ(s.stats.transfers, 3u);
  EXPECT_EQ(s.stats.loops_transferred, 3u);
  EXPECT_EQ(s.stats.loops_dropped, 3u);
  EXPECT_EQ(s.stats.loops_left, 0u);
  EXPECT_EQ(s.final_racking, 0);
}

TEST(Statistics, MachineSecondsFollowTheTimingModel) {
  const MachineProfile prof = timing_profile();
  const TimingModel& t = prof.timing;
  Simulation s = simulate(test::parse_ok(kTimingProgram), prof);
  const double expected = 2 * t.carrier_seconds + t.pause_seconds + 2 * t.rack_seconds +
                          (t.knit_pass_seconds + 3 * t.needle_seconds) +      // tucks f1..f3
                          (t.transfer_pass_seconds + 2 * t.needle_seconds) +  // f1, f2 to the back
                          (t.transfer_pass_seconds + 1 * t.needle_seconds) +  // b2 to f3
                          (t.transfer_pass_seconds + 3 * t.needle_seconds);   // drops f3, b1
  EXPECT_NEAR(s.stats.machine_seconds, expected, 1e-9);
  EXPECT_NEAR(expected, 23.875, 1e-12);  // the sum above, worked by hand
}

TEST(Statistics, YarnFollowsTheYarnModel) {
  const MachineProfile prof = timing_profile();
  Simulation s = simulate(test::parse_ok(kTimingProgram), prof);
  // Three tucks of 2.5 pitches, and one needle of travel before each of the last two.
  const double mm = (3 * 2.5 + 2) * 2.54;
  EXPECT_GT(s.stats.yarn_mm, 0);
  EXPECT_NEAR(s.stats.yarn_mm, mm, 1e-9);
  ASSERT_EQ(s.stats.yarn_mm_per_carrier.size(), 1u);
  EXPECT_EQ(s.stats.yarn_mm_per_carrier[0].first, "A");
  EXPECT_NEAR(s.stats.yarn_mm_per_carrier[0].second, mm, 1e-9);
  EXPECT_EQ(s.stats.carriers_used, 1u);

  // Knit loops, and a change of bed counts one pitch: f1 to b3 at racking 0 is 2 + 1.
  Simulation k = simulate(test::parse_ok(";!knitout-2\n;;Carriers: A B\nin A\nin B\nknit + f1 A\nknit + b3 A\n"
                                         "tuck - f5 B\nout A\nout B\n"),
                          prof);
  ASSERT_EQ(k.stats.yarn_mm_per_carrier.size(), 2u);
  EXPECT_EQ(k.stats.yarn_mm_per_carrier[0].first, "A");
  EXPECT_NEAR(k.stats.yarn_mm_per_carrier[0].second, (4 + 3 + 4) * 2.54, 1e-9);
  EXPECT_EQ(k.stats.yarn_mm_per_carrier[1].first, "B");
  EXPECT_NEAR(k.stats.yarn_mm_per_carrier[1].second, 2.5 * 2.54, 1e-9);
  EXPECT_NEAR(k.stats.yarn_mm, (11 + 2.5) * 2.54, 1e-9);
  EXPECT_EQ(k.stats.carriers_used, 2u);
}

TEST(Statistics, OpCountsAndNeedleRange) {
  Simulation s = simulate(test::parse_ok(kTimingProgram), timing_profile());
  const auto& c = s.stats.op_counts;
  EXPECT_EQ(c[static_cast<int>(OpCode::Tuck)], 3u);
  EXPECT_EQ(c[static_cast<int>(OpCode::Xfer)], 3u);
  EXPECT_EQ(c[static_cast<int>(OpCode::Rack)], 2u);
  EXPECT_EQ(c[static_cast<int>(OpCode::Drop)], 2u);
  EXPECT_EQ(c[static_cast<int>(OpCode::Pause)], 1u);
  EXPECT_EQ(s.stats.operations, 13u);
  EXPECT_TRUE(s.stats.any_needle);
  EXPECT_EQ(s.stats.min_needle, 1);
  EXPECT_EQ(s.stats.max_needle, 3);
}

}  // namespace
}  // namespace knitd::knitout

namespace knitd::knitout {
namespace {

// The specification's examples of the carrier position rules ("set" and
// "motion"), observed line by line.
TEST(CarrierParking, SpecificationSetAndMotionRules) {
  const std::string text =
      ";!knitout-2\n"
      ";;Carriers: A B C D E X Y\n"
      "in A B C D E X Y\n"      // 3
      "knit + f-3 A\n"          // 4: A at f-3+
      "tuck - b2 C D\n"         // 5: C, D at b2-
      "split + f3 b3 B\n"       // 6: B at f3+
      "miss - bs10 E\n"         // 7: E at bs10-
      "knit + f3 X\n"           // 8: X at f3+
      "xfer f3 b3\n"            // 9: X at b3+
      "split - b3 fs3 Y\n"      // 10: X at fs3+, Y at b3-
      "rack -1\n"               // 11: unchanged
      "xfer fs3 b4\n";          // 12: X at b4+
  auto parsed = parse(text);
  ASSERT_TRUE(parsed.ok());
  const Program& p = parsed.program;
  auto id = [&](const char* n) { return *p.find_carrier(n); };
  struct Expect {
    std::uint32_t line;
    const char* carrier;
    Needle needle;
    Direction side;
  };
  const std::vector<Expect> expects = {
      {4, "A", {Bed::Front, -3}, Direction::Plus},    {5, "C", {Bed::Back, 2}, Direction::Minus},
      {5, "D", {Bed::Back, 2}, Direction::Minus},     {6, "B", {Bed::Front, 3}, Direction::Plus},
      {7, "E", {Bed::BackSlider, 10}, Direction::Minus}, {8, "X", {Bed::Front, 3}, Direction::Plus},
      {9, "X", {Bed::Back, 3}, Direction::Plus},      {10, "X", {Bed::FrontSlider, 3}, Direction::Plus},
      {10, "Y", {Bed::Back, 3}, Direction::Minus},    {11, "X", {Bed::FrontSlider, 3}, Direction::Plus},
      {12, "X", {Bed::Back, 4}, Direction::Plus},
  };
  int checked = 0;
  SimulationOptions opt;
  opt.after_line = [&](const Line& l, const MachineView& m) {
    for (const Expect& e : expects) {
      if (e.line != l.line_number) continue;
      CarrierView v = m.carrier(id(e.carrier));
      EXPECT_TRUE(v.parked) << "line " << e.line << " carrier " << e.carrier;
      EXPECT_EQ(v.park_needle, e.needle) << "line " << e.line << " carrier " << e.carrier << " at "
                                          << to_string(v.park_needle);
      EXPECT_EQ(v.park_side, e.side) << "line " << e.line << " carrier " << e.carrier;
      EXPECT_EQ(v.state, CarrierState::In);
      ++checked;
    }
    if (l.line_number == 11) {
      EXPECT_EQ(m.racking(), -1.0);
    }
    // X's loop went f3 -> b3 (xfer) -> fs3 (split) -> b4 (xfer).
    if (l.line_number == 12) {
      EXPECT_EQ(m.loops_on({Bed::Back, 4}).size(), 1u);
    }
  };
  auto prof = builtin_profile("ideal");
  ASSERT_TRUE(prof);
  auto sim = simulate(p, *prof, opt);
  EXPECT_EQ(checked, static_cast<int>(expects.size()));
}

}  // namespace
}  // namespace knitd::knitout
