#include "server/static_files.hpp"

#include <unistd.h>

#include <array>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace knitd::server {

namespace fs = std::filesystem;

namespace {

std::string exe_dir() {
  std::array<char, 4096> buf{};
  const ssize_t n = ::readlink("/proc/self/exe", buf.data(), buf.size() - 1);
  if (n <= 0) return {};
  return fs::path(std::string(buf.data(), static_cast<std::size_t>(n))).parent_path().string();
}

const char* content_type(std::string_view ext) {
  if (ext == ".html") return "text/html; charset=utf-8";
  if (ext == ".js" || ext == ".mjs") return "text/javascript; charset=utf-8";
  if (ext == ".css") return "text/css; charset=utf-8";
  if (ext == ".svg") return "image/svg+xml";
  if (ext == ".png") return "image/png";
  if (ext == ".ico") return "image/x-icon";
  if (ext == ".json" || ext == ".map") return "application/json";
  if (ext == ".txt") return "text/plain; charset=utf-8";
  return nullptr;
}

bool safe_path(std::string_view p) {
  if (p.empty() || p.front() != '/') return false;
  if (p.find("..") != std::string_view::npos || p.find("//") != std::string_view::npos) return false;
  for (char c : p) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' || c == '_' ||
                    c == '-' || c == '/';
    if (!ok) return false;
  }
  return true;
}

}  // namespace

std::string resolve_web_dir(const std::string& configured) {
  if (!configured.empty()) return configured;
  const std::string bin = exe_dir();
  if (bin.empty()) return {};
  for (const char* rel : {"../share/knitd/web", "../web"}) {
    std::error_code ec;
    const fs::path d = fs::path(bin) / rel;
    if (fs::is_regular_file(d / "index.html", ec)) return fs::weakly_canonical(d, ec).string();
  }
  return {};
}

std::optional<StaticFile> find_static_file(const std::string& web_dir, std::string_view path) {
  if (web_dir.empty() || !safe_path(path)) return std::nullopt;
  const std::string rel = path == "/" ? std::string("index.html") : std::string(path.substr(1));
  const fs::path file = fs::path(web_dir) / rel;
  const char* type = content_type(file.extension().string());
  if (!type) return std::nullopt;
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) return std::nullopt;
  std::ifstream in(file, std::ios::binary);
  if (!in) return std::nullopt;
  std::ostringstream ss;
  ss << in.rdbuf();
  return StaticFile{ss.str(), type};
}

}  // namespace knitd::server
