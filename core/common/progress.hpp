// Progress reporting for long stages: a fraction in [0, 1] and a message.
// The callback returns false to ask the stage to stop; the stage then returns
// an Error with ErrorCode::Cancelled.
#pragma once

#include <functional>
#include <string_view>

namespace knitd {

using Progress = std::function<bool(double fraction, std::string_view message)>;

// Calls `p` if set; true means carry on.
inline bool report(const Progress& p, double fraction, std::string_view message) {
  return !p || p(fraction, message);
}

}  // namespace knitd
