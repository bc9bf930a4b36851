#include "cli/remote_commands.hpp"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <set>
#include <sstream>
#include <thread>

#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>

#include "proto/channel_credentials.hpp"
#include <future>
#include <nlohmann/json.hpp>

#include "knitd/v1/knitd.grpc.pb.h"

namespace knitd::cli {

namespace pb = knitd::v1;
using ojson = nlohmann::ordered_json;

struct Conn {
  std::string server;
  std::string key;
  std::string tls_ca;  // PEM roots to trust: talk TLS; empty = plaintext
  bool json = false;
};


struct RemoteCommands {
  Conn conn;
  // submit
  CLI::App *submit = nullptr, *status = nullptr, *watch = nullptr, *list = nullptr, *cancel = nullptr, *get = nullptr,
           *quote = nullptr;
  CLI::App *shop = nullptr, *s_register = nullptr, *s_poll = nullptr, *s_claim = nullptr, *s_renew = nullptr,
           *s_report = nullptr, *s_release = nullptr, *health = nullptr;
  CLI::App *keys = nullptr, *k_create = nullptr, *k_revoke = nullptr, *k_list = nullptr;
  std::string role;
  std::string mesh, params, machine, idem, cref, format, outdir, state, reason, name, profile, profile_file, status_s,
      message;
  std::optional<double> size_mm;
  bool wait = false;
  bool all_machines = false;
  std::int64_t id = 0, after = 0, page = 0, machine_id = 0, lease_ms = 0;
  int limit = 0;
  std::vector<std::string> names;
  std::string previews_dir;  // get --previews: just the preview artifacts, into this folder
  double retry_seconds = 60;
};

int run_get_impl(RemoteCommands& rc, bool quiet);

namespace {

constexpr int kOk = 0, kJobFailed = 1, kUsage = 2, kUnavailable = 3, kDenied = 4, kNotFound = 5, kRejected = 6,
              kServerError = 7;

int exit_code(const grpc::Status& s) {
  switch (s.error_code()) {
    case grpc::StatusCode::OK: return kOk;
    case grpc::StatusCode::UNAVAILABLE:
    case grpc::StatusCode::DEADLINE_EXCEEDED: return kUnavailable;
    case grpc::StatusCode::UNAUTHENTICATED:
    case grpc::StatusCode::PERMISSION_DENIED: return kDenied;
    case grpc::StatusCode::NOT_FOUND: return kNotFound;
    case grpc::StatusCode::INVALID_ARGUMENT:
    case grpc::StatusCode::FAILED_PRECONDITION:
    case grpc::StatusCode::ABORTED:
    case grpc::StatusCode::RESOURCE_EXHAUSTED:
    case grpc::StatusCode::OUT_OF_RANGE: return kRejected;
    default: return kServerError;
  }
}

const char* code_name(grpc::StatusCode c) {
  switch (c) {
    case grpc::StatusCode::OK: return "OK";
    case grpc::StatusCode::CANCELLED: return "CANCELLED";
    case grpc::StatusCode::INVALID_ARGUMENT: return "INVALID_ARGUMENT";
    case grpc::StatusCode::DEADLINE_EXCEEDED: return "DEADLINE_EXCEEDED";
    case grpc::StatusCode::NOT_FOUND: return "NOT_FOUND";
    case grpc::StatusCode::PERMISSION_DENIED: return "PERMISSION_DENIED";
    case grpc::StatusCode::RESOURCE_EXHAUSTED: return "RESOURCE_EXHAUSTED";
    case grpc::StatusCode::FAILED_PRECONDITION: return "FAILED_PRECONDITION";
    case grpc::StatusCode::ABORTED: return "ABORTED";
    case grpc::StatusCode::UNAVAILABLE: return "UNAVAILABLE";
    case grpc::StatusCode::UNAUTHENTICATED: return "UNAUTHENTICATED";
    case grpc::StatusCode::INTERNAL: return "INTERNAL";
    default: return "UNKNOWN";
  }
}

int report(const grpc::Status& s, const Conn& c) {
  if (c.json)
    std::cout << ojson{{"error", {{"code", code_name(s.error_code())}, {"message", s.error_message()}}}}.dump() << "\n";
  std::cerr << "knitctl: " << code_name(s.error_code()) << ": " << s.error_message() << "\n";
  return exit_code(s);
}

std::string state_name(int s) {
  std::string n = pb::JobState_Name(static_cast<pb::JobState>(s));
  for (auto& ch : n) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return n;
}

ojson job_json(const pb::Job& j) {
  ojson o = {{"id", j.id()}, {"state", state_name(j.state())}, {"machine", j.machine()},
             {"mesh_sha256", j.mesh_sha256()}, {"mesh_format", j.mesh_format()}};
  auto p = ojson::parse(j.params_json(), nullptr, false);
  o["params"] = p.is_discarded() ? ojson(j.params_json()) : p;
  o["idempotency_key"] = j.idempotency_key();
  o["customer_ref"] = j.customer_ref();
  o["error"] = j.error();
  o["created_at_ms"] = j.created_at_ms();
  o["updated_at_ms"] = j.updated_at_ms();
  if (j.claim_id()) o["claim_id"] = j.claim_id();
  o["progress"] = j.progress();
  o["progress_message"] = j.progress_message();
  if (j.artifacts_size()) {
    o["artifacts"] = ojson::array();
    for (const auto& a : j.artifacts())
      o["artifacts"].push_back({{"name", a.name()}, {"machine", a.machine()}, {"size", a.size()}, {"sha256", a.sha256()}});
  }
  return o;
}

void print_job(const pb::Job& j, const Conn& c) {
  if (c.json) {
    std::cout << job_json(j).dump() << "\n";
    return;
  }
  std::printf("job %lld: %s", static_cast<long long>(j.id()), state_name(j.state()).c_str());
  if (!j.machine().empty()) std::printf(" (machine %s)", j.machine().c_str());
  if (!j.customer_ref().empty()) std::printf(" ref %s", j.customer_ref().c_str());
  if (!j.error().empty()) std::printf(": %s", j.error().c_str());
  if (j.progress() >= 0) std::printf(", %.0f%% %s", 100 * j.progress(), j.progress_message().c_str());
  std::printf("\n");
  for (const auto& a : j.artifacts())
    std::printf("  %-16s %-10s %10lld  %s\n", a.name().c_str(), a.machine().empty() ? "-" : a.machine().c_str(),
                static_cast<long long>(a.size()), a.sha256().c_str());
}

class Bar {
 public:
  Bar() : tty_(isatty(STDERR_FILENO) != 0) {}
  ~Bar() { done(); }
  void show(double f, const std::string& msg) {
    if (!tty_) return;
    f = std::clamp(f, 0.0, 1.0);
    int filled = static_cast<int>(f * 30 + 0.5);
    std::fprintf(stderr, "\r[%-30s] %3d%% %-40.40s", std::string(static_cast<std::size_t>(filled), '#').c_str(),
                 static_cast<int>(f * 100 + 0.5), msg.c_str());
    std::fflush(stderr);
    shown_ = true;
  }
  void done() {
    if (shown_) std::fprintf(stderr, "\r%-80s\r", "");
    shown_ = false;
  }

