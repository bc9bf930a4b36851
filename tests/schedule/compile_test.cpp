// compile(): stitch meshes scheduled on real machine profiles; every result
// is proven by compile itself, and these tests check the program again from
// outside (simulation, needles, carriers) and that the proof can fail.
#include "core/schedule/compile.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <optional>
#include <set>
#include <sstream>

#include "core/asm/edit.hpp"
#include "core/knitout/parser.hpp"
#include "core/knitout/simulator.hpp"
#include "core/trace/trace.hpp"
#include "tests/knitgraph/graphs.hpp"
#include "tests/knitout/test_util.hpp"

namespace knitd::schedule {
namespace {

stitchmesh::StitchMesh mesh_of(const knitgraph::KnitGraph& g) {
  auto t = trace::trace(g);
  EXPECT_TRUE(t) << t.error().to_string();
  auto m = stitchmesh::from_traced(*t, stitchmesh::builtin_library());
  EXPECT_TRUE(m) << m.error().to_string();
  return *m;
}

knitgraph::KnitGraph shaped_tube() { return test::shaped_tube(); }

knitout::Simulation resimulate(const std::string& text, const knitout::MachineProfile& p) {
  auto parsed = knitout::parse(text);
  EXPECT_TRUE(parsed.ok());
  return knitout::simulate(parsed.program, p);
}

// Compiles `m` for `machine` and simulates the program again, apart from the
// proof; nullopt (with the failure recorded) if either fails.
std::optional<knitout::Simulation> compiled_and_simulated(const stitchmesh::StitchMesh& m, const char* machine) {
  const auto profile = test::profile(machine);
  auto prog = compile(m, stitchmesh::builtin_library(), profile);
  EXPECT_TRUE(prog) << machine << ": " << (prog ? "" : prog.error().to_string());
  if (!prog) return std::nullopt;
  auto sim = resimulate(prog->text, profile);
  EXPECT_TRUE(sim.ok()) << machine << "\n" << test::dump(sim.diagnostics);
  if (!sim.ok()) return std::nullopt;
  return sim;
}

TEST(Compile, TubeOnTheSwgIsValidHalfGaugeWithTheHook) {
  const auto m = mesh_of(test::tube(12, 6));
  const auto profile = test::profile("swg091n2");
  auto r = compile(m, stitchmesh::builtin_library(), profile);
  ASSERT_TRUE(r) << r.error().to_string();
  const auto sim = resimulate(r->text, profile);
  EXPECT_TRUE(sim.ok()) << test::dump(sim.diagnostics);
  EXPECT_EQ(sim.stats.transfers, 0u);  // a straight tube needs no transfers
  EXPECT_NE(r->text.find("inhook 1"), std::string::npos);
  EXPECT_NE(r->text.find("releasehook 1"), std::string::npos);
  EXPECT_NE(r->text.find("outhook 1"), std::string::npos);
  EXPECT_NE(r->text.find("inhook 10"), std::string::npos);  // the waste section
  EXPECT_EQ(r->text.find("knit + f0 "), std::string::npos);
  // Half gauge: the main yarn knits even front needles and odd back needles only.
  std::istringstream in(r->text);
  int knits = 0;
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("knit ", 0) != 0 && line.rfind("tuck ", 0) != 0) continue;
    std::istringstream w(line);
    std::string op, dir, needle, carrier;
    w >> op >> dir >> needle >> carrier;
    if (carrier != "1") continue;
    const int idx = std::stoi(needle.substr(1));
    EXPECT_EQ(idx % 2, needle[0] == 'f' ? 0 : 1) << line;
    EXPECT_GE(idx, *profile.min_needle);
    EXPECT_LE(idx, *profile.max_needle);
    ++knits;
  }
  EXPECT_EQ(knits, static_cast<int>(m.faces.size()) - 2);  // one op per stitch face
  EXPECT_EQ(r->yarns, 1);
}

