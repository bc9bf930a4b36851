#include "core/io/files.hpp"

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace knitd::io {

Expected<std::string> read_file(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    return make_error(ErrorCode::Io, "is a directory", Where{path});
  std::ifstream in(path, std::ios::binary);
  if (!in) return make_error(ErrorCode::Io, std::string("cannot open: ") + std::strerror(errno), Where{path});
  std::string data;
  in.seekg(0, std::ios::end);
  auto size = in.tellg();
  if (size > 0) {
    data.resize(static_cast<std::size_t>(size));
    in.seekg(0);
    in.read(data.data(), size);
  } else {
    // Not seekable (a pipe): read as a stream.
    in.clear();
    in.seekg(0);
    std::ostringstream ss;
    ss << in.rdbuf();
    data = ss.str();
  }
  if (in.bad()) return make_error(ErrorCode::Io, std::string("read failed: ") + std::strerror(errno), Where{path});
  return data;
}

Expected<bool> write_file(const std::string& path, std::string_view bytes) {
  std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return make_error(ErrorCode::Io, std::string("cannot create: ") + std::strerror(errno), Where{tmp});
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.flush();
    if (!out) return make_error(ErrorCode::Io, std::string("write failed: ") + std::strerror(errno), Where{tmp});
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) return make_error(ErrorCode::Io, "cannot rename into place: " + ec.message(), Where{path});
  return true;
}

Expected<knitout::MachineProfile> load_machine_profile(const std::string& spec) {
  const bool is_path = spec.find('/') != std::string::npos ||
                       (spec.size() > 5 && spec.compare(spec.size() - 5, 5, ".json") == 0);
  if (is_path) {
    auto text = read_file(spec);
    if (!text) return text.error();
    return knitout::parse_machine_profile(*text, spec);
  }
  auto builtin = knitout::builtin_profile(spec);
  if (builtin || builtin.error().code != ErrorCode::NotFound) return builtin;
  if (const char* dir = std::getenv("KNITD_MACHINES_DIR")) {
    std::string path = std::string(dir) + "/" + spec + ".json";
    if (std::filesystem::exists(path)) {
      auto text = read_file(path);
      if (!text) return text.error();
      return knitout::parse_machine_profile(*text, path);
    }
  }
  return builtin.error();
}

}  // namespace knitd::io
