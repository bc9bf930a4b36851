#include "server/grpc_services.hpp"

#include <fstream>
#include <sstream>

#include <chrono>
#include <thread>

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <nlohmann/json.hpp>

#include "core/knitout/machine_profile.hpp"
#include "knitd/v1/knitd.grpc.pb.h"

namespace knitd::server {

namespace {

namespace pb = knitd::v1;
using grpc::ServerContext;
using grpc::Status;
using storage::Role;

grpc::StatusCode grpc_code(ApiCode c) {
  switch (c) {
    case ApiCode::Ok: return grpc::StatusCode::OK;
    case ApiCode::InvalidArgument: return grpc::StatusCode::INVALID_ARGUMENT;
    case ApiCode::Unauthenticated: return grpc::StatusCode::UNAUTHENTICATED;
    case ApiCode::PermissionDenied: return grpc::StatusCode::PERMISSION_DENIED;
    case ApiCode::NotFound: return grpc::StatusCode::NOT_FOUND;
    case ApiCode::FailedPrecondition: return grpc::StatusCode::FAILED_PRECONDITION;
    case ApiCode::Aborted: return grpc::StatusCode::ABORTED;
    case ApiCode::ResourceExhausted: return grpc::StatusCode::RESOURCE_EXHAUSTED;
    case ApiCode::Unavailable: return grpc::StatusCode::UNAVAILABLE;
    case ApiCode::Internal: return grpc::StatusCode::INTERNAL;
    case ApiCode::Cancelled: return grpc::StatusCode::CANCELLED;
  }
  return grpc::StatusCode::UNKNOWN;
}

pb::JobState to_pb(storage::JobState s) { return static_cast<pb::JobState>(static_cast<int>(s) + 1); }
std::optional<storage::JobState> from_pb(pb::JobState s) {
  if (s <= pb::JOB_STATE_UNSPECIFIED || s > pb::CANCELLED) return std::nullopt;
  return static_cast<storage::JobState>(static_cast<int>(s) - 1);
}

// Queues a compile of a designed (or ready) job for `profile` unless one is
// queued or running: the FAILED_PRECONDITION that says so, or nullopt when
// the job is in no state to compile (or is ready for that profile).
std::optional<ApiError> queue_compile(App& app, storage::JobId job_id, const std::string& profile, const std::string& then) {
  auto j = app.store().get_job(storage::Principal::service(), job_id);
  if (!j) return std::nullopt;
  if (j->state != storage::JobState::Designed && j->state != storage::JobState::Ready) return std::nullopt;
  if (j->state == storage::JobState::Ready && j->machine == profile) return std::nullopt;
  auto tasks = app.store().list_tasks(job_id);
  if (!tasks) return api_error(tasks.error());
  bool pending = false;
  for (const auto& t : *tasks)
    pending |= t.kind == storage::TaskKind::Compile && t.machine == profile &&
               (t.state == storage::TaskState::Queued || t.state == storage::TaskState::Leased);
  if (!pending) {
    auto t = app.store().enqueue_task(job_id, {storage::TaskKind::Compile, profile, 3});
    if (!t) return api_error(t.error());
    app.local().notify();
  }
  return ApiError{ApiCode::FailedPrecondition,
                  "job " + std::to_string(job_id) + " is " + storage::to_string(j->state) +
                      (j->machine.empty() ? "" : " for " + j->machine) + "; a compile for " + profile +
                      " is queued: " + then};
}

void fill(pb::Job* out, const storage::Job& j) {
  out->set_id(j.id);
  out->set_state(to_pb(j.state));
  out->set_mesh_sha256(j.mesh_sha256);
  out->set_mesh_format(j.mesh_format);
  out->set_params_json(j.params);
  out->set_machine(j.machine);
  out->set_idempotency_key(j.idempotency_key);
  out->set_customer_ref(j.customer_ref);
  out->set_error(j.error);
  out->set_created_at_ms(j.created_at);
  out->set_updated_at_ms(j.updated_at);
  out->set_progress(-1);
  out->set_claim_id(j.claim_id);
}

void fill(pb::Artifact* out, const storage::Artifact& a) {
  out->set_name(a.name);
  out->set_sha256(a.sha256);
  out->set_size(a.size);
  out->set_machine(a.machine);
}

void fill(pb::Claim* out, const storage::Claim& c) {
  out->set_id(c.id);
  out->set_job_id(c.job_id);
  out->set_machine_id(c.machine_id);
  out->set_state(storage::to_string(c.state));
  out->set_deadline_ms(c.deadline);
}

// Every handler runs through this: authentication, roles, the status it
// returns counted in the metrics.
class Call {
 public:
  Call(App& app, ServerContext* ctx, const char* method) : app_(app), method_(method) {
    auto md = ctx->client_metadata();
    auto it = md.find("authorization");
    std::string_view auth;
    if (it != md.end()) auth = std::string_view(it->second.data(), it->second.size());
    auto k = app.authenticate(auth);
    if (k) key_ = *k;
    else err_ = k.error();
  }
  // Non-OK when the caller is not authenticated or not allowed.
  bool allowed(std::initializer_list<Role> roles, std::string_view what) {
    if (err_) return false;
    if (auto e = App::require(*key_, roles, what)) err_ = *e;
    return !err_;
  }
  const storage::ApiKey& key() const { return *key_; }
  storage::Principal who() const { return key_->principal(); }
  Status fail(const ApiError& e) {
    err_ = e;
    return done();
  }
  Status fail(const Error& e, bool lease_context = false) { return fail(api_error(e, lease_context)); }
  Status done() {
    if (err_) {
      app_.metrics().count(method_, err_->code);
      return Status(grpc_code(err_->code), err_->message);
    }
    app_.metrics().count(method_, ApiCode::Ok);
    return Status::OK;
  }