TEST(Compile, StitchNumberFollowsTheStitchSize) {
  const auto profile = test::profile("swg091n2");
  EXPECT_EQ(profile.stitch_number_for(3.66), 61);
  EXPECT_EQ(profile.stitch_number_for(4.66), 69);
  EXPECT_EQ(profile.stitch_number_for(1e6), 100);  // clamped
  EXPECT_EQ(test::profile("kniterate").stitch_number_for(20), 9);
  EXPECT_EQ(test::profile("ideal").stitch_number_for(3.66), -1);
  CompileOptions o;
  o.stitch_number = profile.stitch_number_for(4.0);
  auto r = compile(mesh_of(test::tube(8, 3)), stitchmesh::builtin_library(), profile, o);
  ASSERT_TRUE(r);
  EXPECT_NE(r->text.find("\nx-stitch-number 64\n"), std::string::npos);
}

TEST(Compile, KniterateHasNoHook) {
  const auto m = mesh_of(test::tube(8, 4));
  const auto profile = test::profile("kniterate");
  auto r = compile(m, stitchmesh::builtin_library(), profile);
  ASSERT_TRUE(r) << r.error().to_string();
  EXPECT_EQ(r->text.find("inhook"), std::string::npos);
  EXPECT_NE(r->text.find("\nin 1\n"), std::string::npos);
  EXPECT_TRUE(resimulate(r->text, profile).ok());
  CompileOptions drop;
  drop.secure_end = SecureEnd::Drop;
  auto d = compile(m, stitchmesh::builtin_library(), profile, drop);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->text.find("in 6"), std::string::npos);  // no waste carrier
  EXPECT_NE(d->text.find("drop "), std::string::npos);
}

// Loops of carrier `c` that no loop is pulled through (they would unravel).
int loops_nothing_holds(const knitout::Simulation& sim, const std::string& c) {
  std::set<knitout::LoopId> held;
  for (const auto& l : sim.loops)
    for (auto p : sim.parents(l)) held.insert(p);
  int n = 0;
  for (const auto& l : sim.loops) {
    const auto ys = sim.yarns(l);
    if (ys.size() == 1 && sim.carrier_names.at(ys[0]) == c && !held.count(l.id)) ++n;
  }
  return n;
}

TEST(Compile, ColumnsThatEndInsideTheFabricAreBoundOffThere) {
  const auto m = mesh_of(test::tube_with_ended_columns());
  for (const char* machine : {"swg091n2", "kniterate"}) {
    const auto profile = test::profile(machine);
    CompileOptions drop;
    drop.secure_end = SecureEnd::Drop;
    auto r = compile(m, stitchmesh::builtin_library(), profile, drop);
    ASSERT_TRUE(r) << machine << ": " << r.error().to_string();
    EXPECT_EQ(r->bound_off, 3) << machine;
    const auto sim = resimulate(r->text, profile);
    ASSERT_TRUE(sim.ok()) << machine << "\n" << test::dump(sim.diagnostics);
    // Only the last row's 9 loops are dropped unheld; carried to the end,
    // the three ended loops would be dropped with them.
    EXPECT_EQ(loops_nothing_holds(sim, "1"), 9) << machine;
    // The waste section holds everything but nothing more is bound off.
    auto w = compile(m, stitchmesh::builtin_library(), profile);
    ASSERT_TRUE(w) << machine << ": " << w.error().to_string();
    EXPECT_EQ(w->bound_off, 3);
    EXPECT_EQ(loops_nothing_holds(resimulate(w->text, profile), "1"), 0) << machine;
  }
}

