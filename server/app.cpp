#include "server/app.hpp"

#include <cstdio>
#include <sstream>

#include <nlohmann/json.hpp>

#include "core/io/files.hpp"
#include "core/knitout/machine_profile.hpp"
#include "core/mesh/mesh.hpp"
#include "core/pipeline_run.hpp"

namespace knitd::server {

namespace {
constexpr std::size_t kCheckWholeBelow = 16 << 20;  // uploads up to this size are loaded once to check them
}

Expected<bool> load_config(const std::string& path, Config& c) {
  auto text = io::read_file(path);
  if (!text) return text.error();
  auto j = nlohmann::json::parse(*text, nullptr, false);
  if (j.is_discarded() || !j.is_object())
    return make_error(ErrorCode::InvalidArgument, "the config is not a JSON object", Where{path});
  try {
    for (auto it = j.begin(); it != j.end(); ++it) {
      const auto& k = it.key();
      const auto& v = it.value();
      if (k == "db") c.db = v.get<std::string>();
      else if (k == "grpc_addr") c.grpc_addr = v.get<std::string>();
      else if (k == "http_addr") c.http_addr = v.get<std::string>();
      else if (k == "workers") c.workers = v.get<int>();
      else if (k == "max_upload_bytes") c.max_upload_bytes = v.get<std::int64_t>();
      else if (k == "max_mesh_faces") c.max_mesh_faces = v.get<std::size_t>();
      else if (k == "requests_per_second") c.requests_per_second = v.get<double>();
      else if (k == "burst") c.burst = v.get<double>();
      else if (k == "default_machine") c.default_machine = v.get<std::string>();
      else if (k == "task_lease_ms") c.task_lease_ms = v.get<std::int64_t>();
      else if (k == "drain_ms") c.drain_ms = v.get<std::int64_t>();
      else if (k == "log_json") c.log_json = v.get<bool>();
      else if (k == "synchronous_full") c.synchronous_full = v.get<bool>();
      else if (k == "http_max_connections") c.http_max_connections = v.get<int>();
      else if (k == "http_read_timeout_ms") c.http_read_timeout_ms = v.get<std::int64_t>();
      else return make_error(ErrorCode::InvalidArgument, "unknown config key '" + k + "'", Where{path});
    }
  } catch (const nlohmann::json::exception& e) {
    return make_error(ErrorCode::InvalidArgument, std::string("config value of the wrong type: ") + e.what(), Where{path});
  }
  return true;
}

const char* to_string(ApiCode c) {
  switch (c) {
    case ApiCode::Ok: return "OK";
    case ApiCode::InvalidArgument: return "INVALID_ARGUMENT";
    case ApiCode::Unauthenticated: return "UNAUTHENTICATED";
    case ApiCode::PermissionDenied: return "PERMISSION_DENIED";
    case ApiCode::NotFound: return "NOT_FOUND";
    case ApiCode::FailedPrecondition: return "FAILED_PRECONDITION";
    case ApiCode::Aborted: return "ABORTED";
    case ApiCode::ResourceExhausted: return "RESOURCE_EXHAUSTED";
    case ApiCode::Unavailable: return "UNAVAILABLE";
    case ApiCode::Internal: return "INTERNAL";
    case ApiCode::Cancelled: return "CANCELLED";
  }
  return "UNKNOWN";
}

int http_status(ApiCode c) {
  switch (c) {
    case ApiCode::Ok: return 200;
    case ApiCode::InvalidArgument: return 400;
    case ApiCode::Unauthenticated: return 401;
    case ApiCode::PermissionDenied: return 403;
    case ApiCode::NotFound: return 404;
    case ApiCode::FailedPrecondition: return 409;
    case ApiCode::Aborted: return 409;
    case ApiCode::ResourceExhausted: return 429;
    case ApiCode::Unavailable: return 503;
    case ApiCode::Internal: return 500;
    case ApiCode::Cancelled: return 499;
  }
  return 500;
}

ApiError api_error(const Error& e, bool lease_context) {
  ApiCode c = ApiCode::Internal;
  switch (e.code) {
    case ErrorCode::InvalidArgument: c = ApiCode::InvalidArgument; break;
    case ErrorCode::NotFound: c = ApiCode::NotFound; break;
    case ErrorCode::Io: c = ApiCode::Internal; break;
    case ErrorCode::Unsupported: c = ApiCode::InvalidArgument; break;
    case ErrorCode::Cancelled: c = ApiCode::Cancelled; break;
    case ErrorCode::Conflict: c = lease_context ? ApiCode::Aborted : ApiCode::FailedPrecondition; break;
    case ErrorCode::PermissionDenied: c = ApiCode::PermissionDenied; break;
    case ErrorCode::Internal: c = ApiCode::Internal; break;
  }
  // Idempotency keys reused for another request: the client's mistake, not the state's.
  if (e.code == ErrorCode::Conflict && e.message.find("idempotency key") != std::string::npos) c = ApiCode::Aborted;
  return {c, e.to_string()};
}

bool RateLimiter::allow(storage::KeyId key) {
  if (rate_ <= 0) return true;
  auto now = std::chrono::steady_clock::now();
  std::lock_guard lk(mu_);
  auto [it, fresh] = buckets_.try_emplace(key, Bucket{burst_, now});
  Bucket& b = it->second;
  if (!fresh) {
    b.tokens = std::min(burst_, b.tokens + rate_ * std::chrono::duration<double>(now - b.at).count());
    b.at = now;
  }
  if (b.tokens < 1) return false;
  b.tokens -= 1;
  return true;
}

void Metrics::count(const std::string& method, ApiCode code) {
  std::lock_guard lk(mu);
  ++requests[{method, to_string(code)}];
}

App::App(Config config, storage::Store& store, workers::LocalTaskSource& local)
    : config_(std::move(config)), store_(store), local_(local),
      limiter_(config_.requests_per_second, std::max(1.0, config_.burst)) {}

ApiResult<storage::ApiKey> App::authenticate(std::string_view auth) {
  if (draining.load()) return ApiError{ApiCode::Unavailable, "the server is shutting down"};
  constexpr std::string_view kBearer = "Bearer ";
  if (auth.empty())
    return ApiError{ApiCode::Unauthenticated, "no API key: send the metadata/header 'authorization: Bearer KEY'"};
  if (auth.substr(0, kBearer.size()) != kBearer)
    return ApiError{ApiCode::Unauthenticated, "the authorization value must be 'Bearer KEY'"};
  auto key = store_.authenticate(auth.substr(kBearer.size()));
  if (!key) {
    if (key.error().code == ErrorCode::NotFound) return ApiError{ApiCode::Unauthenticated, "unknown API key"};
    if (key.error().code == ErrorCode::PermissionDenied) return ApiError{ApiCode::PermissionDenied, "the API key was revoked"};
    return api_error(key.error());
  }
  if (!limiter_.allow(key->id))
    return ApiError{ApiCode::ResourceExhausted, "rate limit: more than " + std::to_string(int(config_.requests_per_second)) +
                                                    " requests per second for key " + key->prefix};
  return *key;
}

std::optional<ApiError> App::require(const storage::ApiKey& key, std::initializer_list<storage::Role> allowed,
                                     std::string_view what) {
  for (auto r : allowed)
    if (key.role == r) return std::nullopt;
  return ApiError{ApiCode::PermissionDenied,
                  std::string("a ") + storage::to_string(key.role) + " key cannot " + std::string(what)};
}

ApiResult<std::unique_ptr<Submission>> App::begin_submit(const storage::ApiKey& key, SubmitHeader h) {
  if (auto e = require(key, {storage::Role::Storefront, storage::Role::Admin}, "submit jobs")) return *e;
  auto s = std::make_unique<Submission>();
  s->app_ = this;
  s->who_ = key.principal();
  std::string fmt = h.format;
  if (fmt.empty()) {
    auto f = mesh::format_from_name(h.file_name);
    if (!f) return ApiError{ApiCode::InvalidArgument, "cannot tell the mesh format from the file name '" + h.file_name +
                                                          "': give format (obj, off, ply, stl)"};
    fmt = std::string(mesh::extension(*f));
  } else if (!mesh::format_from_name("mesh." + fmt)) {
    return ApiError{ApiCode::InvalidArgument, "unknown mesh format '" + fmt + "' (obj, off, ply, stl)"};
  }
  for (auto& ch : fmt) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  s->format_ = fmt;
  auto p = pipeline::parse_design_params(h.params_json);
  if (!p) return ApiError{ApiCode::InvalidArgument, p.error().message};
  s->params_ = pipeline::canonical_json(*p);
  if (h.machine.empty()) h.machine = config_.default_machine;
  if (!h.machine.empty())
    if (auto p = workers::resolve_profile(store_, h.machine); !p)
      return p.error().code == ErrorCode::NotFound ? ApiError{ApiCode::InvalidArgument, p.error().message}
                                                   : api_error(p.error());
  if (h.size_bytes > config_.max_upload_bytes)
    return ApiError{ApiCode::ResourceExhausted, "upload of " + std::to_string(h.size_bytes) + " bytes is over the limit of " +
                                                    std::to_string(config_.max_upload_bytes) + " bytes"};
  if (h.idempotency_key.size() > 255) return ApiError{ApiCode::InvalidArgument, "idempotency key longer than 255 characters"};
  if (h.customer_ref.size() > 255) return ApiError{ApiCode::InvalidArgument, "customer reference longer than 255 characters"};
  auto w = store_.create_blob();
  if (!w) return api_error(w.error());
  s->writer_ = std::move(*w);
  s->h_ = std::move(h);
  return s;
}

ApiResult<bool> Submission::add(std::string_view chunk) {
  const auto& cfg = app_->config();
  if (writer_->bytes_written() + static_cast<std::int64_t>(chunk.size()) > cfg.max_upload_bytes)
    return ApiError{ApiCode::ResourceExhausted,
                    "upload is over the limit of " + std::to_string(cfg.max_upload_bytes) + " bytes"};
  auto r = writer_->write(chunk);
  if (!r) return api_error(r.error());
  app_->metrics().upload_bytes += chunk.size();
  if (!too_big_to_check_) {
    if (whole_.size() + chunk.size() > kCheckWholeBelow) {
      too_big_to_check_ = true;
      whole_.clear();
      whole_.shrink_to_fit();
    } else {
      whole_.append(chunk);
    }
  }
  return true;
}

ApiResult<storage::SubmitResult> Submission::finish() {
  const auto& cfg = app_->config();
  if (writer_->bytes_written() == 0) return ApiError{ApiCode::InvalidArgument, "the upload is empty: no mesh bytes"};
  if (h_.size_bytes > 0 && writer_->bytes_written() != h_.size_bytes)
    return ApiError{ApiCode::InvalidArgument, "truncated upload: " + std::to_string(writer_->bytes_written()) +
                                                  " bytes received of the " + std::to_string(h_.size_bytes) + " announced"};
  std::string name = h_.file_name.empty() ? "mesh." + format_ : h_.file_name;
  if (!too_big_to_check_) {
    // The mesh must load (format, structure, finite coordinates, face limit)
    // before it is accepted; the design itself runs in a worker.
    mesh::MeshOptions mo;
    mo.max_faces = cfg.max_mesh_faces;
    auto m = mesh::load_mesh({reinterpret_cast<const std::byte*>(whole_.data()), whole_.size()},
                             *mesh::format_from_name("mesh." + format_), mo, name);
    if (!m) {
      ApiCode c = m.error().message.find("more than the limit") != std::string::npos ? ApiCode::ResourceExhausted
                                                                                     : ApiCode::InvalidArgument;
      return ApiError{c, "the mesh does not load: " + m.error().to_string()};
    }
  }
  auto info = writer_->commit();
  if (!info) return api_error(info.error());
  storage::SubmitRequest req;
  req.mesh_sha256 = info->sha256;
  req.mesh_format = format_;
  req.params = params_;
  req.machine = h_.machine;
  req.idempotency_key = h_.idempotency_key;
  req.customer_ref = h_.customer_ref;
  auto r = app_->store().submit_job(who_, req);
  if (!r) return api_error(r.error());
  (r->created ? app_->metrics().submits_created : app_->metrics().submits_existing)++;
  if (r->created) app_->local().notify();
  return *r;
}

std::int64_t rss_bytes() {
  std::FILE* f = std::fopen("/proc/self/status", "r");
  if (!f) return 0;
  char line[256];
  long long kb = 0;
  while (std::fgets(line, sizeof line, f))
    if (std::sscanf(line, "VmRSS: %lld kB", &kb) == 1) break;
  std::fclose(f);
  return kb * 1024;
}

std::string metrics_text(App& app) {
  std::ostringstream o;
  o << "# HELP knitd_requests_total API requests by method and status code.\n# TYPE knitd_requests_total counter\n";
  {
    std::lock_guard lk(app.metrics().mu);
    for (const auto& [k, n] : app.metrics().requests)
      o << "knitd_requests_total{method=\"" << k.first << "\",code=\"" << k.second << "\"} " << n << "\n";
  }
  o << "# HELP knitd_submits_total Accepted submits (created: a new job; existing: an idempotent repeat).\n"
       "# TYPE knitd_submits_total counter\n"
    << "knitd_submits_total{result=\"created\"} " << app.metrics().submits_created.load() << "\n"
    << "knitd_submits_total{result=\"existing\"} " << app.metrics().submits_existing.load() << "\n"
    << "# TYPE knitd_upload_bytes_total counter\nknitd_upload_bytes_total " << app.metrics().upload_bytes.load() << "\n"
    << "# TYPE knitd_resident_memory_bytes gauge\nknitd_resident_memory_bytes " << rss_bytes() << "\n"
    << "# TYPE knitd_uptime_seconds gauge\nknitd_uptime_seconds "
    << std::chrono::duration<double>(std::chrono::steady_clock::now() - app.started).count() << "\n";
  if (app.worker_stats) o << app.worker_stats();
  return o.str();
}

}  // namespace knitd::server
