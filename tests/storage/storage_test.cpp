// storage/ against real SQLite files in a temporary directory.
#include <gtest/gtest.h>
#include <signal.h>
#include <sqlite3.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <sstream>
#include <thread>

#include "storage/hash.hpp"
#include "storage/schema.hpp"
#include "storage/storage.hpp"

namespace fs = std::filesystem;
using namespace knitd;
using namespace knitd::storage;

namespace {

// Fails the test with the error's message if e holds an error.
#define ASSERT_OK(e) ASSERT_TRUE((e).has_value()) << (e).error().to_string()
#define EXPECT_OK(e) EXPECT_TRUE((e).has_value()) << (e).error().to_string()

class TempDir {
 public:
  TempDir() {
    std::string tmpl = (fs::temp_directory_path() / "knitd-storage-XXXXXX").string();
    char* p = ::mkdtemp(tmpl.data());
    if (!p) std::abort();
    path_ = p;
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

std::string read_all(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

class StorageTest : public ::testing::Test {
 protected:
  void SetUp() override { open(); }

  void open(Options o = {}) {
    store_.reset();
    o.clock = [this] { return clock_.load(); };
    auto s = open_sqlite_store(db_path(), std::move(o));
    ASSERT_OK(s);
    store_ = std::move(*s);
  }
  std::string db_path() const { return (dir_.path() / "knitd.db").string(); }

  // A stored mesh blob; returns its sha256.
  std::string put_blob(std::string_view bytes) {
    auto w = store_->create_blob();
    EXPECT_OK(w);
    EXPECT_OK((*w)->write(bytes));
    auto info = (*w)->commit();
    EXPECT_OK(info);
    return info->sha256;
  }

  Principal key(Role role, const std::string& name) {
    auto k = store_->create_api_key(name, role);
    EXPECT_OK(k);
    return k->key.principal();
  }

  Job submit(const Principal& who, const std::string& mesh, std::string params = "{}",
             std::string idem = "", int max_attempts = 3) {
    SubmitRequest r;
    r.mesh_sha256 = mesh;
    r.mesh_format = "obj";
    r.params = std::move(params);
    r.idempotency_key = std::move(idem);
    r.max_attempts = max_attempts;
    auto s = store_->submit_job(who, r);
    EXPECT_OK(s);
    return s ? s->job : Job{};
  }

  Task lease(const std::string& worker, Millis ms = 1000, std::vector<TaskKind> kinds = {}) {
    auto t = store_->lease_task(worker, kinds, ms);
    EXPECT_OK(t);
    EXPECT_TRUE(t && t->has_value()) << "nothing to lease";
    return (t && *t) ? **t : Task{};
  }

  TempDir dir_;
  std::atomic<Millis> clock_{1'700'000'000'000};
  std::unique_ptr<Store> store_;
};

// --- migrations and opening -------------------------------------------------

TEST_F(StorageTest, EmptyDatabaseGetsLatestSchemaInWalMode) {
  auto v = store_->schema_version();
  ASSERT_OK(v);
  EXPECT_EQ(*v, latest_schema_version());
  EXPECT_GE(latest_schema_version(), 3);
  store_.reset();
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(db_path().c_str(), &db), SQLITE_OK);
  sqlite3_stmt* st = nullptr;
  ASSERT_EQ(sqlite3_prepare_v2(db, "PRAGMA journal_mode", -1, &st, nullptr), SQLITE_OK);
  ASSERT_EQ(sqlite3_step(st), SQLITE_ROW);
  EXPECT_STREQ(reinterpret_cast<const char*>(sqlite3_column_text(st, 0)), "wal");
  sqlite3_finalize(st);
  sqlite3_close(db);
  EXPECT_TRUE(fs::is_directory(db_path() + ".blobs"));
}

TEST_F(StorageTest, UpgradesVersion1Database) {
  store_.reset();
  fs::remove(db_path());
  // A database as the first release wrote it: migration 1 only, with a job.
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(db_path().c_str(), &db), SQLITE_OK);
  std::string v1(migrations()[0].sql);
  std::string mesh = sha256_hex("old mesh");
  std::string sql = v1 + "PRAGMA user_version=1; PRAGMA application_id=" + std::to_string(kApplicationId) +
                    ";INSERT INTO blobs VALUES ('" + mesh + "', 8, 1);"
                    "INSERT INTO jobs(owner, state, mesh_sha256, mesh_format, params, params_hash, created_at, "
                    "updated_at) VALUES (0, 'designed', '" + mesh + "', 'obj', '{}', 'h', 1, 2);";
  char* err = nullptr;
  ASSERT_EQ(sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &err), SQLITE_OK) << (err ? err : "");
  sqlite3_close(db);

  open();
  auto v = store_->schema_version();
  ASSERT_OK(v);
  EXPECT_EQ(*v, latest_schema_version());
  auto job = store_->get_job(Principal::service(), 1);
  ASSERT_OK(job);
  EXPECT_EQ(job->state, JobState::Designed);
  EXPECT_EQ(job->machine, "");  // column added by version 2
  EXPECT_EQ(job->claim_id, 0);
  // The new tables work on the upgraded file.
  auto t = store_->enqueue_task(1, NewTask{TaskKind::Compile, "swg091n2", 3});
  ASSERT_OK(t);
  auto integrity = store_->check_integrity();
  ASSERT_OK(integrity);
  EXPECT_EQ(*integrity, "ok");
}

TEST_F(StorageTest, StepwiseMigrationOfAStoreMadeDatabase) {
  store_.reset();
  fs::remove(db_path());
  Options o;
  o.migrate_to = 1;
  open(o);
  EXPECT_EQ(*store_->schema_version(), 1);
  auto k = store_->create_api_key("early", Role::Storefront);
  ASSERT_OK(k);
  open();
  EXPECT_EQ(*store_->schema_version(), latest_schema_version());
  auto a = store_->authenticate(k->secret);
  ASSERT_OK(a);
  EXPECT_EQ(a->name, "early");
}

TEST_F(StorageTest, RefusesNewerSchema) {
  store_.reset();
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(db_path().c_str(), &db), SQLITE_OK);
  std::string sql = "PRAGMA user_version=" + std::to_string(latest_schema_version() + 1);
  ASSERT_EQ(sqlite3_exec(db, sql.c_str(), nullptr, nullptr, nullptr), SQLITE_OK);
  sqlite3_close(db);
  auto s = open_sqlite_store(db_path());
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().code, ErrorCode::Unsupported);
  EXPECT_NE(s.error().message.find("newer"), std::string::npos) << s.error().message;
  EXPECT_NE(s.error().message.find(db_path()), std::string::npos) << s.error().message;
}