 private:
  App& app_;
  const char* method_;
  std::optional<storage::ApiKey> key_;
  std::optional<ApiError> err_;
};

constexpr std::size_t kChunk = 64 << 10;

template <class Writer, class Msg, class SetFirst>
Status stream_blob(storage::Store& store, const std::string& sha, Writer* w, Call& call, SetFirst set_first) {
  auto rd = store.open_blob(sha);
  if (!rd) return call.fail(rd.error());
  std::string buf(kChunk, '\0');
  bool first = true;
  for (;;) {
    auto n = (*rd)->read({reinterpret_cast<std::byte*>(buf.data()), buf.size()});
    if (!n) return call.fail(ApiError{ApiCode::Internal, n.error().to_string()});
    if (*n == 0 && !first) break;
    Msg m;
    if (first) set_first(m);
    first = false;
    m.set_data(buf.data(), *n);
    if (!w->Write(m)) return call.fail(ApiError{ApiCode::Cancelled, "the client went away"});
    if (*n == 0) break;
  }
  return call.done();
}

// --- JobService ----------------------------------------------------------------

class JobServiceImpl final : public pb::JobService::Service {
 public:
  explicit JobServiceImpl(App& app) : app_(app) {}

  Status SubmitJob(ServerContext* ctx, grpc::ServerReader<pb::SubmitJobRequest>* reader,
                   pb::SubmitJobResponse* resp) override {
    Call call(app_, ctx, "SubmitJob");
    if (!call.allowed({Role::Storefront, Role::Admin}, "submit jobs")) return call.done();
    pb::SubmitJobRequest msg;
    if (!reader->Read(&msg)) return call.fail(ApiError{ApiCode::InvalidArgument, "empty stream: no header message"});
    if (!msg.has_header())
      return call.fail(ApiError{ApiCode::InvalidArgument, "the first message must be the header (file name, format, parameters)"});
    const auto& h = msg.header();
    SubmitHeader sh{h.file_name(), h.format(), h.params_json(), h.idempotency_key(), h.customer_ref(), h.machine(),
                    h.size_bytes()};
    auto sub = app_.begin_submit(call.key(), std::move(sh));
    if (!sub) return call.fail(sub.error());
    while (reader->Read(&msg)) {
      if (msg.has_header()) return call.fail(ApiError{ApiCode::InvalidArgument, "a second header in the stream"});
      auto r = (*sub)->add(msg.chunk());
      if (!r) return call.fail(r.error());
    }
    if (ctx->IsCancelled()) return call.fail(ApiError{ApiCode::Cancelled, "the upload was cancelled by the client"});
    auto r = (*sub)->finish();
    if (!r) return call.fail(r.error());
    fill(resp->mutable_job(), r->job);
    resp->set_created(r->created);
    return call.done();
  }

