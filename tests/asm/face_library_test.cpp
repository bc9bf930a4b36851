// The face libraries: the built-in data files parse and agree with
// themselves, the checker catches disagreements, and every code face's
// program, run in the knitout simulator on a few needles, consumes only its
// in-edge loops, produces all its out-edge loops and ends at racking 0.
#include <gtest/gtest.h>
#include <gtest/gtest-spi.h>

#include <algorithm>
#include <filesystem>
#include <map>
#include <set>

#include "core/asm/face_library.hpp"
#include "core/asm/face_program.hpp"
#include "core/io/files.hpp"
#include "tests/knitout/test_util.hpp"

namespace knitd::stitchmesh {
namespace {

std::string errors_text(const std::vector<Error>& es) {
  std::string s;
  for (const auto& e : es) s += e.to_string() + "\n";
  return s;
}

TEST(FaceLibrary, DataFilesParseAndCheckClean) {
  FaceLibrary lib;
  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(KNITD_FACES_DIR)) {
    if (entry.path().extension() != ".json") continue;
    auto text = io::read_file(entry.path().string());
    ASSERT_TRUE(text) << text.error().to_string();
    auto r = add_faces(lib, *text, entry.path().string());
    ASSERT_TRUE(r) << r.error().to_string();
    ++files;
  }
  EXPECT_GE(files, 1);
  EXPECT_EQ(lib.code.size(), builtin_library().code.size());
  EXPECT_EQ(lib.geometry.size(), builtin_library().geometry.size());
  EXPECT_TRUE(check_library(lib).empty()) << errors_text(check_library(lib));
  EXPECT_TRUE(check_library(builtin_library()).empty());
}

TEST(FaceLibrary, HasTheBasicFacesInBothDirections) {
  const auto& lib = builtin_library();
  for (const char* base : {"knit", "purl", "tuck", "miss", "cast-on", "yarn-in", "yarn-out", "increase", "decrease", "turn"})
    for (const char* side : {"-r", "-l"}) EXPECT_NE(lib.find_code(std::string(base) + side), nullptr) << base << side;
  for (const char* k : {"cable1x1-lr", "cable1x1-rl", "cable2x2-lr", "cable2x2-rl"}) EXPECT_NE(lib.find_code(k), nullptr) << k;
  // Leaning decreases: k2tog has the left loop (edge 0, the bottom edges run
  // left to right) on top, ssk the right one; both swap with the plain decrease.
  for (const char* side : {"-r", "-l"}) {
    const auto* plain = lib.find_code(std::string("decrease") + side);
    const auto* k2tog = lib.find_code(std::string("k2tog") + side);
    const auto* ssk = lib.find_code(std::string("ssk") + side);
    ASSERT_TRUE(plain && k2tog && ssk) << side;
    EXPECT_EQ(plain->on_top, -1);
    EXPECT_EQ(k2tog->on_top, 0);
    EXPECT_EQ(ssk->on_top, 1);
    EXPECT_TRUE(edge_compatible(*plain, *k2tog));
    EXPECT_TRUE(edge_compatible(*plain, *ssk));
    EXPECT_EQ(k2tog->family, "decrease");
  }
  // Increases with the new loop ahead of the yarn (increase-r/-l) or behind
  // it (increase-left-r, increase-right-l): edge-compatible, locs shifted.
  EXPECT_TRUE(edge_compatible(*lib.find_code("increase-r"), *lib.find_code("increase-left-r")));
  EXPECT_TRUE(edge_compatible(*lib.find_code("increase-l"), *lib.find_code("increase-right-l")));
  EXPECT_FALSE(edge_compatible(*lib.find_code("increase-r"), *lib.find_code("increase-right-l")));
  EXPECT_FALSE(edge_compatible(*lib.find_code("increase-r"), *lib.find_code("decrease-r")));
  // The edge signatures the rest of the pipeline relies on.
  const auto inc = count_edges(*lib.find_code("increase-r"));
  EXPECT_EQ(inc.loop_in, 1);
  EXPECT_EQ(inc.loop_out, 2);
  const auto dec = count_edges(*lib.find_code("decrease-l"));
  EXPECT_EQ(dec.loop_in, 2);
  EXPECT_EQ(dec.loop_out, 1);
  const auto cab = count_edges(*lib.find_code("cable2x2-lr"));
  EXPECT_EQ(cab.loop_in, 4);
  EXPECT_EQ(cab.yarn_in + cab.yarn_out, 0);
  EXPECT_TRUE(edge_compatible(*lib.find_code("knit-r"), *lib.find_code("purl-r")));
  EXPECT_FALSE(edge_compatible(*lib.find_code("knit-r"), *lib.find_code("knit-l")));
}

TEST(FaceLibrary, CheckerCatchesCodeAndGeometryDisagreeing) {
  FaceLibrary lib = builtin_library();
  lib.geometry["knit-r"].edges[1].dir = EdgeDir::In;  // geometry says yarn-in where the code says yarn-out
  lib.code["purl-l"].geometry = "no-such-geometry";
  lib.code["tuck-r"].main = {"knot D n0 Y"};
  lib.code["miss-r"].main = {"miss D n3 Y"};
  lib.code["cable1x1-lr"].main.push_back("knit D n0 Y");  // a yarnless face using a yarn
  lib.code["ssk-r"].on_top = 2;                                 // the yarn-out edge
  lib.code["knit-l"].on_top = 0;                                // a loop with nothing stacked on it
  const auto errs = check_library(lib);
  const std::string s = errors_text(errs);
  EXPECT_NE(s.find("code face 'knit-r': edge 1 is 'out yarn' but geometry face 'knit-r' has 'in yarn'"), std::string::npos) << s;
  EXPECT_NE(s.find("'no-such-geometry' is not in the library"), std::string::npos) << s;
  EXPECT_NE(s.find("'knot' is not a face-program operation"), std::string::npos) << s;
  EXPECT_NE(s.find("needle offset 3 is not the loc of any loop edge"), std::string::npos) << s;
  EXPECT_NE(s.find("uses a yarn but the face has no yarn edge"), std::string::npos) << s;
  EXPECT_NE(s.find("code face 'ssk-r': on_top 2 is not a loop-in edge"), std::string::npos) << s;
  EXPECT_NE(s.find("code face 'knit-l': on_top edge 0 shares its needle with no other loop-in edge"), std::string::npos) << s;
  EXPECT_EQ(errs.size(), 7u) << s;
}

TEST(FaceLibrary, BadFilesAreRefusedWithTheirProblem) {
  FaceLibrary lib;
  auto r1 = add_faces(lib, "{\"format\":\"knitd-faces\",\"version\":1,\"code\":[{\"key\":\"x\",\"edges\":[\"in loop\"]}]}", "mine.json");
  ASSERT_FALSE(r1);
  EXPECT_NE(r1.error().to_string().find("mine.json"), std::string::npos);
  EXPECT_NE(r1.error().message.find("needs its loc"), std::string::npos) << r1.error().message;
  auto r2 = add_faces(lib, "{\"format\":\"knitd-faces\",\"version\":1,\"colour\":1}", "a.json");
  ASSERT_FALSE(r2);
  EXPECT_NE(r2.error().message.find("unknown key 'colour'"), std::string::npos);
  auto r3 = add_faces(lib, "{\"format\":\"knitd-faces\",\"version\":1,\"code\":[{\"key\":\"x\",\"edges\":[\"sideways loop 0\"]}]}", "b.json");
  ASSERT_FALSE(r3);
  EXPECT_NE(r3.error().message.find("code face 'x'"), std::string::npos) << r3.error().message;
  auto r4 = add_faces(lib, "not json", "c.json");
  ASSERT_FALSE(r4);
  EXPECT_TRUE(lib.code.empty());  // nothing half-added
  // A user file extends the library and replaces faces by key.
  FaceLibrary ext = builtin_library();
  auto r5 = add_faces(ext, R"({"format":"knitd-faces","version":1,"code":[{"key":"knit-r","geometry":"knit-r","yarn":"right",
      "edges":["in loop 0","out yarn","out loop 0","in yarn"],"main":["knit D n0 Y","miss D n0 Y"]}]})", "ext.json");
  ASSERT_TRUE(r5) << r5.error().to_string();
  EXPECT_EQ(ext.find_code("knit-r")->main.size(), 2u);
  EXPECT_TRUE(check_library(ext).empty()) << errors_text(check_library(ext));
}

