// knitctl preview: the pictures of a job, written to a folder.
#pragma once

#include <string>

#include "core/asm/face_library.hpp"
#include "core/asm/stitch_mesh.hpp"
#include "core/common/expected.hpp"

namespace knitd::cli {

// The pictures that need only the stitch mesh: pattern.svg/.png and yarn.glb.
struct MeshPreviews {
  std::string pattern_svg, pattern_png, yarn_glb;
  std::size_t faces = 0;
  double pattern_seconds = 0, yarn_seconds = 0;
};

// Renders them (no I/O; safe to run beside other work on other data).
Expected<MeshPreviews> render_mesh_previews(const stitchmesh::StitchMesh& sm, const stitchmesh::FaceLibrary& lib,
                                            bool tubes);

struct PreviewCommandOptions {
  std::string asm_in;   // stitch mesh JSON (required)
  std::string program;  // knitout program; empty = no timeline
  std::string machine;  // profile name or JSON; empty = from ;;Machine:, else "ideal"
  std::string out_dir;  // DIR: pattern.svg, pattern.png, timeline.svg, yarn.glb
  std::string faces;    // extra face library directory
  bool tubes = false;   // yarn.glb as tubes instead of lines
  bool json = false;
  // Rendered already (knitctl run renders them while compile runs): asm_in
  // is then not read.
  const MeshPreviews* ready = nullptr;
};

// Writes DIR/pattern.svg, DIR/pattern.png, DIR/yarn.glb and, with a program,
// DIR/timeline.svg. Exit 0 written, 1 invalid input, 2 unreadable/unwritable.
int run_preview(const PreviewCommandOptions& opt);

}  // namespace knitd::cli
