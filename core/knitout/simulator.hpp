// The knitout machine simulator: runs a Program on a MachineProfile one
// operation at a time and reports what fabric it makes and what is wrong.
//
// State tracked: every loop on every needle (bottom to top), each loop's
// parents (the loops it was pulled through), the yarns that made it and the
// needles it has been on; each carrier's state (out, pending in, in, held by
// the hook) and logical parking position (needle and side, by the
// specification's set and motion rules); the racking; and the yarn-inserting
// hook.
//
// Carriage pass model (Statistics::*_passes), which a backend will do at least
// as well as:
//   - a knitting pass is a run of knit/tuck/split/miss with carriers, one
//     direction, one carrier set, at one racking, whose needles advance in
//     that direction (a needle may be revisited only on the other bed at the
//     same position);
//   - a transfer pass is a run of xfers (and splits without carriers) at one
//     racking from one side (front to back, or back to front);
//   - a drop pass is a run of drops/amisses (knit/tuck without carriers)
//     with no needle used twice;
//   - a rack is its own event, counted in `racks`, and ends any pass; so do
//     carrier operations, pause, stitch and x-* settings.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "core/knitout/diagnostics.hpp"
#include "core/knitout/machine_profile.hpp"
#include "core/knitout/program.hpp"

namespace knitd::knitout {

using LoopId = std::uint32_t;
constexpr LoopId kNoLoop = 0xffffffffu;

enum class LoopFate : std::uint8_t {
  OnNeedle,    // still held by a needle when the program ended
  KnitThrough, // a newer loop was pulled through it (knit or split)
  Dropped,     // dropped with nothing pulled through it
};

// Where a loop was at some point: it arrived on `needle` at program line `line`.
struct NeedleVisit {
  Needle needle;
  std::uint32_t line = 0;
  std::uint32_t next = 0xffffffffu;  // next visit of the same loop, or ~0
};

struct Loop {
  LoopId id = 0;
  OpCode made_by = OpCode::Knit;     // Knit, Tuck or Split
  Direction dir = Direction::None;
  std::uint32_t line = 0;            // line that formed it
  PoolRef yarns;                     // carriers that made it (Simulation::carriers())
  PoolRef parents;                   // loops it was pulled through (Simulation::parents())
  LoopFate fate = LoopFate::OnNeedle;
  std::uint32_t end_line = 0;        // line that knit it through or dropped it
  LoopId child = kNoLoop;            // the loop pulled through it, if any
  std::uint32_t first_visit = 0;     // its needle history (Simulation::history())
  std::uint32_t last_visit = 0;
};

struct Statistics {
  std::uint64_t lines = 0;                      // lines after the header
  std::array<std::uint64_t, kOpCodeCount> op_counts{};
  std::uint64_t operations = 0;                 // lines with an operation
  std::uint64_t passes = 0;                     // knit + transfer + drop passes
  std::uint64_t knit_passes = 0;
  std::uint64_t transfer_passes = 0;
  std::uint64_t drop_passes = 0;
  std::uint64_t racks = 0;                      // rack operations that changed the racking
  double max_racking = 0;                       // largest |R| used
  std::uint64_t transfers = 0;                  // xfer operations (and carrier-less splits)
  std::uint64_t loops_transferred = 0;          // loops moved by them
  std::uint64_t loops_formed = 0;
  std::uint64_t loops_dropped = 0;              // dropped with nothing pulled through
  std::uint64_t loops_left = 0;                 // still on needles at the end
  std::int32_t min_needle = 0, max_needle = 0;  // range of needle indices used
  bool any_needle = false;
  std::uint64_t carriers_used = 0;
  std::vector<std::pair<std::string, double>> yarn_mm_per_carrier;  // by first use
  double yarn_mm = 0;           // total estimated yarn length
  double machine_seconds = 0;   // from the profile's timing model
};

enum class CarrierState : std::uint8_t {
  Out,          // not in action
  PendingIn,    // 'in' given; comes in at its first use
  PendingHook,  // 'inhook' given; comes in with the hook at its first use
  In,           // in action
  Hooked,       // in action, its yarn end still held by the hook (until releasehook)
};

// A carrier as the simulator sees it after a line.
struct CarrierView {
  CarrierState state = CarrierState::Out;
  bool parked = false;      // has a logical position
  Needle park_needle;       // the specification's logical position: just
  Direction park_side = Direction::None;  // left (-) or right (+) of this needle
};

// Read access to the machine between lines (SimulationOptions::after_line).
class MachineView {
 public:
  virtual double racking() const = 0;
  virtual std::vector<LoopId> loops_on(Needle n) const = 0;  // bottom to top
  virtual CarrierView carrier(CarrierId c) const = 0;
  virtual bool hook_holding() const = 0;

 protected:
  ~MachineView() = default;
};

struct SimulationOptions {
  bool track_history = true;  // record every needle a loop visits (Loop::first_visit)
  // Overrides the profile's slack factor (k of Property 4.1) when >= 0; 0 turns
  // the check off. The scheduler passes its own, stricter k here.
  double slack_factor = -1;
  // Called after every line with the machine state; for tests, tracing and
  // previews. Unset costs nothing.
  std::function<void(const Line&, const MachineView&)> after_line;
};

struct Simulation {
  std::vector<Diagnostic> diagnostics;  // errors and warnings, in order of detection
  BigVector<Loop> loops;                // indexed by LoopId
  Statistics stats;
  double final_racking = 0;

  std::span<const LoopId> parents(const Loop& l) const {
    return {parent_pool.data() + l.parents.offset, l.parents.size};
  }
  // The carrier ids (indexes into carrier_names) of the yarns that made a loop.
  std::span<const CarrierId> yarns(const Loop& l) const {
    return {yarn_pool.data() + l.yarns.offset, l.yarns.size};
  }
  // Every needle a loop was on, in order (empty if history was not tracked).
  std::vector<NeedleVisit> needle_history(const Loop& l) const;
  // The loops on each needle at the end, bottom to top.
  std::vector<std::pair<Needle, std::vector<LoopId>>> final_needles;

  bool ok() const { return count_errors(diagnostics) == 0; }
  std::size_t error_count() const { return count_errors(diagnostics); }
  std::size_t warning_count() const { return diagnostics.size() - count_errors(diagnostics); }

  std::vector<std::string> carrier_names;  // the program's carrier names
  BigVector<LoopId> parent_pool;
  BigVector<CarrierId> yarn_pool;
  BigVector<NeedleVisit> visits;
};

// Runs `program` on `profile`. Never fails as a whole: every problem is a
// diagnostic naming its line. Precondition: the program parsed without errors
// (lines dropped by the parser are simply absent).
Simulation simulate(const Program& program, const MachineProfile& profile,
                    const SimulationOptions& options = {});

}  // namespace knitd::knitout