TEST(FacePrograms, ExpandRacksForEachTransferAndReturnsToZero) {
  const auto& lib = builtin_library();
  FacePlacement p;
  p.needle = 10;
  p.pitch = 2;
  p.carrier = "3";
  auto purl = expand(*lib.find_code("purl-r"), p);
  ASSERT_TRUE(purl);
  EXPECT_EQ(purl->pre, (std::vector<std::string>{"xfer f10 b10"}));
  EXPECT_EQ(purl->main, (std::vector<std::string>{"knit + b10 3"}));
  EXPECT_EQ(purl->post, (std::vector<std::string>{"xfer b10 f10"}));
  auto cable = expand(*lib.find_code("cable1x1-lr"), p);
  ASSERT_TRUE(cable);
  EXPECT_EQ(cable->main, (std::vector<std::string>{"rack 2", "xfer b10 f12", "rack -2", "xfer b12 f10", "rack 0"}));
  // Mirrored on the back bed: steps run to lower needles and the direction flips.
  p.front = false;
  p.mirrored = true;
  auto inc = expand(*lib.find_code("increase-r"), p);
  ASSERT_TRUE(inc);
  EXPECT_EQ(inc->main, (std::vector<std::string>{"knit - b10 3", "tuck + b8 3"}));
}

// Runs one code face on the simulator: loops cast on (with another yarn) at
// its in-edge needles and on sentinel needles beside it, its yarn brought to
// the side it enters from, then pre/main/post. Checks what it consumed and
// produced.
void run_face(const CodeFace& face, const FacePlacement& where) {
  SCOPED_TRACE(face.key + (where.mirrored ? " (back bed, mirrored)" : " (front bed)"));
  const std::string machine = "kniterate";
  const auto counts = count_edges(face);
  std::map<std::pair<bool, int>, int> in_loops, out_locs;  // (front, index) -> count
  int lo = 0, hi = 0;
  for (const auto& e : face.edges) {
    if (e.type != EdgeType::Loop) continue;
    const PlacedNeedle pn = place(where, {false, e.loc});
    (e.dir == EdgeDir::In ? in_loops : out_locs)[{pn.front, pn.index}] += 1;
    lo = std::min(lo, e.loc);
    hi = std::max(hi, e.loc);
  }
  const int left = where.needle + std::min(lo, -hi) * where.pitch - 6 * where.pitch;
  const int right = where.needle + std::max(hi, -lo) * where.pitch + 6 * where.pitch;
  // Sentinel loops beside the face (the last two anchor the face's yarn).
  const std::vector<std::pair<bool, int>> sentinels = {{true, left + 2}, {false, left + 2}, {true, right - 2},
                                                       {false, right - 2}, {true, left}, {true, right}};
  auto name = [](std::pair<bool, int> n) { return (n.first ? "f" : "b") + std::to_string(n.second); };

  std::string k = ";!knitout-2\n;;Machine: Kniterate\n;;Carriers: 1 2 3 4 5 6\n";
  k += "in 2\n";
  for (const auto& [n, c] : in_loops)
    for (int i = 0; i < c; ++i) k += "tuck + " + name(n) + " 2\n";
  for (std::size_t i = 0; i + 2 < sentinels.size(); ++i) k += "tuck + " + name(sentinels[i]) + " 2\n";
  k += "miss + f" + std::to_string(right + 4) + " 2\nout 2\n";
  const bool right_going = (face.yarn != YarnDir::Left) != where.mirrored;
  if (counts.yarn_in) {
    k += "in 1\n";
    // The Kniterate's carriers come in from the left: a left-going yarn is
    // taken rightward past the face first.
    k += right_going ? "tuck + f" + std::to_string(left) + " 1\n"
                     : "miss + f" + std::to_string(right) + " 1\ntuck - f" + std::to_string(right) + " 1\n";
  }
  const auto setup_lines = std::count(k.begin(), k.end(), '\n') - 3;  // lines after the header
  auto ex = expand(face, where);
  ASSERT_TRUE(ex) << ex.error().to_string();
  std::size_t face_lines = 0;
  for (const auto* part : {&ex->pre, &ex->main, &ex->post})
    for (const auto& l : *part) k += l + "\n", ++face_lines;
  const bool yarn_left_in = counts.yarn_out > 0;
  // A program ends with its carriers out, and a yarn must stitch before it goes.
  if (yarn_left_in && counts.yarn_in == 0) k += "tuck + f" + std::to_string(right) + " 1\n";
  if (yarn_left_in) k += "out 1\n";
  // The machine as the face left it: after its last line.
  const std::size_t last_face_line = static_cast<std::size_t>(setup_lines) + face_lines;
  double racking_at_end = 99;
  std::map<std::string, knitout::CarrierState> carriers_at_end;
  knitout::Program prog = test::parse_ok(k);
  const auto yarn_id = prog.find_carrier("1");
  knitout::SimulationOptions opt;
  // Slack depends on the fabric round a face (a 2x2 cable at half gauge
  // stretches its neighbours' yarn); the scheduler checks it, not this test.
  opt.slack_factor = 0;
  std::size_t line_no = 0;
  opt.after_line = [&](const knitout::Line&, const knitout::MachineView& m) {
    if (++line_no != last_face_line) return;
    racking_at_end = m.racking();
    if (yarn_id) carriers_at_end["1"] = m.carrier(*yarn_id).state;
  };
  const auto sim = knitout::simulate(prog, test::profile(machine), opt);
  ASSERT_TRUE(sim.ok()) << test::dump(sim.diagnostics) << k;
  EXPECT_EQ(racking_at_end, 0.0) << k;

  // Setup loops are those formed before the face's first line.
  auto formed_by_face = [&](const knitout::Loop& l) { return static_cast<long>(l.line) > setup_lines; };
  std::set<knitout::LoopId> sentinel_loops, in_edge_loops;
  for (const auto& l : sim.loops) {
    if (formed_by_face(l)) continue;
    const auto hist = sim.needle_history(l);
    ASSERT_FALSE(hist.empty());
    const knitout::Needle first = hist.front().needle;
    const std::pair<bool, int> at{first.bed == knitout::Bed::Front, first.index};
    if (std::find(sentinels.begin(), sentinels.end(), at) != sentinels.end()) sentinel_loops.insert(l.id);
    else in_edge_loops.insert(l.id);
  }
  // Sentinels untouched: still on their needle, never moved, nothing pulled through.
  for (auto id : sentinel_loops) {
    const auto& l = sim.loops.at(id);
    EXPECT_EQ(l.fate, knitout::LoopFate::OnNeedle);
    EXPECT_EQ(sim.needle_history(l).size(), 1u) << "a sentinel loop was moved";
  }
  // At the end, loops sit only on out-edge needles (and sentinels), each
  // out-edge needle holds a loop, and every loop left is the face's or an
  // in-edge loop it kept (tuck, miss).
  std::set<std::pair<bool, int>> occupied;
  for (const auto& [needle, loops] : sim.final_needles) {
    if (loops.empty()) continue;
    const std::pair<bool, int> at{needle.bed == knitout::Bed::Front, needle.index};
    if (std::find(sentinels.begin(), sentinels.end(), at) != sentinels.end()) continue;
    occupied.insert(at);
    EXPECT_TRUE(out_locs.count(at)) << "loops left on " << name(at) << ", which is no out edge's needle\n" << k;
    for (auto id : loops) EXPECT_TRUE(formed_by_face(sim.loops.at(id)) || in_edge_loops.count(id));
  }
  for (const auto& [n, c] : out_locs) EXPECT_TRUE(occupied.count(n)) << "out edge needle " << name(n) << " is empty\n" << k;
  // Every in-edge loop is used: knit through, or still held at an out edge needle.
  for (auto id : in_edge_loops) {
    const auto& l = sim.loops.at(id);
    EXPECT_NE(l.fate, knitout::LoopFate::Dropped) << "an in-edge loop was dropped";
  }
  // Yarn: a face with a yarn-out edge leaves its carrier in; yarn-out faces take it out.
  if (counts.yarn_out) {
    EXPECT_NE(carriers_at_end["1"], knitout::CarrierState::Out);
  }
  if (face.main == std::vector<std::string>{"out Y"}) {
    EXPECT_EQ(carriers_at_end["1"], knitout::CarrierState::Out);
  }
}