  Status GetJob(ServerContext* ctx, const pb::GetJobRequest* req, pb::Job* resp) override {
    Call call(app_, ctx, "GetJob");
    if (!call.allowed({Role::Storefront, Role::Shop, Role::Worker, Role::Admin}, "read jobs")) return call.done();
    auto j = app_.store().get_job(call.who(), req->id());
    if (!j) return call.fail(j.error());
    fill(resp, *j);
    if (auto p = app_.store().current_progress(j->id); p && *p) {
      resp->set_progress((*p)->fraction);
      resp->set_progress_message((*p)->stage.empty() ? (*p)->message : (*p)->stage + ": " + (*p)->message);
    }
    auto arts = app_.store().list_artifacts(call.who(), req->id());
    if (arts)
      for (const auto& a : *arts) fill(resp->add_artifacts(), a);
    return call.done();
  }

  Status WatchJob(ServerContext* ctx, const pb::WatchJobRequest* req, grpc::ServerWriter<pb::JobEvent>* w) override {
    Call call(app_, ctx, "WatchJob");
    if (!call.allowed({Role::Storefront, Role::Shop, Role::Worker, Role::Admin}, "watch jobs")) return call.done();
    std::int64_t after = req->after_seq();
    for (;;) {
      auto evs = app_.store().events_after(call.who(), req->id(), after, 500);
      if (!evs) return call.fail(evs.error());
      for (const auto& e : *evs) {
        pb::JobEvent m;
        m.set_seq(e.seq);
        m.set_job_id(e.job_id);
        m.set_at_ms(e.at);
        m.set_kind(e.kind);
        if (e.state) m.set_state(to_pb(*e.state));
        m.set_fraction(e.fraction);
        m.set_stage(e.stage);
        m.set_message(e.message);
        if (!w->Write(m)) return call.fail(ApiError{ApiCode::Cancelled, "the watcher went away"});
        after = e.seq;
      }
      if (evs->size() < 500) {
        auto j = app_.store().get_job(call.who(), req->id());
        if (!j) return call.fail(j.error());
        if (storage::is_terminal(j->state)) {
          // Events written between the read above and this state check.
          auto rest = app_.store().events_after(call.who(), req->id(), after, 500);
          if (rest && !rest->empty()) continue;
          return call.done();
        }
        if (ctx->IsCancelled()) return call.fail(ApiError{ApiCode::Cancelled, "the watcher went away"});
        if (app_.draining.load()) return call.fail(ApiError{ApiCode::Unavailable, "the server is shutting down; resume with after_seq"});
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
    }
  }

  Status ListJobs(ServerContext* ctx, const pb::ListJobsRequest* req, pb::ListJobsResponse* resp) override {
    Call call(app_, ctx, "ListJobs");
    if (!call.allowed({Role::Storefront, Role::Shop, Role::Worker, Role::Admin}, "list jobs")) return call.done();
    storage::JobFilter f;
    for (int s : req->states()) {
      auto st = from_pb(static_cast<pb::JobState>(s));
      if (!st) return call.fail(ApiError{ApiCode::InvalidArgument, "unknown job state " + std::to_string(s)});
      f.states.push_back(*st);
    }
    f.before = req->page_token();
    f.limit = req->page_size() == 0 ? 50 : req->page_size();
    auto page = app_.store().list_jobs(call.who(), f);
    if (!page) return call.fail(page.error());
    for (const auto& j : page->jobs) fill(resp->add_jobs(), j);
    resp->set_next_page_token(page->next);
    return call.done();
  }

  Status CancelJob(ServerContext* ctx, const pb::CancelJobRequest* req, pb::Job* resp) override {
    Call call(app_, ctx, "CancelJob");
    if (!call.allowed({Role::Storefront, Role::Admin}, "cancel jobs")) return call.done();
    auto j = app_.store().cancel_job(call.who(), req->id(), req->reason().empty() ? "cancelled by the client" : req->reason());
    if (!j) return call.fail(j.error());
    fill(resp, *j);
    return call.done();
  }

  Status GetArtifact(ServerContext* ctx, const pb::GetArtifactRequest* req,
                     grpc::ServerWriter<pb::ArtifactChunk>* w) override {
    Call call(app_, ctx, "GetArtifact");
    if (!call.allowed({Role::Storefront, Role::Shop, Role::Worker, Role::Admin}, "read artifacts")) return call.done();
    auto a = find_artifact(call, req->job_id(), req->name(), req->machine());
    if (!a) return call.fail(a.error());
    return stream_blob<grpc::ServerWriter<pb::ArtifactChunk>, pb::ArtifactChunk>(
        app_.store(), a->sha256, w, call, [&](pb::ArtifactChunk& m) { fill(m.mutable_artifact(), *a); });
  }

  Status Quote(ServerContext* ctx, const pb::QuoteRequest* req, pb::QuoteResponse* resp) override {
    Call call(app_, ctx, "Quote");
    if (!call.allowed({Role::Storefront, Role::Shop, Role::Admin}, "ask for quotes")) return call.done();
    auto a = find_artifact(call, req->job_id(), "report.json", req->machine());
    if (!a && a.error().code == ApiCode::NotFound && !req->machine().empty() &&
        app_.store().get_job(call.who(), req->job_id())) {
      // A quote for another machine than the job was compiled for: compile for it first.
      if (auto p = workers::resolve_profile(app_.store(), req->machine()); !p)
        return call.fail(ApiError{ApiCode::InvalidArgument, p.error().message});
      if (auto queued = queue_compile(app_, req->job_id(), req->machine(), "ask again when it is done")) return call.fail(*queued);
    }
    if (!a) return call.fail(a.error());
    auto text = read_small_blob(a->sha256);
    if (!text) return call.fail(text.error());
    auto j = nlohmann::json::parse(*text, nullptr, false);
    if (j.is_discarded()) return call.fail(ApiError{ApiCode::Internal, "report.json of job is not JSON"});
    resp->set_machine(a->machine);
    resp->set_yarn_mm(j.value("yarn_mm", 0.0));
    resp->set_machine_seconds(j.value("machine_seconds", 0.0));
    resp->set_passes(j.value("passes", 0));
    resp->set_transfers(j.value("transfers", 0));
    resp->set_racks(j.value("racks", 0));
    resp->set_courses(j.value("courses", 0));
    resp->set_program_lines(j.value("lines", 0));
    if (auto d = find_artifact(call, req->job_id(), "design.json", "")) {
      if (auto dt = read_small_blob(d->sha256)) {
        auto dj = nlohmann::json::parse(*dt, nullptr, false);
        if (!dj.is_discarded()) resp->set_stitches(dj.value("stitches", 0));
      }
    }
    return call.done();
  }

 private:
  ApiResult<storage::Artifact> find_artifact(Call& call, storage::JobId job, const std::string& name,
                                             std::string machine) {
    auto j = app_.store().get_job(call.who(), job);
    if (!j) return api_error(j.error());
    auto arts = app_.store().list_artifacts(call.who(), job);
    if (!arts) return api_error(arts.error());
    const storage::Artifact* best = nullptr;
    for (const auto& a : *arts) {
      if (a.name != name) continue;
      if (!machine.empty() && a.machine != machine) continue;
      if (!best || (a.machine == j->machine && best->machine != j->machine)) best = &a;
    }
    if (!best) {
      std::string have;
      for (const auto& a : *arts) have += (have.empty() ? "" : ", ") + a.name + (a.machine.empty() ? "" : "@" + a.machine);
      return ApiError{ApiCode::NotFound, "job " + std::to_string(job) + " has no artifact '" + name + "'" +
                                             (machine.empty() ? "" : " for " + machine) + " (state " +
                                             storage::to_string(j->state) + "; has: " + (have.empty() ? "none" : have) + ")"};
    }
    return *best;
  }

  ApiResult<std::string> read_small_blob(const std::string& sha) {
    auto rd = app_.store().open_blob(sha);
    if (!rd) return api_error(rd.error());
    std::string out, buf(kChunk, '\0');
    for (;;) {
      auto n = (*rd)->read({reinterpret_cast<std::byte*>(buf.data()), buf.size()});
      if (!n) return api_error(n.error());
      if (*n == 0) return out;
      out.append(buf.data(), *n);
    }
  }

  App& app_;
};

// --- ShopService ----------------------------------------------------------------

class ShopServiceImpl final : public pb::ShopService::Service {
 public:
  explicit ShopServiceImpl(App& app) : app_(app) {}