TEST(Compile, BindOffEndLeavesOnlyTheTailToTie) {
  const auto m = mesh_of(test::tube(8, 4));
  for (const char* machine : {"swg091n2", "kniterate"}) {
    const auto profile = test::profile(machine);
    CompileOptions o;
    o.secure_end = SecureEnd::BindOff;
    auto r = compile(m, stitchmesh::builtin_library(), profile, o);
    ASSERT_TRUE(r) << machine << ": " << r.error().to_string();
    EXPECT_EQ(r->bound_off, 8) << machine;
    const auto sim = resimulate(r->text, profile);
    ASSERT_TRUE(sim.ok()) << machine << "\n" << test::dump(sim.diagnostics);
    EXPECT_EQ(sim.stats.loops_left, 0u);
    const std::string waste = profile.carriers.back();
    for (const auto& l : sim.loops)
      for (auto y : sim.yarns(l)) EXPECT_NE(sim.carrier_names.at(y), waste) << machine << ": a waste loop at line " << l.line;
    // The chain's last tail stitch is the one loop nothing holds.
    EXPECT_EQ(loops_nothing_holds(sim, "1"), 1) << machine;
    // Every other ended loop goes across first, in one pass, so each step of
    // the chain is one transfer: fewer than two a loop.
    CompileOptions drop = o;
    drop.secure_end = SecureEnd::Drop;
    auto dropped = compile(m, stitchmesh::builtin_library(), profile, drop);
    ASSERT_TRUE(dropped);
    const auto chain_transfers = sim.stats.transfers - resimulate(dropped->text, profile).stats.transfers;
    EXPECT_LE(chain_transfers, 7u + 4u) << machine;
    o.bind_off_tail = 5;
    auto longer = compile(m, stitchmesh::builtin_library(), profile, o);
    ASSERT_TRUE(longer);
    EXPECT_EQ(resimulate(longer->text, profile).loops.size(), sim.loops.size() + 2);
  }
}

TEST(Compile, IncreasesAndDecreasesAreTransferredIntoPlace) {
  const auto m = mesh_of(shaped_tube());
  for (const char* machine : {"swg091n2", "kniterate"}) {
    const auto profile = test::profile(machine);
    auto r = compile(m, stitchmesh::builtin_library(), profile);
    ASSERT_TRUE(r) << machine << ": " << r.error().to_string();
    const auto sim = resimulate(r->text, profile);
    EXPECT_TRUE(sim.ok()) << machine << "\n" << test::dump(sim.diagnostics);
    EXPECT_GT(sim.stats.transfers, 0u) << machine;
    EXPECT_NE(r->text.find("rack "), std::string::npos) << machine;
    EXPECT_EQ(sim.final_racking, 0.0);
  }
}

TEST(Compile, PurlCourseTakesThreePassesNotThreePerStitch) {
  auto m = mesh_of(test::tube(10, 4));
  const auto& lib = stitchmesh::builtin_library();
  // Turn every knit of the third course into a purl (an edge-compatible type edit).
  int purls = 0;
  for (auto& f : m.faces) {
    if (f.code != "knit-r" || f.stitches.empty()) continue;
    const int s = f.stitches.front();
    if (s >= 40 && s < 50) f.code = "purl-r", f.geometry = "purl-r", ++purls;
  }
  ASSERT_EQ(purls, 10);
  const auto profile = test::profile("swg091n2");
  auto plain = compile(mesh_of(test::tube(10, 4)), lib, profile);
  auto r = compile(m, lib, profile);
  ASSERT_TRUE(r) << r.error().to_string();
  ASSERT_TRUE(plain);
  EXPECT_EQ(r->stats.transfers - plain->stats.transfers, 20u);          // there and back for each purl
  // Pre and post parts grouped: a few passes per course touched (the ten
  // purls may straddle two courses of the spiral), not three per stitch.
  EXPECT_LE(r->stats.transfer_passes - plain->stats.transfer_passes, 8u);
}

TEST(Compile, TheProofRefusesAFaceThatMakesTheWrongLoop) {
  const auto m = mesh_of(test::tube(8, 3));
  // A knit face that knits twice: valid knitout, but the loop the next course
  // pulls through is not the one the stitch mesh says.
  stitchmesh::FaceLibrary twice = stitchmesh::builtin_library();
  twice.code["knit-r"].main = {"knit D n0 Y", "knit D n0 Y"};
  auto r = compile(m, twice, test::profile("swg091n2"));
  ASSERT_FALSE(r);
  EXPECT_GE(r.error().where.face, 0);
  EXPECT_NE(r.error().message.find("but the stitch mesh says"), std::string::npos) << r.error().message;
  // A knit face that tucks: the machine refuses the stack it builds.
  stitchmesh::FaceLibrary tucks = stitchmesh::builtin_library();
  tucks.code["knit-r"].main = {"tuck D n0 Y"};
  auto t = compile(m, tucks, test::profile("swg091n2"));
  ASSERT_FALSE(t);
  EXPECT_NE(t.error().message.find("fails on machine 'swg091n2'"), std::string::npos) << t.error().message;
}