TEST_F(StorageTest, GarbageFileIsAClearError) {
  store_.reset();
  std::string path = (dir_.path() / "garbage.db").string();
  {
    std::ofstream f(path, std::ios::binary);
    std::mt19937 rng(7);
    for (int i = 0; i < 16384; ++i) f.put(static_cast<char>(rng()));
  }
  auto s = open_sqlite_store(path);
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().message.find(path), std::string::npos) << s.error().message;
  EXPECT_NE(s.error().message.find("not a database"), std::string::npos) << s.error().message;

  // A SQLite header followed by garbage.
  std::string path2 = (dir_.path() / "header.db").string();
  {
    std::ofstream f(path2, std::ios::binary);
    f.write("SQLite format 3", 16);
    std::mt19937 rng(9);
    for (int i = 0; i < 8192; ++i) f.put(static_cast<char>(rng()));
  }
  auto s2 = open_sqlite_store(path2);
  ASSERT_FALSE(s2);
  EXPECT_NE(s2.error().message.find(path2), std::string::npos) << s2.error().message;

  // Another application's SQLite database.
  std::string path3 = (dir_.path() / "other.db").string();
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path3.c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db, "CREATE TABLE photos(x)", nullptr, nullptr, nullptr), SQLITE_OK);
  sqlite3_close(db);
  auto s3 = open_sqlite_store(path3);
  ASSERT_FALSE(s3);
  EXPECT_NE(s3.error().message.find("another application"), std::string::npos) << s3.error().message;

  // A directory where the file should be, and an unwritable place.
  auto s4 = open_sqlite_store(dir_.path().string());
  EXPECT_FALSE(s4);
  auto s5 = open_sqlite_store("/proc/knitd-no/such.db");
  ASSERT_FALSE(s5);
  EXPECT_NE(s5.error().message.find("/proc/knitd-no"), std::string::npos) << s5.error().message;
}

TEST_F(StorageTest, DamagedDatabasePagesGiveErrorsNotCrashes) {
  auto shop = Principal::service();
  std::string mesh = put_blob("mesh");
  for (int i = 0; i < 300; ++i) submit(shop, mesh, "{\"i\":" + std::to_string(i) + ",\"pad\":\"" +
                                                   std::string(200, 'x') + "\"}");
  store_.reset();  // checkpoints the WAL into the file
  {
    std::fstream f(db_path(), std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(4096 * 3);
    std::mt19937 rng(3);
    for (int i = 0; i < 4096 * 6; ++i) f.put(static_cast<char>(rng()));
  }
  auto s = open_sqlite_store(db_path());
  if (!s) {
    SUCCEED() << "refused at open: " << s.error().message;
    return;
  }
  // Whatever each call finds, it returns (an error or a value), never crashes.
  auto integrity = (*s)->check_integrity();
  if (integrity) {
    EXPECT_NE(*integrity, "ok");
  }
  int errors = 0;
  for (JobId id = 1; id <= 300; ++id)
    if (!(*s)->get_job(Principal::service(), id)) ++errors;
  auto page = (*s)->list_jobs(Principal::service(), JobFilter{{}, 0, 1000});
  if (!page) ++errors;
  EXPECT_GT(errors + (integrity ? 0 : 1), 0);
}

// --- job state machine ----------------------------------------------------------

TEST(JobStateMachine, TableAndNames) {
  for (int i = 0; i <= static_cast<int>(JobState::Cancelled); ++i) {
    auto s = static_cast<JobState>(i);
    EXPECT_EQ(parse_job_state(to_string(s)), s);
    for (int j = 0; j <= static_cast<int>(JobState::Cancelled); ++j)
      if (is_terminal(s)) {
        EXPECT_FALSE(transition_allowed(s, static_cast<JobState>(j)));
      }
  }
  EXPECT_TRUE(transition_allowed(JobState::Received, JobState::Designing));
  EXPECT_FALSE(transition_allowed(JobState::Received, JobState::Ready));
  EXPECT_TRUE(transition_allowed(JobState::Fabricating, JobState::Failed));
  EXPECT_TRUE(transition_allowed(JobState::Claimed, JobState::Ready));
}

TEST_F(StorageTest, JobLifecycle) {
  auto front = key(Role::Storefront, "store");
  auto shop = key(Role::Shop, "shop");
  std::string mesh = put_blob("v 0 0 0\n");
  Job job = submit(front, mesh, "{\"size\":10}");
  EXPECT_EQ(job.state, JobState::Received);
  EXPECT_EQ(job.owner, front.key_id);
  EXPECT_EQ(job.params_hash, sha256_hex("{\"size\":10}"));

  Task design = lease("w1");
  EXPECT_EQ(design.kind, TaskKind::Design);
  EXPECT_EQ(design.job_id, job.id);
  EXPECT_EQ(store_->get_job(front, job.id)->state, JobState::Designing);
  std::string asm_sha = put_blob("{\"faces\":[]}");
  auto done = store_->complete_task({design.id, "w1", design.attempts},
                                    TaskCompletion{{{"asm.json", asm_sha, ""}}, {{TaskKind::Compile, "swg091n2", 3}}});
  ASSERT_OK(done);
  EXPECT_EQ(done->state, TaskState::Done);
  EXPECT_EQ(store_->get_job(front, job.id)->state, JobState::Designed);

  Task compile = lease("w2");
  EXPECT_EQ(compile.kind, TaskKind::Compile);
  EXPECT_EQ(compile.machine, "swg091n2");
  auto compiling = store_->get_job(front, job.id);
  EXPECT_EQ(compiling->state, JobState::Compiling);
  EXPECT_EQ(compiling->machine, "swg091n2");
  std::string prog = put_blob(";!knitout-2\n");
  ASSERT_OK(store_->complete_task({compile.id, "w2", 1}, TaskCompletion{{{"program.k", prog, "swg091n2"}}, {}}));
  EXPECT_EQ(store_->get_job(front, job.id)->state, JobState::Ready);

  auto m = store_->register_machine(shop, "left bed", "swg091n2");
  ASSERT_OK(m);
  auto claim = store_->claim_job(shop, job.id, m->id, 60'000);
  ASSERT_OK(claim);
  EXPECT_EQ(store_->get_job(front, job.id)->state, JobState::Claimed);
  ASSERT_OK(store_->report_fabrication(shop, claim->id, JobState::Fabricating, "on the machine"));
  auto fin = store_->report_fabrication(shop, claim->id, JobState::Done, "");
  ASSERT_OK(fin);
  EXPECT_EQ(fin->state, JobState::Done);
  EXPECT_EQ(store_->get_claim(claim->id)->state, ClaimState::Finished);

  auto arts = store_->list_artifacts(front, job.id);
  ASSERT_OK(arts);
  ASSERT_EQ(arts->size(), 2u);
  EXPECT_EQ((*arts)[0].name, "asm.json");
  EXPECT_EQ((*arts)[1].machine, "swg091n2");

  // The state events, in order.
  auto ev = store_->events_after(front, job.id, 0);
  ASSERT_OK(ev);
  std::vector<JobState> states;
  for (const Event& e : *ev)
    if (e.kind == "state") states.push_back(*e.state);
  std::vector<JobState> want = {JobState::Received, JobState::Designing, JobState::Designed, JobState::Compiling,
                                JobState::Ready,    JobState::Claimed,   JobState::Fabricating, JobState::Done};
  EXPECT_EQ(states, want);

  // Illegal transitions are refused, naming both states.
  auto bad = store_->transition_job(job.id, JobState::Designing, "again");
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().code, ErrorCode::Conflict);
  EXPECT_NE(bad.error().message.find("from done to designing"), std::string::npos) << bad.error().message;
  Job other = submit(front, mesh, "{\"size\":11}");
  auto bad2 = store_->transition_job(other.id, JobState::Ready, "");
  ASSERT_FALSE(bad2);
  EXPECT_NE(bad2.error().message.find("from received to ready"), std::string::npos) << bad2.error().message;
  EXPECT_EQ(store_->get_job(front, other.id)->state, JobState::Received);
  auto cancel = store_->cancel_job(front, job.id, "");
  ASSERT_FALSE(cancel);
  EXPECT_EQ(cancel.error().code, ErrorCode::Conflict);
}

TEST_F(StorageTest, SubmitChecksRoleAndMesh) {
  auto shop = key(Role::Shop, "shop");
  std::string mesh = put_blob("m");
  SubmitRequest r{mesh, "obj", "{}", "", "", 3};
  auto s = store_->submit_job(shop, r);
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error().code, ErrorCode::PermissionDenied);
  r.mesh_sha256 = sha256_hex("never stored");
  auto s2 = store_->submit_job(Principal::service(), r);
  ASSERT_FALSE(s2);
  EXPECT_EQ(s2.error().code, ErrorCode::NotFound);
  r.mesh_sha256 = "xyz";
  EXPECT_EQ(store_->submit_job(Principal::service(), r).error().code, ErrorCode::InvalidArgument);
}

