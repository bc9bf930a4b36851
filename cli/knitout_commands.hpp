// knitctl's local knitout commands: validate and stats.
#pragma once

#include <string>

#include "core/common/expected.hpp"
#include "core/knitout/machine_profile.hpp"
#include "core/knitout/program.hpp"

namespace knitd::cli {

// Exit codes shared by the local commands.
enum ExitCode : int {
  kExitOk = 0,          // valid / success
  kExitInvalid = 1,     // the input was read but is not valid
  kExitUnreadable = 2,  // the input (or a named profile) could not be read; bad usage
};

struct KnitoutCommandOptions {
  std::string file;
  std::string machine;  // name or path; empty = choose from the ;;Machine: header, else "ideal"
  double slack = -1;    // overrides the profile's slack factor when >= 0
  bool json = false;
  bool all_diagnostics = false;  // print every warning, not the first few of each kind
};

// The profile named by `spec` (name or JSON file), else the built-in one whose
// machine matches the program's ;;Machine: header, else "ideal".
Expected<knitout::MachineProfile> choose_profile(const std::string& spec, const knitout::Program* program);

int run_validate(const KnitoutCommandOptions& opt);
int run_stats(const KnitoutCommandOptions& opt);

}  // namespace knitd::cli
