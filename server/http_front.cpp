#include "server/http_front.hpp"

#include <sys/socket.h>

#include <atomic>
#include <charconv>
#include <list>
#include <mutex>
#include <set>
#include <thread>

#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/ssl.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <nlohmann/json.hpp>

#include "core/knitout/machine_profile.hpp"
#include "server/static_files.hpp"
#include "workers/worker.hpp"

namespace knitd::server {

namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = asio::ip::tcp;
using ojson = nlohmann::ordered_json;

std::string url_decode(std::string_view s) {
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '+') out += ' ';
    else if (s[i] == '%' && i + 2 < s.size()) {
      int v = 0;
      std::from_chars(s.data() + i + 1, s.data() + i + 3, v, 16);
      out += static_cast<char>(v);
      i += 2;
    } else out += s[i];
  }
  return out;
}

std::map<std::string, std::string> parse_query(std::string_view q) {
  std::map<std::string, std::string> m;
  while (!q.empty()) {
    auto amp = q.find('&');
    auto part = q.substr(0, amp);
    auto eq = part.find('=');
    if (eq == std::string_view::npos) m[url_decode(part)] = "";
    else m[url_decode(part.substr(0, eq))] = url_decode(part.substr(eq + 1));
    if (amp == std::string_view::npos) break;
    q = q.substr(amp + 1);
  }
  return m;
}

std::optional<std::int64_t> to_id(std::string_view s) {
  std::int64_t v = 0;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || p != s.data() + s.size() || v <= 0) return std::nullopt;
  return v;
}

ojson job_json(const storage::Job& j) {
  ojson o;
  o["id"] = j.id;
  o["state"] = storage::to_string(j.state);
  o["mesh_sha256"] = j.mesh_sha256;
  o["mesh_format"] = j.mesh_format;
  auto p = ojson::parse(j.params, nullptr, false);
  o["params"] = p.is_discarded() ? ojson(j.params) : p;
  o["machine"] = j.machine;
  o["idempotency_key"] = j.idempotency_key;
  o["customer_ref"] = j.customer_ref;
  o["error"] = j.error;
  o["created_at_ms"] = j.created_at;
  o["updated_at_ms"] = j.updated_at;
  return o;
}

using Request = http::request<http::string_body>;
using Response = http::response<http::string_body>;

class Server;

std::int64_t steady_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

class Connection {
 public:
  Connection(Server& s, tcp::socket sock) : srv_(s), sock_(std::move(sock)) {}
  // Serves requests until the client leaves (over TLS when the server has a certificate).
  void run();
  void close() {
    beast::error_code ec;
    sock_.shutdown(tcp::socket::shutdown_both, ec);
  }
  // Since when (steady ms) the connection has waited for a request to
  // arrive whole; 0 while it is not reading. The server's watchdog closes it
  // past the read timeout (a blocking read then returns).
  std::atomic<std::int64_t> reading_since{0};

 private:
  // Stream: the TCP socket, or a TLS stream over it.
  template <class Stream>
  void serve(Stream& s);
  Response handle(const Request& req, bool& sse, std::int64_t& sse_job, std::int64_t& after,
                  std::optional<storage::ApiKey>& key);
  template <class Stream>
  void serve_sse(Stream& s, const storage::ApiKey& key, std::int64_t job, std::int64_t after);
  Server& srv_;
  tcp::socket sock_;
};

class Server final : public HttpFront {
 public:
  Server(App& app) : app_(app), acceptor_(io_), web_dir_(resolve_web_dir(app.config().web_dir)) {}
  ~Server() override { stop(); }
  int port() const override { return port_; }