TEST_F(StorageTest, CancelStopsTasksAndReleasesClaim) {
  auto front = key(Role::Storefront, "store");
  std::string mesh = put_blob("m");
  Job job = submit(front, mesh);
  Task t = lease("w1");
  auto c = store_->cancel_job(front, job.id, "customer changed their mind");
  ASSERT_OK(c);
  EXPECT_EQ(c->state, JobState::Cancelled);
  EXPECT_EQ(c->error, "customer changed their mind");
  auto hb = store_->heartbeat_task({t.id, "w1", 1}, 1000);
  ASSERT_FALSE(hb);
  EXPECT_EQ(hb.error().code, ErrorCode::Cancelled);
  auto none = store_->lease_task("w2", {}, 1000);
  ASSERT_OK(none);
  EXPECT_FALSE(none->has_value());
}

// A write that fails halfway leaves nothing behind, also when it shares a
// group commit with writes that succeed.
TEST_F(StorageTest, FailedWriteLeavesNoTraceInAGroupCommit) {
  std::string mesh = put_blob("m");
  std::string good = put_blob("good artifact");
  std::string missing = sha256_hex("never stored");
  constexpr int kThreads = 8, kEach = 30;
  std::vector<JobId> jobs;
  std::vector<Task> tasks;
  for (int i = 0; i < kThreads; ++i) {
    jobs.push_back(submit(Principal::service(), mesh, "{\"t\":" + std::to_string(i) + "}").id);
    tasks.push_back(lease(std::string("w").append(std::to_string(i)), 3'600'000));
  }
  std::atomic<int> ok{0}, refused{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t)
    threads.emplace_back([&, t] {
      const Task& task = tasks[static_cast<std::size_t>(t)];
      for (int i = 0; i < kEach; ++i) {
        // Attaches the first artifact, then fails on the second: rolled back.
        TaskCompletion bad{{{"a.json", good, ""}, {"b.json", missing, ""}}, {}};
        auto r = store_->complete_task({task.id, task.worker, 1}, bad);
        if (!r && r.error().code == ErrorCode::NotFound) ++refused;
        // Meanwhile, ordinary submits succeed.
        SubmitRequest req{mesh, "obj", "{\"t\":" + std::to_string(t) + ",\"i\":" + std::to_string(i) + "}", "", "", 3};
        if (store_->submit_job(Principal::service(), req)) ++ok;
      }
    });
  for (auto& th : threads) th.join();
  EXPECT_EQ(refused.load(), kThreads * kEach);
  EXPECT_EQ(ok.load(), kThreads * kEach);
  for (int t = 0; t < kThreads; ++t) {
    EXPECT_TRUE(store_->list_artifacts(Principal::service(), jobs[static_cast<std::size_t>(t)])->empty());
    auto task = store_->get_task(tasks[static_cast<std::size_t>(t)].id);
    EXPECT_EQ(task->state, TaskState::Leased);
    EXPECT_EQ(store_->get_job(Principal::service(), jobs[static_cast<std::size_t>(t)])->state, JobState::Designing);
  }
  JobFilter all;
  all.limit = 1000;
  EXPECT_EQ(store_->list_jobs(Principal::service(), all)->jobs.size(),
            static_cast<std::size_t>(kThreads + kThreads * kEach));
  EXPECT_EQ(*store_->check_integrity(), "ok");
}

// --- idempotency --------------------------------------------------------------------

TEST_F(StorageTest, IdempotencyKeyUnderConcurrentSubmits) {
  auto front = key(Role::Storefront, "store");
  auto other = key(Role::Storefront, "other store");
  std::string mesh = put_blob("mesh bytes");
  constexpr int kThreads = 16, kEach = 25;
  std::atomic<int> created{0}, failures{0};
  std::vector<JobId> ids(kThreads * kEach);
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t)
    threads.emplace_back([&, t] {
      for (int i = 0; i < kEach; ++i) {
        SubmitRequest r{mesh, "obj", "{\"a\":1}", "", "order-42", 3};
        auto s = store_->submit_job(front, r);
        if (!s) {
          ++failures;
          ADD_FAILURE() << s.error().to_string();
          continue;
        }
        if (s->created) ++created;
        ids[t * kEach + i] = s->job.id;
        // Readers run alongside the writers.
        if (!store_->get_job(front, s->job.id)) ++failures;
      }
    });
  for (auto& th : threads) th.join();
  EXPECT_EQ(failures.load(), 0);
  EXPECT_EQ(created.load(), 1);
  std::set<JobId> distinct(ids.begin(), ids.end());
  EXPECT_EQ(distinct.size(), 1u);
  auto page = store_->list_jobs(Principal::service(), JobFilter{{}, 0, 100});
  ASSERT_OK(page);
  EXPECT_EQ(page->jobs.size(), 1u);
  EXPECT_EQ(store_->list_tasks(*distinct.begin())->size(), 1u);

  // Same key, different request: refused. Same key, other owner: its own job.
  SubmitRequest changed{mesh, "obj", "{\"a\":2}", "", "order-42", 3};
  auto c = store_->submit_job(front, changed);
  ASSERT_FALSE(c);
  EXPECT_EQ(c.error().code, ErrorCode::Conflict);
  auto o = store_->submit_job(other, changed);
  ASSERT_OK(o);
  EXPECT_TRUE(o->created);
  EXPECT_NE(o->job.id, *distinct.begin());
}