 private:
  bool tty_;
  bool shown_ = false;
};

class Client {
 public:
  explicit Client(const Conn& c) : c_(c) {
    grpc::ChannelArguments args;
    args.SetMaxReceiveMessageSize(64 << 20);
    channel_ = grpc::CreateCustomChannel(c.server, proto::channel_credentials(c.tls_ca), args);
    jobs = pb::JobService::NewStub(channel_);
    shops = pb::ShopService::NewStub(channel_);
    admin = pb::AdminService::NewStub(channel_);
  }
  void prepare(grpc::ClientContext& ctx, int timeout_s = 30) const {
    if (!c_.key.empty()) ctx.AddMetadata("authorization", "Bearer " + c_.key);
    if (timeout_s > 0) ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(timeout_s));
  }
  std::unique_ptr<pb::JobService::Stub> jobs;
  std::unique_ptr<pb::ShopService::Stub> shops;
  std::unique_ptr<pb::AdminService::Stub> admin;

 private:
  const Conn& c_;
  std::shared_ptr<grpc::Channel> channel_;
};

// Follows a job's events until it reaches a state in `until` (or ends);
// reconnects with after_seq when the server goes away, for retry_s seconds.
int follow(Client& cl, const RemoteCommands& rc, std::int64_t id, std::int64_t after, const std::set<int>& until,
           bool print_events) {
  Bar bar;
  auto give_up_at = std::chrono::steady_clock::now() + std::chrono::duration<double>(rc.retry_seconds);
  for (;;) {
    grpc::ClientContext ctx;
    cl.prepare(ctx, 0);
    pb::WatchJobRequest req;
    req.set_id(id);
    req.set_after_seq(after);
    auto reader = cl.jobs->WatchJob(&ctx, req);
    pb::JobEvent e;
    int final_state = 0;
    while (reader->Read(&e)) {
      after = e.seq();
      give_up_at = std::chrono::steady_clock::now() + std::chrono::duration<double>(rc.retry_seconds);
      if (print_events) {
        bar.done();
        if (rc.conn.json) {
          ojson j = {{"seq", e.seq()}, {"job_id", e.job_id()}, {"at_ms", e.at_ms()}, {"kind", e.kind()}};
          if (e.kind() == "state") j["state"] = state_name(e.state());
          if (e.fraction() >= 0) j["fraction"] = e.fraction();
          j["stage"] = e.stage();
          j["message"] = e.message();
          std::cout << j.dump() << std::endl;
        } else if (e.kind() != "progress") {
          std::printf("%lld %-8s %-12s %s\n", static_cast<long long>(e.seq()), e.kind().c_str(),
                      e.kind() == "state" ? state_name(e.state()).c_str() : e.stage().c_str(), e.message().c_str());
          std::fflush(stdout);
        }
      }
      if (e.kind() == "progress" && e.fraction() >= 0) bar.show(e.fraction(), e.message());
      if (e.kind() == "state" && until.count(e.state())) {
        final_state = e.state();
        ctx.TryCancel();
        break;
      }
    }
    auto s = reader->Finish();
    bar.done();
    if (final_state) return final_state == pb::FAILED || final_state == pb::CANCELLED ? kJobFailed : kOk;
    if (s.ok()) {
      // The stream ended: the job is terminal. Ask for the state.
      grpc::ClientContext c2;
      cl.prepare(c2);
      pb::GetJobRequest g;
      g.set_id(id);
      pb::Job j;
      auto gs = cl.jobs->GetJob(&c2, g, &j);
      if (!gs.ok()) return report(gs, rc.conn);
      return j.state() == pb::FAILED || j.state() == pb::CANCELLED ? kJobFailed : kOk;
    }
    if ((s.error_code() == grpc::StatusCode::UNAVAILABLE || s.error_code() == grpc::StatusCode::INTERNAL) &&
        std::chrono::steady_clock::now() < give_up_at) {
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
      continue;
    }
    return report(s, rc.conn);
  }
}

int run_submit(RemoteCommands& rc) {
  Client cl(rc.conn);
  std::ifstream in(rc.mesh, std::ios::binary);
  if (!in) return std::cerr << "knitctl: " << rc.mesh << ": cannot open\n", kUsage;
  std::error_code ec;
  auto size = static_cast<std::int64_t>(std::filesystem::file_size(rc.mesh, ec));
  std::string params = rc.params;
  if (!params.empty() && params[0] == '@') {
    std::ifstream pf(params.substr(1));
    if (!pf) return std::cerr << "knitctl: " << params.substr(1) << ": cannot open\n", kUsage;
    params.assign(std::istreambuf_iterator<char>(pf), {});
  }
  if (rc.size_mm) {
    auto j = params.empty() ? ojson::object() : ojson::parse(params, nullptr, false);
    if (j.is_discarded() || !j.is_object()) return std::cerr << "knitctl: --params is not a JSON object\n", kUsage;
    j["size_mm"] = *rc.size_mm;
    params = j.dump();
  }
  grpc::ClientContext ctx;
  cl.prepare(ctx, 600);
  pb::SubmitJobResponse resp;
  auto writer = cl.jobs->SubmitJob(&ctx, &resp);
  pb::SubmitJobRequest first;
  auto* h = first.mutable_header();
  h->set_file_name(std::filesystem::path(rc.mesh).filename().string());
  h->set_format(rc.format);
  h->set_params_json(params);
  h->set_idempotency_key(rc.idem);
  h->set_customer_ref(rc.cref);
  h->set_machine(rc.machine);
  if (!ec) h->set_size_bytes(size);
  Bar bar;
  bool ok = writer->Write(first);
  std::string buf(64 << 10, '\0');
  std::int64_t sent = 0;
  while (ok && in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    auto n = in.gcount();
    if (n <= 0) break;
    pb::SubmitJobRequest m;
    m.set_chunk(buf.data(), static_cast<std::size_t>(n));
    ok = writer->Write(m);
    sent += n;
    if (size > 0) bar.show(double(sent) / double(size), "uploading " + std::to_string(sent) + " bytes");
  }
  writer->WritesDone();
  auto s = writer->Finish();
  bar.done();
  if (!s.ok()) return report(s, rc.conn);
  const auto& j = resp.job();
  if (!rc.wait) {
    if (rc.conn.json) {
      auto o = job_json(j);
      o["created"] = resp.created();
      std::cout << o.dump() << "\n";
    } else {
      std::printf("job %lld %s (%s)\n", static_cast<long long>(j.id()), resp.created() ? "accepted" : "already submitted",
                  state_name(j.state()).c_str());
    }
    return kOk;
  }
  if (!rc.conn.json)
    std::fprintf(stderr, "job %lld %s; waiting\n", static_cast<long long>(j.id()),
                 resp.created() ? "accepted" : "already submitted");
  std::set<int> until = {pb::READY, pb::CLAIMED, pb::FABRICATING, pb::DONE, pb::FAILED, pb::CANCELLED};
  if (j.machine().empty()) until.insert(pb::DESIGNED);
  RemoteCommands quiet = rc;
  int code = follow(cl, quiet, j.id(), 0, until, false);
  if (code != kOk && code != kJobFailed) return code;
  grpc::ClientContext c2;
  cl.prepare(c2);
  pb::GetJobRequest g;
  g.set_id(j.id());
  pb::Job now;
  auto gs = cl.jobs->GetJob(&c2, g, &now);
  if (!gs.ok()) return report(gs, rc.conn);
  print_job(now, rc.conn);
  if (code == kOk && !rc.outdir.empty()) {
    // Download the artifacts into outdir.
    RemoteCommands g2 = rc;
    g2.id = j.id();
    g2.names.clear();
    return run_get_impl(g2, true);
  }
  return code;
}

}  // namespace

