// The preview artifacts of a job, rendered by the worker beside its other
// outputs (preview/preview.hpp does the drawing):
//   design task:  pattern.svg, pattern.png (the stitch pattern, three views)
//                 and yarn.glb (yarn-level geometry, one colour per yarn);
//   compile task: timeline.svg (the needle-bed timeline of program.k), stored
//                 under the task's machine like program.k.
// A preview that cannot be drawn does not fail the task: it is left out and
// named in `skipped` (the message says why), so the job still gets its program.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "core/asm/face_library.hpp"
#include "core/asm/stitch_mesh.hpp"
#include "core/knitout/machine_profile.hpp"

namespace knitd::workers {

struct PreviewOutputs {
  std::vector<std::pair<std::string, std::string>> files;  // artifact name, bytes
  std::vector<std::string> skipped;                         // "name: why"
};

PreviewOutputs design_previews(const stitchmesh::StitchMesh& mesh, const stitchmesh::FaceLibrary& lib);
PreviewOutputs compile_previews(const std::string& program_text, const knitout::MachineProfile& profile);

}  // namespace knitd::workers
