// The gRPC front: JobService, ShopService, WorkerService, health checking and
// server reflection, over App. The one translation unit that includes gRPC
// on the server side.
#pragma once

#include <memory>
#include <string>

#include "core/common/expected.hpp"
#include "server/app.hpp"

namespace knitd::server {

class GrpcFront {
 public:
  virtual ~GrpcFront() = default;
  virtual int port() const = 0;
  // Health NOT_SERVING, then stops: in-flight calls get until deadline_ms.
  virtual void shutdown(std::int64_t deadline_ms) = 0;
  virtual void wait() = 0;
};

// Binds addr ("host:port"; port 0 picks one) and starts serving.
Expected<std::unique_ptr<GrpcFront>> start_grpc(App& app, const std::string& addr);

}  // namespace knitd::server