  Status RegisterMachine(ServerContext* ctx, const pb::RegisterMachineRequest* req, pb::Machine* resp) override {
    Call call(app_, ctx, "RegisterMachine");
    if (!call.allowed({Role::Shop, Role::Admin}, "register machines")) return call.done();
    if (req->name().empty()) return call.fail(ApiError{ApiCode::InvalidArgument, "the machine needs a name"});
    std::string prof = req->profile().profile();
    const std::string& json = req->profile().json();
    if (!json.empty()) {
      // A new profile: it must parse and check like `--machine FILE`.
      auto p = knitout::parse_machine_profile(json, "profile.json");
      if (!p) return call.fail(ApiError{ApiCode::InvalidArgument, "machine profile: " + p.error().to_string()});
      if (!prof.empty() && prof != p->name)
        return call.fail(ApiError{ApiCode::InvalidArgument, "profile '" + prof + "' does not match the definition's name '" +
                                                                p->name + "'"});
      prof = p->name;
      if (knitout::builtin_profile(prof))
        return call.fail(ApiError{ApiCode::InvalidArgument, "'" + prof + "' is a built-in profile; give the definition another name"});
    } else if (auto p = workers::resolve_profile(app_.store(), prof); !p) {
      return call.fail(ApiError{p.error().code == ErrorCode::NotFound ? ApiCode::InvalidArgument : api_error(p.error()).code,
                                p.error().message});
    }
    auto m = app_.store().register_machine(call.who(), req->name(), prof, json);
    if (!m) return call.fail(m.error());
    fill_machine(resp, *m);
    return call.done();
  }

