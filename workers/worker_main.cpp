// knitd-worker: a worker process on any machine, leasing tasks from a knitd
// server over gRPC (WorkerService) and running them with the pipeline.
//   knitd-worker --server HOST:PORT --key KEY [--threads N] [--lease-ms MS] [--kinds design,compile]
// KNITD_SERVER and KNITD_KEY stand in for the flags. SIGTERM/SIGINT: stop
// leasing, let running stages finish for --drain-ms, hand the rest back.
#include <signal.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <iostream>
#include <mutex>

#include "workers/remote_source.hpp"
#include "workers/worker.hpp"

int main(int argc, char** argv) {
  using namespace knitd;
  CLI::App app{"knitd-worker: leases design and compile tasks from a knitd server"};
  std::string server = std::getenv("KNITD_SERVER") ? std::getenv("KNITD_SERVER") : "127.0.0.1:7443";
  std::string key = std::getenv("KNITD_KEY") ? std::getenv("KNITD_KEY") : "";
  int threads = 0;
  std::int64_t lease_ms = 30'000, drain_ms = 10'000;
  std::string name;
  app.add_option("--server", server, "knitd gRPC address (default $KNITD_SERVER or 127.0.0.1:7443)");
  app.add_option("--key", key, "a worker API key (default $KNITD_KEY)");
  app.add_option("--threads", threads, "worker threads (default one per core)");
  app.add_option("--lease-ms", lease_ms, "task lease; heartbeats every third of it");
  app.add_option("--drain-ms", drain_ms, "on SIGTERM, how long running stages may finish");
  app.add_option("--name", name, "worker name prefix (default remote-HOST-PID)");
  std::vector<std::string> kinds;
  app.add_option("--kinds", kinds, "task kinds to take: design, compile (default both)")
      ->delimiter(',')
      ->check(CLI::IsMember({"design", "compile", "preview"}));
  std::string tls_ca = std::getenv("KNITD_TLS_CA") ? std::getenv("KNITD_TLS_CA") : "";
  app.add_option("--tls-ca", tls_ca, "PEM file of the server's CA: connect over TLS (default $KNITD_TLS_CA)")
      ->check(CLI::ExistingFile);
  CLI11_PARSE(app, argc, argv);
  if (key.empty()) {
    std::cerr << "knitd-worker: no key: pass --key or set KNITD_KEY\n";
    return 2;
  }
  sigset_t sigs;
  sigemptyset(&sigs);
  sigaddset(&sigs, SIGTERM);
  sigaddset(&sigs, SIGINT);
  pthread_sigmask(SIG_BLOCK, &sigs, nullptr);

  auto source = workers::remote_task_source(server, key, tls_ca);
  std::mutex log_mu;
  workers::WorkerOptions wo;
  wo.lease_ms = lease_ms;
  wo.wait_ms = 5'000;
  for (const auto& k : kinds) wo.kinds.push_back(*storage::parse_task_kind(k));
  wo.log = [&](const std::string& line) {
    std::lock_guard lk(log_mu);
    std::time_t t = std::time(nullptr);
    char ts[32];
    std::strftime(ts, sizeof ts, "%Y-%m-%dT%H:%M:%S", std::gmtime(&t));
    std::fprintf(stderr, "%s knitd-worker %s\n", ts, line.c_str());
  };
  workers::WorkerPool pool(*source, name.empty() ? "remote-" + workers::process_tag() : name, threads, wo);
  pool.start();
  wo.log("serving " + server + " with " + std::to_string(pool.threads()) + " threads");
  int sig = 0;
  sigwait(&sigs, &sig);
  wo.log("draining");
  bool abandoned = pool.stop(drain_ms);
  wo.log("stopped");
  if (abandoned) std::_Exit(0);  // a stage still runs in a detached thread
  return 0;
}
