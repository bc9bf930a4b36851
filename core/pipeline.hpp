// The knitd pipeline on one page: every stage, the data passed between them,
// and where each is declared. Each stage is a function of its inputs with an
// Expected<> result; none does I/O (core/io/ reads and writes files at the
// edge). Long stages take a Progress callback that can cancel them.
//
//   bytes ──► Mesh ──► TimeField ──► KnitGraph ──► TracedYarn ──► Asm ══► Schedule ──► knitout::Program
//            load      Laplacian,    remesh        trace          faces    needles,     text + simulated
//            check     heat, Fiedler                                       transfers    check, stats
//            refine
//
//   design(mesh, DesignParams) -> Asm          machine independent (issues 3-4)
//   compile(Asm, MachineProfile) -> Program    per machine (issue 5)
#pragma once

#include "core/asm/edit.hpp"                 // edits with the legality check
#include "core/asm/edit_script.hpp"          // apply_script (JSON edit scripts)
#include "core/asm/face_library.hpp"         // FaceLibrary, CodeFace, GeometryFace
#include "core/asm/face_program.hpp"         // expand(CodeFace, FacePlacement)
#include "core/asm/smobj.hpp"                // write_smobj, read_smobj
#include "core/asm/stitch_mesh.hpp"          // StitchMesh, from_traced, topological_order
#include "core/asm/texture.hpp"              // apply_texture, decode_pgm
#include "core/asm/yarn_geometry.hpp"        // yarn_polylines
#include "core/common/expected.hpp"           // Expected<T>, Error, Where
#include "core/common/progress.hpp"           // Progress
#include "core/field/field.hpp"               // FieldSolver
#include "core/field/time_field.hpp"          // TimeConstraints, TimeField
#include "core/knitgraph/knitgraph.hpp"       // KnitGraph, property checks
#include "core/knitout/machine_profile.hpp"   // MachineProfile
#include "core/knitout/parser.hpp"            // parse, write
#include "core/knitout/simulator.hpp"         // simulate, Simulation, Statistics
#include "core/mesh/mesh.hpp"                 // Mesh, MeshOptions
#include "core/remesh/remesh.hpp"             // StitchSize
#include "core/schedule/compile.hpp"          // compile, CompileOptions, CompileResult
#include "core/schedule/transfer_plan.hpp"    // plan_cycle_transfers, PlanLimits
#include "core/trace/trace.hpp"               // TracedYarn

namespace knitd {

// --- design: mesh to yarns -------------------------------------------------
//
//   Expected<mesh::Mesh>          mesh::load_mesh(bytes, MeshFormat, const MeshOptions&, source);
//   Expected<std::size_t>         mesh::refine(Mesh&, max_edge_mm);          // max_edge_length(w, h)
//   Expected<field::FieldSolver>  field::FieldSolver::create(const TriMesh&); // factors kept for reuse
//   Expected<field::TimeField>    field::time_field(const TriMesh&, mm_per_unit,
//                                                   const TimeConstraints&, FieldSolver&, const TimeOptions&);
//   Expected<knitgraph::KnitGraph> remesh::remesh_by_distance(const TriMesh&, time, FieldSolver&,
//                                                             const StitchSize&, const Progress&);
//     or remesh::remesh_incremental (same arguments): rows follow the time
//     function with short rows (DesignParams::rows = "incremental").
//   Expected<remesh::EndChoice>   remesh::remesh_from_better_end(const TriMesh&, time, FieldSolver&,
//                                                                  const StitchSize&, const Progress&);
//     rows by distance from a Fiedler vector (its sign is arbitrary): the
//     other end too when the first graph falls short of the quality goal.
//   std::vector<knitgraph::Violation> knitgraph::check_properties(const KnitGraph&);   // 6.1-6.8
//   Expected<trace::TracedYarn>   trace::trace(const KnitGraph&, TraceStats*, const TraceOptions&);
//   Expected<stitchmesh::StitchMesh> stitchmesh::from_traced(const TracedYarn&, const FaceLibrary&);
//   Expected<std::vector<FaceId>> stitchmesh::topological_order(const StitchMesh&);     // the DAG check
//   Expected<std::vector<YarnPolyline>> stitchmesh::yarn_polylines(const StitchMesh&, const FaceLibrary&);
//
// --- edits of the stitch mesh (thesis 5.2; each refused if it makes a dependency cycle) --
//
//   Expected<StitchMesh> stitchmesh::edits::set_type / reverse_row / insert_cable / remove_cable /
//                        glue_yarn / glue_loop / cut_yarn / cut_turn / join_turn / move_yarn_break /
//                        move_yarn_end / zip_yarn_end / insert_yarn / extract_yarn / extend_row /
//                        contract_row / move_decrease_up / move_increase_down / slide_pentagon /
//                        eliminate_pentagon / introduce_pentagon               (core/asm/edit.hpp)
//   Expected<StitchMesh> stitchmesh::apply_texture(const StitchMesh&, lib, const Image&, opts);
//   Expected<StitchMesh> stitchmesh::apply_script(const StitchMesh&, lib, script_json, ctx, log);
//   std::string / Expected<StitchMesh> stitchmesh::write_smobj / read_smobj      (smobj editor files)
//
// --- compile: stitch mesh to knitout for one machine --------------------------
//
//   Expected<schedule::CompileResult> schedule::compile(const StitchMesh&, const FaceLibrary&,
//                                                       const MachineProfile&, const CompileOptions&, Progress);
//   Expected<schedule::TransferPlan> schedule::plan_cycle_transfers(from, to, const PlanLimits&);
//   Expected<schedule::TransferPlan> schedule::plan_sheet_transfers(from, to, const PlanLimits&);
//
// --- compile end: knitout ----------------------------------------------------
//
//   knitout::ParseResult  knitout::parse(std::string_view text);
//   std::string           knitout::write(const knitout::Program&);
//   knitout::Simulation   knitout::simulate(const knitout::Program&, const knitout::MachineProfile&,
//                                           const knitout::SimulationOptions&);
//
// --- previews (preview/preview.hpp, library knitd_preview: Cairo, tinygltf) -----
//
//   Expected<preview::PatternViews>  preview::render_pattern(const StitchMesh&, const FaceLibrary&, opts);  // SVG + PNG
//   Expected<preview::TimelineViews> preview::render_timeline(const knitout::Program&, const MachineProfile&, opts);
//   Expected<std::string> preview::yarn_glb(const std::vector<YarnPolyline>&, opts);                       // .glb
//
// simulate() is the authority on whether a program is valid for a machine and
// what fabric it makes: its loop graph (Simulation::loops) is what the
// compiler's correctness proof compares with the traced yarn (issue 5).

}  // namespace knitd
