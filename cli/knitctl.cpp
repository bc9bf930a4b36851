// knitctl: the knitd command-line client.
#include <CLI/CLI.hpp>
#include <iostream>

#include "cli/edit_commands.hpp"
#include "cli/knitout_commands.hpp"
#include "cli/mesh_commands.hpp"
#include "cli/preview_commands.hpp"
#include "core/knitout/machine_profile.hpp"
#ifdef KNITD_WITH_SERVICE
#include "cli/remote_commands.hpp"
#endif

int main(int argc, char** argv) {
  using namespace knitd::cli;
  CLI::App app{"knitctl: the knitd command-line client"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("knitctl 0.1.0"));

  KnitoutCommandOptions vopt;
  auto* validate = app.add_subcommand(
      "validate",
      "Check a knitout program for a machine. Exit 0 valid, 1 invalid, 2 unreadable.");
  validate->add_option("file", vopt.file, "knitout file (.k)")->required();
  validate->add_option("--machine", vopt.machine,
                       "machine profile name or JSON file (default: from ;;Machine:, else 'ideal')");
  validate->add_flag("--json", vopt.json, "print a JSON report");
  validate->add_option("--slack", vopt.slack,
                       "slack factor k of thesis Property 4.1 (overrides the profile; 0 = off)")
      ->check(CLI::NonNegativeNumber);
  validate->add_flag("--all", vopt.all_diagnostics, "print every warning (default: first 10 of each kind)");

  KnitoutCommandOptions sopt;
  auto* stats = app.add_subcommand(
      "stats", "Simulate a knitout program and print its statistics (passes, transfers, time, yarn).");
  stats->add_option("file", sopt.file, "knitout file (.k)")->required();
  stats->add_option("--machine", sopt.machine, "machine profile name or JSON file");
  stats->add_flag("--json", sopt.json, "print JSON");
  stats->add_option("--slack", sopt.slack, "slack factor override (0 = off)")->check(CLI::NonNegativeNumber);

  auto* machines = app.add_subcommand("machines", "List the built-in machine profiles.");

  RemeshCommandOptions ropt;
  auto* remesh = app.add_subcommand(
      "remesh", "Turn a mesh into a knit graph (rows by geodesic distance from the start; see README).");
  remesh->add_option("mesh", ropt.mesh, "mesh file (.obj, .off, .ply, .stl)")->required();
  remesh->add_option("-o,--output", ropt.output, "write the knit graph JSON here");
  remesh->add_option("--traced", ropt.traced, "trace the graph and write the yarns here (autoknit .st format)");
  auto* size = remesh->add_option("--size", ropt.size_mm, "longest bounding-box side in millimetres");
  remesh->add_option("--scale", ropt.scale, "millimetres per mesh unit")->excludes(size);
  remesh->add_option("--stitch-width", ropt.stitch_width, "stitch width l_r in mm (default 3.66)")
      ->check(CLI::PositiveNumber);
  remesh->add_option("--stitch-height", ropt.stitch_height, "stitch height l_c in mm (default 1.73)")
      ->check(CLI::PositiveNumber);
  remesh->add_option("--constraints", ropt.constraints, "time constraints (.json, or autoknit .cons)");
  remesh->add_option("--axis", ropt.axis, "up axis for the automatic time function")
      ->check(CLI::IsMember({"x", "y", "z"}));
  remesh->add_option("--closed", ropt.closed, "time function for a closed mesh without constraints")
      ->check(CLI::IsMember({"fiedler", "axis"}));
  remesh->add_option("--asm", ropt.asm_out, "also build the augmented stitch mesh and write it here (JSON)");
  remesh->add_option("--decrease", ropt.decrease, "decreases of the stitch mesh: plain, k2tog (leaning right) or ssk (leaning left)")
      ->check(CLI::IsMember({"plain", "k2tog", "ssk"}));
  remesh->add_option("--rows", ropt.rows, "rows: level sets of the distance from the start (distance), or following the time function with short rows (incremental, thesis 6.1.1)")
      ->check(CLI::IsMember({"distance", "incremental"}));
  remesh->add_option("--steps", ropt.steps, "how the traced yarn steps up to the next row: auto (one node on from the node above, but straight above next to short rows and waiting branches), or autoknit (always one node on, as autoknit traces: autoknit's scheduler reads the .st; ours may refuse it)")
      ->check(CLI::IsMember({"auto", "autoknit"}));
  remesh->add_option("--yarn", ropt.yarn, "also write the yarn geometry here (OBJ polylines)");
  remesh->add_option("--faces", ropt.faces, "directory of extra face-library JSON files");
  remesh->add_flag("--json", ropt.json, "print a JSON report");

  AsmCommandOptions aopt;
  auto* asm_cmd = app.add_subcommand(
      "asm", "Build (from a traced .st file) or read (JSON) an augmented stitch mesh and check it.");
  asm_cmd->add_option("input", aopt.input, "traced yarn (.st, e.g. from autoknit) or stitch mesh (.json, .smobj)")->required();
  asm_cmd->add_option("-o,--output", aopt.output, "write the stitch mesh JSON here");
  asm_cmd->add_option("--yarn", aopt.yarn, "write the yarn geometry here (OBJ polylines)");
  asm_cmd->add_option("--faces", aopt.faces, "directory of extra face-library JSON files");
  asm_cmd->add_flag("--json", aopt.json, "print a JSON report");

  RemeshCommandOptions runopt;
  std::string run_outdir;
  auto* run = app.add_subcommand("run", "The whole pipeline, locally: mesh to a proven knitout program and its report.");
  run->add_option("mesh", runopt.mesh, "mesh file (.obj, .off, .ply, .stl)")->required();
  run->add_option("-o,--output", run_outdir, "folder for program.k, asm.json, knitgraph.json, traced.st, yarn.obj, report.json")
      ->required();
  auto* run_size = run->add_option("--size", runopt.size_mm, "longest bounding-box side in millimetres");
  run->add_option("--scale", runopt.scale, "millimetres per mesh unit")->excludes(run_size);
  run->add_option("--stitch-width", runopt.stitch_width, "stitch width l_r in mm (default 3.66)")->check(CLI::PositiveNumber);
  run->add_option("--stitch-height", runopt.stitch_height, "stitch height l_c in mm (default 1.73)")->check(CLI::PositiveNumber);
  run->add_option("--constraints", runopt.constraints, "time constraints (.json, or autoknit .cons)");
  run->add_option("--axis", runopt.axis, "up axis for the automatic time function")->check(CLI::IsMember({"x", "y", "z"}));
  run->add_option("--closed", runopt.closed, "time function for a closed mesh without constraints")
      ->check(CLI::IsMember({"fiedler", "axis"}));
  run->add_option("--machine", runopt.machine, "machine profile name or JSON file (default swg091n2)");
  run->add_option("--faces", runopt.faces, "directory of extra face-library JSON files");
  run->add_option("--end", runopt.end, "secure the last loops: a waste section (waste), a chain bind-off with a tail (bind-off), or drop them")
      ->check(CLI::IsMember({"waste", "drop", "bind-off"}));
  run->add_option("--decrease", runopt.decrease, "decreases: plain (stacked as the scheduler likes), k2tog (leaning right) or ssk (leaning left)")
      ->check(CLI::IsMember({"plain", "k2tog", "ssk"}));
  run->add_option("--rows", runopt.rows, "rows: level sets of the distance from the start (distance), or following the time function with short rows (incremental, thesis 6.1.1)")
      ->check(CLI::IsMember({"distance", "incremental"}));
  run->add_option("--steps", runopt.steps, "how the traced yarn steps up to the next row: auto (one node on from the node above, but straight above next to short rows and waiting branches), or autoknit (always one node on, as autoknit traces: autoknit's scheduler reads the .st; ours may refuse it)")
      ->check(CLI::IsMember({"auto", "autoknit"}));
  run->add_flag("--json", runopt.json, "print the report as JSON");

  CompileCommandOptions copt;
  auto* compile_cmd = app.add_subcommand(
      "compile", "Schedule a stitch mesh (.json) or traced yarn (.st, e.g. autoknit's) for a machine; write the proven knitout.");
  compile_cmd->add_option("input", copt.input, "stitch mesh (.json, .smobj) or traced yarn (.st)")->required();
  compile_cmd->add_option("-o,--output", copt.output, "write the knitout program here");
  compile_cmd->add_option("--machine", copt.machine, "machine profile name or JSON file (default swg091n2)");
  compile_cmd->add_option("--faces", copt.faces, "directory of extra face-library JSON files");
  compile_cmd->add_option("--end", copt.end, "secure the last loops: a waste section (waste), a chain bind-off with a tail (bind-off), or drop them")
      ->check(CLI::IsMember({"waste", "drop", "bind-off"}));
  compile_cmd->add_option("--stitch-width", copt.stitch_width, "stitch width in mm, for the machine's stitch setting (default 3.66)")
      ->check(CLI::PositiveNumber);
  compile_cmd->add_flag("--json", copt.json, "print a JSON report");

  PreviewCommandOptions popt;
  auto* preview_cmd = app.add_subcommand(
      "preview", "Render a job's previews: pattern.svg/.png (stitch mesh views), timeline.svg (needle beds), yarn.glb.");
  preview_cmd->add_option("--asm", popt.asm_in, "stitch mesh (.json)")->required();
  preview_cmd->add_option("--program", popt.program, "knitout program (.k) for timeline.svg");
  preview_cmd->add_option("--machine", popt.machine,
                          "machine profile name or JSON file (default: from ;;Machine:, else 'ideal')");
  preview_cmd->add_option("-o,--output", popt.out_dir, "folder to write the previews into")->required();
  preview_cmd->add_option("--faces", popt.faces, "directory of extra face-library JSON files");
  preview_cmd->add_flag("--tubes", popt.tubes, "yarn.glb as tubes (triangles) instead of lines");
  preview_cmd->add_flag("--json", popt.json, "print a JSON report (file sizes, seconds per preview)");

  EditCommandOptions eopt;
  auto* edit_cmd = app.add_subcommand(
      "edit", "Apply an edit script (knitd-edits JSON) to a stitch mesh (.json or .smobj); write .json or .smobj.");
  edit_cmd->add_option("input", eopt.input, "stitch mesh (.json, or .smobj from the smobj editor)")->required();
  edit_cmd->add_option("script", eopt.script, "edit script (knitd-edits JSON; core/asm/README.md); none: just convert");
  edit_cmd->add_option("-o,--output", eopt.output, "write the edited stitch mesh here (.smobj: smobj format, else JSON)");
  edit_cmd->add_option("--sf", eopt.sf, "also write smobj's face library (.sf) for the faces of the output");
  edit_cmd->add_option("--faces", eopt.faces, "directory of extra face-library JSON files");
  edit_cmd->add_flag("--json", eopt.json, "print a JSON report");

  std::string faces_dir;
  bool faces_json = false;
  auto* faces = app.add_subcommand("faces", "List and check the face library.");
  faces->add_option("--faces", faces_dir, "directory of extra face-library JSON files");
  faces->add_flag("--json", faces_json, "print JSON");

#ifdef KNITD_WITH_SERVICE
  auto remote = add_remote_commands(app);
#endif
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    int rc = app.exit(e);
    return rc == 0 ? 0 : kExitUnreadable;
  }
#ifdef KNITD_WITH_SERVICE
  if (auto rc = run_remote_command(*remote)) return *rc;
#endif
  if (*validate) return run_validate(vopt);
  if (*stats) return run_stats(sopt);
  if (*remesh) return run_remesh(ropt);
  if (*asm_cmd) return run_asm(aopt);
  if (*compile_cmd) return run_compile(copt);
  if (*run) return run_pipeline(runopt, run_outdir);
  if (*preview_cmd) return run_preview(popt);
  if (*edit_cmd) return run_edit(eopt);
  if (*faces) return run_faces(faces_dir, faces_json);
  if (*machines) {
    for (const auto& name : knitd::knitout::builtin_profile_names()) {
      auto p = knitd::knitout::builtin_profile(name);
      std::cout << name;
      if (p) std::cout << "\t" << p->description;
      std::cout << "\n";
    }
    return 0;
  }
  return kExitUnreadable;
}