  Expected<bool> listen(const std::string& addr) {
    auto colon = addr.rfind(':');
    if (colon == std::string::npos) return make_error(ErrorCode::InvalidArgument, "HTTP address must be host:port: " + addr);
    beast::error_code ec;
    auto ip = asio::ip::make_address(addr.substr(0, colon) == "localhost" ? "127.0.0.1" : addr.substr(0, colon), ec);
    if (ec) return make_error(ErrorCode::InvalidArgument, "bad HTTP address " + addr + ": " + ec.message());
    auto port = to_id(addr.substr(colon + 1));
    tcp::endpoint ep(ip, static_cast<unsigned short>(port ? *port : 0));
    acceptor_.open(ep.protocol(), ec);
    if (!ec) acceptor_.set_option(asio::socket_base::reuse_address(true), ec);
    if (!ec) acceptor_.bind(ep, ec);
    if (!ec) acceptor_.listen(asio::socket_base::max_listen_connections, ec);
    if (ec) return make_error(ErrorCode::Io, "cannot listen for HTTP on " + addr + ": " + ec.message());
    port_ = acceptor_.local_endpoint().port();
    accept_thread_ = std::thread([this] { accept_loop(); });
    watchdog_ = std::thread([this] { watch_reads(); });
    return true;
  }

  // HTTPS with the certificate and key the gRPC API uses (PEM files).
  Expected<bool> use_tls(const std::string& cert, const std::string& key) {
    namespace ssl = asio::ssl;
    auto ctx = std::make_unique<ssl::context>(ssl::context::tls_server);
    beast::error_code ec;
    ctx->set_options(ssl::context::default_workarounds | ssl::context::no_sslv2 | ssl::context::no_sslv3 |
                         ssl::context::no_tlsv1 | ssl::context::no_tlsv1_1 | ssl::context::single_dh_use,
                     ec);
    if (!ec) ctx->use_certificate_chain_file(cert, ec);
    if (ec) return make_error(ErrorCode::InvalidArgument, "HTTPS certificate " + cert + ": " + ec.message());
    ctx->use_private_key_file(key, ssl::context::pem, ec);
    if (ec) return make_error(ErrorCode::InvalidArgument, "HTTPS private key " + key + ": " + ec.message());
    tls_ = std::move(ctx);
    return true;
  }
  asio::ssl::context* tls() { return tls_.get(); }