// Leaning decreases: every decrease retyped to k2tog (left loop on top) or
// ssk (right loop on top). The simulator, apart from compile's proof, says
// which parent lies on top of each loop knit through two: the one made first
// or the one made last (on a spiral tube the course below runs the same way
// as the decrease, so for a rightwards face the left loop was made first).
TEST(Compile, LeaningDecreasesStackTheLoopTheirFaceNames) {
  const auto& lib = stitchmesh::builtin_library();
  for (const char* machine : {"swg091n2", "kniterate"}) {
    const auto profile = test::profile(machine);
    for (const std::string lean : {"k2tog", "ssk"}) {
      SCOPED_TRACE(std::string(machine) + " " + lean);
      auto m = mesh_of(shaped_tube());
      int rightwards = 0, leftwards = 0;
      for (auto& f : m.faces) {
        if (f.code != "decrease-r" && f.code != "decrease-l") continue;
        const bool r = f.code == "decrease-r";
        (r ? rightwards : leftwards) += 1;
        f.code = lean + (r ? "-r" : "-l");
      }
      ASSERT_GT(rightwards + leftwards, 0);
      auto prog = compile(m, lib, profile);
      ASSERT_TRUE(prog) << prog.error().to_string();
      const auto sim = resimulate(prog->text, profile);
      ASSERT_TRUE(sim.ok()) << test::dump(sim.diagnostics);
      int first_on_top = 0, last_on_top = 0;
      for (const auto& loop : sim.loops) {
        const auto ps = sim.parents(loop);
        if (ps.size() != 2) continue;
        (sim.loops[ps[1]].line < sim.loops[ps[0]].line ? first_on_top : last_on_top) += 1;
      }
      // k2tog: left on top, made first by a rightwards course; ssk the other way.
      const bool left_on_top = lean == "k2tog";
      EXPECT_EQ(first_on_top, left_on_top ? rightwards : leftwards);
      EXPECT_EQ(last_on_top, left_on_top ? leftwards : rightwards);
    }
  }
}

// Increases with the new loop on either side: every increase retyped (a type
// edit within the family) to make its new loop behind the yarn instead of
// ahead of it. The program is proven (the faces above each increase pull
// through the loops the stitch mesh says: the left one through the tuck),
// and the simulator shows one tuck per increase, each followed by a knit.
// (In the loop graph alone, an increase with its new loop on the left is
// the next column's with it on the right: only the stitch mesh tells them
// apart, and the proof checks against it.)
TEST(Compile, IncreasesMakeTheirNewLoopOnEitherSide) {
  const auto& lib = stitchmesh::builtin_library();
  auto m = mesh_of(shaped_tube());
  std::vector<stitchmesh::FaceId> incs;
  for (stitchmesh::FaceId f = 0; f < m.faces.size(); ++f)
    if (m.faces[f].code == "increase-r" || m.faces[f].code == "increase-l") incs.push_back(f);
  ASSERT_FALSE(incs.empty());
  for (const auto f : incs) {
    const bool r = m.faces[f].code == "increase-r";
    auto e = stitchmesh::edits::set_type(m, lib, std::vector<stitchmesh::FaceId>{f}, r ? "increase-left-r" : "increase-right-l");
    ASSERT_TRUE(e) << e.error().to_string();
    m = std::move(*e);
  }
  for (const char* machine : {"swg091n2", "kniterate"}) {
    const auto simulated = compiled_and_simulated(m, machine);
    ASSERT_TRUE(simulated);
    const knitout::Simulation& sim = *simulated;
    // Each tuck of the main yarn is an increase's new loop.
    int tucks = 0;
    for (std::size_t i = 0; i + 1 < sim.loops.size(); ++i) {
      const auto& t = sim.loops[i];
      if (t.made_by != knitout::OpCode::Tuck || sim.yarns(t).empty() || sim.carrier_names[sim.yarns(t)[0]] != "1") continue;
      const auto& k = sim.loops[i + 1];
      if (k.made_by != knitout::OpCode::Knit) continue;
      ++tucks;
      EXPECT_EQ(sim.parents(k).size(), 1u);
    }
    EXPECT_EQ(tucks, static_cast<int>(incs.size())) << machine;
  }
}

