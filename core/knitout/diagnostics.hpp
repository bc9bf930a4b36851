// Diagnostics from the knitout parser and simulator: what is wrong, how bad,
// and on which line. Each kind has a stable kebab-case name (used in --json
// output and in tests), so tools can match on it.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace knitd::knitout {

enum class Severity : std::uint8_t { Error, Warning };

enum class DiagKind : std::uint8_t {
  // --- parse errors ---
  MissingMagic,        // first line is not ";!knitout-N"
  BadHeader,           // a known header with an unusable value (Carriers, Gauge)
  UnknownOperation,    // opcode not in the specification and not x-*
  BadDirection,        // expected '+' or '-'
  BadNeedle,           // expected f/b/fs/bs followed by an integer
  BadNumber,           // expected a finite number (rack, stitch, x-*-number)
  MissingArgument,     // too few parameters
  ExtraArgument,       // too many parameters (pause, rack, stitch, x-*)
  CarriersNotAllowed,  // drop, amiss or xfer given carriers
  BadCarrierName,      // a carrier name with ',' in it
  DuplicateCarrier,    // the same carrier twice in one set
  BadExtensionValue,   // x-speed-number / x-sub-roller-number / x-presser-mode out of range
  // --- simulation errors ---
  UnknownCarrier,          // carrier not named in the Carriers header / not on the machine
  CarrierNotIn,            // carrier used before in/inhook
  CarrierAlreadyIn,        // in/inhook of a carrier already in
  NoHook,                  // inhook/releasehook/outhook on a machine without a hook
  HookBusy,                // inhook/outhook while the hook holds another yarn
  ReleasehookWithoutInhook,// releasehook of carriers the hook does not hold
  ReleasehookBeforeStitch, // releasehook before any stitch with the hooked carriers
  OutNotIn,                // out/outhook of a carrier that is not in
  OutNeverStitched,        // out/outhook of a carrier that never made a stitch
  OutWhileHooked,          // out/outhook of a carrier the hook still holds
  CarrierLeftIn,           // carrier still in at the end of the program
  InSetMismatch,           // first use of carriers differs from the set brought in together
  TooManyCarriers,         // more carriers in one operation than the machine can combine
  HookInterference,        // needle operation in the way of the held yarn-inserting hook
  FirstPassLeftward,       // a carrier's first pass moves leftward though it comes in from the left
  MissWithoutCarriers,     // miss with an empty carrier set
  XferSameBed,             // xfer/split between needles on one side of the machine
  XferNotAligned,          // xfer/split between needles not aligned at this racking
  XferFractionalRacking,   // xfer/split at a fractional racking
  SliderToSlider,          // xfer between two sliders
  KnitOnSlider,            // knit/tuck/split/miss forming loops on a slider needle
  NoSliders,               // slider needle on a machine without sliders
  RackingTooFar,           // |racking| beyond the machine's limit
  RackingFraction,         // a fractional racking the machine cannot do
  NeedleOutOfRange,        // needle outside the machine's bed
  TooManyLoops,            // more loops on a needle than the machine allows
  SlackExceeded,           // yarn between yarn-wise neighbouring loops stretched too far (Property 4.1)
  // --- warnings ---
  NonStandardText,         // CRLF line endings, trailing text after the magic string
  NewerVersion,            // knitout version above 2
  MissingCarriersHeader,
  UnknownHeader,           // a header the specification does not define (kept)
  UnsupportedExtension,    // X-* header or x-* opcode knitd does not interpret (kept)
  DuplicateHeader,
  NonStandardPosition,     // Position header other than Left/Center/Right/Keep
  KnitEmptyNeedle,         // knit on a needle that holds no loops
  LoopsLeftOnNeedles,      // loops still on needles at the end
  LongFloat,               // carrier moved farther than the float limit without a stitch
  CarrierInNotUsed,        // in/inhook never followed by a stitch
  MachineMismatch,         // Machine/Gauge headers disagree with the profile
};
constexpr int kDiagKindCount = static_cast<int>(DiagKind::MachineMismatch) + 1;

std::string_view kind_name(DiagKind k);  // "carrier-not-in", ...
Severity default_severity(DiagKind k);

struct Diagnostic {
  Severity severity = Severity::Error;
  DiagKind kind = DiagKind::UnknownOperation;
  std::uint32_t line = 0;    // 1-based; 0 for the program as a whole
  std::uint32_t column = 0;  // 1-based; 0 if not known
  std::string message;
};

// "LINE:COL: error: message" (column left out when unknown).
std::string format(const Diagnostic& d);

inline std::size_t count_errors(const std::vector<Diagnostic>& ds) {
  std::size_t n = 0;
  for (const auto& d : ds) n += d.severity == Severity::Error;
  return n;
}

}  // namespace knitd::knitout
