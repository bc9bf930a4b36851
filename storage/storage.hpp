// storage/: knitd's persistent state behind one interface.
//
// Everything the service must not lose lives here: jobs and their state
// machine, the tasks workers lease, shop claims, per-job events, artifacts
// (content-addressed blobs), machines, API keys and idempotency keys. The
// server and the workers are built on this interface only; SQLite is one
// backend (open_sqlite_store), a second one can implement the same class.
//
// Rules every backend keeps:
// - Every state change is one transaction: a call either happens entirely
//   (rows, events, follow-up tasks) or not at all. A call that returned a
//   value has been made durable before returning, so a process killed at any
//   moment afterwards loses nothing it reported as done. (The SQLite backend
//   group-commits concurrent calls: each runs in its own savepoint inside a
//   shared transaction, so each is still all-or-nothing on its own.)
// - No call throws or crashes on I/O trouble; each returns Expected with an
//   Error whose message names what failed (the backend's message, the path).
//   Error codes: NotFound (no such job, key, blob, or not visible to the
//   caller), Conflict (the current state forbids it: an illegal transition,
//   a lost or expired lease, an idempotency key reused for another request),
//   PermissionDenied (revoked key, wrong role), InvalidArgument (malformed
//   input), Io (the database or a blob file could not be read or written,
//   including "database is locked" after the busy timeout), Internal.
// - Times are milliseconds since the Unix epoch, taken from Options::clock,
//   so tests can move time without sleeping. Lease durations (lease_ms) are
//   1 ms to 30 days; others are InvalidArgument.
// - Calls are safe from many threads at once on one Store.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "core/common/expected.hpp"