int run_get_impl(RemoteCommands& rc, bool quiet) {
  Client cl(rc.conn);
  std::vector<std::pair<std::string, std::string>> wanted;  // name, machine
  if (rc.names.empty()) {
    grpc::ClientContext ctx;
    cl.prepare(ctx);
    pb::GetJobRequest g;
    g.set_id(rc.id);
    pb::Job j;
    auto s = cl.jobs->GetJob(&ctx, g, &j);
    if (!s.ok()) return report(s, rc.conn);
    const std::set<std::string> previews = {"pattern.svg", "pattern.png", "timeline.svg", "yarn.glb"};
    for (const auto& a : j.artifacts())
      if (rc.machine.empty() ? (a.machine().empty() || a.machine() == j.machine()) : (a.machine().empty() || a.machine() == rc.machine))
        if (rc.previews_dir.empty() || previews.count(a.name())) wanted.push_back({a.name(), a.machine()});
    if (wanted.empty())
      return std::cerr << "knitctl: job " << rc.id << " has no " << (rc.previews_dir.empty() ? "artifacts" : "previews") << " yet\n", kNotFound;
  } else {
    for (const auto& n : rc.names) wanted.push_back({n, rc.machine});
  }
  const std::string dir = !rc.previews_dir.empty() ? rc.previews_dir : rc.outdir.empty() ? "." : rc.outdir;
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return std::cerr << "knitctl: " << dir << ": " << ec.message() << "\n", kUsage;
  ojson out = ojson::array();
  for (const auto& [name, machine] : wanted) {
    grpc::ClientContext ctx;
    cl.prepare(ctx, 600);
    pb::GetArtifactRequest r;
    r.set_job_id(rc.id);
    r.set_name(name);
    r.set_machine(machine);
    auto reader = cl.jobs->GetArtifact(&ctx, r);
    const std::string path = dir + "/" + name;
    const std::string tmp = path + ".part";
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) return std::cerr << "knitctl: " << tmp << ": cannot write\n", kUsage;
    pb::ArtifactChunk c;
    pb::Artifact info;
    while (reader->Read(&c)) {
      if (c.has_artifact()) info = c.artifact();
      f.write(c.data().data(), static_cast<std::streamsize>(c.data().size()));
    }
    f.close();
    auto s = reader->Finish();
    if (!s.ok()) {
      std::filesystem::remove(tmp, ec);
      return report(s, rc.conn);
    }
    std::filesystem::rename(tmp, path, ec);
    if (ec) return std::cerr << "knitctl: " << path << ": " << ec.message() << "\n", kUsage;
    out.push_back({{"name", name}, {"machine", info.machine()}, {"path", path}, {"size", info.size()}, {"sha256", info.sha256()}});
    if (!rc.conn.json && !quiet) std::printf("%s (%lld bytes, sha256 %s)\n", path.c_str(), static_cast<long long>(info.size()), info.sha256().c_str());
  }
  if (rc.conn.json) std::cout << out.dump() << "\n";
  else if (quiet) std::printf("artifacts written to %s\n", dir.c_str());
  return kOk;
}