TEST(FacePrograms, EveryCodeFaceRunsOnTheSimulator) {
  for (const auto& [key, face] : builtin_library().code) {
    FacePlacement front;
    front.needle = 40;
    front.pitch = 2;
    front.carrier = "1";
    run_face(face, front);
    FacePlacement back = front;
    back.front = false;
    back.mirrored = true;
    back.needle = 41;
    run_face(face, back);
  }
}

// The harness can fail: a purl that forgets to move its loop back leaves it
// on the other bed; a knit that knits the wrong needle touches a sentinel.
void run_broken_purl() {
  CodeFace purl = *builtin_library().find_code("purl-r");
  purl.post.clear();
  FacePlacement p;
  p.needle = 40;
  p.pitch = 2;
  run_face(purl, p);
}
void run_wrong_needle_knit() {
  CodeFace knit = *builtin_library().find_code("knit-r");
  knit.edges[0].loc = 1;  // its loop comes in one step over, but it knits n0
  knit.edges[2].loc = 1;
  FacePlacement p;
  p.needle = 40;
  p.pitch = 2;
  run_face(knit, p);
}

std::string failures_of(void (*f)()) {
  ::testing::TestPartResultArray results;
  {
    ::testing::ScopedFakeTestPartResultReporter reporter(
        ::testing::ScopedFakeTestPartResultReporter::INTERCEPT_ONLY_CURRENT_THREAD, &results);
    f();
  }
  std::string s;
  for (int i = 0; i < results.size(); ++i) s += std::string(results.GetTestPartResult(i).message()) + "\n";
  return s;
}

TEST(FacePrograms, HarnessCatchesFacesThatBreakTheirSignature) {
  const std::string purl = failures_of(run_broken_purl);
  EXPECT_NE(purl.find("loops left on b40, which is no out edge's needle"), std::string::npos) << purl;
  EXPECT_NE(purl.find("out edge needle f40 is empty"), std::string::npos) << purl;
  const std::string knit = failures_of(run_wrong_needle_knit);
  EXPECT_NE(knit.find("loops left on f40, which is no out edge's needle"), std::string::npos) << knit;
}

}  // namespace
}  // namespace knitd::stitchmesh