// Two stores on one file (as two processes would be): their writers wait
// for each other through BEGIN IMMEDIATE and busy_timeout, nothing fails.
TEST_F(StorageTest, TwoStoresOnOneFile) {
  std::string mesh = put_blob("m");
  Options o;
  o.clock = [this] { return clock_.load(); };
  auto second = open_sqlite_store(db_path(), o);
  ASSERT_OK(second);
  std::atomic<int> failures{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([&, t] {
      Store& s = t % 2 ? **second : *store_;
      for (int i = 0; i < 40; ++i) {
        SubmitRequest r{mesh, "obj", "{\"t\":" + std::to_string(t) + ",\"i\":" + std::to_string(i) + "}", "", "", 3};
        auto j = s.submit_job(Principal::service(), r);
        if (!j) {
          ++failures;
          ADD_FAILURE() << j.error().to_string();
        }
      }
    });
  for (auto& th : threads) th.join();
  EXPECT_EQ(failures.load(), 0);
  JobFilter all;
  all.limit = 1000;
  EXPECT_EQ((*second)->list_jobs(Principal::service(), all)->jobs.size(), 160u);
}

// --- task leases ---------------------------------------------------------------------

TEST_F(StorageTest, TaskLeaseExpiresAndIsRetriedThenFails) {
  std::string mesh = put_blob("m");
  Job job = submit(Principal::service(), mesh, "{}", "", 3);
  Task a = lease("w1", 1000);
  EXPECT_EQ(a.attempts, 1);
  EXPECT_EQ(a.lease_deadline, clock_.load() + 1000);

  // Heartbeats keep it.
  clock_ += 800;
  ASSERT_OK(store_->heartbeat_task({a.id, "w1", 1}, 1000));
  clock_ += 800;
  ASSERT_OK(store_->report_progress({a.id, "w1", 1}, 0.5, "remesh", "row 40 of 80"));
  auto nothing = store_->lease_task("w2", {}, 1000);
  ASSERT_OK(nothing);
  EXPECT_FALSE(nothing->has_value());

  // w1 goes silent: the lease expires and w2 gets the task.
  clock_ += 1001;
  auto hb = store_->heartbeat_task({a.id, "w1", 1}, 1000);
  ASSERT_FALSE(hb);
  EXPECT_EQ(hb.error().code, ErrorCode::Conflict);
  EXPECT_NE(hb.error().message.find("expired"), std::string::npos) << hb.error().message;
  Task b = lease("w2", 1000);
  EXPECT_EQ(b.id, a.id);
  EXPECT_EQ(b.attempts, 2);
  EXPECT_EQ(b.worker, "w2");
  EXPECT_EQ(store_->get_job(Principal::service(), job.id)->state, JobState::Designing);
  // The stale holder cannot finish it.
  auto stale = store_->complete_task({a.id, "w1", 1}, {});
  ASSERT_FALSE(stale);
  EXPECT_EQ(stale.error().code, ErrorCode::Conflict);

  clock_ += 1000;
  Task c = lease("w3", 1000);
  EXPECT_EQ(c.attempts, 3);
  clock_ += 1000;
  auto n = store_->expire_leases();
  ASSERT_OK(n);
  EXPECT_EQ(*n, 1);
  auto t = store_->get_task(a.id);
  EXPECT_EQ(t->state, TaskState::Failed);
  EXPECT_NE(t->last_error.find("expired"), std::string::npos);
  auto failed = store_->get_job(Principal::service(), job.id);
  EXPECT_EQ(failed->state, JobState::Failed);
  EXPECT_NE(failed->error.find("no attempts left after 3"), std::string::npos) << failed->error;
  EXPECT_NE(failed->error.find("w3"), std::string::npos) << failed->error;
}

TEST_F(StorageTest, FailTaskRetriesThenFailsWithReason) {
  std::string mesh = put_blob("m");
  Job job = submit(Principal::service(), mesh, "{}", "", 2);
  Task a = lease("w1");
  auto r = store_->fail_task({a.id, "w1", 1}, "solver ran out of memory", true);
  ASSERT_OK(r);
  EXPECT_EQ(r->state, TaskState::Queued);
  Task b = lease("w1");
  EXPECT_EQ(b.attempts, 2);
  auto r2 = store_->fail_task({b.id, "w1", 2}, "solver ran out of memory again", true);
  ASSERT_OK(r2);
  EXPECT_EQ(r2->state, TaskState::Failed);
  auto j = store_->get_job(Principal::service(), job.id);
  EXPECT_EQ(j->state, JobState::Failed);
  EXPECT_EQ(j->error, "design failed: solver ran out of memory again");

  // A non-retryable failure fails at once.
  Job job2 = submit(Principal::service(), mesh, "{\"x\":1}");
  Task c = lease("w1");
  EXPECT_EQ(c.job_id, job2.id);
  ASSERT_OK(store_->fail_task({c.id, "w1", 1}, "mesh is not manifold at vertex 12", false));
  EXPECT_EQ(store_->get_job(Principal::service(), job2.id)->error, "design failed: mesh is not manifold at vertex 12");
}

TEST_F(StorageTest, LeaseByKind) {
  std::string mesh = put_blob("m");
  submit(Principal::service(), mesh);
  std::vector<TaskKind> compile_only = {TaskKind::Compile};
  auto none = store_->lease_task("c1", compile_only, 1000);
  ASSERT_OK(none);
  EXPECT_FALSE(none->has_value());
  std::vector<TaskKind> design_only = {TaskKind::Design};
  EXPECT_EQ(lease("d1", 1000, design_only).kind, TaskKind::Design);
}

TEST_F(StorageTest, CompileTasksRunOneAtATimeAndRetryFromDesigned) {
  std::string mesh = put_blob("m");
  Job job = submit(Principal::service(), mesh);
  std::vector<TaskKind> compile_only = {TaskKind::Compile};
  // A compile queued before the design is done waits for it.
  ASSERT_OK(store_->enqueue_task(job.id, NewTask{TaskKind::Compile, "swg091n2", 2}));
  auto early = store_->lease_task("c", compile_only, 1000);
  ASSERT_OK(early);
  EXPECT_FALSE(early->has_value());
  Task d = lease("d", 1000, {TaskKind::Design});
  ASSERT_OK(store_->complete_task({d.id, "d", 1}, TaskCompletion{{}, {{TaskKind::Compile, "kniterate", 2}}}));

  Task c1 = lease("c", 1000, compile_only);
  EXPECT_EQ(c1.machine, "swg091n2");
  EXPECT_EQ(store_->get_job(Principal::service(), job.id)->state, JobState::Compiling);
  // The second machine's compile waits while the first runs.
  auto waiting = store_->lease_task("c2", compile_only, 1000);
  ASSERT_OK(waiting);
  EXPECT_FALSE(waiting->has_value());
  // The first one's worker dies: the job is handed back to designed.
  clock_ += 1000;
  ASSERT_OK(store_->expire_leases());
  EXPECT_EQ(store_->get_job(Principal::service(), job.id)->state, JobState::Designed);
  Task again = lease("c2", 1000, compile_only);
  EXPECT_EQ(again.id, c1.id);
  EXPECT_EQ(again.attempts, 2);
  ASSERT_OK(store_->complete_task({again.id, "c2", 2}, {}));
  auto ready = store_->get_job(Principal::service(), job.id);
  EXPECT_EQ(ready->state, JobState::Ready);
  EXPECT_EQ(ready->machine, "swg091n2");
  // Now the other machine's compile runs: ready -> compiling -> ready.
  Task c2 = lease("c3", 1000, compile_only);
  EXPECT_EQ(c2.machine, "kniterate");
  EXPECT_EQ(store_->get_job(Principal::service(), job.id)->machine, "kniterate");
  ASSERT_OK(store_->complete_task({c2.id, "c3", 1}, {}));
  EXPECT_EQ(store_->get_job(Principal::service(), job.id)->state, JobState::Ready);
  // A preview changes no state, and a failed preview does not fail the job.
  ASSERT_OK(store_->enqueue_task(job.id, NewTask{TaskKind::Preview, "", 1}));
  Task p = lease("p", 1000, {TaskKind::Preview});
  ASSERT_OK(store_->fail_task({p.id, "p", 1}, "renderer crashed", false));
  EXPECT_EQ(store_->get_job(Principal::service(), job.id)->state, JobState::Ready);
}

// --- claims ---------------------------------------------------------------------------

TEST_F(StorageTest, ClaimLeasesRenewAndExpire) {
  auto shop = key(Role::Shop, "shop A");
  auto shop_b = key(Role::Shop, "shop B");
  std::string mesh = put_blob("m");
  Job job = submit(Principal::service(), mesh);
  Task d = lease("w");
  ASSERT_OK(store_->complete_task({d.id, "w", 1}, {{}, {{TaskKind::Compile, "kniterate", 3}}}));
  Task c = lease("w");
  ASSERT_OK(store_->complete_task({c.id, "w", 1}, {}));
  ASSERT_EQ(store_->get_job(shop, job.id)->state, JobState::Ready);

  auto ma = store_->register_machine(shop, "k1", "kniterate");
  auto mb = store_->register_machine(shop_b, "k2", "kniterate");
  auto wrong = store_->register_machine(shop_b, "s1", "swg091n2");
  ASSERT_OK(ma);
  ASSERT_OK(mb);
  ASSERT_OK(wrong);
  EXPECT_EQ(store_->register_machine(shop, "k1", "kniterate").error().code, ErrorCode::Conflict);
  EXPECT_EQ(store_->list_machines(shop)->size(), 1u);

  // Someone else's machine, and a machine of another profile, are refused.
  EXPECT_EQ(store_->claim_job(shop, job.id, mb->id, 1000).error().code, ErrorCode::NotFound);
  auto mismatch = store_->claim_job(shop_b, job.id, wrong->id, 1000);
  ASSERT_FALSE(mismatch);
  EXPECT_EQ(mismatch.error().code, ErrorCode::Conflict);

  auto cl = store_->claim_job(shop, job.id, ma->id, 1000);
  ASSERT_OK(cl);
  EXPECT_EQ(cl->deadline, clock_.load() + 1000);
  EXPECT_EQ(store_->claim_job(shop_b, job.id, mb->id, 1000).error().code, ErrorCode::NotFound);  // no longer visible
  clock_ += 900;
  auto renewed = store_->renew_claim(shop, cl->id, 1000);
  ASSERT_OK(renewed);
  EXPECT_EQ(renewed->deadline, clock_.load() + 1000);
  EXPECT_EQ(store_->renew_claim(shop_b, cl->id, 1000).error().code, ErrorCode::NotFound);
  ASSERT_OK(store_->report_fabrication(shop, cl->id, JobState::Fabricating, ""));

  // The shop goes silent past the deadline: the job is back in the queue.
  clock_ += 1000;
  auto late = store_->renew_claim(shop, cl->id, 1000);
  ASSERT_FALSE(late);
  EXPECT_EQ(late.error().code, ErrorCode::Conflict);
  EXPECT_NE(late.error().message.find("expired"), std::string::npos) << late.error().message;
  auto n = store_->expire_leases();
  ASSERT_OK(n);
  EXPECT_EQ(*n, 1);
  auto j = store_->get_job(Principal::service(), job.id);
  EXPECT_EQ(j->state, JobState::Ready);
  EXPECT_EQ(j->claim_id, 0);
  EXPECT_EQ(store_->get_claim(cl->id)->state, ClaimState::Expired);
  EXPECT_EQ(store_->report_fabrication(shop, cl->id, JobState::Done, "").error().code, ErrorCode::Conflict);

  auto cl2 = store_->claim_job(shop_b, job.id, mb->id, 1000);
  ASSERT_OK(cl2);
  auto rel = store_->release_claim(shop_b, cl2->id, "yarn ran out");
  ASSERT_OK(rel);
  EXPECT_EQ(rel->state, JobState::Ready);
}

// --- artifacts ------------------------------------------------------------------------

// Peak resident set size (VmHWM) in KiB; resettable through clear_refs.
long peak_rss_kib() {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::strtol(line.c_str() + 6, nullptr, 10);
  return -1;
}
bool reset_peak_rss() {
  std::ofstream f("/proc/self/clear_refs");
  f << "5";
  return static_cast<bool>(f.flush());
}

// Deterministic bytes, generated a chunk at a time.
struct ByteStream {
  std::uint64_t x = 88172645463325252ull;
  void fill(std::span<std::byte> out) {
    for (auto& b : out) {
      x ^= x << 13;
      x ^= x >> 7;
      x ^= x << 17;
      b = static_cast<std::byte>(x >> 24);
    }
  }
};

TEST_F(StorageTest, FiftyMegabyteArtifactStreamsInAndOut) {
  constexpr std::size_t kTotal = 50u << 20, kChunk = 64u << 10;
  std::vector<std::byte> chunk(kChunk);
  bool can_reset = reset_peak_rss();
  long before = peak_rss_kib();

  Sha256 expect;
  auto w = store_->create_blob();
  ASSERT_OK(w);
  ByteStream gen;
  for (std::size_t done = 0; done < kTotal; done += kChunk) {
    gen.fill(chunk);
    expect.update(chunk);
    ASSERT_OK((*w)->write(chunk));
  }
  EXPECT_EQ((*w)->bytes_written(), static_cast<std::int64_t>(kTotal));
  auto info = (*w)->commit();
  ASSERT_OK(info);
  w->reset();
  std::string sha = expect.final_hex();
  EXPECT_EQ(info->sha256, sha);
  EXPECT_EQ(info->size, static_cast<std::int64_t>(kTotal));
  EXPECT_FALSE(info->existed);
  EXPECT_EQ(fs::file_size(db_path() + ".blobs/" + sha.substr(0, 2) + "/" + sha), kTotal);

  auto r = store_->open_blob(sha);
  ASSERT_OK(r);
  EXPECT_EQ((*r)->size(), static_cast<std::int64_t>(kTotal));
  Sha256 got;
  std::size_t total = 0, chunks = 0;
  std::vector<std::byte> buf(kChunk);
  for (;;) {
    auto n = (*r)->read(buf);
    ASSERT_OK(n);
    if (*n == 0) break;
    EXPECT_LE(*n, kChunk);
    got.update(std::span<const std::byte>(buf.data(), *n));
    total += *n;
    ++chunks;
  }
  EXPECT_EQ(total, kTotal);
  EXPECT_GE(chunks, kTotal / kChunk);
  EXPECT_EQ(got.final_hex(), sha);
  long after = peak_rss_kib();
  std::printf("50 MB in and out: %zu chunks read, peak RSS %ld -> %ld KiB (reset %s)\n", chunks, before, after,
              can_reset ? "ok" : "unavailable");
  if (can_reset && before > 0) {
    // Streaming 50 MB in and out must not hold it: peak grows by far less than 50 MB.
    EXPECT_LT(after - before, 12 * 1024) << "peak RSS grew from " << before << " to " << after << " KiB";
  }

  // The same content again is stored once.
  auto w2 = store_->create_blob();
  ASSERT_OK(w2);
  ByteStream gen2;
  for (std::size_t done = 0; done < kTotal; done += kChunk) {
    gen2.fill(chunk);
    ASSERT_OK((*w2)->write(chunk));
  }
  auto info2 = (*w2)->commit();
  ASSERT_OK(info2);
  EXPECT_EQ(info2->sha256, sha);
  EXPECT_TRUE(info2->existed);
  std::size_t files = 0;
  for (auto& e : fs::recursive_directory_iterator(db_path() + ".blobs"))
    if (e.is_regular_file()) ++files;
  EXPECT_EQ(files, 1u);  // one blob, no temporary files left
}

TEST_F(StorageTest, StaleTemporaryFilesAreRemovedAtOpen) {
  fs::path tmp = fs::path(db_path() + ".blobs") / "tmp";
  std::ofstream(tmp / "old.part") << "interrupted upload";
  std::ofstream(tmp / "new.part") << "upload in progress";
  fs::last_write_time(tmp / "old.part", fs::file_time_type::clock::now() - std::chrono::hours(48));
  open();
  EXPECT_FALSE(fs::exists(tmp / "old.part"));
  EXPECT_TRUE(fs::exists(tmp / "new.part"));
}

TEST_F(StorageTest, BlobEdgeCases) {
  // An abandoned writer leaves nothing.
  {
    auto w = store_->create_blob();
    ASSERT_OK(w);
    ASSERT_OK((*w)->write(std::string_view("half an upload")));
  }
  EXPECT_TRUE(fs::is_empty(db_path() + ".blobs/tmp"));
  // Empty blob.
  std::string empty = put_blob("");
  EXPECT_EQ(empty, sha256_hex(""));
  auto r = store_->open_blob(empty);
  ASSERT_OK(r);
  std::byte b[16];
  EXPECT_EQ(*(*r)->read(b), 0u);
  // Unknown and malformed names.
  EXPECT_EQ(store_->open_blob(sha256_hex("nope")).error().code, ErrorCode::NotFound);
  EXPECT_EQ(store_->open_blob("../../etc/passwd").error().code, ErrorCode::InvalidArgument);
  // A damaged file is reported by the read that reaches the end.
  std::string sha = put_blob("precious program bytes");
  {
    std::fstream f(db_path() + ".blobs/" + sha.substr(0, 2) + "/" + sha, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(3);
    f.put('X');
  }
  auto rd = store_->open_blob(sha);
  ASSERT_OK(rd);
  std::byte buf[64];
  auto n1 = (*rd)->read(buf);
  ASSERT_OK(n1);
  auto n2 = (*rd)->read(buf);
  ASSERT_FALSE(n2);
  EXPECT_NE(n2.error().message.find("damaged"), std::string::npos) << n2.error().message;
  // A blob directory that vanished is an I/O error naming the path.
  fs::rename(db_path() + ".blobs/tmp", db_path() + ".blobs/tmp.away");
  auto nowhere = store_->create_blob();
  ASSERT_FALSE(nowhere);
  EXPECT_EQ(nowhere.error().code, ErrorCode::Io);
  EXPECT_NE(nowhere.error().message.find(".blobs/tmp/"), std::string::npos) << nowhere.error().message;
  fs::rename(db_path() + ".blobs/tmp.away", db_path() + ".blobs/tmp");
  // A missing blob file is an I/O error naming it.
  fs::remove(db_path() + ".blobs/" + sha.substr(0, 2) + "/" + sha);
  auto gone = store_->open_blob(sha);
  ASSERT_FALSE(gone);
  EXPECT_NE(gone.error().message.find(sha), std::string::npos);
}

// --- API keys --------------------------------------------------------------------------

TEST_F(StorageTest, ApiKeysAreStoredHashedAndRevocable) {
  auto k = store_->create_api_key("web shop", Role::Storefront);
  ASSERT_OK(k);
  EXPECT_EQ(k->secret.rfind("knitd_", 0), 0u);
  EXPECT_EQ(k->secret.size(), 6u + 64u);
  EXPECT_EQ(k->key.prefix, k->secret.substr(0, 12));
  auto k2 = store_->create_api_key("web shop 2", Role::Shop);
  ASSERT_OK(k2);
  EXPECT_NE(k->secret, k2->secret);

  auto a = store_->authenticate(k->secret);
  ASSERT_OK(a);
  EXPECT_EQ(a->id, k->key.id);
  EXPECT_EQ(a->role, Role::Storefront);
  EXPECT_EQ(store_->authenticate("knitd_0000").error().code, ErrorCode::NotFound);
  EXPECT_EQ(store_->authenticate("").error().code, ErrorCode::NotFound);

  // Neither the database file nor its WAL contains the secret.
  std::string bytes = read_all(db_path()) + read_all(db_path() + "-wal");
  EXPECT_EQ(bytes.find(k->secret), std::string::npos);
  EXPECT_EQ(bytes.find(k->secret.substr(12)), std::string::npos);
  EXPECT_NE(bytes.find(sha256_hex(k->secret)), std::string::npos);  // the hash is what is stored

  auto rv = store_->revoke_api_key(k->key.id);
  ASSERT_OK(rv);
  EXPECT_TRUE(rv->revoked_at.has_value());
  auto denied = store_->authenticate(k->secret);
  ASSERT_FALSE(denied);
  EXPECT_EQ(denied.error().code, ErrorCode::PermissionDenied);
  EXPECT_OK(store_->authenticate(k2->secret));
  EXPECT_EQ(store_->revoke_api_key(999).error().code, ErrorCode::NotFound);
  auto keys = store_->list_api_keys();
  ASSERT_OK(keys);
  EXPECT_EQ(keys->size(), 2u);
}

// --- visibility --------------------------------------------------------------------------

TEST_F(StorageTest, StorefrontsSeeOnlyTheirOwnJobs) {
  auto a = key(Role::Storefront, "a");
  auto b = key(Role::Storefront, "b");
  auto shop = key(Role::Shop, "shop");
  std::string mesh = put_blob("m");
  Job ja = submit(a, mesh, "{\"a\":1}");
  Job jb = submit(b, mesh, "{\"b\":1}");
  submit(a, mesh, "{\"a\":2}");

  EXPECT_OK(store_->get_job(a, ja.id));
  auto hidden = store_->get_job(b, ja.id);
  ASSERT_FALSE(hidden);
  EXPECT_EQ(hidden.error().code, ErrorCode::NotFound);
  EXPECT_EQ(store_->events_after(b, ja.id, 0).error().code, ErrorCode::NotFound);
  EXPECT_EQ(store_->list_artifacts(b, ja.id).error().code, ErrorCode::NotFound);
  EXPECT_EQ(store_->cancel_job(b, ja.id, "").error().code, ErrorCode::NotFound);
  EXPECT_EQ(store_->list_jobs(a, {})->jobs.size(), 2u);
  auto lb = store_->list_jobs(b, {});
  ASSERT_EQ(lb->jobs.size(), 1u);
  EXPECT_EQ(lb->jobs[0].id, jb.id);
  EXPECT_EQ(store_->list_jobs(Principal::service(), {})->jobs.size(), 3u);
  // A shop sees the queue (ready jobs) only.
  EXPECT_EQ(store_->list_jobs(shop, {})->jobs.size(), 0u);
  EXPECT_EQ(store_->get_job(shop, ja.id).error().code, ErrorCode::NotFound);
}

// --- events ------------------------------------------------------------------------------

TEST_F(StorageTest, EventsAfterSequenceNumber) {
  std::string mesh = put_blob("m");
  Job j1 = submit(Principal::service(), mesh, "{\"j\":1}");
  Job j2 = submit(Principal::service(), mesh, "{\"j\":2}");
  Task t = lease("w");
  ASSERT_EQ(t.job_id, j1.id);
  for (int i = 1; i <= 5; ++i)
    ASSERT_OK(store_->report_progress({t.id, "w", 1}, i / 5.0, "remesh", "step " + std::to_string(i)));
  EXPECT_FALSE(store_->report_progress({t.id, "w", 1}, 1.5, "remesh", ""));

  auto all = store_->events_after(Principal::service(), j1.id, 0);
  ASSERT_OK(all);
  // received, designing, task leased, 5 progress
  ASSERT_EQ(all->size(), 8u);
  for (std::size_t i = 1; i < all->size(); ++i) EXPECT_GT((*all)[i].seq, (*all)[i - 1].seq);
  for (const Event& e : *all) EXPECT_EQ(e.job_id, j1.id);
  EXPECT_EQ(all->back().kind, "progress");
  EXPECT_DOUBLE_EQ(all->back().fraction, 1.0);
  EXPECT_EQ(all->back().message, "step 5");

  std::int64_t mark = (*all)[4].seq;
  auto rest = store_->events_after(Principal::service(), j1.id, mark);
  ASSERT_OK(rest);
  ASSERT_EQ(rest->size(), 3u);
  EXPECT_EQ((*rest)[0].message, "step 3");
  auto limited = store_->events_after(Principal::service(), j1.id, 0, 2);
  EXPECT_EQ(limited->size(), 2u);
  auto none = store_->events_after(Principal::service(), j1.id, all->back().seq);
  EXPECT_TRUE(none->empty());
  EXPECT_EQ(store_->events_after(Principal::service(), j2.id, 0)->size(), 1u);

  // The latest event is progress: that is the running stage's progress.
  auto cur = store_->current_progress(j1.id);
  ASSERT_OK(cur);
  ASSERT_TRUE(cur->has_value());
  EXPECT_DOUBLE_EQ((*cur)->fraction, 1.0);
  EXPECT_EQ((*cur)->stage, "remesh");
  EXPECT_EQ((*cur)->message, "step 5");
  // A job whose latest event is a state change has none.
  EXPECT_FALSE(store_->current_progress(j2.id)->has_value());
  ASSERT_OK(store_->complete_task({t.id, "w", 1}, {}));
  EXPECT_FALSE(store_->current_progress(j1.id)->has_value());
}

TEST_F(StorageTest, MachineProfilesDefinedOnceByName) {
  auto shop = key(Role::Shop, "shop A");
  auto shop_b = key(Role::Shop, "shop B");
  const std::string def = R"({"name":"wide-bed","needles":[0,540]})";
  EXPECT_FALSE(store_->machine_profile_json("wide-bed")->has_value());
  auto m = store_->register_machine(shop, "big one", "wide-bed", def);
  ASSERT_OK(m);
  EXPECT_EQ(m->profile, "wide-bed");
  auto got = store_->machine_profile_json("wide-bed");
  ASSERT_OK(got);
  ASSERT_TRUE(got->has_value());
  EXPECT_EQ(**got, def);
  // The same definition again (another shop, another machine) is fine; a
  // different one under the same name is refused, and adds no machine.
  ASSERT_OK(store_->register_machine(shop_b, "twin", "wide-bed", def));
  auto clash = store_->register_machine(shop_b, "other", "wide-bed", R"({"name":"wide-bed","needles":[0,100]})");
  ASSERT_FALSE(clash);
  EXPECT_EQ(clash.error().code, ErrorCode::Conflict);
  EXPECT_EQ(store_->list_machines(shop_b)->size(), 1u);
  // A machine of an already defined profile needs no definition.
  ASSERT_OK(store_->register_machine(shop_b, "third", "wide-bed"));
  EXPECT_EQ(**store_->machine_profile_json("wide-bed"), def);
  auto names = store_->list_machine_profiles();
  ASSERT_OK(names);
  EXPECT_EQ(*names, std::vector<std::string>{"wide-bed"});
  // Profiles persist across reopening.
  open();
  EXPECT_EQ(**store_->machine_profile_json("wide-bed"), def);
}

// --- listing -------------------------------------------------------------------------------

TEST_F(StorageTest, ListJobsPagingAndStateFilter) {
  std::string mesh = put_blob("m");
  std::vector<JobId> ids;
  for (int i = 0; i < 25; ++i) ids.push_back(submit(Principal::service(), mesh, std::to_string(i)).id);
  for (int i = 0; i < 25; i += 3) ASSERT_OK(store_->cancel_job(Principal::service(), ids[i], "test"));

  std::vector<JobId> seen;
  JobFilter f;
  f.limit = 10;
  int pages = 0;
  for (;;) {
    auto p = store_->list_jobs(Principal::service(), f);
    ASSERT_OK(p);
    ++pages;
    for (const Job& j : p->jobs) seen.push_back(j.id);
    if (p->next == 0) break;
    f.before = p->next;
  }
  EXPECT_EQ(pages, 3);
  std::vector<JobId> want(ids.rbegin(), ids.rend());
  EXPECT_EQ(seen, want);

  JobFilter cancelled;
  cancelled.states = {JobState::Cancelled};
  auto c = store_->list_jobs(Principal::service(), cancelled);
  ASSERT_OK(c);
  EXPECT_EQ(c->jobs.size(), 9u);
  for (const Job& j : c->jobs) EXPECT_EQ(j.state, JobState::Cancelled);
  JobFilter two;
  two.states = {JobState::Cancelled, JobState::Received};
  two.limit = 5;
  auto t = store_->list_jobs(Principal::service(), two);
  EXPECT_EQ(t->jobs.size(), 5u);
  EXPECT_NE(t->next, 0);
  JobFilter bad;
  bad.limit = 0;
  EXPECT_EQ(store_->list_jobs(Principal::service(), bad).error().code, ErrorCode::InvalidArgument);
}

// --- reuse -----------------------------------------------------------------------------------

TEST_F(StorageTest, FindReusableBySameMeshAndParameters) {
  std::string mesh = put_blob("the same mesh");
  std::string params = "{\"stitch\":3.5}";
  Job first = submit(Principal::service(), mesh, params);
  auto early = store_->find_reusable(mesh, sha256_hex(params));
  ASSERT_OK(early);
  EXPECT_FALSE(early->has_value());  // not designed yet
  Task t = lease("w");
  std::string asm_sha = put_blob("asm");
  ASSERT_OK(store_->complete_task({t.id, "w", 1}, TaskCompletion{{{"asm.json", asm_sha, ""}}, {}}));
  Job second = submit(Principal::service(), mesh, params);
  auto hit = store_->find_reusable(second.mesh_sha256, second.params_hash);
  ASSERT_OK(hit);
  ASSERT_TRUE(hit->has_value());
  EXPECT_EQ((*hit)->id, first.id);
  auto arts = store_->list_artifacts(Principal::service(), (*hit)->id);
  ASSERT_EQ(arts->size(), 1u);
  EXPECT_EQ((*arts)[0].sha256, asm_sha);
  EXPECT_FALSE(store_->find_reusable(mesh, sha256_hex("{\"stitch\":4}"))->has_value());
}

// --- crash safety ------------------------------------------------------------------------------

TEST(StorageCrash, KillDashNineLosesNoAcceptedJob) {
  TempDir dir;
  std::string path = (dir.path() / "crash.db").string();
  std::string mesh;
  {
    auto s = open_sqlite_store(path);
    ASSERT_OK(s);
    auto w = (*s)->create_blob();
    ASSERT_OK((*w)->write(std::string_view("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")));
    auto info = (*w)->commit();
    ASSERT_OK(info);
    mesh = info->sha256;
  }
  std::mt19937 rng(std::random_device{}());
  for (int round = 0; round < 3; ++round) {
    int fds[2];
    ASSERT_EQ(::pipe(fds), 0);
    pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      ::close(fds[0]);
      auto s = open_sqlite_store(path);
      if (!s) ::_exit(2);
      // Three threads, so kills also land inside group commits.
      auto loop = [&](int thread) {
        for (int i = 0;; ++i) {
          std::string line;
          if (i % 7 == 0) {  // now and then an artifact too
            auto w = (*s)->create_blob();
            if (!w) ::_exit(3);
            std::string body = "artifact " + std::to_string(round) + "/" + std::to_string(thread) + "/" +
                               std::to_string(i) + std::string(3000, 'k');
            if (!(*w)->write(body)) ::_exit(3);
            auto info = (*w)->commit();
            if (!info) ::_exit(3);
            line = "B " + info->sha256 + "\n";
          } else {
            SubmitRequest r{mesh, "obj", "{\"t\":" + std::to_string(thread) + ",\"n\":" + std::to_string(i) + "}",
                            "", "", 3};
            auto j = (*s)->submit_job(Principal::service(), r);
            if (!j) ::_exit(4);
            line = "J " + std::to_string(j->job.id) + "\n";
          }
          // One write() of less than PIPE_BUF bytes: lines never interleave.
          if (::write(fds[1], line.data(), line.size()) != static_cast<ssize_t>(line.size())) ::_exit(5);
        }
      };
      std::thread a(loop, 1), b(loop, 2);
      loop(0);
    }
    ::close(fds[1]);
    // The random moment is counted from the child's first accepted job, so a
    // slow start on a loaded machine cannot make the round kill it before it
    // has done anything.
    std::string out;
    char buf[4096];
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (out.find("J ") == std::string::npos && std::chrono::steady_clock::now() < give_up) {
      ssize_t n = ::read(fds[0], buf, sizeof buf);
      if (n <= 0) break;
      out.append(buf, static_cast<std::size_t>(n));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(150 + rng() % 600));
    ::kill(pid, SIGKILL);
    for (;;) {
      ssize_t n = ::read(fds[0], buf, sizeof buf);
      if (n <= 0) break;
      out.append(buf, static_cast<std::size_t>(n));
    }
    ::close(fds[0]);
    int status = 0;
    ::waitpid(pid, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status)) << "child exited early with " << WEXITSTATUS(status);

    auto s = open_sqlite_store(path);
    ASSERT_OK(s);
    std::istringstream lines(out);
    std::string kind, value;
    int jobs = 0, blobs = 0;
    while (lines >> kind >> value) {
      if (kind == "J") {
        auto j = (*s)->get_job(Principal::service(), std::stoll(value));
        EXPECT_OK(j);
        ++jobs;
      } else {
        auto r = (*s)->open_blob(value);
        ASSERT_OK(r);
        std::vector<std::byte> b(8192);
        for (;;) {
          auto n = (*r)->read(b);
          ASSERT_OK(n);
          if (*n == 0) break;
        }
        ++blobs;
      }
    }
    EXPECT_GT(jobs, 0);
    auto integrity = (*s)->check_integrity();
    ASSERT_OK(integrity);
    EXPECT_EQ(*integrity, "ok");
    std::printf("crash round %d: %d jobs and %d blobs reported before kill -9, all present\n", round, jobs, blobs);
  }
}

}  // namespace
