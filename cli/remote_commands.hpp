// knitctl's commands against a knitd server (gRPC): submit, status, watch,
// list, cancel, get, quote, shop register|poll|claim|renew|report|release.
// Built only with KNITD_BUILD_SERVICE. Every command takes --server and
// --key (else KNITD_SERVER, KNITD_KEY; default server 127.0.0.1:7443) and
// --json. Exit codes:
//   0 ok; 1 the job ended failed or cancelled (submit --wait, watch);
//   2 bad usage or an unreadable local file; 3 server unreachable or draining
//   (UNAVAILABLE, DEADLINE_EXCEEDED); 4 refused key (UNAUTHENTICATED,
//   PERMISSION_DENIED); 5 NOT_FOUND; 6 request rejected (INVALID_ARGUMENT,
//   FAILED_PRECONDITION, ABORTED, RESOURCE_EXHAUSTED); 7 server error.
#pragma once

#include <CLI/CLI.hpp>
#include <memory>
#include <optional>

namespace knitd::cli {

struct RemoteCommands;

// Adds the subcommands to app; keep the returned object alive until run.
std::shared_ptr<RemoteCommands> add_remote_commands(CLI::App& app);

// Runs the chosen remote subcommand; nullopt if none of them was chosen.
std::optional<int> run_remote_command(RemoteCommands& rc);

}  // namespace knitd::cli