  void stop() override {
    if (stopped_.exchange(true)) return;
    beast::error_code ec;
    // A blocking accept() returns once its socket is shut down (Linux).
    ::shutdown(acceptor_.native_handle(), SHUT_RDWR);
    if (accept_thread_.joinable()) accept_thread_.join();
    if (watchdog_.joinable()) watchdog_.join();
    acceptor_.close(ec);
    {
      std::lock_guard lk(mu_);
      for (auto* c : live_) c->close();
    }
    // Connection threads end when their socket closes.
    for (int i = 0; i < 200; ++i) {
      {
        std::lock_guard lk(mu_);
        if (live_.empty()) break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }

  App& app() { return app_; }
  bool stopped() const { return stopped_.load(); }
  const std::string& web_dir() const { return web_dir_; }

 private:
  void accept_loop() {
    while (!stopped_.load()) {
      beast::error_code ec;
      tcp::socket s(io_);
      acceptor_.accept(s, ec);
      if (ec) {
        if (stopped_.load()) return;
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
        continue;
      }
      {
        std::lock_guard lk(mu_);
        if (static_cast<int>(live_.size()) >= app_.config().http_max_connections) {
          // Full: say so and close, rather than queue behind the others.
          static const std::string kBusy = [] {
            const std::string body = "{\"error\":{\"code\":\"UNAVAILABLE\",\"message\":\"too many connections; try again\"}}\n";
            return "HTTP/1.1 503 Service Unavailable\r\nServer: knitd\r\nContent-Type: application/json\r\n"
                   "Connection: close\r\nRetry-After: 1\r\nContent-Length: " +
                   std::to_string(body.size()) + "\r\n\r\n" + body;
          }();
          if (!tls_) asio::write(s, asio::buffer(kBusy), ec);
          s.close(ec);
          app_.metrics().count("http busy", ApiCode::Unavailable);
          continue;
        }
      }
      auto* c = new Connection(*this, std::move(s));
      {
        std::lock_guard lk(mu_);
        live_.insert(c);
      }
      std::thread([this, c] {
        c->run();
        std::lock_guard lk(mu_);
        live_.erase(c);
        delete c;
      }).detach();
    }
  }

  // Closes connections whose request has not arrived within the read timeout.
  void watch_reads() {
    while (!stopped_.load()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      const std::int64_t now = steady_ms(), limit = app_.config().http_read_timeout_ms;
      std::lock_guard lk(mu_);
      for (auto* c : live_) {
        const std::int64_t since = c->reading_since.load();
        if (since != 0 && now - since > limit) {
          c->reading_since.store(0);
          c->close();
          app_.metrics().count("http read timeout", ApiCode::Cancelled);
        }
      }
    }
  }

  App& app_;
  asio::io_context io_;
  tcp::acceptor acceptor_;
  std::thread accept_thread_, watchdog_;
  std::atomic<bool> stopped_{false};
  int port_ = 0;
  std::mutex mu_;
  std::set<Connection*> live_;
  std::string web_dir_;
  std::unique_ptr<asio::ssl::context> tls_;
};

Response make(const Request& req, http::status st, std::string body, const char* type = "application/json") {
  Response r{st, req.version()};
  r.set(http::field::server, "knitd");
  r.set(http::field::content_type, type);
  r.keep_alive(req.keep_alive());
  r.body() = std::move(body);
  r.prepare_payload();
  return r;
}

Response error_response(const Request& req, const ApiError& e) {
  ojson j = {{"error", {{"code", to_string(e.code)}, {"message", e.message}}}};
  return make(req, static_cast<http::status>(http_status(e.code)), j.dump() + "\n");
}

void Connection::run() {
  if (asio::ssl::context* ctx = srv_.tls()) {
    asio::ssl::stream<tcp::socket&> tls(sock_, *ctx);
    beast::error_code ec;
    reading_since.store(steady_ms());
    tls.handshake(asio::ssl::stream_base::server, ec);
    reading_since.store(0);
    if (ec) return;  // not TLS, or a client that does not trust us: nothing to answer in
    serve(tls);
    tls.shutdown(ec);
    return;
  }
  serve(sock_);
}

template <class Stream>
void Connection::serve(Stream& sock) {
  beast::flat_buffer buf;
  for (;;) {
    http::request_parser<http::string_body> parser;
    parser.body_limit(static_cast<std::uint64_t>(srv_.app().config().max_upload_bytes));
    parser.header_limit(16 << 10);
    beast::error_code ec;
    reading_since.store(steady_ms());
    http::read(sock, buf, parser, ec);
    reading_since.store(0);
    if (ec == http::error::end_of_stream || ec == asio::error::eof || ec == asio::error::connection_reset) return;
    if (ec == http::error::body_limit) {
      Request dummy;
      dummy.version(11);
      auto r = error_response(dummy, {ApiCode::ResourceExhausted, "upload is over the limit of " +
                                                                     std::to_string(srv_.app().config().max_upload_bytes) +
                                                                     " bytes"});
      r.keep_alive(false);
      srv_.app().metrics().count("http", ApiCode::ResourceExhausted);
      http::write(sock, r, ec);
      return;
    }
    if (ec) {
      if (ec != beast::errc::not_connected && ec != asio::error::operation_aborted && ec != asio::error::bad_descriptor) {
        Request dummy;
        dummy.version(11);
        auto r = error_response(dummy, {ApiCode::InvalidArgument, "malformed HTTP request: " + ec.message()});
        r.keep_alive(false);
        http::write(sock, r, ec);
      }
      return;
    }
    Request req = parser.release();
    bool sse = false;
    std::int64_t sse_job = 0, after = 0;
    std::optional<storage::ApiKey> key;
    Response res = handle(req, sse, sse_job, after, key);
    if (sse) {
      serve_sse(sock, *key, sse_job, after);
      return;
    }
    http::write(sock, res, ec);
    if (ec || !res.keep_alive() || srv_.stopped()) return;
  }
}

Response Connection::handle(const Request& req, bool& sse, std::int64_t& sse_job,
                            std::int64_t& after, std::optional<storage::ApiKey>& key) {
  App& app = srv_.app();
  std::string_view target(req.target().data(), req.target().size());
  auto qpos = target.find('?');
  std::string_view path = target.substr(0, qpos);
  auto query = parse_query(qpos == std::string_view::npos ? "" : target.substr(qpos + 1));
  auto result = [&](const char* name, Response r, ApiCode code) {
    app.metrics().count(std::string("http ") + name, code);
    return r;
  };
  auto fail = [&](const char* name, const ApiError& e) { return result(name, error_response(req, e), e.code); };

  if (path == "/healthz") {
    if (app.draining.load()) return result("healthz", make(req, http::status::service_unavailable, "{\"status\":\"draining\"}\n"), ApiCode::Unavailable);
    return result("healthz", make(req, http::status::ok, "{\"status\":\"ok\"}\n"), ApiCode::Ok);
  }
  if (path == "/metrics")
    return result("metrics", make(req, http::status::ok, metrics_text(app), "text/plain; version=0.0.4"), ApiCode::Ok);

  // The web page (no key needed; it asks for one and sends it to /v1).
  if (req.method() == http::verb::get && path.substr(0, 4) != "/v1/") {
    if (auto f = find_static_file(srv_.web_dir(), path))
      return result("static", make(req, http::status::ok, std::move(f->body), f->content_type.c_str()), ApiCode::Ok);
    if (path == "/" && srv_.web_dir().empty())
      return fail("static", {ApiCode::NotFound, "no web page here: build web/ (target knitd_web) or give knitd --web-dir DIR"});
  }

  if (path.substr(0, 8) != "/v1/jobs" && path != "/v1/machines")
    return fail("unknown", {ApiCode::NotFound, "no route " + std::string(path)});
  auto auth_it = req.find(http::field::authorization);
  std::string_view auth = auth_it == req.end() ? std::string_view{} : std::string_view(auth_it->value().data(), auth_it->value().size());
  auto k = app.authenticate(auth);
  if (!k) return fail("auth", k.error());
  key = *k;

  if (path == "/v1/machines") {
    // The machine profiles orders can name: the built-in ones, then those shops defined.
    if (req.method() != http::verb::get) return fail("machines", {ApiCode::InvalidArgument, "method not allowed on /v1/machines"});
    std::vector<std::pair<std::string, bool>> names;
    for (const auto& n : knitout::builtin_profile_names()) names.emplace_back(n, true);
    auto defined = app.store().list_machine_profiles();
    if (!defined) return fail("machines", api_error(defined.error()));
    for (const auto& n : *defined) names.emplace_back(n, false);
    ojson o;
    o["default"] = app.config().default_machine;
    o["profiles"] = ojson::array();
    for (const auto& [n, builtin] : names) {
      auto p = workers::resolve_profile(app.store(), n);
      if (!p) continue;  // a stored definition this build no longer reads
      ojson e{{"name", p->name}, {"builtin", builtin}, {"description", p->description}, {"machine", p->machine},
              {"gauge", p->gauge}, {"carriers", p->carriers}};
      e["needles"] = p->bounded() ? ojson{{"min", *p->min_needle}, {"max", *p->max_needle}} : ojson(nullptr);
      o["profiles"].push_back(std::move(e));
    }
    return result("machines", make(req, http::status::ok, o.dump() + "\n"), ApiCode::Ok);
  }
  const auto who = key->principal();
  std::string_view rest = path.substr(8);  // "", "/{id}", "/{id}/events", "/{id}/artifacts/{name}"

  if (rest.empty() || rest == "/") {
    if (req.method() == http::verb::post) {
      SubmitHeader h;
      h.file_name = query["file_name"];
      h.format = query["format"];
      h.params_json = query["params"];
      h.idempotency_key = query["idempotency_key"];
      if (auto it = req.find("Idempotency-Key"); it != req.end()) h.idempotency_key = std::string(it->value());
      h.customer_ref = query["customer_ref"];
      h.machine = query["machine"];
      if (h.file_name.empty() && h.format.empty())
        return fail("submit", {ApiCode::InvalidArgument, "give ?file_name=NAME.obj or ?format=obj"});
      auto sub = app.begin_submit(*key, h);
      if (!sub) return fail("submit", sub.error());
      auto a = (*sub)->add(req.body());
      if (!a) return fail("submit", a.error());
      auto r = (*sub)->finish();
      if (!r) return fail("submit", r.error());
      ojson j = job_json(r->job);
      j["created"] = r->created;
      return result("submit", make(req, r->created ? http::status::created : http::status::ok, j.dump() + "\n"), ApiCode::Ok);
    }
    if (req.method() == http::verb::get) {
      storage::JobFilter f;
      if (!query["state"].empty()) {
        auto st = storage::parse_job_state(query["state"]);
        if (!st) return fail("list", {ApiCode::InvalidArgument, "unknown state '" + query["state"] + "'"});
        f.states.push_back(*st);
      }
      if (!query["page_token"].empty()) f.before = to_id(query["page_token"]).value_or(0);
      if (!query["page_size"].empty()) f.limit = static_cast<int>(to_id(query["page_size"]).value_or(0));
      auto page = app.store().list_jobs(who, f);
      if (!page) return fail("list", api_error(page.error()));
      ojson j;
      j["jobs"] = ojson::array();
      for (const auto& job : page->jobs) j["jobs"].push_back(job_json(job));
      j["next_page_token"] = page->next;
      return result("list", make(req, http::status::ok, j.dump() + "\n"), ApiCode::Ok);
    }
    return fail("jobs", {ApiCode::InvalidArgument, "method not allowed on /v1/jobs"});
  }
  rest.remove_prefix(1);
  auto slash = rest.find('/');
  auto id = to_id(rest.substr(0, slash));
  if (!id) return fail("job", {ApiCode::InvalidArgument, "job id must be a positive integer"});
  std::string_view sub = slash == std::string_view::npos ? "" : rest.substr(slash);
  if (sub.empty()) {
    if (req.method() == http::verb::get) {
      auto j = app.store().get_job(who, *id);
      if (!j) return fail("get", api_error(j.error()));
      ojson o = job_json(*j);
      // The running stage's progress, as GetJob gives it (-1: none).
      o["progress"] = -1.0;
      o["progress_stage"] = "";
      o["progress_message"] = "";
      if (auto p = app.store().current_progress(j->id); p && *p) {
        o["progress"] = (*p)->fraction;
        o["progress_stage"] = (*p)->stage;
        o["progress_message"] = (*p)->message;
      }
      o["artifacts"] = ojson::array();
      if (auto arts = app.store().list_artifacts(who, *id))
        for (const auto& a : *arts)
          o["artifacts"].push_back({{"name", a.name}, {"sha256", a.sha256}, {"size", a.size}, {"machine", a.machine}});
      return result("get", make(req, http::status::ok, o.dump() + "\n"), ApiCode::Ok);
    }
    if (req.method() == http::verb::delete_) {
      if (auto e = App::require(*key, {storage::Role::Storefront, storage::Role::Admin}, "cancel jobs")) return fail("cancel", *e);
      auto j = app.store().cancel_job(who, *id, query["reason"].empty() ? "cancelled by the client" : query["reason"]);
      if (!j) return fail("cancel", api_error(j.error()));
      return result("cancel", make(req, http::status::ok, job_json(*j).dump() + "\n"), ApiCode::Ok);
    }
    return fail("job", {ApiCode::InvalidArgument, "method not allowed"});
  }
  if (sub == "/events" && req.method() == http::verb::get) {
    auto j = app.store().get_job(who, *id);
    if (!j) return fail("events", api_error(j.error()));
    sse = true;
    sse_job = *id;
    after = to_id(query["after"]).value_or(0);
    if (auto it = req.find("Last-Event-ID"); it != req.end()) after = to_id(std::string(it->value())).value_or(after);
    app.metrics().count("http events", ApiCode::Ok);
    return {};
  }
  if (sub.substr(0, 11) == "/artifacts/" && req.method() == http::verb::get) {
    std::string name = url_decode(sub.substr(11));
    auto j = app.store().get_job(who, *id);
    if (!j) return fail("artifact", api_error(j.error()));
    auto arts = app.store().list_artifacts(who, *id);
    if (!arts) return fail("artifact", api_error(arts.error()));
    const std::string& machine = query["machine"];
    const storage::Artifact* best = nullptr;
    for (const auto& a : *arts) {
      if (a.name != name || (!machine.empty() && a.machine != machine)) continue;
      if (!best || (a.machine == j->machine && best->machine != j->machine)) best = &a;
    }
    if (!best)
      return fail("artifact", {ApiCode::NotFound, "job " + std::to_string(*id) + " has no artifact '" + name + "' (state " +
                                                      storage::to_string(j->state) + ")"});
    auto rd = app.store().open_blob(best->sha256);
    if (!rd) return fail("artifact", api_error(rd.error()));
    // Artifacts are texts of at most a few MB: read whole for the response.
    std::string body, chunk(64 << 10, '\0');
    for (;;) {
      auto n = (*rd)->read({reinterpret_cast<std::byte*>(chunk.data()), chunk.size()});
      if (!n) return fail("artifact", api_error(n.error()));
      if (*n == 0) break;
      body.append(chunk.data(), *n);
    }
    auto r = make(req, http::status::ok, std::move(body), "application/octet-stream");
    r.set(http::field::etag, "\"" + best->sha256 + "\"");
    r.set("X-Knitd-Sha256", best->sha256);
    return result("artifact", std::move(r), ApiCode::Ok);
  }
  return fail("job", {ApiCode::NotFound, "no route " + std::string(path)});
}

template <class Stream>
void Connection::serve_sse(Stream& sock, const storage::ApiKey& key, std::int64_t job, std::int64_t after) {
  App& app = srv_.app();
  std::string head = "HTTP/1.1 200 OK\r\nServer: knitd\r\nContent-Type: text/event-stream\r\nCache-Control: no-cache\r\n"
                     "Connection: close\r\n\r\n";
  beast::error_code ec;
  asio::write(sock, asio::buffer(head), ec);
  if (ec) return;
  const auto who = key.principal();
  int idle = 0;
  while (!srv_.stopped() && !app.draining.load()) {
    auto evs = app.store().events_after(who, job, after, 500);
    if (!evs) return;
    std::string out;
    for (const auto& e : *evs) {
      ojson j = {{"seq", e.seq}, {"job_id", e.job_id}, {"at_ms", e.at}, {"kind", e.kind}};
      if (e.state) j["state"] = storage::to_string(*e.state);
      if (e.fraction >= 0) j["fraction"] = e.fraction;
      if (!e.stage.empty()) j["stage"] = e.stage;
      j["message"] = e.message;
      out += "id: " + std::to_string(e.seq) + "\nevent: " + e.kind + "\ndata: " + j.dump() + "\n\n";
      after = e.seq;
    }
    if (!out.empty()) {
      asio::write(sock, asio::buffer(out), ec);
      if (ec) return;
      idle = 0;
    } else if (++idle % 150 == 0) {
      asio::write(sock, asio::buffer(std::string(": keep-alive\n\n")), ec);  // every 15 s
      if (ec) return;
    }
    if (evs->size() < 500) {
      auto j = app.store().get_job(who, job);
      if (!j) return;
      if (storage::is_terminal(j->state)) {
        auto more = app.store().events_after(who, job, after, 1);
        if (more && more->empty()) {
          asio::write(sock, asio::buffer(std::string("event: end\ndata: {}\n\n")), ec);
          return;
        }
        continue;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  }
}

}  // namespace

Expected<std::unique_ptr<HttpFront>> start_http(App& app, const std::string& addr) {
  auto s = std::make_unique<Server>(app);
  if (!app.config().tls_cert.empty()) {
    auto t = s->use_tls(app.config().tls_cert, app.config().tls_key);
    if (!t) return t.error();
  }
  auto r = s->listen(addr);
  if (!r) return r.error();
  return std::unique_ptr<HttpFront>(std::move(s));
}

}  // namespace knitd::server
