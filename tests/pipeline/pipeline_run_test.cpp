// The pipeline's two library calls as knitctl and the service's workers use
// them: design parameters (parsing, canonical text) and a design's choices
// reaching the stitch mesh and the proven program.
#include "core/pipeline_run.hpp"

#include <gtest/gtest.h>

#include <string>

#include "core/io/files.hpp"

namespace knitd::pipeline {
namespace {

TEST(DesignParams, DecreaseLeanIsParsedCheckedAndCanonical) {
  auto plain = parse_design_params(R"({"size_mm": 150})");
  ASSERT_TRUE(plain) << plain.error().to_string();
  EXPECT_EQ(plain->decrease, "plain");
  // The default leaves the canonical text as it was, so earlier designs are still reused.
  EXPECT_EQ(canonical_json(*plain).find("decrease"), std::string::npos);
  auto ssk = parse_design_params(R"({"size_mm": 150, "decrease": "ssk"})");
  ASSERT_TRUE(ssk) << ssk.error().to_string();
  EXPECT_EQ(ssk->decrease, "ssk");
  EXPECT_NE(canonical_json(*ssk), canonical_json(*plain));
  EXPECT_NE(canonical_json(*ssk).find(R"("decrease":"ssk")"), std::string::npos);
  auto again = parse_design_params(canonical_json(*ssk));
  ASSERT_TRUE(again);
  EXPECT_EQ(canonical_json(*again), canonical_json(*ssk));
  auto bad = parse_design_params(R"({"decrease": "lean-left"})");
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("decrease"), std::string::npos) << bad.error().message;
  EXPECT_NE(bad.error().message.find("\"k2tog\""), std::string::npos) << bad.error().message;
}

// The secure end is a design parameter: bind-off reaches compile, and an
// unknown end is refused naming the three.
TEST(DesignParams, BindOffEndIsParsedAndCompiled) {
  auto params = parse_design_params(R"({"size_mm": 60, "end": "bind-off"})");
  ASSERT_TRUE(params) << params.error().to_string();
  EXPECT_EQ(params->end, "bind-off");
  auto bad = parse_design_params(R"({"end": "cast-off"})");
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("\"bind-off\""), std::string::npos) << bad.error().message;
  auto bytes = io::read_file(std::string(KNITD_MESHES_DIR) + "/hemisphere.off");
  ASSERT_TRUE(bytes);
  const auto& lib = stitchmesh::builtin_library();
  auto profile = knitout::builtin_profile("swg091n2");
  ASSERT_TRUE(profile);
  auto d = design({reinterpret_cast<const std::byte*>(bytes->data()), bytes->size()}, mesh::MeshFormat::Off, "hemisphere.off",
                  *params, lib);
  ASSERT_TRUE(d) << d.error().to_string();
  auto prog = compile(*d->stitch_mesh, lib, *profile, *params);
  ASSERT_TRUE(prog) << prog.error().to_string();
  EXPECT_GT(prog->bound_off, 0);
  EXPECT_EQ(prog->text.find("inhook 10"), std::string::npos);  // no waste section
}

// Designs `mesh_name` (an OBJ of the shared meshes) with `params` and
// compiles it for the SWG: the stitch mesh has short rows, and the program
// (proven by compile) leaves no loop on the needles.
void expect_short_rows_and_a_program(const std::string& mesh_name, const DesignParams& params) {
  auto bytes = io::read_file(std::string(KNITD_MESHES_DIR) + "/" + mesh_name);
  ASSERT_TRUE(bytes);
  const auto& lib = stitchmesh::builtin_library();
  auto profile = knitout::builtin_profile("swg091n2");
  ASSERT_TRUE(profile);
  auto d = design({reinterpret_cast<const std::byte*>(bytes->data()), bytes->size()}, *mesh::format_from_name(mesh_name),
                  mesh_name, params, lib);
  ASSERT_TRUE(d) << d.error().to_string();
  EXPECT_GT(d->trace_stats.short_rows, 10);
  auto prog = compile(*d->stitch_mesh, lib, *profile, params);
  ASSERT_TRUE(prog) << prog.error().to_string();
  EXPECT_EQ(prog->stats.loops_left, 0u);
}

