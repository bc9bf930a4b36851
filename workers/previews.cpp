#include "workers/previews.hpp"

#include "core/asm/yarn_geometry.hpp"
#include "core/knitout/parser.hpp"
#include "preview/preview.hpp"

namespace knitd::workers {

PreviewOutputs design_previews(const stitchmesh::StitchMesh& mesh, const stitchmesh::FaceLibrary& lib) {
  PreviewOutputs out;
  if (auto p = preview::render_pattern(mesh, lib)) {
    out.files.emplace_back("pattern.svg", std::move(p->svg));
    out.files.emplace_back("pattern.png", std::move(p->png));
  } else {
    out.skipped.push_back("pattern: " + p.error().to_string());
  }
  auto lines = stitchmesh::yarn_polylines(mesh, lib);
  if (!lines) {
    out.skipped.push_back("yarn.glb: " + lines.error().to_string());
    return out;
  }
  if (auto glb = preview::yarn_glb(*lines)) out.files.emplace_back("yarn.glb", std::move(*glb));
  else out.skipped.push_back("yarn.glb: " + glb.error().to_string());
  return out;
}

PreviewOutputs compile_previews(const std::string& program_text, const knitout::MachineProfile& profile) {
  PreviewOutputs out;
  auto program = knitout::parse_program(program_text, "program.k");
  if (!program) {
    out.skipped.push_back("timeline.svg: " + program.error().to_string());
    return out;
  }
  if (auto tl = preview::render_timeline(*program, profile)) out.files.emplace_back("timeline.svg", std::move(tl->svg));
  else out.skipped.push_back("timeline.svg: " + tl.error().to_string());
  return out;
}

}  // namespace knitd::workers
