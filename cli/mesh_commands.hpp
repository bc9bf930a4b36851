// knitctl's local mesh commands: remesh (mesh to knit graph).
#pragma once

#include <functional>
#include <optional>
#include <string>

#include "core/asm/face_library.hpp"
#include "core/asm/stitch_mesh.hpp"
#include "core/common/expected.hpp"

namespace knitd::cli {

// The built-in face library plus every *.json in `dir` (sorted, later files
// win), checked; `dir` empty: the built-in faces only.
Expected<stitchmesh::FaceLibrary> face_library(const std::string& dir);

struct RemeshCommandOptions {
  std::string mesh;
  std::string output;  // knit graph JSON; empty = do not write
  std::string traced;  // traced yarn as autoknit .st; empty = do not write
  std::string asm_out; // augmented stitch mesh JSON; empty = do not write
  std::string yarn;    // yarn polylines as OBJ; empty = do not write
  std::string faces;   // extra face library directory; empty = built-in only
  // knitctl run: also compile, and write these (empty = do not).
  std::string program;      // knitout program
  std::string report_file;  // report.json
  std::string machine = "swg091n2";
  std::string end = "waste";
  std::string decrease = "plain";  // plain|k2tog|ssk
  std::string rows = "distance";   // distance|incremental
  std::string steps = "auto";      // auto|autoknit: how the traced yarn steps up a row (trace::StepUp)
  std::optional<double> size_mm, scale;
  double stitch_width = 3.66, stitch_height = 1.73;
  std::string constraints;  // .json or .cons
  std::string axis = "y";
  std::string closed = "fiedler";  // or "axis"
  bool json = false;
  // Called with the stitch mesh once its files are written, before compile
  // (knitctl run starts rendering the previews there).
  std::function<void(const stitchmesh::StitchMesh&, const stitchmesh::FaceLibrary&)> before_compile;
};

int run_remesh(const RemeshCommandOptions& opt);

// knitctl run MESH -o OUTDIR: the whole pipeline, locally; writes
// OUTDIR/{program.k, asm.json, knitgraph.json, traced.st, yarn.obj, report.json}.
int run_pipeline(RemeshCommandOptions opt, const std::string& outdir);

// knitctl asm: an augmented stitch mesh from a traced-yarn file (.st, e.g.
// autoknit's) or an ASM JSON file, checked (structure and DAG), optionally
// written out with its yarn geometry.
struct AsmCommandOptions {
  std::string input;   // .st or .json
  std::string output;  // ASM JSON
  std::string yarn;    // OBJ polylines
  std::string faces;
  bool json = false;
};
int run_asm(const AsmCommandOptions& opt);

// knitctl compile: schedule a stitch mesh (.json) or traced yarn (.st) for a
// machine and write the proven knitout program.
struct CompileCommandOptions {
  std::string input;
  std::string output;   // program.k
  std::string machine = "swg091n2";
  std::string faces;
  std::string end = "waste";  // or "drop", "bind-off"
  double stitch_width = 3.66;  // for the x-stitch-number
  bool json = false;
};
int run_compile(const CompileCommandOptions& opt);

// knitctl faces: list and check the face library.
int run_faces(const std::string& faces_dir, bool json);

}  // namespace knitd::cli