namespace {

int run_status(RemoteCommands& rc) {
  Client cl(rc.conn);
  grpc::ClientContext ctx;
  cl.prepare(ctx);
  pb::GetJobRequest g;
  g.set_id(rc.id);
  pb::Job j;
  auto s = cl.jobs->GetJob(&ctx, g, &j);
  if (!s.ok()) return report(s, rc.conn);
  print_job(j, rc.conn);
  return kOk;
}

int run_list(RemoteCommands& rc) {
  Client cl(rc.conn);
  grpc::ClientContext ctx;
  cl.prepare(ctx);
  pb::ListJobsRequest r;
  if (!rc.state.empty()) {
    std::string up = rc.state;
    for (auto& ch : up) ch = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
    pb::JobState st;
    if (!pb::JobState_Parse(up, &st)) return std::cerr << "knitctl: unknown state '" << rc.state << "'\n", kUsage;
    r.add_states(st);
  }
  r.set_page_token(rc.page);
  r.set_page_size(rc.limit);
  pb::ListJobsResponse resp;
  auto s = cl.jobs->ListJobs(&ctx, r, &resp);
  if (!s.ok()) return report(s, rc.conn);
  if (rc.conn.json) {
    ojson o;
    o["jobs"] = ojson::array();
    for (const auto& j : resp.jobs()) o["jobs"].push_back(job_json(j));
    o["next_page_token"] = resp.next_page_token();
    std::cout << o.dump() << "\n";
  } else {
    for (const auto& j : resp.jobs())
      std::printf("%lld\t%s\t%s\t%s\n", static_cast<long long>(j.id()), state_name(j.state()).c_str(), j.machine().c_str(),
                  j.customer_ref().c_str());
    if (resp.next_page_token()) std::printf("more: --page %lld\n", static_cast<long long>(resp.next_page_token()));
  }
  return kOk;
}

int run_cancel(RemoteCommands& rc) {
  Client cl(rc.conn);
  grpc::ClientContext ctx;
  cl.prepare(ctx);
  pb::CancelJobRequest r;
  r.set_id(rc.id);
  r.set_reason(rc.reason);
  pb::Job j;
  auto s = cl.jobs->CancelJob(&ctx, r, &j);
  if (!s.ok()) return report(s, rc.conn);
  print_job(j, rc.conn);
  return kOk;
}

int run_quote(RemoteCommands& rc) {
  Client cl(rc.conn);
  grpc::ClientContext ctx;
  cl.prepare(ctx);
  pb::QuoteRequest r;
  r.set_job_id(rc.id);
  r.set_machine(rc.machine);
  pb::QuoteResponse q;
  auto s = cl.jobs->Quote(&ctx, r, &q);
  if (!s.ok()) return report(s, rc.conn);
  ojson o = {{"machine", q.machine()}, {"yarn_mm", q.yarn_mm()}, {"machine_seconds", q.machine_seconds()},
             {"stitches", q.stitches()}, {"passes", q.passes()}, {"transfers", q.transfers()}, {"racks", q.racks()},
             {"courses", q.courses()}, {"program_lines", q.program_lines()}};
  if (rc.conn.json) std::cout << o.dump() << "\n";
  else
    std::printf("job %lld on %s: %.0f mm of yarn, %.0f s of machine time (%lld stitches, %lld passes, %lld transfers)\n",
                static_cast<long long>(rc.id), q.machine().c_str(), q.yarn_mm(), q.machine_seconds(),
                static_cast<long long>(q.stitches()), static_cast<long long>(q.passes()), static_cast<long long>(q.transfers()));
  return kOk;
}

void print_claim(const pb::Claim& c, const Conn& conn) {
  if (conn.json)
    std::cout << ojson{{"claim_id", c.id()}, {"job_id", c.job_id()}, {"machine_id", c.machine_id()}, {"state", c.state()},
                       {"deadline_ms", c.deadline_ms()}}.dump() << "\n";
  else
    std::printf("claim %lld on job %lld (machine %lld): %s until %lld\n", static_cast<long long>(c.id()),
                static_cast<long long>(c.job_id()), static_cast<long long>(c.machine_id()), c.state().c_str(),
                static_cast<long long>(c.deadline_ms()));
}

int run_shop(RemoteCommands& rc) {
  Client cl(rc.conn);
  grpc::ClientContext ctx;
  cl.prepare(ctx);
  if (*rc.s_register) {
    pb::RegisterMachineRequest r;
    r.set_name(rc.name);
    r.mutable_profile()->set_profile(rc.profile);
    if (rc.profile.empty() && rc.profile_file.empty()) {
      std::cerr << "knitctl: shop register needs --profile NAME or --profile-file FILE\n";
      return kUsage;
    }
    if (!rc.profile_file.empty()) {
      std::ifstream in(rc.profile_file, std::ios::binary);
      std::ostringstream text;
      text << in.rdbuf();
      if (!in) {
        std::cerr << "knitctl: " << rc.profile_file << ": cannot read the machine profile\n";
        return kUsage;
      }
      r.mutable_profile()->set_json(text.str());
    }
    pb::Machine m;
    auto s = cl.shops->RegisterMachine(&ctx, r, &m);
    if (!s.ok()) return report(s, rc.conn);
    if (rc.conn.json) std::cout << ojson{{"id", m.id()}, {"name", m.name()}, {"profile", m.profile()}}.dump() << "\n";
    else std::printf("machine %lld: %s (%s)\n", static_cast<long long>(m.id()), m.name().c_str(), m.profile().c_str());
    return kOk;
  }
  if (*rc.s_poll) {
    pb::PollJobsRequest r;
    r.set_machine_id(rc.machine_id);
    r.set_limit(rc.limit);
    r.set_include_other_machines(rc.all_machines);
    pb::PollJobsResponse resp;
    auto s = cl.shops->PollJobs(&ctx, r, &resp);
    if (!s.ok()) return report(s, rc.conn);
    if (rc.conn.json) {
      ojson o = ojson::array();
      for (const auto& j : resp.jobs()) {
        auto x = job_json(j);
        x["needs_compile"] = j.needs_compile();
        o.push_back(x);
      }
      std::cout << o.dump() << "\n";
    } else {
      for (const auto& j : resp.jobs())
        std::printf("%lld\t%s\t%s%s\n", static_cast<long long>(j.id()), state_name(j.state()).c_str(), j.machine().c_str(),
                    j.needs_compile() ? "\tneeds compile" : "");
    }
    return kOk;
  }
  if (*rc.s_claim) {
    pb::ClaimJobRequest r;
    r.set_job_id(rc.id);
    r.set_machine_id(rc.machine_id);
    r.set_lease_ms(rc.lease_ms);
    pb::Claim c;
    auto s = cl.shops->ClaimJob(&ctx, r, &c);
    if (!s.ok()) return report(s, rc.conn);
    print_claim(c, rc.conn);
    return kOk;
  }
  if (*rc.s_renew) {
    pb::RenewClaimRequest r;
    r.set_claim_id(rc.id);
    r.set_lease_ms(rc.lease_ms);
    pb::Claim c;
    auto s = cl.shops->RenewClaim(&ctx, r, &c);
    if (!s.ok()) return report(s, rc.conn);
    print_claim(c, rc.conn);
    return kOk;
  }
  if (*rc.s_report) {
    pb::ReportFabricationRequest r;
    r.set_claim_id(rc.id);
    r.set_status(rc.status_s == "knitting" ? pb::ReportFabricationRequest::KNITTING
                 : rc.status_s == "done"   ? pb::ReportFabricationRequest::DONE
                                           : pb::ReportFabricationRequest::FAILED);
    r.set_message(rc.message);
    pb::Job j;
    auto s = cl.shops->ReportFabrication(&ctx, r, &j);
    if (!s.ok()) return report(s, rc.conn);
    print_job(j, rc.conn);
    return kOk;
  }
  pb::ReleaseJobRequest r;
  r.set_claim_id(rc.id);
  r.set_reason(rc.reason);
  pb::Job j;
  auto s = cl.shops->ReleaseJob(&ctx, r, &j);
  if (!s.ok()) return report(s, rc.conn);
  print_job(j, rc.conn);
  return kOk;
}

ojson key_json(const pb::ApiKey& k) {
  return {{"id", k.id()}, {"name", k.name()}, {"role", k.role()}, {"prefix", k.prefix()},
          {"created_at_ms", k.created_at_ms()}, {"revoked", k.revoked_at_ms() != 0}};
}

int run_keys(RemoteCommands& rc) {
  Client cl(rc.conn);
  grpc::ClientContext ctx;
  cl.prepare(ctx);
  if (*rc.k_create) {
    pb::CreateKeyRequest r;
    r.set_role(rc.role);
    r.set_name(rc.name);
    pb::CreateKeyResponse resp;
    auto s = cl.admin->CreateKey(&ctx, r, &resp);
    if (!s.ok()) return report(s, rc.conn);
    if (rc.conn.json) {
      auto o = key_json(resp.key());
      o["secret"] = resp.secret();
      std::cout << o.dump() << "\n";
    } else {
      std::cout << resp.secret() << "\n";
      std::cerr << "knitctl: key " << resp.key().id() << " (" << resp.key().role() << ") created; the secret is shown only once\n";
    }
    return kOk;
  }
  if (*rc.k_revoke) {
    pb::RevokeKeyRequest r;
    r.set_id(rc.id);
    pb::ApiKey k;
    auto s = cl.admin->RevokeKey(&ctx, r, &k);
    if (!s.ok()) return report(s, rc.conn);
    if (rc.conn.json) std::cout << key_json(k).dump() << "\n";
    else std::printf("key %lld (%s) revoked\n", static_cast<long long>(k.id()), k.prefix().c_str());
    return kOk;
  }
  pb::ListKeysResponse resp;
  auto s = cl.admin->ListKeys(&ctx, pb::ListKeysRequest(), &resp);
  if (!s.ok()) return report(s, rc.conn);
  for (const auto& k : resp.keys()) {
    if (rc.conn.json) std::cout << key_json(k).dump() << "\n";
    else
      std::printf("%lld\t%s\t%s\t%s%s\n", static_cast<long long>(k.id()), k.role().c_str(), k.prefix().c_str(),
                  k.name().c_str(), k.revoked_at_ms() ? "\trevoked" : "");
  }
  return kOk;
}

// grpc.health.v1.Health/Check through the generic stub: the request is an
// empty message (all services), the reply's field 1 the status.
int run_health(const RemoteCommands& rc) {
  auto ch = grpc::CreateChannel(rc.conn.server, proto::channel_credentials(rc.conn.tls_ca));
  grpc::GenericStub stub(ch);
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
  grpc::Slice empty("");  // a valid, empty message (a default ByteBuffer is no message at all)
  grpc::ByteBuffer req(&empty, 1), resp;
  std::promise<grpc::Status> done;
  stub.UnaryCall(&ctx, "/grpc.health.v1.Health/Check", grpc::StubOptions(), &req, &resp,
                 [&](grpc::Status s) { done.set_value(std::move(s)); });
  auto s = done.get_future().get();
  if (!s.ok()) return report(s, rc.conn);
  std::vector<grpc::Slice> slices;
  std::string bytes;
  if (resp.Dump(&slices).ok())
    for (const auto& sl : slices) bytes.append(reinterpret_cast<const char*>(sl.begin()), sl.size());
  int status = bytes.size() >= 2 && bytes[0] == 0x08 ? bytes[1] : 0;
  const char* names[] = {"UNKNOWN", "SERVING", "NOT_SERVING", "SERVICE_UNKNOWN"};
  const char* name = status >= 0 && status <= 3 ? names[status] : "UNKNOWN";
  if (rc.conn.json) std::cout << ojson{{"status", name}}.dump() << "\n";
  else std::printf("%s\n", name);
  return status == 1 ? kOk : kUnavailable;
}

}  // namespace