  Status PollJobs(ServerContext* ctx, const pb::PollJobsRequest* req, pb::PollJobsResponse* resp) override {
    Call call(app_, ctx, "PollJobs");
    if (!call.allowed({Role::Shop, Role::Admin}, "poll the queue")) return call.done();
    auto m = own_machine(call, req->machine_id());
    if (!m) return call.fail(m.error());
    storage::JobFilter f;
    f.states = {storage::JobState::Ready};
    if (req->include_other_machines()) f.states.push_back(storage::JobState::Designed);
    f.limit = 1000;
    int limit = req->limit() <= 0 ? 20 : std::min(req->limit(), 1000);
    // Shops see ready jobs; designed ones only through this call, so list as the service.
    const auto lister = req->include_other_machines() ? storage::Principal::service() : call.who();
    for (;;) {
      auto page = app_.store().list_jobs(lister, f);
      if (!page) return call.fail(page.error());
      for (const auto& j : page->jobs) {
        const bool fits = j.state == storage::JobState::Ready && j.machine == m->profile;
        if (!fits && !req->include_other_machines()) continue;
        auto* out = resp->add_jobs();
        fill(out, j);
        out->set_needs_compile(!fits);
        if (resp->jobs_size() >= limit) return call.done();
      }
      if (page->next == 0) break;
      f.before = page->next;
    }
    return call.done();
  }

