#include "storage/blob_files.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <filesystem>
#include <cstring>

#include "storage/hash.hpp"

namespace knitd::storage {

namespace {

Error os_error(const std::string& what, const std::string& path, int err) {
  return make_error(ErrorCode::Io, "storage: " + what + " " + path + ": " + std::strerror(err), Where{path});
}

Expected<bool> make_dir(const std::string& path) {
  if (::mkdir(path.c_str(), 0755) == 0 || errno == EEXIST) {
    struct stat st {};
    if (::stat(path.c_str(), &st) != 0) return os_error("cannot stat", path, errno);
    if (!S_ISDIR(st.st_mode)) return make_error(ErrorCode::Io, "storage: " + path + " is not a directory", Where{path});
    return true;
  }
  return os_error("cannot create directory", path, errno);
}

Expected<bool> fsync_dir(const std::string& path) {
  int fd = ::open(path.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) return os_error("cannot open directory", path, errno);
  int rc = ::fsync(fd);
  int err = errno;
  ::close(fd);
  if (rc != 0) return os_error("cannot fsync directory", path, err);
  return true;
}

}  // namespace

Expected<bool> BlobFiles::init() {
  if (dir_.empty()) return make_error(ErrorCode::InvalidArgument, "storage: no blob directory");
  auto r = make_dir(dir_);
  if (!r) return r;
  r = make_dir(dir_ + "/tmp");
  if (!r) return r;
  // Uploads interrupted by a crash leave temporary files; those a day old
  // belong to no live writer.
  std::error_code ec;
  auto limit = std::filesystem::file_time_type::clock::now() - std::chrono::hours(24);
  for (std::filesystem::directory_iterator it(dir_ + "/tmp", ec), end; !ec && it != end; it.increment(ec)) {
    std::error_code ec2;
    if (it->path().extension() == ".part" && it->last_write_time(ec2) < limit && !ec2)
      std::filesystem::remove(it->path(), ec2);
  }
  return true;
}

std::string BlobFiles::path_of(const std::string& sha256) const {
  return dir_ + "/" + sha256.substr(0, 2) + "/" + sha256;
}

BlobFiles::TempFile::TempFile(TempFile&& o) noexcept : fd_(o.fd_), path_(std::move(o.path_)) {
  o.fd_ = -1;
  o.path_.clear();
}

BlobFiles::TempFile& BlobFiles::TempFile::operator=(TempFile&& o) noexcept {
  if (this != &o) {
    discard();
    fd_ = o.fd_;
    path_ = std::move(o.path_);
    o.fd_ = -1;
    o.path_.clear();
  }
  return *this;
}

BlobFiles::TempFile::~TempFile() { discard(); }

void BlobFiles::TempFile::discard() {
  if (fd_ >= 0) ::close(fd_);
  if (!path_.empty()) ::unlink(path_.c_str());
  fd_ = -1;
  path_.clear();
}

Expected<bool> BlobFiles::TempFile::write(std::span<const std::byte> bytes) {
  if (fd_ < 0) return make_error(ErrorCode::Internal, "storage: write to a closed blob file");
  const std::byte* p = bytes.data();
  std::size_t left = bytes.size();
  while (left > 0) {
    ssize_t n = ::write(fd_, p, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      return os_error("cannot write", path_, errno);
    }
    p += n;
    left -= static_cast<std::size_t>(n);
  }
  return true;
}

Expected<BlobFiles::TempFile> BlobFiles::create_temp() {
  auto name = random_hex(12);
  if (!name) return name.error();
  std::string path = dir_ + "/tmp/" + *name + ".part";
  int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd < 0) return os_error("cannot create", path, errno);
  return TempFile(fd, path);
}

Expected<bool> BlobFiles::publish(TempFile& tmp, const std::string& sha256) {
  if (tmp.fd_ < 0) return make_error(ErrorCode::Internal, "storage: publishing a closed blob file");
  if (::fsync(tmp.fd_) != 0) return os_error("cannot fsync", tmp.path_, errno);
  if (::close(tmp.fd_) != 0) {
    tmp.fd_ = -1;
    return os_error("cannot close", tmp.path_, errno);
  }
  tmp.fd_ = -1;
  std::string sub = dir_ + "/" + sha256.substr(0, 2);
  struct stat st {};
  bool new_sub = ::stat(sub.c_str(), &st) != 0;
  if (new_sub) {
    auto r = make_dir(sub);
    if (!r) return r;
    auto d = fsync_dir(dir_);
    if (!d) return d;
  }
  std::string final_path = path_of(sha256);
  if (::stat(final_path.c_str(), &st) == 0) {
    // Same content is stored already (rename() is atomic, so it is whole).
    tmp.discard();
    return true;
  }
  if (::rename(tmp.path_.c_str(), final_path.c_str()) != 0) return os_error("cannot rename into", final_path, errno);
  tmp.path_.clear();
  return fsync_dir(sub);
}

Expected<BlobFiles::ReadFile> BlobFiles::open(const std::string& sha256) {
  std::string path = path_of(sha256);
  int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return os_error("cannot open blob", path, errno);
  return ReadFile(fd, path);
}

BlobFiles::ReadFile::~ReadFile() {
  if (fd_ >= 0) ::close(fd_);
}

Expected<std::size_t> BlobFiles::ReadFile::read(std::span<std::byte> out) {
  for (;;) {
    ssize_t n = ::read(fd_, out.data(), out.size());
    if (n >= 0) return static_cast<std::size_t>(n);
    if (errno != EINTR) return os_error("cannot read", path_, errno);
  }
}

}  // namespace knitd::storage
