// SHA-256 (OpenSSL EVP) as a streaming hasher, and random secrets.
// Internal to storage/.
#pragma once

#include <openssl/evp.h>

#include <cstddef>
#include <span>
#include <string>
#include <string_view>

#include "core/common/expected.hpp"

namespace knitd::storage {

class Sha256 {
 public:
  Sha256();
  ~Sha256();
  Sha256(const Sha256&) = delete;
  Sha256& operator=(const Sha256&) = delete;
  bool ok() const { return ok_; }  // false if OpenSSL could not set up the digest
  void update(std::span<const std::byte> bytes);
  void update(std::string_view bytes) {
    update(std::as_bytes(std::span<const char>(bytes.data(), bytes.size())));
  }
  // Lowercase hex; "" on failure. Call once.
  std::string final_hex();

 private:
  EVP_MD_CTX* ctx_ = nullptr;
  bool ok_ = false;
};

// n random bytes from OpenSSL's CSPRNG as lowercase hex (2n characters).
Expected<std::string> random_hex(std::size_t n);

bool is_sha256_hex(std::string_view s);

}  // namespace knitd::storage