// Cables: the faces above a cable take its loops crossed. The cable's
// transfers run before that course, and the proof (and, apart from it, the
// simulator here) shows each knit above pulled through the loop of the face
// below on the other side.
TEST(Compile, CablesCrossTheirLoopsBeforeTheCourseAbove) {
  const auto& lib = stitchmesh::builtin_library();
  auto m = mesh_of(test::tube(12, 5));
  auto face_of_stitch = [&](int st) {
    for (stitchmesh::FaceId f = 0; f < m.faces.size(); ++f)
      if (!m.faces[f].stitches.empty() && m.faces[f].stitches.front() == st) return f;
    return static_cast<stitchmesh::FaceId>(-1);
  };
  // A 1x1 cable in course 2 and a 2x2 cable in course 3 (stitch numbers in yarn order).
  const std::vector<stitchmesh::FaceId> two{face_of_stitch(2 * 12 + 1), face_of_stitch(2 * 12 + 2)};
  auto c1 = stitchmesh::edits::insert_cable(m, lib, two, "cable1x1-lr");
  ASSERT_TRUE(c1) << c1.error().to_string();
  const std::vector<stitchmesh::FaceId> four{face_of_stitch(3 * 12 + 1), face_of_stitch(3 * 12 + 2), face_of_stitch(3 * 12 + 3),
                                             face_of_stitch(3 * 12 + 4)};
  m = *c1;
  auto c2 = stitchmesh::edits::insert_cable(m, lib, four, "cable2x2-rl");
  ASSERT_TRUE(c2) << c2.error().to_string();
  m = *c2;
  for (const char* machine : {"swg091n2", "kniterate"}) {
    const auto simulated = compiled_and_simulated(m, machine);
    ASSERT_TRUE(simulated);
    const knitout::Simulation& sim = *simulated;
    // Crossed: some knit loop is pulled through a loop made on a needle
    // other than its own (its parent was moved by the cable), six in all
    // (two for the 1x1 cable, four for the 2x2), beside the plain tube's none.
    int crossed = 0;
    for (const auto& l : sim.loops) {
      if (l.made_by != knitout::OpCode::Knit || sim.parents(l).size() != 1) continue;
      const auto& parent = sim.loops[sim.parents(l)[0]];
      const auto made_on = sim.needle_history(parent).front().needle;
      const auto knit_on = sim.needle_history(l).front().needle;
      if (!(made_on == knit_on) && sim.yarns(l).size() == 1 && sim.carrier_names[sim.yarns(l)[0]] == "1") ++crossed;
    }
    EXPECT_EQ(crossed, 6) << machine;
  }
  // A 1x1 cable at each place along a course: those whose loops lie round
  // the tube's edge (the front layer's last slot and the back layer's first)
  // are refused, naming the cable; the others compile.
  const auto plain = mesh_of(test::tube(12, 5));
  m = plain;
  int refused = 0, compiled = 0;
  for (int k = 0; k + 1 < 12; ++k) {
    const std::vector<stitchmesh::FaceId> pair{face_of_stitch(3 * 12 + k), face_of_stitch(3 * 12 + k + 1)};
    auto with = stitchmesh::edits::insert_cable(plain, lib, pair, "cable1x1-rl");
    ASSERT_TRUE(with) << with.error().to_string();
    auto r = compile(*with, lib, test::profile("swg091n2"));
    if (r) {
      ++compiled;
      continue;
    }
    ++refused;
    EXPECT_EQ(r.error().where.face, static_cast<std::int64_t>(plain.faces.size()));
    EXPECT_NE(r.error().message.find("not side by side on one bed"), std::string::npos) << r.error().message;
  }
  EXPECT_GE(refused, 1);
  EXPECT_GE(compiled, 8);
  // A cable on the top course (nothing knit above it) still crosses its
  // loops, before the waste section holds them: its four transfers.
  // (The first place along the course where its loops lie on one bed.)
  const auto without = compiled_and_simulated(plain, "swg091n2");
  ASSERT_TRUE(without);
  bool capped_ok = false;
  for (int k = 0; k + 1 < 12 && !capped_ok; ++k) {
    const std::vector<stitchmesh::FaceId> top{face_of_stitch(4 * 12 + k), face_of_stitch(4 * 12 + k + 1)};
    auto capped = stitchmesh::edits::insert_cable(plain, lib, top, "cable1x1-lr");
    ASSERT_TRUE(capped) << capped.error().to_string();
    if (!compile(*capped, lib, test::profile("swg091n2"))) continue;
    const auto with_top = compiled_and_simulated(*capped, "swg091n2");
    ASSERT_TRUE(with_top);
    EXPECT_EQ(with_top->stats.transfers, without->stats.transfers + 4);
    capped_ok = true;
  }
  EXPECT_TRUE(capped_ok);
}

