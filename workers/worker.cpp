#include "workers/worker.hpp"
#include "workers/previews.hpp"

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>

#include "core/asm/face_library.hpp"
#include "core/knitout/machine_profile.hpp"
#include "core/pipeline_run.hpp"

namespace knitd::workers {

namespace {

using namespace std::chrono_literals;
using storage::Principal;
using storage::TaskKind;

bool retryable(ErrorCode c) {
  switch (c) {
    case ErrorCode::InvalidArgument:
    case ErrorCode::NotFound:
    case ErrorCode::Unsupported:
    case ErrorCode::PermissionDenied:
      return false;
    default:
      return true;
  }
}

// Heartbeats a lease from its own thread while a stage runs, carrying the
// stage's latest progress; notices cancellation and lost leases.
class Heartbeater {
 public:
  Heartbeater(TaskSource& src, const storage::TaskLease& lease, Millis lease_ms, std::string stage)
      : src_(src), lease_(lease), lease_ms_(lease_ms), stage_(std::move(stage)) {
    interval_ = std::chrono::milliseconds(std::clamp<Millis>(lease_ms / 3, 50, 1000));
    thread_ = std::thread([this] { run(); });
  }
  ~Heartbeater() { finish(); }
  void finish() {
    {
      std::lock_guard lk(mu_);
      done_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
  }
  // The stage's Progress callback body.
  void progress(double f, std::string_view msg) {
    std::lock_guard lk(mu_);
    fraction_ = f;
    message_ = std::string(msg);
    fresh_ = true;
  }
  bool cancelled() const { return cancelled_.load(); }
  bool lost() const { return lost_.load(); }

 private:
  void run() {
    std::unique_lock lk(mu_);
    while (!done_) {
      cv_.wait_for(lk, interval_, [&] { return done_; });
      if (done_) break;
      double f = fresh_ ? fraction_ : -1;
      std::string m = message_;
      fresh_ = false;
      lk.unlock();
      auto r = src_.heartbeat(lease_, lease_ms_, f, stage_, m);
      lk.lock();
      if (!r) {
        if (r.error().code == ErrorCode::Conflict || r.error().code == ErrorCode::NotFound) lost_ = true;
        // Other errors (server briefly unreachable): keep trying until the lease runs out.
      } else if (r->cancelled) {
        cancelled_ = true;
      }
      if (lost_ || cancelled_) break;
    }
  }
  TaskSource& src_;
  storage::TaskLease lease_;
  Millis lease_ms_;
  std::string stage_;
  std::chrono::milliseconds interval_;
  std::mutex mu_;
  std::condition_variable cv_;
  bool done_ = false;
  double fraction_ = -1;
  std::string message_;
  bool fresh_ = false;
  std::atomic<bool> cancelled_{false}, lost_{false};
  std::thread thread_;
};

std::string describe(const LeasedTask& t) {
  std::string s = std::string(storage::to_string(t.task.kind)) + " task " + std::to_string(t.task.id) + " of job " +
                  std::to_string(t.job.id);
  if (!t.task.machine.empty()) s += " for " + t.task.machine;
  return s + " (attempt " + std::to_string(t.lease.attempt) + ")";
}

}  // namespace

std::string process_tag() {
  char host[256] = {0};
  if (gethostname(host, sizeof host - 1) != 0) std::snprintf(host, sizeof host, "host");
  return std::string(host) + "-" + std::to_string(getpid());
}

// --- LocalTaskSource ---------------------------------------------------------

Expected<LeasedTask> describe_leased(storage::Store& store, const storage::Task& task) {
  LeasedTask t;
  t.task = task;
  t.lease = {task.id, task.worker, task.attempts};
  auto job = store.get_job(Principal::service(), task.job_id);
  if (!job) return job.error();
  t.job = std::move(*job);
  if (task.kind == TaskKind::Compile) {
    auto arts = store.list_artifacts(Principal::service(), task.job_id);
    if (!arts) return arts.error();
    for (const auto& a : *arts)
      if (a.name == "asm.json" && a.machine.empty()) t.asm_sha256 = a.sha256;
    if (!knitout::builtin_profile(task.machine)) {
      auto json = store.machine_profile_json(task.machine);
      if (!json) return json.error();
      if (!*json) return make_error(ErrorCode::NotFound, "machine profile '" + task.machine + "' is not defined");
      t.machine_profile_json = std::move(**json);
    }
  } else if (task.kind == TaskKind::Design) {
    auto prev = store.find_reusable(t.job.mesh_sha256, t.job.params_hash);
    if (prev && *prev && (*prev)->id != t.job.id) {
      auto arts = store.list_artifacts(Principal::service(), (*prev)->id);
      if (arts)
        for (const auto& a : *arts)
          if (a.machine.empty()) t.reusable.push_back({a.name, a.sha256, ""});
      // A reusable design must have its stitch mesh, else design afresh.
      bool has_asm = false;
      for (const auto& a : t.reusable) has_asm |= a.name == "asm.json";
      if (!has_asm) t.reusable.clear();
    }
  }
  return t;
}

Expected<knitout::MachineProfile> resolve_profile(storage::Store& store, std::string_view name) {
  if (auto p = knitout::builtin_profile(name)) return p;
  auto json = store.machine_profile_json(name);
  if (!json) return json.error();
  if (!*json) {
    std::string known;
    for (const auto& n : knitout::builtin_profile_names()) known += (known.empty() ? "" : ", ") + n;
    if (auto defined = store.list_machine_profiles())
      for (const auto& n : *defined) known += ", " + n;
    return make_error(ErrorCode::NotFound, "unknown machine profile '" + std::string(name) + "' (known: " + known + ")");
  }
  return knitout::parse_machine_profile(**json, "machine profile " + std::string(name));
}

Expected<std::optional<LeasedTask>> LocalTaskSource::lease(const std::string& worker, Millis lease_ms,
                                                          Millis wait_ms, std::span<const storage::TaskKind> kinds) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(wait_ms);
  for (;;) {
    std::uint64_t gen;
    {
      std::lock_guard lk(mu_);
      if (interrupted_) return std::optional<LeasedTask>{};
      gen = generation_;
    }
    auto r = store_.lease_task(worker, kinds, lease_ms);
    if (!r) return r.error();
    if (*r) {
      auto t = describe_leased(store_, **r);
      if (!t) {
        storage::TaskLease l{(*r)->id, worker, (*r)->attempts};
        (void)store_.fail_task(l, "cannot prepare the task: " + t.error().message, retryable(t.error().code));
        return t.error();
      }
      return std::optional<LeasedTask>(std::move(*t));
    }
    std::unique_lock lk(mu_);
    auto now = std::chrono::steady_clock::now();
    if (now >= until) return std::optional<LeasedTask>{};
    auto next = std::min(until, now + std::chrono::milliseconds(poll_ms_));
    cv_.wait_until(lk, next, [&] { return interrupted_ || generation_ != gen; });
  }
}

void LocalTaskSource::notify() {
  {
    std::lock_guard lk(mu_);
    ++generation_;
  }
  cv_.notify_all();
}

void LocalTaskSource::interrupt() {
  {
    std::lock_guard lk(mu_);
    interrupted_ = true;
  }
  cv_.notify_all();
}

Expected<HeartbeatResult> LocalTaskSource::heartbeat(const storage::TaskLease& lease, Millis lease_ms,
                                                     double fraction, const std::string& stage,
                                                     const std::string& message) {
  auto r = store_.heartbeat_task(lease, lease_ms);
  if (!r) {
    if (r.error().code == ErrorCode::Cancelled) return HeartbeatResult{true};
    return r.error();
  }
  if (fraction >= 0) {
    auto p = store_.report_progress(lease, std::min(1.0, fraction), stage, message);
    if (!p && p.error().code == ErrorCode::Cancelled) return HeartbeatResult{true};
  }
  return HeartbeatResult{false};
}

Expected<bool> LocalTaskSource::complete(const storage::TaskLease& lease, const storage::TaskCompletion& done) {
  auto r = store_.complete_task(lease, done);
  if (!r) return r.error();
  notify();  // follow-up tasks
  return true;
}

Expected<bool> LocalTaskSource::fail(const storage::TaskLease& lease, const std::string& reason, bool retry) {
  auto r = store_.fail_task(lease, reason, retry);
  if (!r) return r.error();
  if (retry) notify();
  return true;
}

Expected<std::string> LocalTaskSource::get_blob(const std::string& sha256) {
  auto rd = store_.open_blob(sha256);
  if (!rd) return rd.error();
  std::string out;
  out.reserve(static_cast<std::size_t>((*rd)->size()));
  std::byte buf[1 << 16];
  for (;;) {
    auto n = (*rd)->read(buf);
    if (!n) return n.error();
    if (*n == 0) break;
    out.append(reinterpret_cast<const char*>(buf), *n);
  }
  return out;
}

Expected<std::string> LocalTaskSource::put_blob(const std::string& bytes) {
  auto w = store_.create_blob();
  if (!w) return w.error();
  for (std::size_t off = 0; off < bytes.size(); off += 1 << 20) {
    auto r = (*w)->write(std::string_view(bytes).substr(off, 1 << 20));
    if (!r) return r.error();
  }
  auto info = (*w)->commit();
  if (!info) return info.error();
  return info->sha256;
}

// --- running one task ----------------------------------------------------------

std::string run_task(TaskSource& src, const LeasedTask& t, const WorkerOptions& opt, const std::atomic<bool>& stop) {
  const std::string what = describe(t);
  auto give_up = [&](const Error& e) {
    const bool retry = retryable(e.code);
    auto r = src.fail(t.lease, e.to_string(), retry);
    std::string s = what + ": failed (" + (retry ? "retryable" : "final") + "): " + e.to_string();
    if (!r) s += "; could not report it: " + r.error().message;
    return s;
  };
  auto finish = [&](const storage::TaskCompletion& c, const std::string& ok) {
    auto r = src.complete(t.lease, c);
    if (!r) return what + ": finished but not recorded: " + r.error().message;
    return what + ": " + ok;
  };

  if (t.task.kind == TaskKind::Preview) {
    // No preview stage yet: complete with nothing so the queue moves on.
    return finish({}, "no preview renderer yet; completed empty");
  }
  storage::TaskCompletion done;
  if (t.task.kind == TaskKind::Design && !t.job.machine.empty())
    done.follow_ups.push_back({TaskKind::Compile, t.job.machine, t.task.max_attempts});

  if (t.task.kind == TaskKind::Design && !t.reusable.empty()) {
    done.artifacts = t.reusable;
    return finish(done, "reused an identical design (" + std::to_string(t.reusable.size()) + " artifacts)");
  }

  // Everything below runs a stage under a heartbeat.
  Heartbeater hb(src, t.lease, opt.lease_ms, storage::to_string(t.task.kind));
  Progress progress = [&](double f, std::string_view msg) {
    hb.progress(f, msg);
    return !(hb.cancelled() || hb.lost() || stop.load());
  };
  auto stopped = [&]() -> std::optional<std::string> {
    if (hb.lost()) return what + ": lease lost; dropped";
    if (hb.cancelled()) return what + ": job cancelled; stopped";
    if (stop.load()) {
      auto r = src.fail(t.lease, "the worker stopped (draining); retried elsewhere", true);
      return what + ": handed back (worker stopping)" + (r ? "" : ": " + r.error().message);
    }
    return std::nullopt;
  };
  auto params = pipeline::parse_design_params(t.job.params);
  if (!params) return hb.finish(), give_up(params.error());
  const auto& lib = stitchmesh::builtin_library();
  std::vector<std::pair<std::string, std::string>> outputs;  // name, bytes
  std::string machine;
  PreviewOutputs previews;

  if (t.task.kind == TaskKind::Design) {
    auto bytes = src.get_blob(t.job.mesh_sha256);
    if (!bytes) return hb.finish(), give_up(bytes.error());
    auto fmt = mesh::format_from_name("mesh." + t.job.mesh_format);
    if (!fmt) return hb.finish(), give_up(make_error(ErrorCode::InvalidArgument, "unknown mesh format '" + t.job.mesh_format + "'"));
    pipeline::DesignOptions dopt;
    dopt.max_faces = opt.max_faces;
    auto d = pipeline::design({reinterpret_cast<const std::byte*>(bytes->data()), bytes->size()}, *fmt,
                              "mesh." + t.job.mesh_format, *params, lib, dopt, progress);
    if (!d) {
      hb.finish();
      if (d.error().code == ErrorCode::Cancelled)
        if (auto s = stopped()) return *s;
      return give_up(d.error());
    }
    auto a = pipeline::design_artifacts(*d, lib);
    if (!a) return hb.finish(), give_up(a.error());
    outputs = {{"asm.json", std::move(a->asm_json)},
               {"knitgraph.json", std::move(a->knitgraph_json)},
               {"traced.st", std::move(a->traced_st)},
               {"yarn.obj", std::move(a->yarn_obj)},
               {"design.json", std::move(a->design_json)}};
    previews = design_previews(*d->stitch_mesh, lib);
  } else {
    machine = t.task.machine;
    if (t.asm_sha256.empty())
      return hb.finish(), give_up(make_error(ErrorCode::NotFound, "job " + std::to_string(t.job.id) + " has no asm.json to compile"));
    auto profile = t.machine_profile_json.empty()
                       ? knitout::builtin_profile(machine)
                       : knitout::parse_machine_profile(t.machine_profile_json, "machine profile " + machine);
    if (!profile) return hb.finish(), give_up(profile.error());
    auto text = src.get_blob(t.asm_sha256);
    if (!text) return hb.finish(), give_up(text.error());
    auto sm = stitchmesh::read_json(*text, "asm.json");
    if (!sm) return hb.finish(), give_up(sm.error());
    auto r = pipeline::compile(*sm, lib, *profile, *params, progress);
    if (!r) {
      hb.finish();
      if (r.error().code == ErrorCode::Cancelled)
        if (auto s = stopped()) return *s;
      return give_up(r.error());
    }
    previews = compile_previews(r->text, *profile);
    outputs = {{"program.k", std::move(r->text)}, {"report.json", pipeline::program_report_json(*r, machine)}};
  }
  hb.finish();
  if (auto s = stopped()) return *s;
  for (auto& f : previews.files) outputs.push_back(std::move(f));
  for (auto& [name, bytes] : outputs) {
    auto sha = src.put_blob(bytes);
    if (!sha) return give_up(sha.error());
    done.artifacts.push_back({name, *sha, machine});
  }
  std::string note;
  for (const auto& s : previews.skipped) note += "; preview left out: " + s;
  return finish(done, "done (" + std::to_string(outputs.size()) + " artifacts)" + note);
}

// --- the pool -------------------------------------------------------------------

WorkerPool::WorkerPool(TaskSource& source, std::string name_prefix, int threads, WorkerOptions options)
    : source_(source), prefix_(std::move(name_prefix)), opt_(std::move(options)) {
  if (threads <= 0) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  n_ = threads;
}

WorkerPool::~WorkerPool() {
  if (!threads_.empty()) stop(0);
}

void WorkerPool::start() {
  if (leasing_.exchange(true)) return;
  stop_ = false;
  slots_.assign(static_cast<std::size_t>(n_), Slot{});
  for (int i = 0; i < n_; ++i) threads_.emplace_back([this, i] { loop(i); });
}

bool WorkerPool::stop(Millis grace_ms) {
  leasing_ = false;
  if (threads_.empty()) return false;
  auto wait_idle = [&](Millis ms) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(ms);
    while (busy_.load() > 0 && std::chrono::steady_clock::now() < until) std::this_thread::sleep_for(20ms);
  };
  wait_idle(grace_ms);
  stop_ = true;
  wait_idle(1000);
  bool abandoned = false;
  {
    std::lock_guard lk(slots_mu_);
    for (auto& s : slots_)
      if (s.lease && !s.abandoned) {
        s.abandoned = true;
        abandoned = true;
        (void)source_.fail(*s.lease, "the worker stopped (draining) inside a stage; retried elsewhere", true);
        if (opt_.log) opt_.log("task " + std::to_string(s.lease->task_id) + ": handed back (worker stopping, stage still running)");
      }
  }
  for (std::size_t i = 0; i < threads_.size(); ++i) {
    bool stuck;
    {
      std::lock_guard lk(slots_mu_);
      stuck = slots_[i].abandoned;
    }
    if (stuck) threads_[i].detach();
    else if (threads_[i].joinable()) threads_[i].join();
  }
  threads_.clear();
  return abandoned;
}

