// knitctl's local knitout commands: validate and stats.
#pragma once

#include <string>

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

int run_validate(const KnitoutCommandOptions& opt);
int run_stats(const KnitoutCommandOptions& opt);

}  // namespace knitd::cli