// compile's proof checks the order itself: with the planner left to stack
// as it likes, one of the two leans comes out wrong and is refused.
TEST(Compile, TheProofChecksTheStackOrder) {
  const auto profile = test::profile("swg091n2");
  CompileOptions free_order;
  free_order.plan_stack_order = false;
  int refused = 0;
  for (const std::string lean : {"k2tog", "ssk"}) {
    auto m = mesh_of(shaped_tube());
    for (auto& f : m.faces)
      if (f.code == "decrease-r" || f.code == "decrease-l") f.code = lean + f.code.substr(8);
    ASSERT_TRUE(compile(m, stitchmesh::builtin_library(), profile)) << lean;
    auto r = compile(m, stitchmesh::builtin_library(), profile, free_order);
    if (r) continue;
    ++refused;
    EXPECT_NE(r.error().message.find("on top of the stack it knits"), std::string::npos) << r.error().message;
    EXPECT_GE(r.error().where.face, 0);
  }
  EXPECT_EQ(refused, 1);
}

TEST(Compile, ShortRowIsKnitForthAndBackWithATurn) {
  const auto m = mesh_of(test::tube_with_short_row());
  for (const char* machine : {"swg091n2", "kniterate"}) {
    const auto profile = test::profile(machine);
    auto r = compile(m, stitchmesh::builtin_library(), profile);
    ASSERT_TRUE(r) << machine << ": " << r.error().to_string();
    const auto sim = resimulate(r->text, profile);
    EXPECT_TRUE(sim.ok()) << test::dump(sim.diagnostics);
    // The turn: a tuck and a miss back over it, in opposite directions.
    EXPECT_NE(r->text.find("\ntuck - "), std::string::npos);
    EXPECT_NE(r->text.find("\nmiss + "), std::string::npos);
  }
}

TEST(Compile, HandMadeShortRowFileIsRefusedNamingAFace) {
  trace::TracedYarn t;
  auto S = [](trace::StitchType ty, char d, std::int32_t in0, std::int32_t out0, double x, double z) {
    trace::Stitch s;
    s.type = ty;
    s.dir = d == 'a' ? trace::StitchDir::Anticlockwise : trace::StitchDir::Clockwise;
    s.in = {in0, trace::kNone};
    s.out = {out0, trace::kNone};
    s.position = {x, 0, z};
    return s;
  };
  using trace::StitchType;
  t.stitches = {S(StitchType::Start, 'a', -1, 4, 0, 0), S(StitchType::Start, 'a', -1, 2, 3.66, 0),
                S(StitchType::Tuck, 'a', 1, 3, 3.66, 1.73), S(StitchType::Miss, 'c', 2, 5, 3.66, 1.73),
                S(StitchType::End, 'c', 0, -1, 0, 1.73), S(StitchType::End, 'a', 3, -1, 3.66, 3.46)};
  auto m = stitchmesh::from_traced(t, stitchmesh::builtin_library());
  ASSERT_TRUE(m);
  auto r = compile(*m, stitchmesh::builtin_library(), test::profile("swg091n2"));
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::Unsupported);
  EXPECT_GE(r.error().where.face, 0);
}

TEST(Compile, CancelledThroughProgress) {
  const auto m = mesh_of(test::tube(8, 6));
  auto r = compile(m, stitchmesh::builtin_library(), test::profile("swg091n2"), {},
                   [](double, std::string_view) { return false; });
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::Cancelled);
}

}  // namespace
}  // namespace knitd::schedule
