// File access for the command-line tools and the service. The pipeline stages
// themselves never do I/O; these helpers sit at the edge.
#pragma once

#include <string>
#include <string_view>

#include "core/common/expected.hpp"
#include "core/knitout/machine_profile.hpp"

namespace knitd::io {

// The whole file as bytes. Errors name the path and the OS reason.
Expected<std::string> read_file(const std::string& path);

// Writes atomically: a temporary file in the same folder, then rename.
Expected<bool> write_file(const std::string& path, std::string_view bytes);

// A machine profile by name or path. A spec containing '/' or ending in
// ".json" is a file path; anything else is looked up among the built-in
// profiles, then as NAME.json in $KNITD_MACHINES_DIR.
Expected<knitout::MachineProfile> load_machine_profile(const std::string& name_or_path);

}  // namespace knitd::io
