// A knitd server as a TaskSource, over WorkerService (gRPC): what the
// knitd-worker binary runs its pool on. Blobs travel through GetBlob/PutBlob.
#pragma once

#include <memory>
#include <string>

#include "workers/worker.hpp"

namespace knitd::workers {

// server: "host:port"; key: a worker (or admin) API key.
// `tls_ca`: PEM roots to trust for a TLS connection; empty = plaintext.
std::unique_ptr<TaskSource> remote_task_source(const std::string& server, const std::string& key,
                                               const std::string& tls_ca = {});

}  // namespace knitd::workers
