#include "workers/remote_source.hpp"

#include <chrono>

#include <grpcpp/grpcpp.h>

#include "proto/channel_credentials.hpp"

#include "knitd/v1/knitd.grpc.pb.h"

namespace knitd::workers {

namespace {

namespace pb = knitd::v1;

Error from_status(const grpc::Status& s, const std::string& call) {
  ErrorCode c = ErrorCode::Io;
  switch (s.error_code()) {
    case grpc::StatusCode::NOT_FOUND: c = ErrorCode::NotFound; break;
    case grpc::StatusCode::ABORTED:
    case grpc::StatusCode::FAILED_PRECONDITION: c = ErrorCode::Conflict; break;
    case grpc::StatusCode::PERMISSION_DENIED:
    case grpc::StatusCode::UNAUTHENTICATED: c = ErrorCode::PermissionDenied; break;
    case grpc::StatusCode::INVALID_ARGUMENT: c = ErrorCode::InvalidArgument; break;
    case grpc::StatusCode::CANCELLED: c = ErrorCode::Cancelled; break;
    default: break;
  }
  return make_error(c, call + ": " + s.error_message() + " (gRPC code " + std::to_string(s.error_code()) + ")");
}

pb::TaskLease to_pb(const storage::TaskLease& l) {
  pb::TaskLease p;
  p.set_task_id(l.task_id);
  p.set_worker(l.worker);
  p.set_attempt(l.attempt);
  return p;
}

class RemoteTaskSource : public TaskSource {
 public:
  RemoteTaskSource(const std::string& server, std::string key, const std::string& tls_ca)
      : key_(std::move(key)) {
    grpc::ChannelArguments args;
    args.SetMaxReceiveMessageSize(64 << 20);
    channel_ = grpc::CreateCustomChannel(server, proto::channel_credentials(tls_ca), args);
    stub_ = pb::WorkerService::NewStub(channel_);
  }

