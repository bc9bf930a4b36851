// MachineProfile: what a knitting machine can do, as data.
//
// Profiles are JSON documents (see data/machines/README.md for the format).
// The built-in ones are compiled into the library from data/machines/*.json,
// so a binary needs no data directory to validate against them.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/common/expected.hpp"

namespace knitd::knitout {

// Seconds charged by the machine-time estimate (Statistics::machine_seconds).
struct TimingModel {
  double knit_pass_seconds = 1.0;      // fixed cost of one knitting carriage pass
  double transfer_pass_seconds = 1.0;  // fixed cost of one transfer (or drop) pass
  double needle_seconds = 0.005;       // carriage travel per needle spanned by a pass
  double rack_seconds = 0.5;           // one racking change
  double carrier_seconds = 2.0;        // one in/out/inhook/outhook/releasehook
  double pause_seconds = 0.0;          // operator pause (unknowable; 0 by default)
};

// Yarn consumed, in needle pitches (the pitch is 25.4 mm / gauge).
struct YarnModel {
  double knit_loop_pitches = 3.0;  // one knit or split loop
  double tuck_loop_pitches = 2.0;  // one tuck loop
};

// The machine's stitch setting (knitout's x-stitch-number) for a stitch size:
// `value` at a stitch `at_mm` wide, `per_mm` more per millimetre, rounded and
// clamped to [min, max]. Calibrate per machine and yarn.
struct StitchNumberModel {
  bool set = false;
  double at_mm = 3.66;
  double value = 0;
  double per_mm = 0;
  int min = 0, max = 100;
};

struct MachineProfile {
  std::string name;         // lookup name, e.g. "swg091n2"
  std::string description;
  std::string machine;      // the ;;Machine: header value programs for it carry
  double gauge = 15.0;      // needles per inch

  // Needle indices usable on every bed, inclusive; nothing = unbounded.
  // With ';;Position: Keep' these are absolute; with any other position the
  // backend places the program, so only its width (max-min+1) must fit.
  std::optional<std::int32_t> min_needle;
  std::optional<std::int32_t> max_needle;

  double max_racking = 8.0;                // |R| limit; +infinity = unbounded
  std::vector<double> racking_fractions;   // allowed fractional parts of R in (0,1), e.g. {0.25}
  bool any_racking_fraction = false;       // true: every fraction is allowed (ideal machine)

  int max_loops_per_needle = 0;            // 0 = no limit
  std::vector<std::string> carriers;       // carrier names the machine has
  bool any_carriers = false;               // true: whatever the Carriers header names (ideal machine)
  int max_carriers_per_set = 0;            // carriers one operation may use together; 0 = no limit
  bool exact_carriers_header = false;      // programs must carry exactly these in ;;Carriers:
  bool has_hook = false;                   // yarn-inserting hook (inhook/releasehook/outhook)
  int hook_clearance_needles = 0;          // needles beyond the held hook's side kept clear
  bool has_sliders = false;                // fs/bs needles
  // Carriers out of work rest left of the bed and enter from there without a
  // hook (Kniterate): a carrier's first pass after 'in' must move rightward,
  // or the backend's carrier stops come out reversed.
  bool carriers_enter_left = false;

  double slack_factor = 0.0;        // k of thesis Property 4.1; 0 = not checked
  int float_warning_needles = 0;    // warn on floats longer than this; 0 = never

  TimingModel timing;
  YarnModel yarn;
  StitchNumberModel stitch_number;

  double pitch_mm() const { return 25.4 / gauge; }
  // x-stitch-number for stitches `width_mm` wide, or -1 if the profile has no model.
  int stitch_number_for(double width_mm) const;
  bool bounded() const { return min_needle.has_value(); }
  std::int64_t bed_width() const { return bounded() ? std::int64_t{*max_needle} - *min_needle + 1 : 0; }
  bool needle_in_range(std::int32_t i) const {
    return (!min_needle || i >= *min_needle) && (!max_needle || i <= *max_needle);
  }
  bool has_carrier(std::string_view c) const;
  // Whether racking r is one this machine can set.
  bool racking_allowed(double r) const;
};

// Parses a profile from JSON text. `source` names the text in errors.
// Unknown keys are errors (a typo must not silently fall back to a default).
Expected<MachineProfile> parse_machine_profile(std::string_view json, std::string_view source);

// The names of the profiles compiled into the library ("ideal", "swg091n2", ...).
std::vector<std::string> builtin_profile_names();
Expected<MachineProfile> builtin_profile(std::string_view name);

}  // namespace knitd::knitout
