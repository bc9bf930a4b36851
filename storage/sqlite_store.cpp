// The SQLite backend of storage::Store.
//
// Connections: a pool. A call takes a free connection (opening a new one if
// none is free) and gives it back when it returns, so there are as many
// connections as calls that ever ran at the same time; each connection has
// its own prepared-statement cache. Reads run concurrently (WAL readers do
// not block the writer or each other). Writes queue inside the process and
// are group-committed (see write()), so threads wait on a condition variable
// instead of polling SQLite's busy handler, and concurrent writes share one
// fsync; the batch's BEGIN IMMEDIATE waits up to busy_timeout for writers
// in other processes.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <condition_variable>
#include <functional>
#include <mutex>

#include "storage/blob_files.hpp"
#include "storage/hash.hpp"
#include "storage/schema.hpp"
#include "storage/sqlite.hpp"
#include "storage/storage.hpp"

#define TRY(var, expr)                        \
  auto var##_res = (expr);                    \
  if (!var##_res) return var##_res.error();   \
  auto& var = *var##_res
#define TRY_OK(expr)                          \
  do {                                        \
    auto try_ok_res_ = (expr);                \
    if (!try_ok_res_) return try_ok_res_.error(); \
  } while (0)

namespace knitd::storage {

int latest_schema_version() { return migrations().back().version; }

namespace {

using sql::Conn;
using sql::Stmt;
using sql::Tx;

Error conflict(std::string msg) { return make_error(ErrorCode::Conflict, "storage: " + std::move(msg)); }
Error not_found(std::string msg) { return make_error(ErrorCode::NotFound, "storage: " + std::move(msg)); }
Error denied(std::string msg) { return make_error(ErrorCode::PermissionDenied, "storage: " + std::move(msg)); }
Error invalid(std::string msg) { return make_error(ErrorCode::InvalidArgument, "storage: " + std::move(msg)); }
Error corrupt(const std::string& what) {
  return make_error(ErrorCode::Internal, "storage: unexpected value in the database: " + what);
}

Millis system_now() {
  using namespace std::chrono;
  return duration_cast<milliseconds>(system_clock::now().time_since_epoch()).count();
}

const std::string kJobCols =
    "id, owner, state, mesh_sha256, mesh_format, params, params_hash, machine, idempotency_key, "
    "claimed_by, claim_id, error, created_at, updated_at, customer_ref";
const std::string kTaskCols =
    "id, job_id, kind, machine, state, attempts, max_attempts, worker, lease_deadline, last_error, "
    "created_at, updated_at";
const std::string kClaimCols = "id, job_id, shop, machine_id, state, deadline, created_at, updated_at";
const std::string kKeyCols = "id, name, role, prefix, created_at, revoked_at";

Expected<Job> read_job(const Stmt& s) {
  Job j;
  j.id = s.i64(0);
  j.owner = s.i64(1);
  auto st = parse_job_state(s.text(2));
  if (!st) return corrupt("job state '" + s.text(2) + "'");
  j.state = *st;
  j.mesh_sha256 = s.text(3);
  j.mesh_format = s.text(4);
  j.params = s.text(5);
  j.params_hash = s.text(6);
  j.machine = s.text(7);
  j.idempotency_key = s.text(8);
  j.claimed_by = s.i64(9);
  j.claim_id = s.i64(10);
  j.error = s.text(11);
  j.created_at = s.i64(12);
  j.updated_at = s.i64(13);
  j.customer_ref = s.text(14);
  return j;
}

Expected<Task> read_task(const Stmt& s) {
  Task t;
  t.id = s.i64(0);
  t.job_id = s.i64(1);
  auto k = parse_task_kind(s.text(2));
  auto st = parse_task_state(s.text(4));
  if (!k || !st) return corrupt("task kind/state '" + s.text(2) + "'/'" + s.text(4) + "'");
  t.kind = *k;
  t.machine = s.text(3);
  t.state = *st;
  t.attempts = s.i32(5);
  t.max_attempts = s.i32(6);
  t.worker = s.text(7);
  t.lease_deadline = s.i64(8);
  t.last_error = s.text(9);
  t.created_at = s.i64(10);
  t.updated_at = s.i64(11);
  return t;
}

Expected<Claim> read_claim(const Stmt& s) {
  Claim c;
  c.id = s.i64(0);
  c.job_id = s.i64(1);
  c.shop = s.i64(2);
  c.machine_id = s.i64(3);
  auto st = parse_claim_state(s.text(4));
  if (!st) return corrupt("claim state '" + s.text(4) + "'");
  c.state = *st;
  c.deadline = s.i64(5);
  c.created_at = s.i64(6);
  c.updated_at = s.i64(7);
  return c;
}

Expected<ApiKey> read_key(const Stmt& s) {
  ApiKey k;
  k.id = s.i64(0);
  k.name = s.text(1);
  auto r = parse_role(s.text(2));
  if (!r) return corrupt("role '" + s.text(2) + "'");
  k.role = *r;
  k.prefix = s.text(3);
  k.created_at = s.i64(4);
  if (!s.is_null(5)) k.revoked_at = s.i64(5);
  return k;
}

// SQL condition selecting the jobs `who` may see; binds :who when present.
std::string visible_clause(const Principal& who) {
  switch (who.role) {
    case Role::Storefront: return "owner = :who";
    case Role::Shop: return "(state = 'ready' OR claimed_by = :who)";
    case Role::Worker:
    case Role::Admin: return "1";
  }
  return "0";
}

std::string in_list(const std::vector<std::string>& names) {
  std::string out = "(";
  for (std::size_t i = 0; i < names.size(); ++i) out += (i ? ",'" : "'") + names[i] + "'";
  return out + ")";
}

// The job state a task kind needs when leased, and the one it moves to.
bool lease_moves_job(TaskKind k, JobState from, JobState& to) {
  if (k == TaskKind::Design && from == JobState::Received) { to = JobState::Designing; return true; }
  if (k == TaskKind::Compile && (from == JobState::Designed || from == JobState::Ready)) {
    to = JobState::Compiling;
    return true;
  }
  return false;
}
// Whether a queued task can be leased now, given its job's state.
enum class Readiness { Run, Wait, Drop };
Readiness readiness(TaskKind k, JobState s) {
  if (is_terminal(s)) return (k == TaskKind::Preview && s == JobState::Done) ? Readiness::Run : Readiness::Drop;
  switch (k) {
    case TaskKind::Design:
      return (s == JobState::Received || s == JobState::Designing) ? Readiness::Run : Readiness::Drop;
    case TaskKind::Compile:
      // One compile at a time per job; before the design is done, or while
      // a shop holds the job, compile tasks wait.
      return (s == JobState::Designed || s == JobState::Ready) ? Readiness::Run : Readiness::Wait;
    case TaskKind::Preview: return Readiness::Run;
  }
  return Readiness::Drop;
}

// Lease durations: positive, at most 30 days (so deadlines cannot overflow).
constexpr Millis kMaxLeaseMs = 30LL * 24 * 3600 * 1000;
constexpr const char* kLeaseRange = "a lease duration must be 1 ms to 30 days";
bool valid_lease(Millis ms) { return ms > 0 && ms <= kMaxLeaseMs; }

class SqliteStore;

// A connection borrowed from the pool.
class PooledConn {
 public:
  PooledConn(SqliteStore* s, std::unique_ptr<Conn> c) : s_(s), c_(std::move(c)) {}
  PooledConn(PooledConn&&) = default;
  PooledConn(const PooledConn&) = delete;
  PooledConn& operator=(const PooledConn&) = delete;
  PooledConn& operator=(PooledConn&&) = delete;
  ~PooledConn();
  Conn& operator*() { return *c_; }
  Conn* operator->() { return c_.get(); }

 private:
  SqliteStore* s_;
  std::unique_ptr<Conn> c_;
};

class SqliteBlobWriter;

class SqliteStore final : public Store {
 public:
  SqliteStore(std::string path, Options opt) : path_(std::move(path)), opt_(std::move(opt)) {
    if (!opt_.clock) opt_.clock = system_now;
    blobs_ = BlobFiles(opt_.blob_dir.empty() ? path_ + ".blobs" : opt_.blob_dir);
  }

  Expected<bool> init();

  void give_back(std::unique_ptr<Conn> c) {
    std::lock_guard lock(pool_mu_);
    free_.push_back(std::move(c));
  }
  const std::string& path() const { return path_; }
  BlobFiles& blob_files() { return blobs_; }
  Millis now() const { return opt_.clock(); }

  // Runs f(conn) as one atomic write and returns its result once that is
  // durable. Group commit: writes that arrive while another batch is being
  // committed are run together by one thread in one SQLite transaction, each
  // inside its own SAVEPOINT (so each is all-or-nothing on its own), and made
  // durable by one COMMIT (one fsync) for all of them.
  template <class F>
  auto write(F&& f) -> decltype(f(std::declval<Conn&>())) {
    using R = decltype(f(std::declval<Conn&>()));
    std::optional<R> result;
    WriteOp op;
    op.run = [&](Conn& c) {
      result.emplace(f(c));
      return result->has_value();
    };
    op.fail = [&](const Error& e) { result.emplace(e); };
    submit_write(op);
    return std::move(*result);
  }
  // Runs f(conn) in one read transaction (a consistent snapshot).
  template <class F>
  auto read(F&& f) -> decltype(f(std::declval<Conn&>())) {
    TRY(c, conn());
    TRY(tx, Tx::begin(*c, false));
    auto r = f(*c);
    if (!r) return r;
    TRY_OK(tx.commit());
    return r;
  }

  Expected<PooledConn> conn();

  struct WriteOp {
    std::function<bool(Conn&)> run;          // true: it succeeded
    std::function<void(const Error&)> fail;  // replaces its result with an error
    bool done = false;
  };
  void submit_write(WriteOp& op);
  void run_batch(const std::vector<WriteOp*>& batch);

  // --- Store ---
  Expected<int> schema_version() override;
  Expected<std::string> check_integrity() override;
  Expected<NewApiKey> create_api_key(std::string_view name, Role role) override;
  Expected<ApiKey> authenticate(std::string_view secret) override;
  Expected<ApiKey> revoke_api_key(KeyId id) override;
  Expected<std::vector<ApiKey>> list_api_keys() override;
  Expected<Machine> register_machine(const Principal& who, std::string_view name, std::string_view profile,
                                     std::string_view profile_json) override;
  Expected<std::optional<std::string>> machine_profile_json(std::string_view profile) override;
  Expected<std::vector<std::string>> list_machine_profiles() override;
  Expected<std::vector<Machine>> list_machines(const Principal& who) override;
  Expected<SubmitResult> submit_job(const Principal& who, const SubmitRequest& req) override;
  Expected<Job> get_job(const Principal& who, JobId id) override;
  Expected<JobPage> list_jobs(const Principal& who, const JobFilter& filter) override;
  Expected<Job> transition_job(JobId id, JobState to, std::string_view message) override;
  Expected<Job> cancel_job(const Principal& who, JobId id, std::string_view reason) override;
  Expected<std::optional<Job>> find_reusable(std::string_view mesh_sha256,
                                             std::string_view params_hash) override;
  Expected<std::vector<Event>> events_after(const Principal& who, JobId id, std::int64_t after,
                                            int limit) override;
  Expected<std::optional<Event>> current_progress(JobId id) override;
  Expected<Task> enqueue_task(JobId job, const NewTask& task) override;
  Expected<std::optional<Task>> lease_task(std::string_view worker, std::span<const TaskKind> kinds,
                                           Millis lease_ms) override;
  Expected<Task> heartbeat_task(const TaskLease& lease, Millis lease_ms) override;
  Expected<bool> report_progress(const TaskLease& lease, double fraction, std::string_view stage,
                                 std::string_view message) override;
  Expected<Task> complete_task(const TaskLease& lease, const TaskCompletion& done) override;
  Expected<Task> fail_task(const TaskLease& lease, std::string_view reason, bool retryable) override;
  Expected<Task> get_task(TaskId id) override;
  Expected<std::vector<Task>> list_tasks(JobId job) override;
  Expected<int> expire_leases() override;
  Expected<Claim> claim_job(const Principal& who, JobId job, MachineId machine, Millis lease_ms) override;
  Expected<Claim> renew_claim(const Principal& who, ClaimId claim, Millis lease_ms) override;
  Expected<Job> report_fabrication(const Principal& who, ClaimId claim, JobState to,
                                   std::string_view message) override;
  Expected<Job> release_claim(const Principal& who, ClaimId claim, std::string_view reason) override;
  Expected<Claim> get_claim(ClaimId id) override;
  Expected<std::unique_ptr<BlobWriter>> create_blob() override;
  Expected<std::unique_ptr<BlobReader>> open_blob(std::string_view sha256) override;
  Expected<std::optional<BlobInfo>> stat_blob(std::string_view sha256) override;
  Expected<Artifact> attach_artifact(JobId job, const ArtifactRef& ref) override;
  Expected<std::vector<Artifact>> list_artifacts(const Principal& who, JobId job) override;

  // Records a blob whose file is in place (used by the writer).
  Expected<BlobInfo> record_blob(const std::string& sha, std::int64_t size);

 private:
  Expected<std::unique_ptr<Conn>> open_conn();
  Expected<bool> migrate(Conn& c);

  // Helpers that run inside a caller's transaction.
  Expected<Job> load_job(Conn& c, JobId id);
  Expected<Job> load_visible_job(Conn& c, const Principal& who, JobId id);
  Expected<Task> load_task(Conn& c, TaskId id);
  Expected<Claim> load_claim(Conn& c, ClaimId id);
  Expected<bool> add_event(Conn& c, JobId job, std::string_view kind, std::optional<JobState> state,
                           double fraction, std::string_view stage, std::string_view message, Millis at);
  // Checks the state machine, updates the job and writes the "state" event.
  Expected<bool> set_state(Conn& c, Job& job, JobState to, std::string_view message, Millis at);
  Expected<Task> insert_task(Conn& c, JobId job, const NewTask& t, Millis at);
  Expected<Task> check_lease(Conn& c, const TaskLease& lease, Millis at);
  Expected<bool> fail_job_for_task(Conn& c, const Task& t, const std::string& reason, Millis at);
  Expected<bool> requeued(Conn& c, const Task& t, const std::string& why, Millis at);
  Expected<int> expire_tasks(Conn& c, Millis at);
  Expected<int> expire_claims(Conn& c, Millis at);
  Expected<Claim> check_claim(Conn& c, const Principal& who, ClaimId id, Millis at);
  Expected<bool> blob_exists(Conn& c, std::string_view sha);
  Expected<bool> attach(Conn& c, JobId job, const ArtifactRef& ref, Millis at);

  std::string path_;
  Options opt_;
  BlobFiles blobs_;
  std::mutex pool_mu_;
  std::vector<std::unique_ptr<Conn>> free_;
  std::mutex queue_mu_;
  std::condition_variable queue_cv_;
  std::vector<WriteOp*> queue_;
  bool leader_ = false;  // a thread is running a batch
};

PooledConn::~PooledConn() {
  if (c_) s_->give_back(std::move(c_));
}

Expected<PooledConn> SqliteStore::conn() {
  {
    std::lock_guard lock(pool_mu_);
    if (!free_.empty()) {
      auto c = std::move(free_.back());
      free_.pop_back();
      return PooledConn(this, std::move(c));
    }
  }
  TRY(c, open_conn());
  return PooledConn(this, std::move(c));
}

void SqliteStore::submit_write(WriteOp& op) {
  std::unique_lock lock(queue_mu_);
  queue_.push_back(&op);
  while (!op.done) {
    if (leader_) {
      queue_cv_.wait(lock);
      continue;
    }
    // Lead: take everything queued (op among it) and run it as one batch.
    leader_ = true;
    std::vector<WriteOp*> batch;
    batch.swap(queue_);
    lock.unlock();
    run_batch(batch);
    lock.lock();
    for (WriteOp* p : batch) p->done = true;
    leader_ = false;
    queue_cv_.notify_all();
  }
}

void SqliteStore::run_batch(const std::vector<WriteOp*>& batch) {
  auto fail_all = [&](const std::vector<WriteOp*>& ops, const Error& e) {
    for (WriteOp* p : ops) p->fail(e);
  };
  auto c = conn();
  if (!c) return fail_all(batch, c.error());
  auto tx = Tx::begin(**c, true);
  if (!tx) return fail_all(batch, tx.error());
  std::vector<WriteOp*> applied;
  for (std::size_t i = 0; i < batch.size(); ++i) {
    WriteOp* p = batch[i];
    if (auto sp = (*c)->exec("SAVEPOINT op"); !sp) {
      p->fail(sp.error());
      continue;
    }
    bool ok = p->run(**c);
    if (sqlite3_get_autocommit((*c)->raw())) {
      // SQLite rolled the whole transaction back (I/O error, disk full):
      // nothing of this batch is applied.
      Error e = (*c)->error("a write transaction was rolled back");
      fail_all(applied, e);
      if (ok) p->fail(e);
      fail_all(std::vector<WriteOp*>(batch.begin() + static_cast<std::ptrdiff_t>(i) + 1, batch.end()), e);
      return;
    }
    if (ok) {
      auto rel = (*c)->exec("RELEASE op");
      if (rel) {
        applied.push_back(p);
      } else {
        p->fail(rel.error());
      }
    } else {
      (void)(*c)->exec("ROLLBACK TO op");
      (void)(*c)->exec("RELEASE op");
    }
  }
  auto done = tx->commit();
  if (!done) fail_all(applied, done.error());
}

Expected<std::unique_ptr<Conn>> SqliteStore::open_conn() {
  TRY(c, Conn::open(path_, opt_.busy_timeout_ms));
  TRY_OK(c->exec(opt_.synchronous_full ? "PRAGMA synchronous=FULL" : "PRAGMA synchronous=NORMAL"));
  TRY_OK(c->exec("PRAGMA foreign_keys=ON"));
  return std::move(c);
}

Expected<bool> SqliteStore::init() {
  TRY_OK(blobs_.init());
  TRY(c, Conn::open(path_, opt_.busy_timeout_ms));
  // The first read of the file: a file that is not a SQLite database fails here.
  auto app = c->query_int("PRAGMA application_id");
  if (!app) {
    return make_error(ErrorCode::InvalidArgument,
                      "storage: cannot open " + path_ + " as a knitd database: " + app.error().message,
                      Where{path_});
  }
  TRY(version, c->query_int("PRAGMA user_version"));
  if (*app != 0 && *app != kApplicationId) {
    return make_error(ErrorCode::InvalidArgument,
                      "storage: " + path_ + " is a SQLite database of another application (application_id " +
                          std::to_string(*app) + ")",
                      Where{path_});
  }
  if (version > latest_schema_version()) {
    return make_error(ErrorCode::Unsupported,
                      "storage: " + path_ + " has schema version " + std::to_string(version) +
                          ", newer than this knitd supports (" + std::to_string(latest_schema_version()) +
                          "); use a newer knitd",
                      Where{path_});
  }
  if (*app == 0 && version == 0) {
    TRY(tables, c->query_int("SELECT count(*) FROM sqlite_schema"));
    if (tables > 0)
      return make_error(ErrorCode::InvalidArgument,
                        "storage: " + path_ + " is a SQLite database of another application (it has " +
                            std::to_string(tables) + " schema objects and no knitd version)",
                        Where{path_});
  }
  {
    TRY(st, c->prepare("PRAGMA journal_mode=WAL"));
    TRY(row, st.step());
    std::string mode = row ? st.text(0) : "";
    if (mode != "wal")
      return make_error(ErrorCode::Io, "storage: " + path_ + ": could not switch to WAL mode (got '" + mode + "')",
                        Where{path_});
  }
  TRY_OK(c->exec(opt_.synchronous_full ? "PRAGMA synchronous=FULL" : "PRAGMA synchronous=NORMAL"));
  TRY_OK(migrate(*c));
  TRY_OK(c->exec("PRAGMA foreign_keys=ON"));
  give_back(std::move(c));
  return true;
}

Expected<bool> SqliteStore::migrate(Conn& c) {
  int target = opt_.migrate_to > 0 ? opt_.migrate_to : latest_schema_version();
  for (const Migration& m : migrations()) {
    if (m.version > target) break;
    TRY(tx, Tx::begin(c, true));
    // Read inside the write transaction: another process may have migrated meanwhile.
    TRY(version, c.query_int("PRAGMA user_version"));
    if (version >= m.version) continue;
    auto r = c.exec(m.sql);
    if (!r)
      return make_error(ErrorCode::Io,
                        "storage: migration to schema version " + std::to_string(m.version) + " (" +
                            std::string(m.what) + ") failed: " + r.error().message,
                        Where{path_});
    TRY_OK(c.exec("PRAGMA user_version=" + std::to_string(m.version)));
    TRY_OK(c.exec("PRAGMA application_id=" + std::to_string(kApplicationId)));
    TRY_OK(tx.commit());
  }
  return true;
}

// --- helpers ---------------------------------------------------------------

Expected<Job> SqliteStore::load_job(Conn& c, JobId id) {
  TRY(st, c.prepare("SELECT " + kJobCols + " FROM jobs WHERE id = ?1"));
  st.bind(1, id);
  TRY(row, st.step());
  if (!row) return not_found("job " + std::to_string(id) + " does not exist");
  return read_job(st);
}

Expected<Job> SqliteStore::load_visible_job(Conn& c, const Principal& who, JobId id) {
  TRY(st, c.prepare("SELECT " + kJobCols + " FROM jobs WHERE id = :id AND " + visible_clause(who)));
  st.bind_named(":id", id).bind_named(":who", who.key_id);
  TRY(row, st.step());
  if (!row) return not_found("job " + std::to_string(id) + " does not exist");
  return read_job(st);
}

Expected<Task> SqliteStore::load_task(Conn& c, TaskId id) {
  TRY(st, c.prepare("SELECT " + kTaskCols + " FROM tasks WHERE id = ?1"));
  st.bind(1, id);
  TRY(row, st.step());
  if (!row) return not_found("task " + std::to_string(id) + " does not exist");
  return read_task(st);
}

Expected<Claim> SqliteStore::load_claim(Conn& c, ClaimId id) {
  TRY(st, c.prepare("SELECT " + kClaimCols + " FROM claims WHERE id = ?1"));
  st.bind(1, id);
  TRY(row, st.step());
  if (!row) return not_found("claim " + std::to_string(id) + " does not exist");
  return read_claim(st);
}

Expected<bool> SqliteStore::add_event(Conn& c, JobId job, std::string_view kind, std::optional<JobState> state,
                                      double fraction, std::string_view stage, std::string_view message,
                                      Millis at) {
  TRY(st, c.prepare("INSERT INTO events(job_id, at, kind, state, fraction, stage, message) "
                    "VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)"));
  st.bind(1, job).bind(2, at).bind(3, kind);
  if (state) st.bind(4, to_string(*state));
  st.bind(5, fraction).bind(6, stage).bind(7, message);
  return st.exec();
}

Expected<bool> SqliteStore::set_state(Conn& c, Job& job, JobState to, std::string_view message, Millis at) {
  if (!transition_allowed(job.state, to))
    return conflict("job " + std::to_string(job.id) + ": cannot go from " + to_string(job.state) + " to " +
                    to_string(to));
  bool sets_error = to == JobState::Failed || to == JobState::Cancelled;
  TRY(st, c.prepare("UPDATE jobs SET state = ?2, machine = ?3, claimed_by = ?4, claim_id = ?5, "
                    "error = ?6, updated_at = ?7 WHERE id = ?1"));
  std::string error = sets_error ? std::string(message) : job.error;
  st.bind(1, job.id).bind(2, to_string(to)).bind(3, job.machine).bind(4, job.claimed_by);
  st.bind(5, job.claim_id).bind(6, error).bind(7, at);
  TRY_OK(st.exec());
  job.state = to;
  job.error = error;
  job.updated_at = at;
  return add_event(c, job.id, "state", to, -1, "", message, at);
}

Expected<Task> SqliteStore::insert_task(Conn& c, JobId job, const NewTask& t, Millis at) {
  if (t.max_attempts < 1 || t.max_attempts > 100)
    return invalid("max_attempts must be 1..100, not " + std::to_string(t.max_attempts));
  if (t.kind == TaskKind::Compile && t.machine.empty()) return invalid("a compile task needs a machine profile");
  TRY(st, c.prepare("INSERT INTO tasks(job_id, kind, machine, state, max_attempts, created_at, updated_at) "
                    "VALUES (?1, ?2, ?3, 'queued', ?4, ?5, ?5)"));
  st.bind(1, job).bind(2, to_string(t.kind)).bind(3, t.machine).bind(4, t.max_attempts).bind(5, at);
  TRY_OK(st.exec());
  return load_task(c, sqlite3_last_insert_rowid(c.raw()));
}

Expected<bool> SqliteStore::blob_exists(Conn& c, std::string_view sha) {
  TRY(st, c.prepare("SELECT 1 FROM blobs WHERE sha256 = ?1"));
  st.bind(1, sha);
  return st.step();
}

// --- schema -------------------------------------------------------------------

Expected<int> SqliteStore::schema_version() {
  TRY(c, conn());
  TRY(v, c->query_int("PRAGMA user_version"));
  return static_cast<int>(v);
}

Expected<std::string> SqliteStore::check_integrity() {
  TRY(c, conn());
  TRY(st, c->prepare("PRAGMA integrity_check"));
  std::string out;
  for (;;) {
    TRY(row, st.step());
    if (!row) break;
    if (!out.empty()) out += "\n";
    out += st.text(0);
  }
  return out;
}

// --- API keys -------------------------------------------------------------------

Expected<NewApiKey> SqliteStore::create_api_key(std::string_view name, Role role) {
  if (name.empty() || name.size() > 200) return invalid("an API key needs a name of 1..200 characters");
  TRY(rnd, random_hex(32));
  std::string secret = "knitd_" + rnd;
  std::string hash = sha256_hex(secret);
  if (hash.empty()) return make_error(ErrorCode::Internal, "storage: SHA-256 failed");
  Millis at = now();
  return write([&](Conn& c) -> Expected<NewApiKey> {
    TRY(st, c.prepare("INSERT INTO api_keys(name, role, secret_hash, prefix, created_at) "
                      "VALUES (?1, ?2, ?3, ?4, ?5)"));
    st.bind(1, name).bind(2, to_string(role)).bind(3, hash).bind(4, secret.substr(0, 12)).bind(5, at);
    TRY_OK(st.exec());
    NewApiKey out;
    out.key.id = sqlite3_last_insert_rowid(c.raw());
    out.key.name = std::string(name);
    out.key.role = role;
    out.key.prefix = secret.substr(0, 12);
    out.key.created_at = at;
    out.secret = secret;
    return out;
  });
}

Expected<ApiKey> SqliteStore::authenticate(std::string_view secret) {
  if (secret.empty() || secret.size() > 200) return not_found("unknown API key");
  std::string hash = sha256_hex(secret);
  TRY(c, conn());
  TRY(st, c->prepare("SELECT " + kKeyCols + " FROM api_keys WHERE secret_hash = ?1"));
  st.bind(1, hash);
  TRY(row, st.step());
  if (!row) return not_found("unknown API key");
  TRY(key, read_key(st));
  if (key.revoked_at)
    return denied("API key " + std::to_string(key.id) + " (" + key.name + ") was revoked");
  return key;
}

Expected<ApiKey> SqliteStore::revoke_api_key(KeyId id) {
  Millis at = now();
  return write([&](Conn& c) -> Expected<ApiKey> {
    {
      TRY(st, c.prepare("UPDATE api_keys SET revoked_at = ?2 WHERE id = ?1 AND revoked_at IS NULL"));
      st.bind(1, id).bind(2, at);
      TRY_OK(st.exec());
    }
    TRY(st, c.prepare("SELECT " + kKeyCols + " FROM api_keys WHERE id = ?1"));
    st.bind(1, id);
    TRY(row, st.step());
    if (!row) return not_found("API key " + std::to_string(id) + " does not exist");
    return read_key(st);
  });
}

Expected<std::vector<ApiKey>> SqliteStore::list_api_keys() {
  TRY(c, conn());
  TRY(st, c->prepare("SELECT " + kKeyCols + " FROM api_keys ORDER BY id"));
  std::vector<ApiKey> out;
  for (;;) {
    TRY(row, st.step());
    if (!row) break;
    TRY(k, read_key(st));
    out.push_back(std::move(k));
  }
  return out;
}

// --- machines -------------------------------------------------------------------

Expected<Machine> SqliteStore::register_machine(const Principal& who, std::string_view name,
                                                std::string_view profile, std::string_view profile_json) {
  if (who.role != Role::Shop && who.role != Role::Admin) return denied("only shops register machines");
  if (name.empty() || name.size() > 200) return invalid("a machine needs a name of 1..200 characters");
  if (profile.empty() || profile.size() > 200) return invalid("a machine needs a machine profile name");
  if (profile_json.size() > (1 << 20)) return invalid("a machine profile definition is limited to 1 MiB");
  Millis at = now();
  return write([&](Conn& c) -> Expected<Machine> {
    {
      TRY(st, c.prepare("SELECT id FROM machines WHERE owner = ?1 AND name = ?2"));
      st.bind(1, who.key_id).bind(2, name);
      TRY(row, st.step());
      if (row) return conflict("a machine named '" + std::string(name) + "' is already registered");
    }
    if (!profile_json.empty()) {
      TRY(st, c.prepare("SELECT json FROM machine_profiles WHERE name = ?1"));
      st.bind(1, profile);
      TRY(row, st.step());
      if (row && st.text(0) != profile_json)
        return conflict("machine profile '" + std::string(profile) +
                        "' is already defined differently; give the new definition another name");
      if (!row) {
        TRY(ins, c.prepare("INSERT INTO machine_profiles(name, json, owner, created_at) VALUES (?1, ?2, ?3, ?4)"));
        ins.bind(1, profile).bind(2, profile_json).bind(3, who.key_id).bind(4, at);
        TRY_OK(ins.exec());
      }
    }
    TRY(st, c.prepare("INSERT INTO machines(owner, name, profile, created_at) VALUES (?1, ?2, ?3, ?4)"));
    st.bind(1, who.key_id).bind(2, name).bind(3, profile).bind(4, at);
    TRY_OK(st.exec());
    return Machine{sqlite3_last_insert_rowid(c.raw()), who.key_id, std::string(name), std::string(profile), at};
  });
}

Expected<std::optional<std::string>> SqliteStore::machine_profile_json(std::string_view profile) {
  TRY(c, conn());
  TRY(st, c->prepare("SELECT json FROM machine_profiles WHERE name = ?1"));
  st.bind(1, profile);
  TRY(row, st.step());
  if (!row) return std::optional<std::string>{};
  return std::optional<std::string>{st.text(0)};
}

Expected<std::vector<std::string>> SqliteStore::list_machine_profiles() {
  TRY(c, conn());
  TRY(st, c->prepare("SELECT name FROM machine_profiles ORDER BY name"));
  std::vector<std::string> out;
  for (;;) {
    TRY(row, st.step());
    if (!row) break;
    out.push_back(st.text(0));
  }
  return out;
}

Expected<std::vector<Machine>> SqliteStore::list_machines(const Principal& who) {
  TRY(c, conn());
  bool all = who.role == Role::Admin || who.role == Role::Worker;
  TRY(st, c->prepare(all ? "SELECT id, owner, name, profile, created_at FROM machines ORDER BY id"
                         : "SELECT id, owner, name, profile, created_at FROM machines WHERE owner = ?1 ORDER BY id"));
  if (!all) st.bind(1, who.key_id);
  std::vector<Machine> out;
  for (;;) {
    TRY(row, st.step());
    if (!row) break;
    out.push_back(Machine{st.i64(0), st.i64(1), st.text(2), st.text(3), st.i64(4)});
  }
  return out;
}

// --- jobs -----------------------------------------------------------------------

Expected<SubmitResult> SqliteStore::submit_job(const Principal& who, const SubmitRequest& req) {
  if (who.role != Role::Storefront && who.role != Role::Admin)
    return denied(std::string("a ") + to_string(who.role) + " key cannot submit jobs");
  if (!is_sha256_hex(req.mesh_sha256)) return invalid("mesh_sha256 is not a lowercase hex SHA-256");
  if (req.mesh_format.empty() || req.mesh_format.size() > 16) return invalid("mesh_format is missing");
  if (req.idempotency_key.size() > 255) return invalid("idempotency key longer than 255 characters");
  if (req.customer_ref.size() > 255) return invalid("customer reference longer than 255 characters");
  if (req.max_attempts < 1 || req.max_attempts > 100) return invalid("max_attempts must be 1..100");
  std::string params_hash = sha256_hex(req.params);
  Sha256 rh;
  rh.update(req.mesh_sha256);
  rh.update("\n");
  rh.update(req.mesh_format);
  rh.update("\n");
  rh.update(req.machine);
  rh.update("\n");
  rh.update(req.params);
  std::string request_hash = rh.final_hex();
  if (params_hash.empty() || request_hash.empty()) return make_error(ErrorCode::Internal, "storage: SHA-256 failed");
  Millis at = now();
  return write([&](Conn& c) -> Expected<SubmitResult> {
    if (!req.idempotency_key.empty()) {
      TRY(st, c.prepare("SELECT job_id, request_hash FROM idempotency_keys WHERE owner = ?1 AND key = ?2"));
      st.bind(1, who.key_id).bind(2, req.idempotency_key);
      TRY(row, st.step());
      if (row) {
        JobId id = st.i64(0);
        if (st.text(1) != request_hash)
          return conflict("idempotency key '" + req.idempotency_key + "' was used for job " + std::to_string(id) +
                          " with a different request");
        TRY(job, load_job(c, id));
        return SubmitResult{std::move(job), false};
      }
    }
    TRY(have_mesh, blob_exists(c, req.mesh_sha256));
    if (!have_mesh) return not_found("mesh blob " + req.mesh_sha256 + " is not stored");
    {
      TRY(st, c.prepare("INSERT INTO jobs(owner, state, mesh_sha256, mesh_format, params, params_hash, machine, "
                        "idempotency_key, created_at, updated_at, customer_ref) "
                        "VALUES (?1, 'received', ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?8, ?9)"));
      st.bind(1, who.key_id).bind(2, req.mesh_sha256).bind(3, req.mesh_format).bind(4, req.params);
      st.bind(5, params_hash).bind(6, req.machine).bind(7, req.idempotency_key).bind(8, at);
      st.bind(9, req.customer_ref);
      TRY_OK(st.exec());
    }
    JobId id = sqlite3_last_insert_rowid(c.raw());
    TRY_OK(add_event(c, id, "state", JobState::Received, -1, "", "accepted", at));
    TRY_OK(insert_task(c, id, NewTask{TaskKind::Design, "", req.max_attempts}, at));
    if (!req.idempotency_key.empty()) {
      TRY(st, c.prepare("INSERT INTO idempotency_keys(owner, key, request_hash, job_id, created_at) "
                        "VALUES (?1, ?2, ?3, ?4, ?5)"));
      st.bind(1, who.key_id).bind(2, req.idempotency_key).bind(3, request_hash).bind(4, id).bind(5, at);
      TRY_OK(st.exec());
    }
    TRY(job, load_job(c, id));
    return SubmitResult{std::move(job), true};
  });
}

Expected<Job> SqliteStore::get_job(const Principal& who, JobId id) {
  TRY(c, conn());
  return load_visible_job(*c, who, id);
}

Expected<JobPage> SqliteStore::list_jobs(const Principal& who, const JobFilter& filter) {
  if (filter.limit < 1 || filter.limit > 1000) return invalid("list limit must be 1..1000");
  std::string q = "SELECT " + kJobCols + " FROM jobs WHERE " + visible_clause(who);
  if (!filter.states.empty()) {
    std::vector<std::string> names;
    for (JobState s : filter.states) names.push_back(to_string(s));
    q += " AND state IN " + in_list(names);
  }
  if (filter.before > 0) q += " AND id < :before";
  q += " ORDER BY id DESC LIMIT :limit";
  TRY(c, conn());
  TRY(st, c->prepare(q));
  st.bind_named(":who", who.key_id).bind_named(":before", filter.before).bind_named(":limit", filter.limit + 1);
  JobPage page;
  for (;;) {
    TRY(row, st.step());
    if (!row) break;
    TRY(job, read_job(st));
    page.jobs.push_back(std::move(job));
  }
  if (static_cast<int>(page.jobs.size()) > filter.limit) {
    page.jobs.pop_back();
    page.next = page.jobs.back().id;
  }
  return page;
}

Expected<Job> SqliteStore::transition_job(JobId id, JobState to, std::string_view message) {
  Millis at = now();
  return write([&](Conn& c) -> Expected<Job> {
    TRY(job, load_job(c, id));
    TRY_OK(set_state(c, job, to, message, at));
    return job;
  });
}

Expected<Job> SqliteStore::cancel_job(const Principal& who, JobId id, std::string_view reason) {
  if (who.role != Role::Storefront && who.role != Role::Admin)
    return denied(std::string("a ") + to_string(who.role) + " key cannot cancel jobs");
  Millis at = now();
  return write([&](Conn& c) -> Expected<Job> {
    TRY(job, load_visible_job(c, who, id));
    if (is_terminal(job.state))
      return conflict("job " + std::to_string(id) + " is already " + to_string(job.state));
    std::string why = reason.empty() ? std::string("cancelled") : std::string(reason);
    if (job.claim_id != 0) {
      TRY(st, c.prepare("UPDATE claims SET state = 'released', updated_at = ?2 WHERE id = ?1 AND state = 'active'"));
      st.bind(1, job.claim_id).bind(2, at);
      TRY_OK(st.exec());
    }
    {
      TRY(st, c.prepare("UPDATE tasks SET state = 'cancelled', last_error = ?2, updated_at = ?3 "
                        "WHERE job_id = ?1 AND state IN ('queued', 'leased')"));
      st.bind(1, id).bind(2, why).bind(3, at);
      TRY_OK(st.exec());
    }
    TRY_OK(set_state(c, job, JobState::Cancelled, why, at));
    return job;
  });
}

Expected<std::optional<Job>> SqliteStore::find_reusable(std::string_view mesh_sha256,
                                                        std::string_view params_hash) {
  TRY(c, conn());
  TRY(st, c->prepare("SELECT " + kJobCols + " FROM jobs WHERE mesh_sha256 = ?1 AND params_hash = ?2 AND state IN "
                     "('designed', 'compiling', 'ready', 'claimed', 'fabricating', 'done') "
                     "ORDER BY id DESC LIMIT 1"));
  st.bind(1, mesh_sha256).bind(2, params_hash);
  TRY(row, st.step());
  if (!row) return std::optional<Job>{};
  TRY(job, read_job(st));
  return std::optional<Job>(std::move(job));
}

// --- events -----------------------------------------------------------------------

namespace {
// An events row selected as seq, job_id, at, kind, state, fraction, stage, message.
Event read_event(Stmt& st) {
  Event e;
  e.seq = st.i64(0);
  e.job_id = st.i64(1);
  e.at = st.i64(2);
  e.kind = st.text(3);
  if (!st.is_null(4)) e.state = parse_job_state(st.text(4));
  e.fraction = st.f64(5);
  e.stage = st.text(6);
  e.message = st.text(7);
  return e;
}
}  // namespace

Expected<std::vector<Event>> SqliteStore::events_after(const Principal& who, JobId id, std::int64_t after,
                                                       int limit) {
  if (limit < 1 || limit > 10000) return invalid("event limit must be 1..10000");
  return read([&](Conn& c) -> Expected<std::vector<Event>> {
    TRY_OK(load_visible_job(c, who, id));
    TRY(st, c.prepare("SELECT seq, job_id, at, kind, state, fraction, stage, message FROM events "
                      "WHERE job_id = ?1 AND seq > ?2 ORDER BY seq LIMIT ?3"));
    st.bind(1, id).bind(2, after).bind(3, limit);
    std::vector<Event> out;
    for (;;) {
      TRY(row, st.step());
      if (!row) break;
      out.push_back(read_event(st));
    }
    return out;
  });
}

Expected<std::optional<Event>> SqliteStore::current_progress(JobId id) {
  TRY(c, conn());
  TRY(st, c->prepare("SELECT seq, job_id, at, kind, state, fraction, stage, message FROM events "
                     "WHERE job_id = ?1 ORDER BY seq DESC LIMIT 1"));
  st.bind(1, id);
  TRY(row, st.step());
  if (!row || st.text(3) != "progress") return std::optional<Event>{};
  return std::optional<Event>{read_event(st)};
}

// --- tasks ------------------------------------------------------------------------

Expected<Task> SqliteStore::enqueue_task(JobId job_id, const NewTask& task) {
  Millis at = now();
  return write([&](Conn& c) -> Expected<Task> {
    TRY(job, load_job(c, job_id));
    if (is_terminal(job.state) && !(task.kind == TaskKind::Preview && job.state == JobState::Done))
      return conflict("job " + std::to_string(job_id) + " is " + to_string(job.state) + "; no new tasks");
    TRY(t, insert_task(c, job_id, task, at));
    TRY_OK(add_event(c, job_id, "task", std::nullopt, -1, to_string(t.kind),
                     std::string(to_string(t.kind)) + " task " + std::to_string(t.id) + " queued" +
                         (t.machine.empty() ? "" : " for " + t.machine),
                     at));
    return t;
  });
}

Expected<bool> SqliteStore::fail_job_for_task(Conn& c, const Task& t, const std::string& reason, Millis at) {
  if (t.kind == TaskKind::Preview) return true;  // a missing preview does not fail the job
  TRY(job, load_job(c, t.job_id));
  if (is_terminal(job.state)) return true;
  return set_state(c, job, JobState::Failed, std::string(to_string(t.kind)) + " failed: " + reason, at);
}

// A compile task queued again hands its job back: compiling -> designed, so
// the task (or another machine's) can start it again.
Expected<bool> SqliteStore::requeued(Conn& c, const Task& t, const std::string& why, Millis at) {
  if (t.kind != TaskKind::Compile) return true;
  TRY(job, load_job(c, t.job_id));
  if (job.state != JobState::Compiling || job.machine != t.machine) return true;
  return set_state(c, job, JobState::Designed, "compile for " + t.machine + " interrupted (" + why + "); queued again",
                   at);
}

Expected<int> SqliteStore::expire_tasks(Conn& c, Millis at) {
  std::vector<Task> expired;
  {
    TRY(st, c.prepare("SELECT " + kTaskCols + " FROM tasks WHERE state = 'leased' AND lease_deadline <= ?1"));
    st.bind(1, at);
    for (;;) {
      TRY(row, st.step());
      if (!row) break;
      TRY(t, read_task(st));
      expired.push_back(std::move(t));
    }
  }
  for (const Task& t : expired) {
    bool out_of_attempts = t.attempts >= t.max_attempts;
    std::string reason = "lease of worker '" + t.worker + "' expired (attempt " + std::to_string(t.attempts) +
                         " of " + std::to_string(t.max_attempts) + ")";
    {
      TRY(st, c.prepare("UPDATE tasks SET state = ?2, last_error = ?3, updated_at = ?4 WHERE id = ?1"));
      st.bind(1, t.id).bind(2, out_of_attempts ? "failed" : "queued").bind(3, reason).bind(4, at);
      TRY_OK(st.exec());
    }
    std::string msg = std::string(to_string(t.kind)) + " task " + std::to_string(t.id) + ": " + reason +
                      (out_of_attempts ? "; no attempts left" : "; queued again");
    TRY_OK(add_event(c, t.job_id, "task", std::nullopt, -1, to_string(t.kind), msg, at));
    if (out_of_attempts)
      TRY_OK(fail_job_for_task(c, t,
                               "no attempts left after " + std::to_string(t.attempts) + " (last: " + reason + ")",
                               at));
    else
      TRY_OK(requeued(c, t, reason, at));
  }
  return static_cast<int>(expired.size());
}

Expected<std::optional<Task>> SqliteStore::lease_task(std::string_view worker, std::span<const TaskKind> kinds,
                                                      Millis lease_ms) {
  if (worker.empty() || worker.size() > 200) return invalid("a worker needs a name of 1..200 characters");
  if (!valid_lease(lease_ms)) return invalid(kLeaseRange);
  std::string q = "SELECT " + kTaskCols + " FROM tasks WHERE state = 'queued' AND id > ?1";
  if (!kinds.empty()) {
    std::vector<std::string> names;
    for (TaskKind k : kinds) names.push_back(to_string(k));
    q += " AND kind IN " + in_list(names);
  }
  q += " ORDER BY id LIMIT 1";
  Millis at = now();
  return write([&](Conn& c) -> Expected<std::optional<Task>> {
    TRY_OK(expire_tasks(c, at));
    TaskId after = 0;
    for (;;) {
      std::optional<Task> next;
      {
        TRY(st, c.prepare(q));
        st.bind(1, after);
        TRY(row, st.step());
        if (!row) return std::optional<Task>{};
        TRY(t, read_task(st));
        next = std::move(t);
      }
      Task& t = *next;
      after = t.id;
      TRY(job, load_job(c, t.job_id));
      Readiness ready = readiness(t.kind, job.state);
      if (ready == Readiness::Wait) continue;
      if (ready == Readiness::Drop) {
        // The job moved on (or ended): this task can never run.
        std::string why = "job " + std::to_string(job.id) + " is " + to_string(job.state) + "; cannot run " +
                          to_string(t.kind);
        TRY(st, c.prepare("UPDATE tasks SET state = 'cancelled', last_error = ?2, updated_at = ?3 WHERE id = ?1"));
        st.bind(1, t.id).bind(2, why).bind(3, at);
        TRY_OK(st.exec());
        continue;
      }
      JobState to;
      if (lease_moves_job(t.kind, job.state, to)) {
        if (t.kind == TaskKind::Compile) job.machine = t.machine;
        TRY_OK(set_state(c, job, to,
                         std::string(to_string(t.kind)) + " started" + (t.machine.empty() ? "" : " for " + t.machine),
                         at));
      }
      {
        TRY(st, c.prepare("UPDATE tasks SET state = 'leased', attempts = attempts + 1, worker = ?2, "
                          "lease_deadline = ?3, updated_at = ?4 WHERE id = ?1"));
        st.bind(1, t.id).bind(2, worker).bind(3, at + lease_ms).bind(4, at);
        TRY_OK(st.exec());
      }
      TRY(leased, load_task(c, t.id));
      TRY_OK(add_event(c, t.job_id, "task", std::nullopt, -1, to_string(t.kind),
                       std::string(to_string(t.kind)) + " task " + std::to_string(t.id) + " leased to '" +
                           std::string(worker) + "' (attempt " + std::to_string(leased.attempts) + " of " +
                           std::to_string(leased.max_attempts) + ")",
                       at));
      return std::optional<Task>(std::move(leased));
    }
  });
}

Expected<Task> SqliteStore::check_lease(Conn& c, const TaskLease& lease, Millis at) {
  TRY(t, load_task(c, lease.task_id));
  std::string name = "task " + std::to_string(t.id);
  if (t.state == TaskState::Cancelled)
    return make_error(ErrorCode::Cancelled, "storage: " + name + " was cancelled: " + t.last_error);
  if (t.state != TaskState::Leased || t.worker != lease.worker || t.attempts != lease.attempt)
    return conflict(name + " is not leased to '" + lease.worker + "' (attempt " + std::to_string(lease.attempt) +
                    "); it is " + to_string(t.state) + (t.worker.empty() ? "" : " by '" + t.worker + "'") +
                    " at attempt " + std::to_string(t.attempts));
  if (t.lease_deadline <= at)
    return conflict("the lease of '" + lease.worker + "' on " + name + " expired at " +
                    std::to_string(t.lease_deadline) + " (now " + std::to_string(at) + ")");
  return t;
}

Expected<Task> SqliteStore::heartbeat_task(const TaskLease& lease, Millis lease_ms) {
  if (!valid_lease(lease_ms)) return invalid(kLeaseRange);
  Millis at = now();
  return write([&](Conn& c) -> Expected<Task> {
    TRY(t, check_lease(c, lease, at));
    TRY(st, c.prepare("UPDATE tasks SET lease_deadline = ?2, updated_at = ?3 WHERE id = ?1"));
    st.bind(1, t.id).bind(2, at + lease_ms).bind(3, at);
    TRY_OK(st.exec());
    t.lease_deadline = at + lease_ms;
    t.updated_at = at;
    return t;
  });
}

Expected<bool> SqliteStore::report_progress(const TaskLease& lease, double fraction, std::string_view stage,
                                            std::string_view message) {
  if (!(fraction >= 0.0 && fraction <= 1.0)) return invalid("progress fraction must be within 0..1");
  Millis at = now();
  return write([&](Conn& c) -> Expected<bool> {
    TRY(t, check_lease(c, lease, at));
    return add_event(c, t.job_id, "progress", std::nullopt, fraction, stage, message, at);
  });
}

Expected<bool> SqliteStore::attach(Conn& c, JobId job, const ArtifactRef& ref, Millis at) {
  if (ref.name.empty() || ref.name.size() > 200) return invalid("an artifact needs a name of 1..200 characters");
  TRY(have, blob_exists(c, ref.sha256));
  if (!have) return not_found("artifact '" + ref.name + "': blob " + ref.sha256 + " is not stored");
  TRY(st, c.prepare("INSERT OR REPLACE INTO artifacts(job_id, name, machine, sha256, created_at) "
                    "VALUES (?1, ?2, ?3, ?4, ?5)"));
  st.bind(1, job).bind(2, ref.name).bind(3, ref.machine).bind(4, ref.sha256).bind(5, at);
  return st.exec();
}

Expected<Task> SqliteStore::complete_task(const TaskLease& lease, const TaskCompletion& done) {
  Millis at = now();
  return write([&](Conn& c) -> Expected<Task> {
    TRY(t, check_lease(c, lease, at));
    TRY(job, load_job(c, t.job_id));
    for (const ArtifactRef& a : done.artifacts) TRY_OK(attach(c, job.id, a, at));
    if (t.kind == TaskKind::Design) TRY_OK(set_state(c, job, JobState::Designed, "design done", at));
    if (t.kind == TaskKind::Compile) TRY_OK(set_state(c, job, JobState::Ready, "compiled for " + t.machine, at));
    {
      TRY(st, c.prepare("UPDATE tasks SET state = 'done', updated_at = ?2 WHERE id = ?1"));
      st.bind(1, t.id).bind(2, at);
      TRY_OK(st.exec());
    }
    TRY_OK(add_event(c, job.id, "task", std::nullopt, -1, to_string(t.kind),
                     std::string(to_string(t.kind)) + " task " + std::to_string(t.id) + " done by '" + t.worker + "'",
                     at));
    for (const NewTask& n : done.follow_ups) TRY_OK(insert_task(c, job.id, n, at));
    return load_task(c, t.id);
  });
}

Expected<Task> SqliteStore::fail_task(const TaskLease& lease, std::string_view reason, bool retryable) {
  Millis at = now();
  return write([&](Conn& c) -> Expected<Task> {
    TRY(t, check_lease(c, lease, at));
    bool again = retryable && t.attempts < t.max_attempts;
    {
      TRY(st, c.prepare("UPDATE tasks SET state = ?2, last_error = ?3, updated_at = ?4 WHERE id = ?1"));
      st.bind(1, t.id).bind(2, again ? "queued" : "failed").bind(3, reason).bind(4, at);
      TRY_OK(st.exec());
    }
    TRY_OK(add_event(c, t.job_id, "task", std::nullopt, -1, to_string(t.kind),
                     std::string(to_string(t.kind)) + " task " + std::to_string(t.id) + " failed (attempt " +
                         std::to_string(t.attempts) + " of " + std::to_string(t.max_attempts) +
                         "): " + std::string(reason) + (again ? "; queued again" : ""),
                     at));
    if (again)
      TRY_OK(requeued(c, t, std::string(reason), at));
    else
      TRY_OK(fail_job_for_task(c, t, std::string(reason), at));
    return load_task(c, t.id);
  });
}

Expected<Task> SqliteStore::get_task(TaskId id) {
  TRY(c, conn());
  return load_task(*c, id);
}

Expected<std::vector<Task>> SqliteStore::list_tasks(JobId job) {
  TRY(c, conn());
  TRY(st, c->prepare("SELECT " + kTaskCols + " FROM tasks WHERE job_id = ?1 ORDER BY id"));
  st.bind(1, job);
  std::vector<Task> out;
  for (;;) {
    TRY(row, st.step());
    if (!row) break;
    TRY(t, read_task(st));
    out.push_back(std::move(t));
  }
  return out;
}

Expected<int> SqliteStore::expire_claims(Conn& c, Millis at) {
  std::vector<Claim> expired;
  {
    TRY(st, c.prepare("SELECT " + kClaimCols + " FROM claims WHERE state = 'active' AND deadline <= ?1"));
    st.bind(1, at);
    for (;;) {
      TRY(row, st.step());
      if (!row) break;
      TRY(cl, read_claim(st));
      expired.push_back(cl);
    }
  }
  for (const Claim& cl : expired) {
    {
      TRY(st, c.prepare("UPDATE claims SET state = 'expired', updated_at = ?2 WHERE id = ?1"));
      st.bind(1, cl.id).bind(2, at);
      TRY_OK(st.exec());
    }
    TRY(job, load_job(c, cl.job_id));
    if (job.claim_id == cl.id && (job.state == JobState::Claimed || job.state == JobState::Fabricating)) {
      job.claimed_by = 0;
      job.claim_id = 0;
      TRY_OK(set_state(c, job, JobState::Ready,
                       "claim " + std::to_string(cl.id) + " expired at " + std::to_string(cl.deadline) +
                           "; back in the queue",
                       at));
    }
  }
  return static_cast<int>(expired.size());
}

Expected<int> SqliteStore::expire_leases() {
  Millis at = now();
  return write([&](Conn& c) -> Expected<int> {
    TRY(tasks, expire_tasks(c, at));
    TRY(claims, expire_claims(c, at));
    return tasks + claims;
  });
}

// --- claims -----------------------------------------------------------------------

Expected<Claim> SqliteStore::claim_job(const Principal& who, JobId job_id, MachineId machine_id, Millis lease_ms) {
  if (who.role != Role::Shop && who.role != Role::Admin) return denied("only shops claim jobs");
  if (!valid_lease(lease_ms)) return invalid(kLeaseRange);
  Millis at = now();
  return write([&](Conn& c) -> Expected<Claim> {
    TRY_OK(expire_claims(c, at));
    Machine m;
    {
      TRY(st, c.prepare("SELECT id, owner, name, profile FROM machines WHERE id = ?1"));
      st.bind(1, machine_id);
      TRY(row, st.step());
      if (!row || (who.role != Role::Admin && st.i64(1) != who.key_id))
        return not_found("machine " + std::to_string(machine_id) + " does not exist");
      m = Machine{st.i64(0), st.i64(1), st.text(2), st.text(3), 0};
    }
    TRY(job, load_visible_job(c, who, job_id));
    if (job.state != JobState::Ready)
      return conflict("job " + std::to_string(job_id) + " is " + to_string(job.state) + ", not ready");
    if (!job.machine.empty() && job.machine != m.profile)
      return conflict("job " + std::to_string(job_id) + " is compiled for " + job.machine + ", machine '" + m.name +
                      "' is a " + m.profile);
    {
      TRY(st, c.prepare("INSERT INTO claims(job_id, shop, machine_id, state, deadline, created_at, updated_at) "
                        "VALUES (?1, ?2, ?3, 'active', ?4, ?5, ?5)"));
      st.bind(1, job_id).bind(2, m.owner).bind(3, m.id).bind(4, at + lease_ms).bind(5, at);
      TRY_OK(st.exec());
    }
    ClaimId id = sqlite3_last_insert_rowid(c.raw());
    job.claimed_by = m.owner;
    job.claim_id = id;
    TRY_OK(set_state(c, job, JobState::Claimed,
                     "claimed (claim " + std::to_string(id) + ") for machine '" + m.name + "'", at));
    return load_claim(c, id);
  });
}

Expected<Claim> SqliteStore::check_claim(Conn& c, const Principal& who, ClaimId id, Millis at) {
  auto cl = load_claim(c, id);
  if (!cl) return cl.error();
  if (who.role != Role::Admin && cl->shop != who.key_id)
    return not_found("claim " + std::to_string(id) + " does not exist");
  if (cl->state != ClaimState::Active)
    return conflict("claim " + std::to_string(id) + " is " + to_string(cl->state));
  if (cl->deadline <= at)
    return conflict("claim " + std::to_string(id) + " expired at " + std::to_string(cl->deadline) + " (now " +
                    std::to_string(at) + ")");
  return cl;
}

Expected<Claim> SqliteStore::renew_claim(const Principal& who, ClaimId id, Millis lease_ms) {
  if (!valid_lease(lease_ms)) return invalid(kLeaseRange);
  Millis at = now();
  return write([&](Conn& c) -> Expected<Claim> {
    TRY(cl, check_claim(c, who, id, at));
    TRY(st, c.prepare("UPDATE claims SET deadline = ?2, updated_at = ?3 WHERE id = ?1"));
    st.bind(1, id).bind(2, at + lease_ms).bind(3, at);
    TRY_OK(st.exec());
    cl.deadline = at + lease_ms;
    cl.updated_at = at;
    return cl;
  });
}

Expected<Job> SqliteStore::report_fabrication(const Principal& who, ClaimId id, JobState to,
                                              std::string_view message) {
  if (to != JobState::Fabricating && to != JobState::Done && to != JobState::Failed)
    return invalid(std::string("a shop reports fabricating, done or failed, not ") + to_string(to));
  Millis at = now();
  return write([&](Conn& c) -> Expected<Job> {
    TRY(cl, check_claim(c, who, id, at));
    TRY(job, load_job(c, cl.job_id));
    std::string msg = message.empty() ? std::string(to_string(to)) : std::string(message);
    TRY_OK(set_state(c, job, to, msg, at));
    if (to != JobState::Fabricating) {
      TRY(st, c.prepare("UPDATE claims SET state = 'finished', updated_at = ?2 WHERE id = ?1"));
      st.bind(1, id).bind(2, at);
      TRY_OK(st.exec());
    }
    return job;
  });
}

Expected<Job> SqliteStore::release_claim(const Principal& who, ClaimId id, std::string_view reason) {
  Millis at = now();
  return write([&](Conn& c) -> Expected<Job> {
    TRY(cl, check_claim(c, who, id, at));
    {
      TRY(st, c.prepare("UPDATE claims SET state = 'released', updated_at = ?2 WHERE id = ?1"));
      st.bind(1, id).bind(2, at);
      TRY_OK(st.exec());
    }
    TRY(job, load_job(c, cl.job_id));
    job.claimed_by = 0;
    job.claim_id = 0;
    TRY_OK(set_state(c, job, JobState::Ready,
                     "claim " + std::to_string(id) + " released" + (reason.empty() ? "" : ": " + std::string(reason)),
                     at));
    return job;
  });
}

Expected<Claim> SqliteStore::get_claim(ClaimId id) {
  TRY(c, conn());
  return load_claim(*c, id);
}

// --- artifacts ----------------------------------------------------------------------

Expected<BlobInfo> SqliteStore::record_blob(const std::string& sha, std::int64_t size) {
  Millis at = now();
  return write([&](Conn& c) -> Expected<BlobInfo> {
    TRY(st, c.prepare("INSERT OR IGNORE INTO blobs(sha256, size, created_at) VALUES (?1, ?2, ?3)"));
    st.bind(1, sha).bind(2, size).bind(3, at);
    TRY_OK(st.exec());
    bool existed = sqlite3_changes(c.raw()) == 0;
    return BlobInfo{sha, size, existed};
  });
}

class SqliteBlobWriter final : public BlobWriter {
 public:
  SqliteBlobWriter(SqliteStore* store, BlobFiles::TempFile tmp) : store_(store), tmp_(std::move(tmp)) {}
  Expected<bool> write(std::span<const std::byte> chunk) override {
    if (done_) return invalid("blob writer used after commit");
    hash_.update(chunk);
    auto r = tmp_.write(chunk);
    if (!r) return r.error();
    size_ += static_cast<std::int64_t>(chunk.size());
    return true;
  }
  std::int64_t bytes_written() const override { return size_; }
  Expected<BlobInfo> commit() override {
    if (done_) return invalid("blob writer committed twice");
    done_ = true;
    std::string sha = hash_.final_hex();
    if (sha.empty()) return make_error(ErrorCode::Internal, "storage: SHA-256 failed");
    TRY_OK(store_->blob_files().publish(tmp_, sha));
    return store_->record_blob(sha, size_);
  }

 private:
  SqliteStore* store_;
  BlobFiles::TempFile tmp_;
  Sha256 hash_;
  std::int64_t size_ = 0;
  bool done_ = false;
};

class FileBlobReader final : public BlobReader {
 public:
  FileBlobReader(BlobFiles::ReadFile f, std::string sha, std::int64_t size)
      : f_(std::move(f)), sha_(std::move(sha)), size_(size) {}
  std::int64_t size() const override { return size_; }
  Expected<std::size_t> read(std::span<std::byte> out) override {
    if (finished_ || out.empty()) return std::size_t{0};
    TRY(n, f_.read(out));
    if (n > 0) {
      hash_.update(out.first(n));
      seen_ += static_cast<std::int64_t>(n);
      if (seen_ > size_) return damaged("longer than its recorded " + std::to_string(size_) + " bytes");
      return n;
    }
    finished_ = true;
    if (seen_ != size_)
      return damaged(std::to_string(seen_) + " bytes instead of " + std::to_string(size_));
    if (hash_.final_hex() != sha_) return damaged("its content does not match its SHA-256");
    return std::size_t{0};
  }

 private:
  Error damaged(const std::string& why) {
    finished_ = true;
    return make_error(ErrorCode::Io, "storage: blob " + sha_ + " is damaged: " + why, Where{f_.path()});
  }
  BlobFiles::ReadFile f_;
  std::string sha_;
  std::int64_t size_;
  Sha256 hash_;
  std::int64_t seen_ = 0;
  bool finished_ = false;
};

Expected<std::unique_ptr<BlobWriter>> SqliteStore::create_blob() {
  TRY(tmp, blobs_.create_temp());
  return std::unique_ptr<BlobWriter>(new SqliteBlobWriter(this, std::move(tmp)));
}

Expected<std::optional<BlobInfo>> SqliteStore::stat_blob(std::string_view sha256) {
  TRY(c, conn());
  TRY(st, c->prepare("SELECT size FROM blobs WHERE sha256 = ?1"));
  st.bind(1, sha256);
  TRY(row, st.step());
  if (!row) return std::optional<BlobInfo>{};
  return std::optional<BlobInfo>(BlobInfo{std::string(sha256), st.i64(0), true});
}

Expected<std::unique_ptr<BlobReader>> SqliteStore::open_blob(std::string_view sha256) {
  if (!is_sha256_hex(sha256)) return invalid("'" + std::string(sha256) + "' is not a lowercase hex SHA-256");
  TRY(info, stat_blob(sha256));
  if (!info) return not_found("blob " + std::string(sha256) + " is not stored");
  TRY(f, blobs_.open(std::string(sha256)));
  return std::unique_ptr<BlobReader>(new FileBlobReader(std::move(f), std::string(sha256), info->size));
}

Expected<Artifact> SqliteStore::attach_artifact(JobId job_id, const ArtifactRef& ref) {
  Millis at = now();
  return write([&](Conn& c) -> Expected<Artifact> {
    TRY_OK(load_job(c, job_id));
    TRY_OK(attach(c, job_id, ref, at));
    TRY(st, c.prepare("SELECT size FROM blobs WHERE sha256 = ?1"));
    st.bind(1, ref.sha256);
    TRY(row, st.step());
    return Artifact{ref.name, ref.sha256, row ? st.i64(0) : 0, ref.machine, at};
  });
}

Expected<std::vector<Artifact>> SqliteStore::list_artifacts(const Principal& who, JobId job) {
  return read([&](Conn& c) -> Expected<std::vector<Artifact>> {
    TRY_OK(load_visible_job(c, who, job));
    TRY(st, c.prepare("SELECT a.name, a.sha256, b.size, a.machine, a.created_at FROM artifacts a "
                      "JOIN blobs b ON b.sha256 = a.sha256 WHERE a.job_id = ?1 ORDER BY a.name, a.machine"));
    st.bind(1, job);
    std::vector<Artifact> out;
    for (;;) {
      TRY(row, st.step());
      if (!row) break;
      out.push_back(Artifact{st.text(0), st.text(1), st.i64(2), st.text(3), st.i64(4)});
    }
    return out;
  });
}

}  // namespace

Expected<std::unique_ptr<Store>> open_sqlite_store(const std::string& path, Options options) {
  if (path.empty()) return make_error(ErrorCode::InvalidArgument, "storage: no database path given");
  if (options.migrate_to < 0 || options.migrate_to > latest_schema_version())
    return make_error(ErrorCode::InvalidArgument, "storage: no schema version " + std::to_string(options.migrate_to));
  auto store = std::make_unique<SqliteStore>(path, std::move(options));
  TRY_OK(store->init());
  return std::unique_ptr<Store>(std::move(store));
}

}  // namespace knitd::storage