void WorkerPool::loop(int index) {
  const std::string name = prefix_ + "-" + std::to_string(index);
  if (opt_.nice > 0) (void)setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), opt_.nice);
  while (leasing_.load()) {
    auto t = source_.lease(name, opt_.lease_ms, opt_.wait_ms, opt_.kinds);
    if (!t) {
      if (opt_.log) opt_.log(name + ": cannot lease: " + t.error().to_string());
      for (int i = 0; i < 20 && leasing_.load(); ++i) std::this_thread::sleep_for(50ms);
      continue;
    }
    if (!*t) continue;
    if (!leasing_.load()) {
      // Leased just as the pool stopped: hand it straight back.
      (void)source_.fail((*t)->lease, "the worker stopped before starting; retried", true);
      break;
    }
    {
      std::lock_guard lk(slots_mu_);
      slots_[static_cast<std::size_t>(index)].lease = (*t)->lease;
    }
    ++busy_;
    std::string outcome = run_task(source_, **t, opt_, stop_);
    bool abandoned;
    {
      std::lock_guard lk(slots_mu_);
      auto& slot = slots_[static_cast<std::size_t>(index)];
      abandoned = slot.abandoned;
      slot.lease.reset();
    }
    if (abandoned) return;  // stop() handed the task back and left this thread; touch nothing more
    --busy_;
    ++done_;
    if (opt_.log) opt_.log(name + ": " + outcome);
  }
}

}  // namespace knitd::workers
