// The HTTP/JSON front for storefronts (Boost.Beast on Asio), over App; the
// one translation unit that includes Beast. Routes (docs/openapi.yaml):
//   POST   /v1/jobs                      body: mesh bytes; query: file_name, format, params (JSON),
//                                        idempotency_key, customer_ref, machine
//   GET    /v1/jobs                      query: state, page_token, page_size
//   GET    /v1/jobs/{id}
//   GET    /v1/jobs/{id}/events          Server-Sent Events (Last-Event-ID or ?after= resumes)
//   GET    /v1/jobs/{id}/artifacts/{name}   query: machine
//   DELETE /v1/jobs/{id}
//   GET    /v1/machines                  the machine profiles orders can name
//   GET    /healthz, GET /metrics (no key needed)
//   GET    /, /app.js, ...                the storefront page from --web-dir (server/static_files.hpp, web/README.md)
#pragma once

#include <memory>
#include <string>

#include "core/common/expected.hpp"
#include "server/app.hpp"

namespace knitd::server {

class HttpFront {
 public:
  virtual ~HttpFront() = default;
  virtual int port() const = 0;
  // Stops accepting and closes idle connections; SSE streams end.
  virtual void stop() = 0;
};

Expected<std::unique_ptr<HttpFront>> start_http(App& app, const std::string& addr);

}  // namespace knitd::server