namespace knitd::storage {

using Millis = std::int64_t;  // milliseconds since the Unix epoch
using JobId = std::int64_t;
using TaskId = std::int64_t;
using ClaimId = std::int64_t;
using KeyId = std::int64_t;
using MachineId = std::int64_t;

// ---------------------------------------------------------------------------
// Job state machine.
//
//   received    -> designing            a design task is leased
//   designing   -> designed             the design is done
//   designed    -> compiling            a compile task (for a machine profile) is leased
//   compiling   -> ready | designed     compiled | interrupted, queued again
//   ready       -> claimed | compiling  a shop claims it | compiled for another machine
//   claimed     -> fabricating | ready  the shop started | claim released or expired
//   fabricating -> done | ready         the shop finished | claim released or expired
//   any state but done, failed, cancelled -> failed | cancelled
//
// Design happens once per job; compiling is per machine profile, so a
// designed (or ready) job can be compiled again for the machine of a shop
// that wants it; Job::machine says which profile it is ready for. A compile
// whose lease expires, or that fails retryably, hands the job back
// (compiling -> designed). The table is transition_allowed(); every change
// writes a "state" event.
enum class JobState : std::uint8_t {
  Received, Designing, Designed, Compiling, Ready, Claimed, Fabricating, Done, Failed, Cancelled,
};
const char* to_string(JobState s);
std::optional<JobState> parse_job_state(std::string_view s);
bool is_terminal(JobState s);  // done, failed, cancelled
bool transition_allowed(JobState from, JobState to);

// API key roles. Storefronts submit and see only their own jobs; shops
// register machines, see the queue (ready jobs) and the jobs they claimed,
// and claim and report; workers (remote knitd-worker processes) lease tasks;
// admins see and do everything.
enum class Role : std::uint8_t { Storefront, Shop, Worker, Admin };
const char* to_string(Role r);
std::optional<Role> parse_role(std::string_view s);

// Who is asking. Read and list calls filter by it; write calls check it.
struct Principal {
  KeyId key_id = 0;  // 0 only for the service itself (role Admin)
  Role role = Role::Admin;
  static Principal service() { return {}; }
};

struct ApiKey {
  KeyId id = 0;
  std::string name;
  Role role = Role::Storefront;
  std::string prefix;        // the first characters of the secret, for display ("knitd_ab12cd")
  Millis created_at = 0;
  std::optional<Millis> revoked_at;
  Principal principal() const { return {id, role}; }
};

struct NewApiKey {
  ApiKey key;
  std::string secret;  // shown once; storage keeps only its SHA-256
};

struct Job {
  JobId id = 0;
  KeyId owner = 0;            // the storefront key that submitted it (0: the service)
  JobState state = JobState::Received;
  std::string mesh_sha256;    // blob holding the uploaded mesh
  std::string mesh_format;    // "obj", "off", "ply", "stl"
  std::string params;         // design parameters, canonical JSON text (opaque to storage)
  std::string params_hash;    // sha256 hex of params
  std::string machine;        // machine profile it is compiled (or to be compiled) for; "" if none yet
  std::string idempotency_key;  // "" if none was given
  std::string customer_ref;   // the storefront's order reference ("" if none)
  KeyId claimed_by = 0;       // shop key holding the current claim, 0 if none
  ClaimId claim_id = 0;       // current claim, 0 if none
  std::string error;          // why it failed or was cancelled
  Millis created_at = 0;
  Millis updated_at = 0;
};

struct SubmitRequest {
  std::string mesh_sha256;      // must name a stored blob
  std::string mesh_format;
  std::string params;           // canonical JSON: equal parameters must give equal text
  std::string machine;          // optional target machine profile
  std::string idempotency_key;  // optional; same owner + key -> same job
  int max_attempts = 3;         // for the design task (and compile tasks made from it)
  std::string customer_ref;     // optional; stored with the job (not part of the request identity)
};

struct SubmitResult {
  Job job;
  bool created = false;  // false: the idempotency key named an existing job
};

struct JobFilter {
  std::vector<JobState> states;  // empty: any state
  JobId before = 0;              // paging cursor: only ids below it (0: from the newest)
  int limit = 50;                // 1..1000
};

struct JobPage {
  std::vector<Job> jobs;  // newest first
  JobId next = 0;         // pass as JobFilter::before for the next page; 0 when there is none
};

// ---------------------------------------------------------------------------
// Tasks: units of worker work. A task is leased with a deadline; a worker that
// does not heartbeat in time loses it and the task is queued again, until it
// has been attempted max_attempts times: then it and its job fail with the
// reason. Leasing a design task moves its job received -> designing;
// completing it moves designing -> designed. Compile tasks move
// designed|ready -> compiling -> ready, one at a time per job: a compile task
// waits in the queue while its job is not yet designed, is compiling, or is
// held by a shop. Preview tasks change no state, and their failure does not
// fail the job. A queued task whose job ended is cancelled when reached.
enum class TaskKind : std::uint8_t { Design, Compile, Preview };
enum class TaskState : std::uint8_t { Queued, Leased, Done, Failed, Cancelled };
const char* to_string(TaskKind k);
const char* to_string(TaskState s);
std::optional<TaskKind> parse_task_kind(std::string_view s);
std::optional<TaskState> parse_task_state(std::string_view s);

struct Task {
  TaskId id = 0;
  JobId job_id = 0;
  TaskKind kind = TaskKind::Design;
  std::string machine;       // compile: the machine profile
  TaskState state = TaskState::Queued;
  int attempts = 0;          // leases handed out so far
  int max_attempts = 3;
  std::string worker;        // current or last lease holder
  Millis lease_deadline = 0; // while leased
  std::string last_error;
  Millis created_at = 0;
  Millis updated_at = 0;
};

// Proof of holding a task's lease: stale holders (whose lease expired and
// was handed to someone else, even the same worker again) are refused.
struct TaskLease {
  TaskId task_id = 0;
  std::string worker;
  int attempt = 0;
};

struct NewTask {
  TaskKind kind = TaskKind::Compile;
  std::string machine;
  int max_attempts = 3;
};

struct Artifact {
  std::string name;     // "asm.json", "program.k", "preview.svg", ...
  std::string sha256;   // blob
  std::int64_t size = 0;
  std::string machine;  // "" if machine independent
  Millis created_at = 0;
};

struct ArtifactRef {
  std::string name;
  std::string sha256;
  std::string machine;
};

struct TaskCompletion {
  std::vector<ArtifactRef> artifacts;  // attached to the job (replacing same name + machine)
  std::vector<NewTask> follow_ups;     // queued in the same transaction
};

// ---------------------------------------------------------------------------
// Shop claims: a lease on a ready job, with a deadline the shop renews.
enum class ClaimState : std::uint8_t { Active, Released, Expired, Finished };
const char* to_string(ClaimState s);
std::optional<ClaimState> parse_claim_state(std::string_view s);

struct Machine {
  MachineId id = 0;
  KeyId owner = 0;        // shop key
  std::string name;       // the shop's name for it
  std::string profile;    // machine profile name (what jobs are compiled for)
  Millis created_at = 0;
};

struct Claim {
  ClaimId id = 0;
  JobId job_id = 0;
  KeyId shop = 0;
  MachineId machine_id = 0;
  ClaimState state = ClaimState::Active;
  Millis deadline = 0;
  Millis created_at = 0;
  Millis updated_at = 0;
};

// ---------------------------------------------------------------------------
// Events: per-job history, in one global sequence (seq strictly increases),
// so a watcher reads "events of job J after seq S" and resumes where it was.
struct Event {
  std::int64_t seq = 0;
  JobId job_id = 0;
  Millis at = 0;
  std::string kind;     // "state", "progress", "task", "claim"
  std::optional<JobState> state;  // kind "state": the new state
  double fraction = -1;           // kind "progress": 0..1, else -1
  std::string stage;              // progress: stage name ("remesh", "schedule"); task: kind
  std::string message;
};

// ---------------------------------------------------------------------------
// Blobs: content-addressed by SHA-256, streamed in and out.

struct BlobInfo {
  std::string sha256;  // lowercase hex
  std::int64_t size = 0;
  bool existed = false;  // commit(): the same content was already stored
};

// Accepts chunks, hashes them as they come and writes them to a temporary
// file; commit() makes the file durable under its hash and records it. A
// writer destroyed without commit() leaves nothing behind.
class BlobWriter {
 public:
  virtual ~BlobWriter() = default;
  virtual Expected<bool> write(std::span<const std::byte> chunk) = 0;
  Expected<bool> write(std::string_view chunk) {
    return write(std::as_bytes(std::span<const char>(chunk.data(), chunk.size())));
  }
  virtual std::int64_t bytes_written() const = 0;
  // Precondition: not committed yet. After it (success or not) only the
  // destructor may be called.
  virtual Expected<BlobInfo> commit() = 0;
};

// Yields a blob in chunks. The content is re-hashed while reading; the read
// that reaches the end returns an Io error if it does not match the name
// (the file was damaged on disk).
class BlobReader {
 public:
  virtual ~BlobReader() = default;
  virtual std::int64_t size() const = 0;
  // Fills up to out.size() bytes; returns how many, 0 at the end.
  virtual Expected<std::size_t> read(std::span<std::byte> out) = 0;
};

// ---------------------------------------------------------------------------
struct Options {
  // Where blobs live; "" means "<database path>.blobs" beside the database.
  std::string blob_dir;
  // How long a call waits for another process's write lock before failing
  // with "database is locked".
  int busy_timeout_ms = 5000;
  // true: PRAGMA synchronous=FULL (a commit survives power loss). false:
  // NORMAL (survives a killed process, may lose the last commits on power
  // loss). Both survive kill -9.
  bool synchronous_full = true;
  // The time source; defaults to the system clock.
  std::function<Millis()> clock;
  // Tests only: migrate no further than this schema version (0: latest).
  int migrate_to = 0;
};

class Store {
 public:
  virtual ~Store() = default;

