// Edit scripts: a JSON list of edits (core/asm/edit.hpp, textures) applied in
// order to a stored stitch mesh. The format "knitd-edits" is documented in
// core/asm/README.md. Errors name the edit (0-based index and op) and the
// faces.
#pragma once

#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "core/asm/face_library.hpp"
#include "core/asm/stitch_mesh.hpp"
#include "core/asm/texture.hpp"
#include "core/common/expected.hpp"

namespace knitd::stitchmesh {

struct ScriptContext {
  // Loads the image a "texture" edit names (the script's path as written);
  // empty: texture edits are an error. core/ does no I/O; the caller reads.
  std::function<Expected<Image>(const std::string& path)> load_image;
};

// One line per edit applied, e.g. "edit 0 set-type: 12 faces to purl-r".
using ScriptLog = std::vector<std::string>;

Expected<StitchMesh> apply_script(const StitchMesh& mesh, const FaceLibrary& lib, std::string_view script_json,
                                  const ScriptContext& context = {}, ScriptLog* log = nullptr);

}  // namespace knitd::stitchmesh
