// The storefront's web page (web/ in the source tree): static files served by
// the HTTP front at / (index.html), /app.js, /style.css, /vendor/... for GET.
//
// The folder is Config::web_dir (knitd --web-dir DIR); when that is empty,
// the first of <dir of the knitd binary>/../share/knitd/web (installed) and
// <dir of the knitd binary>/../web (the build tree: build/bin/knitd beside
// build/web) that holds an index.html. No Beast here: the front wraps the
// answer into its response.
#pragma once

#include <optional>
#include <string>
#include <string_view>

namespace knitd::server {

struct StaticFile {
  std::string body;
  std::string content_type;
};

// The folder the page is served from ("" if there is none).
std::string resolve_web_dir(const std::string& configured);

// The file for a request path, or nullopt: no folder, no such file, a path
// outside the folder (any "..", "//", "\\", "%" or character outside
// [A-Za-z0-9._/-]) or a kind of file the page does not use. "/" is index.html.
std::optional<StaticFile> find_static_file(const std::string& web_dir, std::string_view path);

}  // namespace knitd::server
