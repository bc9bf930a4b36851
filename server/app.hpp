// The knitd server's shared core, used by both fronts (gRPC in grpc_services,
// HTTP/JSON in http_front): configuration, authentication and rate limits,
// the submit path (upload into a blob, checks, Store::submit_job), error
// mapping and metrics. Knows no gRPC or Beast types, and runs no pipeline
// stage (the workers do; submit only checks that the mesh loads).
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <variant>

#include "core/common/expected.hpp"
#include "storage/storage.hpp"
#include "workers/worker.hpp"

namespace knitd::server {

struct Config {
  std::string db = "knitd.db";
  std::string grpc_addr = "127.0.0.1:7443";
  std::string http_addr = "127.0.0.1:7480";  // "" or "off": no HTTP front
  int workers = 0;                           // in-process worker threads; 0 = one per core, -1 = none
  std::int64_t max_upload_bytes = 64 << 20;
  std::size_t max_mesh_faces = 2'000'000;
  double requests_per_second = 200;  // per key; 0 = unlimited
  double burst = 400;
  std::string default_machine = "swg091n2";  // compile target of jobs that name none ("" = none)
  std::int64_t task_lease_ms = 30'000;
  std::int64_t drain_ms = 10'000;
  bool log_json = false;
  bool synchronous_full = true;
  std::string web_dir;  // the storefront page's files; "" = beside the binary (server/static_files.hpp)
  // TLS for the gRPC API: PEM certificate chain and private key files; both
  // empty = plaintext (loopback use).
  std::string tls_cert, tls_key;
  // HTTP front: connections served at once (more get 503 and are closed),
  // and how long one request may take to arrive, headers and body (a client
  // that stalls longer is disconnected, so slow clients cannot hold every
  // connection).
  int http_max_connections = 256;
  std::int64_t http_read_timeout_ms = 120'000;
};

// Reads a JSON config file (keys as the Config fields); fields absent keep
// their values.
Expected<bool> load_config(const std::string& path, Config& c);

enum class ApiCode : std::uint8_t {
  Ok, InvalidArgument, Unauthenticated, PermissionDenied, NotFound, FailedPrecondition, Aborted,
  ResourceExhausted, Unavailable, Internal, Cancelled,
};
const char* to_string(ApiCode c);
int http_status(ApiCode c);

struct ApiError {
  ApiCode code = ApiCode::Internal;
  std::string message;
};

// Storage and pipeline errors as API errors. lease_context: Conflict means a
// lost lease or claim (ABORTED) rather than a state that forbids the call.
ApiError api_error(const Error& e, bool lease_context = false);

template <class T>
class ApiResult {
 public:
  ApiResult(T v) : v_(std::move(v)) {}          // NOLINT
  ApiResult(ApiError e) : v_(std::move(e)) {}   // NOLINT
  bool ok() const { return v_.index() == 0; }
  explicit operator bool() const { return ok(); }
  T& operator*() { return std::get<0>(v_); }
  T* operator->() { return &std::get<0>(v_); }
  const ApiError& error() const { return std::get<1>(v_); }

 private:
  std::variant<T, ApiError> v_;
};

class RateLimiter {
 public:
  RateLimiter(double rate, double burst) : rate_(rate), burst_(burst) {}
  bool allow(storage::KeyId key);

 private:
  struct Bucket {
    double tokens;
    std::chrono::steady_clock::time_point at;
  };
  double rate_, burst_;
  std::mutex mu_;
  std::map<storage::KeyId, Bucket> buckets_;
};

struct Metrics {
  std::mutex mu;
  std::map<std::pair<std::string, std::string>, std::uint64_t> requests;  // (method, code) -> count
  std::atomic<std::uint64_t> submits_created{0}, submits_existing{0}, upload_bytes{0};
  void count(const std::string& method, ApiCode code);
};

struct SubmitHeader {
  std::string file_name;
  std::string format;  // "" = from file_name
  std::string params_json;
  std::string idempotency_key;
  std::string customer_ref;
  std::string machine;
  std::int64_t size_bytes = 0;  // 0 = unknown
};

class App;

// One upload in progress: add() chunks as they arrive, finish() once.
class Submission {
 public:
  ApiResult<bool> add(std::string_view chunk);
  ApiResult<storage::SubmitResult> finish();

 private:
  friend class App;
  App* app_ = nullptr;
  storage::Principal who_;
  SubmitHeader h_;
  std::string format_;
  std::string params_;  // canonical
  std::unique_ptr<storage::BlobWriter> writer_;
  std::string head_;    // first bytes, kept for the mesh check of small uploads
  std::string whole_;   // the whole upload while it is small enough to check
  bool too_big_to_check_ = false;
};

class App {
 public:
  App(Config config, storage::Store& store, workers::LocalTaskSource& local);

  const Config& config() const { return config_; }
  storage::Store& store() { return store_; }
  workers::LocalTaskSource& local() { return local_; }
  Metrics& metrics() { return metrics_; }

  // `authorization` header value ("Bearer KEY"), rate limit included.
  ApiResult<storage::ApiKey> authenticate(std::string_view authorization);
  // Checks the role is one of allowed.
  static std::optional<ApiError> require(const storage::ApiKey& key, std::initializer_list<storage::Role> allowed,
                                         std::string_view what);

  // Checks the header and opens the upload.
  ApiResult<std::unique_ptr<Submission>> begin_submit(const storage::ApiKey& key, SubmitHeader header);

  std::atomic<bool> draining{false};
  std::chrono::steady_clock::time_point started = std::chrono::steady_clock::now();
  std::function<std::string()> worker_stats;  // for /metrics; may be empty

 private:
  friend class Submission;
  Config config_;
  storage::Store& store_;
  workers::LocalTaskSource& local_;
  RateLimiter limiter_;
  Metrics metrics_;
};

// Prometheus text for /metrics.
std::string metrics_text(App& app);

// Resident memory of this process, bytes (Linux VmRSS).
std::int64_t rss_bytes();

}  // namespace knitd::server
