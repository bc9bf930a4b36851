#include "core/knitout/diagnostics.hpp"

#include <array>

namespace knitd::knitout {

namespace {
constexpr std::array<std::string_view, kDiagKindCount> kNames = {
    "missing-magic",
    "bad-header",
    "unknown-operation",
    "bad-direction",
    "bad-needle",
    "bad-number",
    "missing-argument",
    "extra-argument",
    "carriers-not-allowed",
    "bad-carrier-name",
    "duplicate-carrier",
    "bad-extension-value",
    "unknown-carrier",
    "carrier-not-in",
    "carrier-already-in",
    "no-hook",
    "hook-busy",
    "releasehook-without-inhook",
    "releasehook-before-stitch",
    "out-not-in",
    "out-never-stitched",
    "out-while-hooked",
    "carrier-left-in",
    "in-set-mismatch",
    "too-many-carriers",
    "hook-interference",
    "first-pass-leftward",
    "miss-without-carriers",
    "xfer-same-bed",
    "xfer-not-aligned",
    "xfer-fractional-racking",
    "slider-to-slider",
    "knit-on-slider",
    "no-sliders",
    "racking-too-far",
    "racking-fraction",
    "needle-out-of-range",
    "too-many-loops",
    "slack-exceeded",
    "non-standard-text",
    "newer-version",
    "missing-carriers-header",
    "unknown-header",
    "unsupported-extension",
    "duplicate-header",
    "non-standard-position",
    "knit-empty-needle",
    "loops-left-on-needles",
    "long-float",
    "carrier-in-not-used",
    "machine-mismatch",
};
}  // namespace

std::string_view kind_name(DiagKind k) { return kNames[static_cast<int>(k)]; }

Severity default_severity(DiagKind k) {
  return static_cast<int>(k) >= static_cast<int>(DiagKind::NonStandardText) ? Severity::Warning
                                                                            : Severity::Error;
}

std::string format(const Diagnostic& d) {
  std::string out;
  if (d.line > 0) {
    out += std::to_string(d.line);
    out += ':';
    if (d.column > 0) {
      out += std::to_string(d.column);
      out += ':';
    }
    out += ' ';
  }
  out += d.severity == Severity::Error ? "error: " : "warning: ";
  out += d.message;
  return out;
}

}  // namespace knitd::knitout