  // --- schema -------------------------------------------------------------
  // The schema version of the open database (after migrations).
  virtual Expected<int> schema_version() = 0;
  // Runs the backend's consistency check; returns "ok" or its findings.
  virtual Expected<std::string> check_integrity() = 0;

  // --- API keys -----------------------------------------------------------
  // Makes a key with a fresh random secret (32 bytes from the OS CSPRNG).
  // Output: the key and the secret, which is never retrievable again.
  virtual Expected<NewApiKey> create_api_key(std::string_view name, Role role) = 0;
  // The key whose secret this is. NotFound for an unknown secret,
  // PermissionDenied for a revoked key.
  virtual Expected<ApiKey> authenticate(std::string_view secret) = 0;
  // Revokes a key (idempotent: revoking twice keeps the first time).
  virtual Expected<ApiKey> revoke_api_key(KeyId id) = 0;
  virtual Expected<std::vector<ApiKey>> list_api_keys() = 0;

  // --- machines -------------------------------------------------------------
  // Precondition: who is a shop (or admin). profile is a machine profile name.
  // With profile_json (a profile definition the caller has validated), the
  // profile is stored under that name in the same transaction; a name is
  // defined once: the same definition again is fine, a different one is a
  // Conflict (jobs compiled for it must keep meaning the same machine).
  virtual Expected<Machine> register_machine(const Principal& who, std::string_view name,
                                             std::string_view profile, std::string_view profile_json = {}) = 0;
  // A stored profile definition by name; nullopt when none is stored (it may
  // be a built-in one).
  virtual Expected<std::optional<std::string>> machine_profile_json(std::string_view profile) = 0;
  // The names of the stored profile definitions, sorted.
  virtual Expected<std::vector<std::string>> list_machine_profiles() = 0;
  // Shops see their own machines, admins all.
  virtual Expected<std::vector<Machine>> list_machines(const Principal& who) = 0;

