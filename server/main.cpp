// knitd: the job service. `knitd --db FILE --grpc ADDR --http ADDR --workers N
// [--config FILE]` serves; `knitd keys create|revoke|list` manages API keys in
// the same database file.
#include <signal.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <iostream>
#include <thread>

#include <nlohmann/json.hpp>
#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>

#include "server/app.hpp"
#include "server/grpc_services.hpp"
#include "server/http_front.hpp"
#include "storage/storage.hpp"
#include "workers/worker.hpp"

namespace {

using namespace knitd;
using nlohmann::ordered_json;

bool g_json_logs = false;

// One structured log line: text "msg key=value ..." or a JSON object.
void log_line(spdlog::level::level_enum lvl, const std::string& msg, const ordered_json& fields = ordered_json::object()) {
  if (g_json_logs) {
    ordered_json j;
    {
      using namespace std::chrono;
      auto now = system_clock::now();
      std::time_t t = system_clock::to_time_t(now);
      std::tm tm{};
      gmtime_r(&t, &tm);
      char buf[40];
      std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%S", &tm);
      char ms[8];
      std::snprintf(ms, sizeof ms, ".%03dZ", static_cast<int>(duration_cast<milliseconds>(now.time_since_epoch()).count() % 1000));
      j["time"] = std::string(buf) + ms;
    }
    j["level"] = spdlog::level::to_string_view(lvl).data();
    j["msg"] = msg;
    for (auto it = fields.begin(); it != fields.end(); ++it) j[it.key()] = it.value();
    spdlog::log(lvl, "{}", j.dump());
  } else {
    std::string s = msg;
    for (auto it = fields.begin(); it != fields.end(); ++it)
      s += " " + it.key() + "=" + (it.value().is_string() ? it.value().get<std::string>() : it.value().dump());
    spdlog::log(lvl, "{}", s);
  }
}

int keys_command(const std::string& db, const std::string& action, const std::string& role, const std::string& name,
                 std::int64_t id, bool json) {
  auto store = storage::open_sqlite_store(db);
  if (!store) return std::cerr << "knitd: " << store.error().to_string() << "\n", 2;
  if (action == "create") {
    auto r = storage::parse_role(role);
    if (!r) return std::cerr << "knitd: unknown role '" << role << "' (storefront, shop, worker, admin)\n", 2;
    auto k = (*store)->create_api_key(name.empty() ? role : name, *r);
    if (!k) return std::cerr << "knitd: " << k.error().to_string() << "\n", 1;
    if (json)
      std::cout << ordered_json{{"id", k->key.id}, {"name", k->key.name}, {"role", role}, {"secret", k->secret}}.dump() << "\n";
    else
      std::cout << k->secret << "\n";
    std::cerr << "knitd: key " << k->key.id << " (" << role << ") created; the secret above is shown only once\n";
    return 0;
  }
  if (action == "revoke") {
    auto k = (*store)->revoke_api_key(id);
    if (!k) return std::cerr << "knitd: " << k.error().to_string() << "\n", k.error().code == ErrorCode::NotFound ? 2 : 1;
    std::cerr << "knitd: key " << id << " (" << k->prefix << "...) revoked\n";
    return 0;
  }
  auto ks = (*store)->list_api_keys();
  if (!ks) return std::cerr << "knitd: " << ks.error().to_string() << "\n", 1;
  for (const auto& k : *ks) {
    if (json)
      std::cout << ordered_json{{"id", k.id}, {"name", k.name}, {"role", storage::to_string(k.role)}, {"prefix", k.prefix},
                                {"revoked", k.revoked_at.has_value()}}.dump() << "\n";
    else
      std::printf("%lld\t%s\t%s\t%s%s\n", static_cast<long long>(k.id), storage::to_string(k.role), k.prefix.c_str(),
                  k.name.c_str(), k.revoked_at ? "\trevoked" : "");
  }
  return 0;
}

int serve(server::Config cfg) {
  g_json_logs = cfg.log_json;
  auto sink = std::make_shared<spdlog::sinks::stderr_sink_mt>();
  auto logger = std::make_shared<spdlog::logger>("knitd", sink);
  spdlog::set_default_logger(logger);
  spdlog::set_pattern(cfg.log_json ? "%v" : "%Y-%m-%dT%H:%M:%S.%e %l %v");
  spdlog::flush_on(spdlog::level::info);

  // SIGTERM/SIGINT are taken by a thread with sigwait, so block them first
  // (threads started later inherit the mask).
  sigset_t sigs;
  sigemptyset(&sigs);
  sigaddset(&sigs, SIGTERM);
  sigaddset(&sigs, SIGINT);
  pthread_sigmask(SIG_BLOCK, &sigs, nullptr);
  signal(SIGPIPE, SIG_IGN);

  storage::Options so;
  so.synchronous_full = cfg.synchronous_full;
  auto store = storage::open_sqlite_store(cfg.db, so);
  if (!store) {
    log_line(spdlog::level::err, "cannot open the database", {{"db", cfg.db}, {"error", store.error().to_string()}});
    return 2;
  }
  workers::LocalTaskSource local(**store);
  server::App app(cfg, **store, local);

  auto grpc = server::start_grpc(app, cfg.grpc_addr);
  if (!grpc) {
    log_line(spdlog::level::err, "cannot start gRPC", {{"error", grpc.error().to_string()}});
    return 2;
  }
  std::unique_ptr<server::HttpFront> http;
  if (!cfg.http_addr.empty() && cfg.http_addr != "off") {
    auto h = server::start_http(app, cfg.http_addr);
    if (!h) {
      log_line(spdlog::level::err, "cannot start HTTP", {{"error", h.error().to_string()}});
      (*grpc)->shutdown(0);
      return 2;
    }
    http = std::move(*h);
  }

  workers::WorkerOptions wo;
  wo.lease_ms = cfg.task_lease_ms;
  wo.max_faces = cfg.max_mesh_faces;
  wo.log = [](const std::string& line) { log_line(spdlog::level::info, line); };
  std::unique_ptr<workers::WorkerPool> pool;
  if (cfg.workers >= 0) {
    pool = std::make_unique<workers::WorkerPool>(local, "local-" + workers::process_tag(), cfg.workers, wo);
    pool->start();
    app.worker_stats = [p = pool.get()] {
      return "# TYPE knitd_workers gauge\nknitd_workers " + std::to_string(p->threads()) +
             "\n# TYPE knitd_workers_busy gauge\nknitd_workers_busy " + std::to_string(p->busy()) +
             "\n# TYPE knitd_tasks_run_total counter\nknitd_tasks_run_total " + std::to_string(p->tasks_done()) + "\n";
    };
  }
  // Keeps expired task leases and claims moving even when nobody leases.
  std::atomic<bool> stopping{false};
  std::thread expirer([&] {
    while (!stopping.load()) {
      for (int i = 0; i < 10 && !stopping.load(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
      auto n = (*store)->expire_leases();
      if (n && *n > 0) log_line(spdlog::level::info, "expired leases", {{"count", *n}});
    }
  });

  log_line(spdlog::level::info, "knitd serving",
           {{"db", cfg.db}, {"grpc", cfg.grpc_addr}, {"grpc_port", (*grpc)->port()},
            {"http", http ? cfg.http_addr : "off"}, {"http_port", http ? http->port() : 0},
            {"workers", pool ? pool->threads() : 0}, {"pid", getpid()}});
  // Tests and scripts read the ports from here when they asked for port 0.
  std::printf("grpc_port=%d http_port=%d\n", (*grpc)->port(), http ? http->port() : 0);
  std::fflush(stdout);

  int sig = 0;
  sigwait(&sigs, &sig);
  log_line(spdlog::level::info, "draining", {{"signal", sig == SIGTERM ? "SIGTERM" : "SIGINT"}, {"drain_ms", cfg.drain_ms}});
  app.draining = true;
  // Running stages may finish within the drain time; the rest hand their tasks back.
  bool abandoned = false;
  std::thread pool_stop([&] {
    if (pool) abandoned = pool->stop(cfg.drain_ms);
  });
  local.interrupt();
  // In-flight calls get the drain time; new ones are refused (UNAVAILABLE).
  std::thread grpc_stop([&] { (*grpc)->shutdown(cfg.drain_ms); });
  if (http) http->stop();
  pool_stop.join();
  grpc_stop.join();
  (*grpc)->wait();
  stopping = true;
  expirer.join();
  log_line(spdlog::level::info, "stopped", {{"abandoned_stages", abandoned}});
  spdlog::shutdown();
  // A stage still running in a detached thread: leave without destructors.
  if (abandoned) std::_Exit(0);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"knitd: the knitd job service"};
  app.set_version_flag("--version", std::string("knitd 0.1.0"));
  server::Config cfg;
  std::string config_file;
  app.add_option("--config", config_file, "JSON config file (keys: db, grpc_addr, http_addr, workers, "
                                          "max_upload_bytes, max_mesh_faces, requests_per_second, burst, default_machine, "
                                          "task_lease_ms, drain_ms, log_json); flags override it");
  auto* o_db = app.add_option("--db", cfg.db, "SQLite database file (default knitd.db)");
  auto* o_grpc = app.add_option("--grpc", cfg.grpc_addr, "gRPC listen address (default 127.0.0.1:7443; port 0 picks one)");
  auto* o_http = app.add_option("--http", cfg.http_addr, "HTTP/JSON listen address (default 127.0.0.1:7480; 'off')");
  auto* o_workers = app.add_option("--workers", cfg.workers, "in-process workers (default one per core; -1 none)");
  auto* o_up = app.add_option("--max-upload-bytes", cfg.max_upload_bytes, "largest mesh upload");
  auto* o_faces = app.add_option("--max-mesh-faces", cfg.max_mesh_faces, "most mesh triangles");
  auto* o_rps = app.add_option("--rate", cfg.requests_per_second, "requests per second per key (0 unlimited)");
  auto* o_lease = app.add_option("--task-lease-ms", cfg.task_lease_ms, "worker task lease");
  auto* o_drain = app.add_option("--drain-ms", cfg.drain_ms, "on SIGTERM, how long running work may finish");
  auto* o_mach = app.add_option("--default-machine", cfg.default_machine, "compile target of jobs that name none");
  auto* o_hconn = app.add_option("--http-max-connections", cfg.http_max_connections,
                                 "HTTP connections served at once; more get 503 (default 256)")
                      ->check(CLI::Range(1, 100000));
  auto* o_hto = app.add_option("--http-read-timeout-ms", cfg.http_read_timeout_ms,
                               "how long one HTTP request may take to arrive (default 120000)")
                    ->check(CLI::Range(static_cast<std::int64_t>(100), static_cast<std::int64_t>(86'400'000)));
  app.add_option("--web-dir", cfg.web_dir, "folder of the web page served at / (default: beside the binary)");
  auto* o_cert = app.add_option("--tls-cert", cfg.tls_cert, "PEM certificate chain: serve gRPC and HTTP over TLS (with --tls-key)");
  app.add_option("--tls-key", cfg.tls_key, "PEM private key of --tls-cert")->needs(o_cert);
  o_cert->needs("--tls-key");
  bool log_json = false;
  auto* o_json = app.add_flag("--log-json", log_json, "log JSON lines");
  bool normal_sync = false;
  app.add_flag("--sync-normal", normal_sync, "SQLite synchronous=NORMAL (survives kill -9, not power loss)");

  auto* keys = app.add_subcommand("keys", "Manage API keys (in --db)");
  std::string role, name;
  std::int64_t key_id = 0;
  bool keys_json = false;
  auto* kc = keys->add_subcommand("create", "Create a key; prints its secret once");
  kc->add_option("--role", role, "storefront, shop, worker or admin")->required();
  kc->add_option("--name", name, "a name for it");
  kc->add_flag("--json", keys_json, "print JSON");
  auto* kr = keys->add_subcommand("revoke", "Revoke a key by id");
  kr->add_option("id", key_id, "key id (from keys list)")->required();
  auto* kl = keys->add_subcommand("list", "List keys");
  kl->add_flag("--json", keys_json, "print JSON lines");
  keys->require_subcommand(1);
  // `knitd keys create --role R --db F`: options of knitd after the subcommand.
  for (auto* sc : {keys, kc, kr, kl}) sc->fallthrough();

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  server::Config file_cfg;
  if (!config_file.empty()) {
    auto r = server::load_config(config_file, file_cfg);
    if (!r) return std::cerr << "knitd: " << r.error().to_string() << "\n", 2;
    // Flags given on the command line win over the file.
    if (!*o_db) cfg.db = file_cfg.db;
    auto take = [&](CLI::Option* o, auto& dst, const auto& src) {
      if (!*o) dst = src;
    };
    take(o_grpc, cfg.grpc_addr, file_cfg.grpc_addr);
    take(o_http, cfg.http_addr, file_cfg.http_addr);
    take(o_workers, cfg.workers, file_cfg.workers);
    take(o_up, cfg.max_upload_bytes, file_cfg.max_upload_bytes);
    take(o_faces, cfg.max_mesh_faces, file_cfg.max_mesh_faces);
    take(o_rps, cfg.requests_per_second, file_cfg.requests_per_second);
    take(o_lease, cfg.task_lease_ms, file_cfg.task_lease_ms);
    take(o_drain, cfg.drain_ms, file_cfg.drain_ms);
    take(o_mach, cfg.default_machine, file_cfg.default_machine);
    take(o_hconn, cfg.http_max_connections, file_cfg.http_max_connections);
    take(o_hto, cfg.http_read_timeout_ms, file_cfg.http_read_timeout_ms);
    cfg.burst = file_cfg.burst;
    cfg.synchronous_full = file_cfg.synchronous_full;
    if (!*o_json) log_json = file_cfg.log_json;
  }
  cfg.log_json = log_json;
  if (normal_sync) cfg.synchronous_full = false;
  if (*o_rps && !config_file.empty()) cfg.burst = std::max(cfg.burst, 2 * cfg.requests_per_second);
  if (*o_rps && config_file.empty()) cfg.burst = std::max(1.0, 2 * cfg.requests_per_second);
  if (*keys) {
    std::string action = *kc ? "create" : *kr ? "revoke" : "list";
    return keys_command(cfg.db, action, role, name, key_id, keys_json);
  }
  return serve(cfg);
}
