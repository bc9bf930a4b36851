// Expected<T>: a value or an Error that says what went wrong and where.
// Every core stage returns one; nothing in core/ throws across its API.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <variant>

namespace knitd {

enum class ErrorCode : std::uint8_t {
  InvalidArgument,  // the caller's input is malformed (file contents, parameters)
  NotFound,         // a named thing (profile, file) does not exist
  Io,               // reading or writing failed
  Unsupported,      // valid input that knitd cannot handle
  Cancelled,        // the progress callback asked to stop
  Conflict,         // the request contradicts current state (illegal job transition, lost lease, reused key)
  PermissionDenied, // the caller's credentials do not allow it (revoked key, wrong role)
  Internal,         // a broken invariant inside knitd
};

const char* to_string(ErrorCode code);

// Where an error is. Fields that do not apply stay at their defaults.
struct Where {
  std::string file;     // path or logical name of the input
  std::int64_t line = 0;    // 1-based text line, 0 if none
  std::int64_t column = 0;  // 1-based column, 0 if none
  std::int64_t face = -1;   // mesh face index, -1 if none
  std::int64_t vertex = -1; // mesh vertex index, -1 if none
};

struct Error {
  ErrorCode code = ErrorCode::Internal;
  std::string message;
  Where where;

  // "file:line:col: message" (parts that are unset are left out).
  std::string to_string() const;
};

inline Error make_error(ErrorCode code, std::string message, Where where = {}) {
  return Error{code, std::move(message), std::move(where)};
}

template <class T>
class [[nodiscard]] Expected {
 public:
  Expected(T value) : v_(std::move(value)) {}          // NOLINT(google-explicit-constructor)
  Expected(Error error) : v_(std::move(error)) {}      // NOLINT(google-explicit-constructor)

  bool has_value() const { return v_.index() == 0; }
  explicit operator bool() const { return has_value(); }

  T& value() & { return std::get<0>(v_); }
  const T& value() const& { return std::get<0>(v_); }
  T&& value() && { return std::get<0>(std::move(v_)); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }

  const Error& error() const { return std::get<1>(v_); }

 private:
  std::variant<T, Error> v_;
};

}  // namespace knitd