  // --- jobs -----------------------------------------------------------------
  // Accepts an order: the job (state received), its "state" event and its
  // design task, in one transaction. With an idempotency key, a second
  // submit by the same owner with the same key returns the first job
  // (created = false) however many arrive at once; the same key with a
  // different request (mesh, params, machine) is a Conflict.
  // Preconditions: who is a storefront or admin; the mesh blob exists.
  virtual Expected<SubmitResult> submit_job(const Principal& who, const SubmitRequest& req) = 0;
  // NotFound also when the job is not visible to who.
  virtual Expected<Job> get_job(const Principal& who, JobId id) = 0;
  // The jobs visible to who, filtered, newest first, one page.
  virtual Expected<JobPage> list_jobs(const Principal& who, const JobFilter& filter) = 0;
  // Moves a job to a new state and records the event. Conflict (naming both
  // states) if the state machine does not allow it. Meant for the workers
  // layer; the task and claim calls below make their transitions themselves.
  virtual Expected<Job> transition_job(JobId id, JobState to, std::string_view message) = 0;
  // Cancels a job in any non-terminal state: its open tasks are cancelled
  // and its claim released. Storefronts may cancel their own jobs only.
  virtual Expected<Job> cancel_job(const Principal& who, JobId id, std::string_view reason) = 0;
  // Result reuse: the newest job with the same mesh bytes and parameters
  // whose design finished (state designed or later, but not failed or
  // cancelled), if any. Its artifacts are list_artifacts(job).
  virtual Expected<std::optional<Job>> find_reusable(std::string_view mesh_sha256,
                                                     std::string_view params_hash) = 0;

  // --- events ---------------------------------------------------------------
  // The job's events with seq > after, oldest first, at most limit.
  virtual Expected<std::vector<Event>> events_after(const Principal& who, JobId id,
                                                    std::int64_t after, int limit = 1000) = 0;
  // The progress of the stage running now: the job's latest event when it is
  // a "progress" event (a state change or a task event since means none).
  // No visibility check: for callers that already loaded the job for who.
  virtual Expected<std::optional<Event>> current_progress(JobId id) = 0;

