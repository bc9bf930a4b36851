// storage_bench: what the storage layer alone sustains.
//
//   storage_bench [--dir DIR] [--seconds S] [--threads N] [--normal]
//
// Prints one JSON object per line:
//   submit, 1 thread and N threads: accepted submits per second, each one
//     transaction (job + event + design task), durable before it returns;
//   get_job, idle and while one thread keeps submitting: latency p50/p99/max.
// The database lives in a new folder inside DIR (default: the system temp
// directory; use a real disk, not tmpfs, or fsync costs nothing) and is
// removed afterwards. --normal uses synchronous=NORMAL
// instead of FULL.
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "storage/storage.hpp"

namespace fs = std::filesystem;
using namespace knitd;
using namespace knitd::storage;
using Clock = std::chrono::steady_clock;

namespace {

[[noreturn]] void die(const std::string& msg) {
  std::fprintf(stderr, "storage_bench: %s\n", msg.c_str());
  std::exit(1);
}

template <class T>
T must(Expected<T> e, const char* what) {
  if (!e) die(std::string(what) + ": " + e.error().to_string());
  return std::move(e).value();
}

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

struct SubmitResult {
  long count = 0;
  double seconds = 0;
};

SubmitResult run_submits(Store& store, const std::string& mesh, int threads, double seconds,
                         std::atomic<long>& serial) {
  std::atomic<long> total{0};
  std::atomic<bool> stop{false};
  std::vector<std::thread> pool;
  auto t0 = Clock::now();
  for (int t = 0; t < threads; ++t)
    pool.emplace_back([&] {
      while (!stop.load(std::memory_order_relaxed)) {
        long n = serial++;
        SubmitRequest r{mesh, "obj", "{\"n\":" + std::to_string(n) + "}", "", "", 3};
        must(store.submit_job(Principal::service(), r), "submit_job");
        ++total;
      }
    });
  while (seconds_since(t0) < seconds) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  stop = true;
  for (auto& th : pool) th.join();
  return {total.load(), seconds_since(t0)};
}

struct Latency {
  double p50 = 0, p99 = 0, max = 0;
  long n = 0;
};

Latency run_gets(Store& store, JobId max_id, double seconds) {
  std::mt19937_64 rng(42);
  std::vector<double> us;
  auto t0 = Clock::now();
  while (seconds_since(t0) < seconds) {
    JobId id = 1 + static_cast<JobId>(rng() % static_cast<std::uint64_t>(max_id));
    auto a = Clock::now();
    must(store.get_job(Principal::service(), id), "get_job");
    us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - a).count());
  }
  std::sort(us.begin(), us.end());
  Latency l;
  l.n = static_cast<long>(us.size());
  if (!us.empty()) {
    l.p50 = us[us.size() / 2];
    l.p99 = us[std::min(us.size() - 1, us.size() * 99 / 100)];
    l.max = us.back();
  }
  return l;
}

}  // namespace

int main(int argc, char** argv) {
  std::string dir;
  double seconds = 3;
  int threads = 4;
  bool full = true;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--dir" && i + 1 < argc) dir = argv[++i];
    else if (a == "--seconds" && i + 1 < argc) seconds = std::atof(argv[++i]);
    else if (a == "--threads" && i + 1 < argc) threads = std::atoi(argv[++i]);
    else if (a == "--normal") full = false;
    else die("usage: storage_bench [--dir DIR] [--seconds S] [--threads N] [--normal]");
  }
  {
    fs::path base = dir.empty() ? fs::temp_directory_path() : fs::path(dir);
    std::string tmpl = (base / "knitd-storage-bench-XXXXXX").string();
    if (!::mkdtemp(tmpl.data())) die("cannot create a directory in " + base.string());
    dir = tmpl;
  }
  std::string path = dir + "/bench.db";
  const char* sync = full ? "full" : "normal";
  {
    Options o;
    o.synchronous_full = full;
    auto store = must(open_sqlite_store(path, o), "open");
    auto w = must(store->create_blob(), "create_blob");
    must(w->write(std::string_view("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")), "write");
    std::string mesh = must(w->commit(), "commit").sha256;
    w.reset();
    std::atomic<long> serial{0};

    for (int n : {1, threads}) {
      auto r = run_submits(*store, mesh, n, seconds, serial);
      std::printf("{\"bench\":\"submit\",\"threads\":%d,\"synchronous\":\"%s\",\"submits\":%ld,"
                  "\"seconds\":%.3f,\"per_second\":%.1f}\n",
                  n, sync, r.count, r.seconds, r.count / r.seconds);
      std::fflush(stdout);
    }
    JobId max_id = serial.load();
    auto idle = run_gets(*store, max_id, seconds);
    std::printf("{\"bench\":\"get_job\",\"load\":\"idle\",\"jobs\":%ld,\"gets\":%ld,\"p50_us\":%.1f,"
                "\"p99_us\":%.1f,\"max_us\":%.1f}\n",
                static_cast<long>(max_id), idle.n, idle.p50, idle.p99, idle.max);
    std::fflush(stdout);

    // Reads while one thread keeps submitting.
    std::atomic<bool> stop{false};
    std::atomic<long> writes{0};
    std::thread writer([&] {
      while (!stop) {
        long k = serial++;
        SubmitRequest r{mesh, "obj", "{\"n\":" + std::to_string(k) + "}", "", "", 3};
        must(store->submit_job(Principal::service(), r), "submit_job");
        ++writes;
      }
    });
    auto busy = run_gets(*store, max_id, seconds);
    stop = true;
    writer.join();
    std::printf("{\"bench\":\"get_job\",\"load\":\"1 thread submitting\",\"jobs\":%ld,\"gets\":%ld,"
                "\"p50_us\":%.1f,\"p99_us\":%.1f,\"max_us\":%.1f,\"submits_meanwhile\":%ld}\n",
                static_cast<long>(max_id), busy.n, busy.p50, busy.p99, busy.max, writes.load());
  }
  std::error_code ec;
  fs::remove_all(dir, ec);
  return 0;
}
