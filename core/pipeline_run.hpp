// The pipeline driven end to end, as two library calls: design (mesh bytes
// to knit graph, traced yarn and augmented stitch mesh) and compile (stitch
// mesh to a proven knitout program for one machine). knitctl's local
// commands and the service's workers both call these, so a job designed by
// the service gives the same bytes as `knitctl run` on the same inputs.
//
// No I/O: inputs are bytes and values, outputs are texts. The texts put in
// artifacts (everything but the stage times) depend on the inputs only, so
// the same mesh bytes and parameters give byte-identical artifacts.
#pragma once

#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "core/asm/face_library.hpp"
#include "core/asm/stitch_mesh.hpp"
#include "core/common/expected.hpp"
#include "core/common/progress.hpp"
#include "core/field/time_field.hpp"
#include "core/knitgraph/knitgraph.hpp"
#include "core/knitout/machine_profile.hpp"
#include "core/mesh/mesh.hpp"
#include "core/remesh/remesh.hpp"
#include "core/schedule/compile.hpp"
#include "core/trace/trace.hpp"

namespace knitd::pipeline {

// The design choices of an order. JSON form (every field optional):
//   {"size_mm": 150, "scale": null, "stitch_width": 3.66, "stitch_height": 1.73,
//    "axis": "y", "closed": "fiedler", "constraints": {...time constraints JSON...},
//    "end": "waste", "decrease": "plain"}
// size_mm and scale exclude each other; neither keeps the mesh's units as mm.
struct DesignParams {
  std::optional<double> size_mm;
  std::optional<double> scale;  // mm per mesh unit
  double stitch_width = 3.66;   // l_r, mm
  double stitch_height = 1.73;  // l_c, mm
  std::string axis = "y";       // x|y|z
  std::string closed = "fiedler";  // fiedler|axis
  std::string constraints_json;  // "" = none; else time constraints (core/field/time_field.hpp)
  std::string end = "waste";     // waste|drop|bind-off: how the compiled program secures its last loops
  // plain|k2tog|ssk: the decreases of the stitch mesh (plain: the scheduler
  // stacks the two loops as it likes; k2tog leans right, ssk left).
  std::string decrease = "plain";
  // distance|incremental: rows as level sets of the geodesic distance from
  // the start (remesh_by_distance), or thesis 6.1.1's walk that follows the
  // time function with short rows (remesh_incremental).
  std::string rows = "distance";
};

// Parses and checks the JSON form (InvalidArgument naming the field).
Expected<DesignParams> parse_design_params(std::string_view json);
// The canonical JSON text: every field, fixed order, so equal parameters
// give equal text (and equal hashes, for result reuse).
std::string canonical_json(const DesignParams& p);

enum class Until : std::uint8_t { Graph, Traced, Asm };

struct DesignOptions {
  Until until = Until::Asm;
  std::size_t max_faces = 2'000'000;         // mesh faces after triangulation, and after refining
  std::string constraints_source = "constraints";  // name in error messages
  // Pre-parsed constraints (e.g. autoknit .cons read by knitctl); overrides params.constraints_json.
  std::optional<field::TimeConstraints> constraints;
  trace::TraceOptions trace;  // how the yarn steps up a row (autoknit's way, for comparing schedulers)
};

struct StageTime {
  std::string stage;
  double seconds = 0;
};

struct DesignResult {
  mesh::Mesh mesh;
  std::string time_method;
  bool time_reversed = false;    // knitting starts at the time function's highest end (remesh_from_better_end)
  bool other_end_tried = false;  // the first end's knit graph fell short of the quality goal
  knitgraph::KnitGraph graph;
  std::vector<knitgraph::Violation> violations;
  std::optional<trace::TracedYarn> traced;   // until >= Traced
  trace::TraceStats trace_stats;
  remesh::RemeshStats remesh_stats;
  std::optional<stitchmesh::StitchMesh> stitch_mesh;  // until == Asm
  std::vector<StageTime> times;
};

// mesh bytes -> knit graph [-> traced yarn [-> stitch mesh]]. Progress goes
// 0..1 over the whole call; a false return cancels (ErrorCode::Cancelled).
Expected<DesignResult> design(std::span<const std::byte> mesh_bytes, mesh::MeshFormat format,
                              std::string_view source_name, const DesignParams& params,
                              const stitchmesh::FaceLibrary& lib, const DesignOptions& options = {},
                              const Progress& progress = {});

// The artifacts of a finished design, as texts: knitgraph.json, traced.st,
// asm.json, yarn.obj and design.json (sizes, quality, property checks; no
// times). Precondition: the design ran until Asm.
struct DesignArtifacts {
  std::string knitgraph_json, traced_st, asm_json, yarn_obj, design_json;
};
Expected<DesignArtifacts> design_artifacts(const DesignResult& d, const stitchmesh::FaceLibrary& lib);

// Stitch mesh -> proven knitout for one machine. Checks the stitch mesh
// (structure and DAG) first.
Expected<schedule::CompileResult> compile(const stitchmesh::StitchMesh& sm, const stitchmesh::FaceLibrary& lib,
                                          const knitout::MachineProfile& profile, const DesignParams& params,
                                          const Progress& progress = {});

// report.json's "program" object for a compile result, as JSON text
// (lines, passes, transfers, racks, machine_seconds, yarn_mm, needles, ...).
std::string program_report_json(const schedule::CompileResult& r, std::string_view machine);

}  // namespace knitd::pipeline