  Expected<std::optional<LeasedTask>> lease(const std::string& worker, Millis lease_ms, Millis wait_ms,
                                            std::span<const storage::TaskKind> kinds) override {
    grpc::ClientContext ctx;
    prepare(ctx, wait_ms + 10'000);
    pb::LeaseTaskRequest req;
    req.set_worker(worker);
    for (auto k : kinds)
      req.add_kinds(k == storage::TaskKind::Compile   ? pb::COMPILE
                    : k == storage::TaskKind::Preview ? pb::PREVIEW
                                                      : pb::DESIGN);
    req.set_lease_ms(lease_ms);
    req.set_wait_ms(wait_ms);
    pb::LeaseTaskResponse resp;
    auto s = stub_->LeaseTask(&ctx, req, &resp);
    if (!s.ok()) return from_status(s, "LeaseTask");
    if (!resp.has_task()) return std::optional<LeasedTask>{};
    LeasedTask t;
    t.lease = {resp.lease().task_id(), resp.lease().worker(), resp.lease().attempt()};
    t.task.id = t.lease.task_id;
    t.task.job_id = resp.job_id();
    t.task.kind = resp.kind() == pb::COMPILE ? storage::TaskKind::Compile
                  : resp.kind() == pb::PREVIEW ? storage::TaskKind::Preview
                                               : storage::TaskKind::Design;
    t.task.machine = resp.machine();
    t.task.attempts = t.lease.attempt;
    t.task.worker = worker;
    t.task.lease_deadline = resp.lease_deadline_ms();
    t.job.id = resp.job_id();
    t.job.mesh_sha256 = resp.mesh_sha256();
    t.job.mesh_format = resp.mesh_format();
    t.job.params = resp.params_json();
    t.job.machine = resp.job_machine();
    t.asm_sha256 = resp.asm_sha256();
    t.task.max_attempts = resp.max_attempts();
    for (const auto& a : resp.reusable()) t.reusable.push_back({a.name(), a.sha256(), a.machine()});
    t.machine_profile_json = resp.machine_profile_json();
    return std::optional<LeasedTask>(std::move(t));
  }

  Expected<HeartbeatResult> heartbeat(const storage::TaskLease& lease, Millis lease_ms, double fraction,
                                      const std::string& stage, const std::string& message) override {
    grpc::ClientContext ctx;
    prepare(ctx, 10'000);
    pb::HeartbeatRequest req;
    *req.mutable_lease() = to_pb(lease);
    req.set_lease_ms(lease_ms);
    req.set_fraction(fraction);
    req.set_stage(stage);
    req.set_message(message);
    pb::HeartbeatResponse resp;
    auto s = stub_->Heartbeat(&ctx, req, &resp);
    if (!s.ok()) return from_status(s, "Heartbeat");
    return HeartbeatResult{resp.cancelled()};
  }

  Expected<bool> complete(const storage::TaskLease& lease, const storage::TaskCompletion& done) override {
    grpc::ClientContext ctx;
    prepare(ctx, 30'000);
    pb::CompleteTaskRequest req;
    *req.mutable_lease() = to_pb(lease);
    for (const auto& a : done.artifacts) {
      auto* r = req.add_artifacts();
      r->set_name(a.name);
      r->set_sha256(a.sha256);
      r->set_machine(a.machine);
    }
    for (const auto& f : done.follow_ups)
      if (f.kind == storage::TaskKind::Compile) req.add_compile_machines(f.machine);
    pb::CompleteTaskResponse resp;
    auto s = stub_->CompleteTask(&ctx, req, &resp);
    if (!s.ok()) return from_status(s, "CompleteTask");
    return true;
  }

  Expected<bool> fail(const storage::TaskLease& lease, const std::string& reason, bool retryable) override {
    grpc::ClientContext ctx;
    prepare(ctx, 30'000);
    pb::FailTaskRequest req;
    *req.mutable_lease() = to_pb(lease);
    req.set_reason(reason);
    req.set_retryable(retryable);
    pb::FailTaskResponse resp;
    auto s = stub_->FailTask(&ctx, req, &resp);
    if (!s.ok()) return from_status(s, "FailTask");
    return true;
  }

  Expected<std::string> get_blob(const std::string& sha256) override {
    grpc::ClientContext ctx;
    prepare(ctx, 600'000);
    pb::GetBlobRequest req;
    req.set_sha256(sha256);
    auto reader = stub_->GetBlob(&ctx, req);
    std::string out;
    pb::BlobChunk chunk;
    while (reader->Read(&chunk)) out += chunk.data();
    auto s = reader->Finish();
    if (!s.ok()) return from_status(s, "GetBlob");
    return out;
  }

  Expected<std::string> put_blob(const std::string& bytes) override {
    grpc::ClientContext ctx;
    prepare(ctx, 600'000);
    pb::PutBlobResponse resp;
    auto writer = stub_->PutBlob(&ctx, &resp);
    constexpr std::size_t kChunk = 1 << 20;
    for (std::size_t off = 0; off < bytes.size() || off == 0; off += kChunk) {
      pb::BlobChunk c;
      c.set_data(bytes.substr(off, kChunk));
      if (!writer->Write(c)) break;
      if (bytes.empty()) break;
    }
    writer->WritesDone();
    auto s = writer->Finish();
    if (!s.ok()) return from_status(s, "PutBlob");
    return resp.sha256();
  }

 private:
  void prepare(grpc::ClientContext& ctx, Millis timeout_ms) {
    ctx.AddMetadata("authorization", "Bearer " + key_);
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(timeout_ms));
  }
  std::string key_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<pb::WorkerService::Stub> stub_;
};

}  // namespace

std::unique_ptr<TaskSource> remote_task_source(const std::string& server, const std::string& key, const std::string& tls_ca) {
  return std::make_unique<RemoteTaskSource>(server, key, tls_ca);
}

}  // namespace knitd::workers