  Status ClaimJob(ServerContext* ctx, const pb::ClaimJobRequest* req, pb::Claim* resp) override {
    Call call(app_, ctx, "ClaimJob");
    if (!call.allowed({Role::Shop, Role::Admin}, "claim jobs")) return call.done();
    auto c = app_.store().claim_job(call.who(), req->job_id(), req->machine_id(),
                                    req->lease_ms() > 0 ? req->lease_ms() : 600'000);
    if (!c) {
      if (c.error().code == ErrorCode::Conflict)
        if (auto queued = compile_for_machine(call, req->job_id(), req->machine_id())) return call.fail(*queued);
      return call.fail(c.error());
    }
    fill(resp, *c);
    return call.done();
  }

  Status RenewClaim(ServerContext* ctx, const pb::RenewClaimRequest* req, pb::Claim* resp) override {
    Call call(app_, ctx, "RenewClaim");
    if (!call.allowed({Role::Shop, Role::Admin}, "renew claims")) return call.done();
    auto c = app_.store().renew_claim(call.who(), req->claim_id(), req->lease_ms() > 0 ? req->lease_ms() : 600'000);
    if (!c) return call.fail(c.error(), true);
    fill(resp, *c);
    return call.done();
  }

  Status ReportFabrication(ServerContext* ctx, const pb::ReportFabricationRequest* req, pb::Job* resp) override {
    Call call(app_, ctx, "ReportFabrication");
    if (!call.allowed({Role::Shop, Role::Admin}, "report fabrication")) return call.done();
    storage::JobState to;
    switch (req->status()) {
      case pb::ReportFabricationRequest::KNITTING: to = storage::JobState::Fabricating; break;
      case pb::ReportFabricationRequest::DONE: to = storage::JobState::Done; break;
      case pb::ReportFabricationRequest::FAILED: to = storage::JobState::Failed; break;
      default: return call.fail(ApiError{ApiCode::InvalidArgument, "status must be KNITTING, DONE or FAILED"});
    }
    if (to == storage::JobState::Failed && req->message().empty())
      return call.fail(ApiError{ApiCode::InvalidArgument, "a FAILED report needs the reason in message"});
    auto j = app_.store().report_fabrication(call.who(), req->claim_id(), to, req->message());
    if (!j) return call.fail(j.error(), true);
    fill(resp, *j);
    return call.done();
  }

  Status ReleaseJob(ServerContext* ctx, const pb::ReleaseJobRequest* req, pb::Job* resp) override {
    Call call(app_, ctx, "ReleaseJob");
    if (!call.allowed({Role::Shop, Role::Admin}, "release jobs")) return call.done();
    auto j = app_.store().release_claim(call.who(), req->claim_id(), req->reason().empty() ? "released by the shop" : req->reason());
    if (!j) return call.fail(j.error(), true);
    fill(resp, *j);
    return call.done();
  }

 private:
  static void fill_machine(pb::Machine* out, const storage::Machine& m) {
    out->set_id(m.id);
    out->set_name(m.name);
    out->set_profile(m.profile);
    out->set_created_at_ms(m.created_at);
  }
  // A claim refused because the job is designed, or ready for another
  // profile: queue its compile for this machine's profile (once) and say so.
  std::optional<ApiError> compile_for_machine(Call& call, storage::JobId job_id, storage::MachineId mid) {
    auto m = own_machine(call, mid);
    if (!m) return std::nullopt;
    return queue_compile(app_, job_id, m->profile, "poll again and claim it when it is ready");
  }

  ApiResult<storage::Machine> own_machine(Call& call, storage::MachineId id) {
    auto ms = app_.store().list_machines(call.who());
    if (!ms) return api_error(ms.error());
    for (const auto& m : *ms)
      if (m.id == id) return m;
    return ApiError{ApiCode::NotFound, "no machine " + std::to_string(id) + " registered by this key"};
  }
  App& app_;
};

// --- WorkerService ----------------------------------------------------------------

class WorkerServiceImpl final : public pb::WorkerService::Service {
 public:
  explicit WorkerServiceImpl(App& app) : app_(app) {}

  static storage::TaskLease lease_of(const pb::TaskLease& l) { return {l.task_id(), l.worker(), l.attempt()}; }

  Status LeaseTask(ServerContext* ctx, const pb::LeaseTaskRequest* req, pb::LeaseTaskResponse* resp) override {
    Call call(app_, ctx, "LeaseTask");
    if (!call.allowed({Role::Worker, Role::Admin}, "lease tasks")) return call.done();
    if (req->worker().empty() || req->worker().size() > 200)
      return call.fail(ApiError{ApiCode::InvalidArgument, "worker must be a name of 1..200 characters"});
    const std::int64_t lease_ms = req->lease_ms() > 0 ? req->lease_ms() : 30'000;
    const std::int64_t wait_ms = std::clamp<std::int64_t>(req->wait_ms(), 0, 30'000);
    std::vector<storage::TaskKind> kinds;
    for (int k : req->kinds()) {
      switch (k) {
        case pb::DESIGN: kinds.push_back(storage::TaskKind::Design); break;
        case pb::COMPILE: kinds.push_back(storage::TaskKind::Compile); break;
        case pb::PREVIEW: kinds.push_back(storage::TaskKind::Preview); break;
        default: return call.fail(ApiError{ApiCode::InvalidArgument, "unknown task kind " + std::to_string(k) + " in kinds"});
      }
    }
    // Waits in slices so a shutdown or a client that left ends the wait.
    auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(wait_ms);
    for (;;) {
      auto t = app_.local().lease("remote:" + req->worker(), lease_ms,
                                  std::min<std::int64_t>(500, std::max<std::int64_t>(0, wait_ms)), kinds);
      if (!t) return call.fail(t.error());
      if (*t) {
        const auto& lt = **t;
        resp->set_has_task(true);
        auto* l = resp->mutable_lease();
        l->set_task_id(lt.lease.task_id);
        l->set_worker(lt.lease.worker);
        l->set_attempt(lt.lease.attempt);
        resp->set_kind(lt.task.kind == storage::TaskKind::Compile   ? pb::COMPILE
                       : lt.task.kind == storage::TaskKind::Preview ? pb::PREVIEW
                                                                    : pb::DESIGN);
        resp->set_job_id(lt.job.id);
        resp->set_machine(lt.task.machine);
        resp->set_mesh_sha256(lt.job.mesh_sha256);
        resp->set_mesh_format(lt.job.mesh_format);
        resp->set_params_json(lt.job.params);
        resp->set_asm_sha256(lt.asm_sha256);
        resp->set_lease_deadline_ms(lt.task.lease_deadline);
        resp->set_job_machine(lt.job.machine);
        resp->set_max_attempts(lt.task.max_attempts);
        resp->set_machine_profile_json(lt.machine_profile_json);
        for (const auto& a : lt.reusable) {
          auto* r = resp->add_reusable();
          r->set_name(a.name);
          r->set_sha256(a.sha256);
          r->set_machine(a.machine);
        }
        return call.done();
      }
      if (std::chrono::steady_clock::now() >= until || ctx->IsCancelled() || app_.draining.load()) break;
    }
    resp->set_has_task(false);
    return call.done();
  }

  Status Heartbeat(ServerContext* ctx, const pb::HeartbeatRequest* req, pb::HeartbeatResponse* resp) override {
    Call call(app_, ctx, "Heartbeat");
    if (!call.allowed({Role::Worker, Role::Admin}, "heartbeat tasks")) return call.done();
    auto r = app_.local().heartbeat(lease_of(req->lease()), req->lease_ms() > 0 ? req->lease_ms() : 30'000,
                                    req->fraction(), req->stage(), req->message());
    if (!r) return call.fail(r.error(), true);
    resp->set_cancelled(r->cancelled);
    return call.done();
  }

  Status CompleteTask(ServerContext* ctx, const pb::CompleteTaskRequest* req, pb::CompleteTaskResponse*) override {
    Call call(app_, ctx, "CompleteTask");
    if (!call.allowed({Role::Worker, Role::Admin}, "complete tasks")) return call.done();
    storage::TaskCompletion c;
    for (const auto& a : req->artifacts()) {
      auto st = app_.store().stat_blob(a.sha256());
      if (!st) return call.fail(st.error());
      if (!*st) return call.fail(ApiError{ApiCode::FailedPrecondition, "artifact " + a.name() + ": blob " + a.sha256() + " was not uploaded"});
      c.artifacts.push_back({a.name(), a.sha256(), a.machine()});
    }
    for (const auto& m : req->compile_machines()) c.follow_ups.push_back({storage::TaskKind::Compile, m, 3});
    auto r = app_.local().complete(lease_of(req->lease()), c);
    if (!r) return call.fail(r.error(), true);
    return call.done();
  }

  Status FailTask(ServerContext* ctx, const pb::FailTaskRequest* req, pb::FailTaskResponse*) override {
    Call call(app_, ctx, "FailTask");
    if (!call.allowed({Role::Worker, Role::Admin}, "fail tasks")) return call.done();
    auto r = app_.local().fail(lease_of(req->lease()), req->reason(), req->retryable());
    if (!r) return call.fail(r.error(), true);
    return call.done();
  }

  Status GetBlob(ServerContext* ctx, const pb::GetBlobRequest* req, grpc::ServerWriter<pb::BlobChunk>* w) override {
    Call call(app_, ctx, "GetBlob");
    if (!call.allowed({Role::Worker, Role::Admin}, "read blobs")) return call.done();
    return stream_blob<grpc::ServerWriter<pb::BlobChunk>, pb::BlobChunk>(app_.store(), req->sha256(), w, call,
                                                                         [](pb::BlobChunk&) {});
  }

  Status PutBlob(ServerContext* ctx, grpc::ServerReader<pb::BlobChunk>* reader, pb::PutBlobResponse* resp) override {
    Call call(app_, ctx, "PutBlob");
    if (!call.allowed({Role::Worker, Role::Admin}, "write blobs")) return call.done();
    auto wr = app_.store().create_blob();
    if (!wr) return call.fail(wr.error());
    pb::BlobChunk c;
    while (reader->Read(&c)) {
      auto r = (*wr)->write(c.data());
      if (!r) return call.fail(r.error());
    }
    if (ctx->IsCancelled()) return call.fail(ApiError{ApiCode::Cancelled, "the upload was cancelled"});
    auto info = (*wr)->commit();
    if (!info) return call.fail(info.error());
    resp->set_sha256(info->sha256);
    resp->set_size(info->size);
    return call.done();
  }

 private:
  App& app_;
};

// --- AdminService ----------------------------------------------------------------

class AdminServiceImpl final : public pb::AdminService::Service {
 public:
  explicit AdminServiceImpl(App& app) : app_(app) {}

  static void fill_key(pb::ApiKey* out, const storage::ApiKey& k) {
    out->set_id(k.id);
    out->set_name(k.name);
    out->set_role(storage::to_string(k.role));
    out->set_prefix(k.prefix);
    out->set_created_at_ms(k.created_at);
    out->set_revoked_at_ms(k.revoked_at.value_or(0));
  }

  Status CreateKey(ServerContext* ctx, const pb::CreateKeyRequest* req, pb::CreateKeyResponse* resp) override {
    Call call(app_, ctx, "CreateKey");
    if (!call.allowed({Role::Admin}, "manage keys")) return call.done();
    auto role = storage::parse_role(req->role());
    if (!role) return call.fail(ApiError{ApiCode::InvalidArgument, "unknown role '" + req->role() + "' (storefront, shop, worker, admin)"});
    auto k = app_.store().create_api_key(req->name().empty() ? req->role() : req->name(), *role);
    if (!k) return call.fail(k.error());
    fill_key(resp->mutable_key(), k->key);
    resp->set_secret(k->secret);
    return call.done();
  }

  Status RevokeKey(ServerContext* ctx, const pb::RevokeKeyRequest* req, pb::ApiKey* resp) override {
    Call call(app_, ctx, "RevokeKey");
    if (!call.allowed({Role::Admin}, "manage keys")) return call.done();
    auto k = app_.store().revoke_api_key(req->id());
    if (!k) return call.fail(k.error());
    fill_key(resp, *k);
    return call.done();
  }

  Status ListKeys(ServerContext* ctx, const pb::ListKeysRequest*, pb::ListKeysResponse* resp) override {
    Call call(app_, ctx, "ListKeys");
    if (!call.allowed({Role::Admin}, "manage keys")) return call.done();
    auto ks = app_.store().list_api_keys();
    if (!ks) return call.fail(ks.error());
    for (const auto& k : *ks) fill_key(resp->add_keys(), k);
    return call.done();
  }

 private:
  App& app_;
};

class GrpcFrontImpl final : public GrpcFront {
 public:
  explicit GrpcFrontImpl(App& app) : jobs_(app), shops_(app), workers_(app), admin_(app) {}
  int port() const override { return port_; }
  void shutdown(std::int64_t deadline_ms) override {
    if (auto* h = server_->GetHealthCheckService()) h->SetServingStatus(false);
    server_->Shutdown(std::chrono::system_clock::now() + std::chrono::milliseconds(deadline_ms));
  }
  void wait() override { server_->Wait(); }

  JobServiceImpl jobs_;
  ShopServiceImpl shops_;
  WorkerServiceImpl workers_;
  AdminServiceImpl admin_;
  std::unique_ptr<grpc::Server> server_;
  int port_ = 0;
};

}  // namespace

Expected<std::unique_ptr<GrpcFront>> start_grpc(App& app, const std::string& addr) {
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  auto f = std::make_unique<GrpcFrontImpl>(app);
  grpc::ServerBuilder b;
  std::shared_ptr<grpc::ServerCredentials> creds = grpc::InsecureServerCredentials();
  if (!app.config().tls_cert.empty()) {
    auto read = [](const std::string& path) -> Expected<std::string> {
      std::ifstream in(path, std::ios::binary);
      if (!in) return make_error(ErrorCode::Io, "cannot read the TLS file", Where{path});
      std::ostringstream ss;
      ss << in.rdbuf();
      return ss.str();
    };
    auto cert = read(app.config().tls_cert);
    if (!cert) return cert.error();
    auto key = read(app.config().tls_key);
    if (!key) return key.error();
    grpc::SslServerCredentialsOptions opts;
    opts.pem_key_cert_pairs.push_back({*key, *cert});
    creds = grpc::SslServerCredentials(opts);
  }
  b.AddListeningPort(addr, creds, &f->port_);
  b.RegisterService(&f->jobs_);
  b.RegisterService(&f->shops_);
  b.RegisterService(&f->workers_);
  b.RegisterService(&f->admin_);
  // Chunks are 64 KiB; a message over 8 MiB is a misbehaving client.
  b.SetMaxReceiveMessageSize(8 << 20);
  f->server_ = b.BuildAndStart();
  if (!f->server_ || f->port_ == 0)
    return make_error(ErrorCode::Io, "cannot listen for gRPC on " + addr + " (address in use or invalid)");
  if (auto* h = f->server_->GetHealthCheckService()) h->SetServingStatus(true);
  return std::unique_ptr<GrpcFront>(std::move(f));
}

}  // namespace knitd::server
