// Blob files on disk: <dir>/tmp/ for uploads in progress, <dir>/ab/<sha256>
// for stored content (ab = the hash's first two characters). Internal to
// storage/; the database records which blobs exist.
#pragma once

#include <cstddef>
#include <span>
#include <string>

#include "core/common/expected.hpp"

namespace knitd::storage {

class BlobFiles {
 public:
  BlobFiles() = default;
  explicit BlobFiles(std::string dir) : dir_(std::move(dir)) {}

  // Creates the directories if missing.
  Expected<bool> init();
  const std::string& dir() const { return dir_; }

  // A new file in tmp/, removed on destruction unless published.
  class TempFile {
   public:
    TempFile() = default;
    TempFile(int fd, std::string path) : fd_(fd), path_(std::move(path)) {}
    TempFile(TempFile&& o) noexcept;
    TempFile& operator=(TempFile&& o) noexcept;
    TempFile(const TempFile&) = delete;
    TempFile& operator=(const TempFile&) = delete;
    ~TempFile();
    Expected<bool> write(std::span<const std::byte> bytes);
    const std::string& path() const { return path_; }

   private:
    friend class BlobFiles;
    void discard();
    int fd_ = -1;
    std::string path_;
  };

  class ReadFile {
   public:
    ReadFile(int fd, std::string path) : fd_(fd), path_(std::move(path)) {}
    ReadFile(ReadFile&& o) noexcept : fd_(o.fd_), path_(std::move(o.path_)) { o.fd_ = -1; }
    ReadFile(const ReadFile&) = delete;
    ReadFile& operator=(const ReadFile&) = delete;
    ReadFile& operator=(ReadFile&&) = delete;
    ~ReadFile();
    Expected<std::size_t> read(std::span<std::byte> out);  // 0 at the end
    const std::string& path() const { return path_; }

   private:
    int fd_;
    std::string path_;
  };

  Expected<TempFile> create_temp();
  // fsyncs the temp file, renames it to its hash's name (or drops it if that
  // file exists already) and fsyncs the directory.
  Expected<bool> publish(TempFile& tmp, const std::string& sha256);
  Expected<ReadFile> open(const std::string& sha256);
  std::string path_of(const std::string& sha256) const;

 private:
  std::string dir_;
};

}  // namespace knitd::storage
