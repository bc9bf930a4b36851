// chain_bind_off() on its own: each chain is run on the simulator after a
// cast-on of the ended loops and a holding loop, and the loop graph says
// what it made (the scheduler's proof checks the same inside compile).
#include "core/schedule/bind_off.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <string>
#include <vector>

#include "core/knitout/parser.hpp"
#include "core/knitout/simulator.hpp"
#include "tests/knitout/test_util.hpp"

namespace knitd::schedule {
namespace {

using knitout::Bed;
using knitout::Needle;

// Casts on `loops` and `holder` with carrier 3, binds the loops off, knits
// `holder` through the chain's last loop, and simulates on the SWG.
knitout::Simulation bound_and_held(const std::vector<Needle>& loops, Needle holder, const ChainBindOff& c) {
  std::string k = ";!knitout-2\n;;Machine: SWG091N2\n;;Gauge: 15\n;;Carriers: 1 2 3 4 5 6 7 8 9 10\n;;Position: Keep\nin 3\n";
  for (const auto& n : loops) k += "tuck + " + knitout::to_string(n) + " 3\n";
  k += "tuck + " + knitout::to_string(holder) + " 3\n";
  for (const auto& l : c.lines) k += l + "\n";
  for (const auto& l : move_loops_lines(c.last, holder)) k += l + "\n";
  k += "knit + " + knitout::to_string(holder) + " 3\nout 3\n";
  auto parsed = knitout::parse(k);
  EXPECT_TRUE(parsed.ok()) << k;
  return knitout::simulate(parsed.program, test::profile("swg091n2"));
}

TEST(ChainBindOff, EachLoopIsKnitThroughItsEndedLoopAndTheChainBefore) {
  // Six loops on the front (half gauge), then round the tube's corner onto
  // the back, a wide edge (a new piece), and held by a stitch further on.
  const std::vector<Needle> loops = {{Bed::Front, 10}, {Bed::Front, 12}, {Bed::Front, 14}, {Bed::Front, 16},
                                     {Bed::Front, 18}, {Bed::Front, 20}, {Bed::Back, 27},  {Bed::Back, 25}};
  const Needle holder{Bed::Back, 23};
  const auto c = chain_bind_off(loops, {Bed::Front, 8}, holder, "3");
  ASSERT_EQ(c.knit_at.size(), loops.size());
  ASSERT_EQ(c.owner.size(), c.lines.size());
  const auto sim = bound_and_held(loops, holder, c);
  ASSERT_TRUE(sim.ok()) << test::dump(sim.diagnostics);
  EXPECT_EQ(sim.final_racking, 0.0);
  // Loops: 9 cast on, then one per chain knit, then the holder's stitch.
  ASSERT_EQ(sim.loops.size(), 9u + loops.size() + 1u);
  for (std::size_t i = 0; i < loops.size(); ++i) {
    const auto& chain = sim.loops[9 + i];
    std::vector<knitout::LoopId> want = {static_cast<knitout::LoopId>(i)};
    if (i > 0) want.push_back(static_cast<knitout::LoopId>(9 + i - 1));
    auto ps = sim.parents(chain);
    std::vector<knitout::LoopId> got(ps.begin(), ps.end());
    std::sort(got.begin(), got.end());
    EXPECT_EQ(got, want) << "chain loop " << i;
  }
  auto held = sim.parents(sim.loops.back());
  EXPECT_EQ(held.size(), 2u);  // its own loop and the chain's last
  // Inside the first piece (6 loops, one slot apart) every step is one
  // transfer, after 3 loops went across: 3 + 5; the corner is a new piece.
  int xfers_before_corner = 0;
  for (std::size_t i = 0; i < c.lines.size() && c.owner[i] < 6; ++i) xfers_before_corner += c.lines[i].rfind("xfer ", 0) == 0;
  EXPECT_EQ(xfers_before_corner, 3 + 5);
}

TEST(ChainBindOff, ATailKnitsTheLastLoopAgainBothWays) {
  const std::vector<Needle> loops = {{Bed::Front, 10}, {Bed::Front, 12}, {Bed::Front, 14}};
  const auto c = chain_bind_off(loops, {Bed::Front, 8}, loops.back(), "3", 3);
  ASSERT_EQ(c.tail_at.size(), 3u);
  EXPECT_EQ(c.tail_at.back() + 1, c.lines.size());  // the tail comes last
  const std::string last = "f" + std::to_string(c.last.index);
  char dir = c.lines[c.knit_at.back()][5];
  for (std::size_t t : c.tail_at) {
    EXPECT_EQ(c.lines[t].substr(7, last.size()), last) << c.lines[t];
    EXPECT_NE(c.lines[t][5], dir) << c.lines[t];  // each the other way from the one before
    dir = c.lines[t][5];
  }
}

TEST(ChainBindOff, MovesStayWithinTheRackingLimit) {
  EXPECT_TRUE(can_move_loops({Bed::Front, 10}, {Bed::Front, 12}, 2));
  EXPECT_FALSE(can_move_loops({Bed::Front, 10}, {Bed::Front, 22}, 8));
  EXPECT_TRUE(can_move_loops({Bed::Back, 27}, {Bed::Front, 20}, 8));
  EXPECT_EQ(racking_between({Bed::Front, 20}, {Bed::Back, 27}), -7);
  EXPECT_EQ(move_loops_lines({Bed::Front, 10}, {Bed::Front, 12}),
            (std::vector<std::string>{"xfer f10 b10", "rack 2", "xfer b10 f12", "rack 0"}));  // b10 faces f12 at racking 2
}

}  // namespace
}  // namespace knitd::schedule