// rows: "incremental" selects thesis 6.1.1's walk that follows the time
// function: parsed (a bad value names the choices), kept in the canonical
// text only when not the default (earlier designs keep their text), and the
// duck designed so has short rows and compiles (compile's proof checks the
// program).
TEST(DesignParams, IncrementalRowsAreParsedAndCompiled) {
  auto params = parse_design_params(R"({"size_mm": 150, "rows": "incremental"})");
  ASSERT_TRUE(params) << params.error().to_string();
  EXPECT_EQ(params->rows, "incremental");
  EXPECT_NE(canonical_json(*params).find("\"rows\":\"incremental\""), std::string::npos);
  auto plain = parse_design_params(R"({"size_mm": 150})");
  ASSERT_TRUE(plain);
  EXPECT_EQ(canonical_json(*plain).find("rows"), std::string::npos);
  auto bad = parse_design_params(R"({"rows": "geodesic"})");
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("\"incremental\""), std::string::npos) << bad.error().message;
  expect_short_rows_and_a_program("bob-duck.obj", *params);
}

// The elbow with incremental rows has short rows whose turn tucks on a loop
// that stays on the needle under the tuck: the yarn between that loop and
// the one made beside it is watched through the tuck's loop from then on
// (the layout change after the short row used to stretch it unseen, and
// the proof refused the program).
TEST(DesignParams, IncrementalElbowCompilesThroughItsShortRowTurns) {
  auto params = parse_design_params(R"({"size_mm": 150, "rows": "incremental"})");
  ASSERT_TRUE(params);
  expect_short_rows_and_a_program("gen-elbow.obj", *params);
}

// The bunny with incremental rows: where a yarn ends, the loops of its last
// course are chained off. An ear's tip ends as a 6-loop tube with one loop on
// the back, and the chain's first step (the back loop onto the front's far
// end, 7 needles on) stretched the yarn from the loop made just before it,
// still on its needle, beyond slack; the proof refused the program. The
// chain is now cut there (each part gets its own tail).
TEST(DesignParams, IncrementalBunnyChainsOffItsEarTipsWithinSlack) {
  auto params = parse_design_params(R"({"size_mm": 150, "rows": "incremental"})");
  ASSERT_TRUE(params);
  expect_short_rows_and_a_program("bunny-closed.off", *params);
}

// A hemisphere designed with k2tog decreases: every decrease of the stitch mesh
// has the face asked for, and the program compiles (compile's proof checks
// each decrease's stack order).
TEST(DesignParams, DecreaseLeanReachesTheStitchMeshAndTheProgram) {
  auto bytes = io::read_file(std::string(KNITD_MESHES_DIR) + "/hemisphere.off");
  ASSERT_TRUE(bytes);
  const auto& lib = stitchmesh::builtin_library();
  auto profile = knitout::builtin_profile("swg091n2");
  ASSERT_TRUE(profile);
  for (const char* lean : {"k2tog"}) {
    SCOPED_TRACE(lean);
    auto params = parse_design_params(std::string(R"({"size_mm": 150, "decrease": ")") + lean + "\"}");
    ASSERT_TRUE(params);
    auto d = design({reinterpret_cast<const std::byte*>(bytes->data()), bytes->size()}, mesh::MeshFormat::Off,
                    "hemisphere.off", *params, lib);
    ASSERT_TRUE(d) << d.error().to_string();
    int decreases = 0, as_asked = 0;
    for (const auto& f : d->stitch_mesh->faces) {
      const auto* c = lib.find_code(f.code);
      if (!c || c->family != "decrease") continue;
      ++decreases;
      const std::string want = std::string(lean) == "plain" ? "decrease-" : std::string(lean) + "-";
      as_asked += f.code.rfind(want, 0) == 0;
    }
    EXPECT_GE(decreases, 20);
    EXPECT_EQ(as_asked, decreases);
    auto prog = compile(*d->stitch_mesh, lib, *profile, *params);
    ASSERT_TRUE(prog) << prog.error().to_string();
  }
}

}  // namespace
}  // namespace knitd::pipeline