std::shared_ptr<RemoteCommands> add_remote_commands(CLI::App& app) {
  auto rc = std::make_shared<RemoteCommands>();
  const char* env_server = std::getenv("KNITD_SERVER");
  const char* env_key = std::getenv("KNITD_KEY");
  rc->conn.server = env_server ? env_server : "127.0.0.1:7443";
  rc->conn.key = env_key ? env_key : "";
  if (const char* env_ca = std::getenv("KNITD_TLS_CA")) rc->conn.tls_ca = env_ca;
  auto common = [&](CLI::App* c) {
    c->add_option("--server", rc->conn.server, "knitd gRPC address (default $KNITD_SERVER or 127.0.0.1:7443)");
    c->add_option("--key", rc->conn.key, "API key (default $KNITD_KEY)");
    c->add_option("--tls-ca", rc->conn.tls_ca, "PEM file of the server's CA: connect over TLS (default $KNITD_TLS_CA)")
        ->check(CLI::ExistingFile);
    c->add_flag("--json", rc->conn.json, "print JSON");
  };
  auto* R = rc.get();
  R->submit = app.add_subcommand("submit", "Submit a mesh to a knitd server (streams the upload)");
  R->submit->add_option("mesh", R->mesh, "mesh file (.obj, .off, .ply, .stl)")->required();
  R->submit->add_option("--params", R->params, "design parameters: JSON text or @FILE (size_mm, stitch_width, ...)");
  R->submit->add_option("--size", R->size_mm, "shortcut for params size_mm");
  R->submit->add_option("--machine", R->machine, "machine profile to compile for (default: the server's)");
  R->submit->add_option("--format", R->format, "mesh format if the extension does not say");
  R->submit->add_option("--idempotency-key", R->idem, "the same key gives the same job");
  R->submit->add_option("--customer-ref", R->cref, "the storefront's order reference");
  R->submit->add_flag("--wait", R->wait, "wait (with progress) until the job is ready or failed");
  R->submit->add_option("-o,--output", R->outdir, "with --wait: download the artifacts into this folder");
  R->submit->add_option("--retry-seconds", R->retry_seconds, "with --wait: keep reconnecting this long if the server goes away");
  common(R->submit);
  R->status = app.add_subcommand("status", "Show a job on the server");
  R->status->add_option("id", R->id, "job id")->required();
  common(R->status);
  R->watch = app.add_subcommand("watch", "Follow a job's events until it ends");
  R->watch->add_option("id", R->id, "job id")->required();
  R->watch->add_option("--after", R->after, "resume after this event sequence number");
  R->watch->add_option("--retry-seconds", R->retry_seconds, "keep reconnecting this long if the server goes away");
  common(R->watch);
  R->list = app.add_subcommand("list", "List jobs on the server");
  R->list->add_option("--state", R->state, "only jobs in this state");
  R->list->add_option("--limit", R->limit, "page size (default 50)");
  R->list->add_option("--page", R->page, "page token from the previous page");
  common(R->list);
  R->cancel = app.add_subcommand("cancel", "Cancel a job");
  R->cancel->add_option("id", R->id, "job id")->required();
  R->cancel->add_option("--reason", R->reason, "why");
  common(R->cancel);
  R->get = app.add_subcommand("get", "Download a job's artifacts");
  R->get->add_option("id", R->id, "job id")->required();
  R->get->add_option("--name", R->names, "artifact name (repeatable; default all)");
  R->get->add_option("--machine", R->machine, "machine of machine-specific artifacts (default the job's)");
  R->get->add_option("-o,--output", R->outdir, "folder (default .)");
  R->get->add_option("--previews", R->previews_dir, "download just the previews (pattern.svg/.png, timeline.svg, yarn.glb) into this folder")
      ->excludes("--name");
  common(R->get);
  R->quote = app.add_subcommand("quote", "Yarn length and machine time of a compiled job");
  R->quote->add_option("id", R->id, "job id")->required();
  R->quote->add_option("--machine", R->machine, "machine profile (default the job's)");
  common(R->quote);
  R->shop = app.add_subcommand("shop", "Knitting-shop calls: register, poll, claim, renew, report, release");
  R->shop->require_subcommand(1);
  R->s_register = R->shop->add_subcommand("register", "Register a machine");
  R->s_register->add_option("name", R->name, "the shop's name for it")->required();
  R->s_register->add_option("--profile", R->profile,
                            "machine profile: built in (swg091n2, kniterate, ideal) or one defined before");
  R->s_register->add_option("--profile-file", R->profile_file,
                            "define a new machine profile from this JSON file (the format of run --machine FILE)");
  common(R->s_register);
  R->s_poll = R->shop->add_subcommand("poll", "Jobs ready for a machine");
  R->s_poll->add_option("--machine", R->machine_id, "machine id")->required();
  R->s_poll->add_option("--limit", R->limit, "at most this many");
  R->s_poll->add_flag("--all-machines", R->all_machines,
                      "also designed jobs and jobs ready for other profiles (claiming one queues its compile)");
  common(R->s_poll);
  R->s_claim = R->shop->add_subcommand("claim", "Claim a ready job for a machine");
  R->s_claim->add_option("job", R->id, "job id")->required();
  R->s_claim->add_option("--machine", R->machine_id, "machine id")->required();
  R->s_claim->add_option("--lease-ms", R->lease_ms, "claim lease (default 10 minutes)");
  common(R->s_claim);
  R->s_renew = R->shop->add_subcommand("renew", "Renew a claim");
  R->s_renew->add_option("claim", R->id, "claim id")->required();
  R->s_renew->add_option("--lease-ms", R->lease_ms, "new lease from now");
  common(R->s_renew);
  R->s_report = R->shop->add_subcommand("report", "Report fabrication: knitting, done or failed");
  R->s_report->add_option("claim", R->id, "claim id")->required();
  R->s_report->add_option("--status", R->status_s, "knitting|done|failed")->required()->check(CLI::IsMember({"knitting", "done", "failed"}));
  R->s_report->add_option("--message", R->message, "the reason, for failed");
  common(R->s_report);
  R->s_release = R->shop->add_subcommand("release", "Give a claimed job back to the queue");
  R->s_release->add_option("claim", R->id, "claim id")->required();
  R->s_release->add_option("--reason", R->reason, "why");
  common(R->s_release);
  R->keys = app.add_subcommand("keys", "API keys on the server (admin key): create, revoke, list");
  R->keys->require_subcommand(1);
  R->k_create = R->keys->add_subcommand("create", "Create a key; prints its secret once");
  R->k_create->add_option("--role", R->role, "storefront, shop, worker or admin")->required();
  R->k_create->add_option("--name", R->name, "a name for it");
  common(R->k_create);
  R->k_revoke = R->keys->add_subcommand("revoke", "Revoke a key");
  R->k_revoke->add_option("id", R->id, "key id (from keys list)")->required();
  common(R->k_revoke);
  R->k_list = R->keys->add_subcommand("list", "List keys");
  common(R->k_list);
  R->health = app.add_subcommand("health", "Ask the server's gRPC health service (exit 0 when SERVING)");
  common(R->health);
  return rc;
}

std::optional<int> run_remote_command(RemoteCommands& rc) {
  if (*rc.submit) return run_submit(rc);
  if (*rc.status) return run_status(rc);
  if (*rc.watch) {
    Client cl(rc.conn);
    return follow(cl, rc, rc.id, rc.after, {pb::DONE, pb::FAILED, pb::CANCELLED}, true);
  }
  if (*rc.list) return run_list(rc);
  if (*rc.cancel) return run_cancel(rc);
  if (*rc.get) return run_get_impl(rc, false);
  if (*rc.quote) return run_quote(rc);
  if (*rc.shop) return run_shop(rc);
  if (*rc.health) return run_health(rc);
  if (*rc.keys) return run_keys(rc);
  return std::nullopt;
}

}  // namespace knitd::cli
