// workers/: the code that runs pipeline stages for jobs.
//
// A worker leases a task (design or compile) from a TaskSource, runs the
// stage with pipeline_run.hpp, heartbeats while it runs (carrying the
// stage's progress), and completes the task with its artifacts, or fails
// it. Two sources: the Store itself (the in-process pool inside knitd) and
// a knitd server over gRPC (knitd-worker, remote_source.hpp). The job state
// machine itself is the Store's (storage.hpp): leasing and completing
// tasks move the job; expired leases are requeued or failed by the Store.
//
// Cancellation: a heartbeat that finds the job cancelled sets the task's
// cancel flag; the stage's Progress callback returns false at its next call
// and the stage stops with ErrorCode::Cancelled. The worker then drops the
// task (the Store already cancelled it). Stopping the pool does the same for
// running stages and hands their tasks back (fail, retryable).
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "core/common/expected.hpp"
#include "core/knitout/machine_profile.hpp"
#include "storage/storage.hpp"

namespace knitd::workers {

using storage::Millis;

// A leased task with what it needs to run.
struct LeasedTask {
  storage::Task task;
  storage::TaskLease lease;
  storage::Job job;
  std::string asm_sha256;  // compile: the job's asm.json blob
  // design: artifacts of a finished design of the same mesh bytes and
  // parameters (Store::find_reusable); non-empty means "reuse, do not run".
  std::vector<storage::ArtifactRef> reusable;
  // compile for a shop-defined machine profile: its JSON definition ("" for
  // a built-in profile).
  std::string machine_profile_json;
};

struct HeartbeatResult {
  bool cancelled = false;  // the job was cancelled: stop, do not complete
};

// What a worker needs from the service.
class TaskSource {
 public:
  virtual ~TaskSource() = default;
  // The next task of one of `kinds` (empty: any), waiting up to wait_ms for
  // one (0: do not wait).
  virtual Expected<std::optional<LeasedTask>> lease(const std::string& worker, Millis lease_ms, Millis wait_ms,
                                                    std::span<const storage::TaskKind> kinds = {}) = 0;
  // Extends the lease; with fraction >= 0 also records progress. Conflict:
  // the lease is lost (expired and handed on): stop without completing.
  virtual Expected<HeartbeatResult> heartbeat(const storage::TaskLease& lease, Millis lease_ms, double fraction,
                                              const std::string& stage, const std::string& message) = 0;
  virtual Expected<bool> complete(const storage::TaskLease& lease, const storage::TaskCompletion& done) = 0;
  virtual Expected<bool> fail(const storage::TaskLease& lease, const std::string& reason, bool retryable) = 0;
  // Blobs, whole (meshes are bounded by the upload limit; artifacts are texts).
  virtual Expected<std::string> get_blob(const std::string& sha256) = 0;
  virtual Expected<std::string> put_blob(const std::string& bytes) = 0;  // returns the sha256
};

// The Store as a task source (the in-process pool). lease() polls the store
// every poll_ms while waiting, or sooner after notify().
class LocalTaskSource : public TaskSource {
 public:
  explicit LocalTaskSource(storage::Store& store, Millis poll_ms = 200) : store_(store), poll_ms_(poll_ms) {}
  Expected<std::optional<LeasedTask>> lease(const std::string& worker, Millis lease_ms, Millis wait_ms,
                                            std::span<const storage::TaskKind> kinds = {}) override;
  Expected<HeartbeatResult> heartbeat(const storage::TaskLease& lease, Millis lease_ms, double fraction,
                                      const std::string& stage, const std::string& message) override;
  Expected<bool> complete(const storage::TaskLease& lease, const storage::TaskCompletion& done) override;
  Expected<bool> fail(const storage::TaskLease& lease, const std::string& reason, bool retryable) override;
  Expected<std::string> get_blob(const std::string& sha256) override;
  Expected<std::string> put_blob(const std::string& bytes) override;
  // Wakes waiting lease() calls (a job was submitted, a task queued).
  void notify();
  // Makes waiting lease() calls return now (shutdown).
  void interrupt();

 private:
  storage::Store& store_;
  Millis poll_ms_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::uint64_t generation_ = 0;
  bool interrupted_ = false;
};

// Builds the LeasedTask for a task the store just leased (job, asm blob,
// reusable artifacts). Shared by LocalTaskSource and the server's
// WorkerService.
Expected<LeasedTask> describe_leased(storage::Store& store, const storage::Task& task);

// A machine profile by name: a built-in one, else the definition a shop
// registered (Store::machine_profile_json). NotFound names the known ones.
Expected<knitout::MachineProfile> resolve_profile(storage::Store& store, std::string_view name);

struct WorkerOptions {
  Millis lease_ms = 30'000;       // task lease; heartbeats every lease_ms / 3 (at most each second)
  Millis wait_ms = 1'000;         // how long one lease() call waits for work
  std::size_t max_faces = 2'000'000;
  std::vector<storage::TaskKind> kinds;  // task kinds to lease; empty: any
  // Worker threads run at this nice level (Linux: per thread), so API calls
  // served by the same process keep their latency while stages run.
  int nice = 19;
  std::function<void(const std::string& line)> log;  // one line per task event; may be empty
};

// Runs one leased task to its end (complete, fail, or dropped on cancel or
// lost lease). `stop` asks a running stage to give up (the task is handed
// back, retryable). Returns a one-line description of the outcome.
std::string run_task(TaskSource& source, const LeasedTask& t, const WorkerOptions& options,
                     const std::atomic<bool>& stop);

// A pool of worker threads over one source.
class WorkerPool {
 public:
  // threads 0: one per core.
  WorkerPool(TaskSource& source, std::string name_prefix, int threads, WorkerOptions options);
  ~WorkerPool();
  void start();
  // Stops leasing; running stages may finish for grace_ms, then are asked
  // to stop (their tasks handed back). A stage that does not stop within a
  // further second (one inside a step without progress calls, such as a
  // matrix factorisation) has its task handed back by stop() itself and its
  // thread is left running, detached: returns true if that happened, and
  // the process should then exit without running destructors (std::_Exit).
  bool stop(Millis grace_ms);
  int threads() const { return n_; }
  int busy() const { return busy_.load(); }
  std::uint64_t tasks_done() const { return done_.load(); }

 private:
  void loop(int index);
  struct Slot {
    std::optional<storage::TaskLease> lease;  // the task running, if any
    bool abandoned = false;                   // handed back by stop(); do not report
  };
  TaskSource& source_;
  std::mutex slots_mu_;
  std::vector<Slot> slots_;
  std::string prefix_;
  int n_;
  WorkerOptions opt_;
  std::vector<std::thread> threads_;
  std::atomic<bool> leasing_{false};
  std::atomic<bool> stop_{false};
  std::atomic<int> busy_{0};
  std::atomic<std::uint64_t> done_{0};
};

// "host-pid", for worker names.
std::string process_tag();

}  // namespace knitd::workers