  // --- tasks ----------------------------------------------------------------
  // Adds a task for a job (e.g. compile for a machine a shop has).
  virtual Expected<Task> enqueue_task(JobId job, const NewTask& task) = 0;
  // Leases the oldest queued task of one of these kinds (all if empty) to
  // worker until now + lease_ms, first requeueing (or failing, when out of
  // attempts) tasks whose leases expired. nullopt: nothing to do.
  virtual Expected<std::optional<Task>> lease_task(std::string_view worker,
                                                   std::span<const TaskKind> kinds,
                                                   Millis lease_ms) = 0;
  // Extends a lease to now + lease_ms. Conflict if the lease expired or was
  // handed to someone else; Cancelled if the job was cancelled (stop work).
  virtual Expected<Task> heartbeat_task(const TaskLease& lease, Millis lease_ms) = 0;
  // Records progress (0..1) as a "progress" event. Same checks as heartbeat.
  virtual Expected<bool> report_progress(const TaskLease& lease, double fraction,
                                         std::string_view stage, std::string_view message) = 0;
  // Finishes a task: its artifacts attached, the job's state advanced, the
  // follow-up tasks queued, all in one transaction. Same checks as heartbeat.
  // Precondition: each artifact's blob exists.
  virtual Expected<Task> complete_task(const TaskLease& lease, const TaskCompletion& done) = 0;
  // Gives a task up. retryable and attempts left: queued again; otherwise the
  // task fails and so does its job (unless it is a preview), with reason.
  virtual Expected<Task> fail_task(const TaskLease& lease, std::string_view reason,
                                   bool retryable) = 0;
  virtual Expected<Task> get_task(TaskId id) = 0;
  virtual Expected<std::vector<Task>> list_tasks(JobId job) = 0;
  // Requeues or fails expired task leases and returns expired claims' jobs
  // to the queue. Returns how many leases and claims it expired. lease_task
  // and claim_job do this themselves; a periodic call keeps states current.
  virtual Expected<int> expire_leases() = 0;

  // --- shop claims ------------------------------------------------------------
  // Claims a ready job for one of who's machines until now + lease_ms: the
  // job goes ready -> claimed. Conflict if it is not ready (or was compiled
  // for another machine profile than the machine's).
  virtual Expected<Claim> claim_job(const Principal& who, JobId job, MachineId machine,
                                    Millis lease_ms) = 0;
  // Extends an active, unexpired claim to now + lease_ms. Conflict otherwise.
  virtual Expected<Claim> renew_claim(const Principal& who, ClaimId claim, Millis lease_ms) = 0;
  // The shop's report on a claimed job: to is Fabricating, Done or Failed.
  // Done and Failed finish the claim. Requires an active, unexpired claim.
  virtual Expected<Job> report_fabrication(const Principal& who, ClaimId claim, JobState to,
                                           std::string_view message) = 0;
  // Gives the job back to the queue (claimed|fabricating -> ready).
  virtual Expected<Job> release_claim(const Principal& who, ClaimId claim,
                                      std::string_view reason) = 0;
  virtual Expected<Claim> get_claim(ClaimId id) = 0;

  // --- artifacts ----------------------------------------------------------------
  // Streams a new blob in. The writer may outlive nothing: destroy it before
  // the Store.
  virtual Expected<std::unique_ptr<BlobWriter>> create_blob() = 0;
  // Streams a stored blob out. NotFound if there is no such blob.
  virtual Expected<std::unique_ptr<BlobReader>> open_blob(std::string_view sha256) = 0;
  virtual Expected<std::optional<BlobInfo>> stat_blob(std::string_view sha256) = 0;
  // Attaches a stored blob to a job under a name (replacing one with the same
  // name and machine).
  virtual Expected<Artifact> attach_artifact(JobId job, const ArtifactRef& ref) = 0;
  // The job's artifacts, visible to who as the job is.
  virtual Expected<std::vector<Artifact>> list_artifacts(const Principal& who, JobId job) = 0;
};

// Opens (creating if absent) a SQLite database in WAL mode and migrates it
// to the current schema. Refuses a database from a newer knitd, a file that
// is not a SQLite database, and a SQLite database of another application.
//
// Concurrency: a pool of connections, one per concurrent caller (a call
// takes a connection for its duration and gives it back), so reads run in
// parallel. Writes queue inside the process and are group-committed by one
// thread at a time (one BEGIN IMMEDIATE ... COMMIT, one fsync, for all the
// writes that queued meanwhile); across processes BEGIN IMMEDIATE waits up
// to busy_timeout for the other writer.
Expected<std::unique_ptr<Store>> open_sqlite_store(const std::string& path, Options options = {});

// The newest schema version this build knows.
int latest_schema_version();

// SHA-256 helpers (OpenSSL EVP), lowercase hex.
std::string sha256_hex(std::string_view bytes);

}  // namespace knitd::storage
