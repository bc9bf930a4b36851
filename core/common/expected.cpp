#include "core/common/expected.hpp"

namespace knitd {

const char* to_string(ErrorCode code) {
  switch (code) {
    case ErrorCode::InvalidArgument: return "invalid argument";
    case ErrorCode::NotFound: return "not found";
    case ErrorCode::Io: return "i/o error";
    case ErrorCode::Unsupported: return "unsupported";
    case ErrorCode::Cancelled: return "cancelled";
    case ErrorCode::Conflict: return "conflict";
    case ErrorCode::PermissionDenied: return "permission denied";
    case ErrorCode::Internal: return "internal error";
  }
  return "error";
}

std::string Error::to_string() const {
  std::string out;
  if (!where.file.empty()) out += where.file + ":";
  if (where.line > 0) out += std::to_string(where.line) + ":";
  if (where.column > 0) out += std::to_string(where.column) + ":";
  if (where.face >= 0) out += (out.empty() ? "" : " ") + std::string("face ") + std::to_string(where.face) + ":";
  if (where.vertex >= 0) out += (out.empty() ? "" : " ") + std::string("vertex ") + std::to_string(where.vertex) + ":";
  if (!out.empty()) out += " ";
  out += message;
  return out;
}

}  // namespace knitd
