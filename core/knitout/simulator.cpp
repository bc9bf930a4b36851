#include "core/knitout/simulator.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>

namespace knitd::knitout {

std::vector<NeedleVisit> Simulation::needle_history(const Loop& l) const {
  std::vector<NeedleVisit> out;
  if (visits.empty()) return out;
  for (std::uint32_t v = l.first_visit; v != 0xffffffffu; v = visits[v].next) out.push_back(visits[v]);
  return out;
}

namespace {

constexpr std::int64_t kMaxBedSpan = std::int64_t{1} << 20;  // needles per bed the simulator will hold
constexpr std::uint32_t kNone = 0xffffffffu;

struct CarrierInfo {
  CarrierState state = CarrierState::Out;
  bool known = true;          // named by the Carriers header and the machine
  bool stitched = false;      // formed a loop since it came in
  bool used = false;          // any knit/tuck/split/miss since it came in
  bool ever_used = false;
  bool parked = false;        // has a logical position
  Needle park_needle;
  Direction park_side = Direction::None;
  bool has_last = false;      // position of its last loop, for floats and yarn length
  double last_pos = 0;
  bool last_back = false;
  LoopId last_loop = kNoLoop;
  std::uint32_t in_line = 0;
  const Line* in_op = nullptr;  // the in/inhook that brought it in
  bool in_set_checked = false;
  double yarn_mm = 0;
  int stats_slot = -1;        // index into Statistics::yarn_mm_per_carrier
};

struct Slot {
  std::vector<LoopId> loops;
  std::uint32_t pass_stamp = 0;  // the pass that last used this needle
};

struct BedLine {
  std::int64_t offset = 0;  // index of slots[0]
  std::vector<Slot> slots;
};

// A yarn-wise pair of loops and the distance between them when the second was made.
struct SlackPair {
  LoopId a, b;
  double d0;
  std::uint32_t next_a, next_b;  // next pair in the lists of a and of b
  bool reported;
};

enum class PassKind : std::uint8_t { None, Knit, Transfer, Drop };

class Machine final : public MachineView {
 public:
  Machine(const Program& p, const MachineProfile& prof, const SimulationOptions& opt)
      : prog_(p), prof_(prof), opt_(opt) {}

  Simulation run() {
    sim_.carrier_names.reserve(prog_.carrier_count());
    for (std::size_t i = 0; i < prog_.carrier_count(); ++i)
      sim_.carrier_names.emplace_back(prog_.carrier_name(static_cast<CarrierId>(i)));
    carriers_.resize(prog_.carrier_count());
    check_headers();
    sim_.loops.reserve(prog_.lines.size());
    sim_.parent_pool.reserve(prog_.lines.size());
    sim_.yarn_pool.reserve(prog_.lines.size());
    if (opt_.track_history) sim_.visits.reserve(prog_.lines.size() + prog_.lines.size() / 4);

    if (opt_.after_line) {
      for (const Line& l : prog_.lines) {
        step(l);
        opt_.after_line(l, *this);
      }
    } else {
      for (const Line& l : prog_.lines) step(l);
    }
    end_pass();
    finish();
    return std::move(sim_);
  }

  // ---------------------------------------------------------------- MachineView
  double racking() const override { return racking_; }
  std::vector<LoopId> loops_on(Needle n) const override {
    const BedLine& b = beds_[bed_index(n.bed)];
    std::int64_t i = std::int64_t{n.index} - b.offset;
    if (i < 0 || i >= static_cast<std::int64_t>(b.slots.size())) return {};
    return b.slots[static_cast<std::size_t>(i)].loops;
  }
  CarrierView carrier(CarrierId c) const override {
    if (c >= carriers_.size()) return {};
    const CarrierInfo& ci = carriers_[c];
    return {ci.state, ci.parked, ci.park_needle, ci.park_side};
  }
  bool hook_holding() const override { return hook_holding_; }

 private:
  // ---------------------------------------------------------------- diagnostics
  void report(DiagKind k, const Line& l, std::string msg) {
    report_at(k, l.line_number, std::move(msg), &l);
  }
  void report_at(DiagKind k, std::uint32_t line, std::string msg, const Line* l = nullptr) {
    if (l) {
      if (auto src = prog_.source_comment(*l)) {
        msg += " [source: ";
        msg += *src;
        msg += ']';
      }
    }
    sim_.diagnostics.push_back({default_severity(k), k, line, 0, std::move(msg)});
  }
  std::string cname(CarrierId c) const { return "carrier " + std::string(prog_.carrier_name(c)); }

  // ---------------------------------------------------------------- headers
  void check_headers() {
    auto layout = prog_.carrier_layout();
    std::vector<bool> in_header(prog_.carrier_count(), !layout.has_value());
    if (layout)
      for (const auto& rail : *layout)
        for (const auto& n : rail.names)
          if (auto id = prog_.find_carrier(n)) in_header[*id] = true;
    for (std::size_t i = 0; i < prog_.carrier_count(); ++i) {
      bool on_machine = prof_.has_carrier(prog_.carrier_name(static_cast<CarrierId>(i)));
      carriers_[i].known = in_header[i] && on_machine;
      carriers_[i].ever_used = false;
    }
    if (prof_.exact_carriers_header) {
      std::string want;
      for (const auto& c : prof_.carriers) want += (want.empty() ? "" : " ") + c;
      auto have = prog_.header("Carriers");
      if (!have)
        report_at(DiagKind::BadHeader, 1,
                  "machine '" + prof_.name + "' needs the header ';;Carriers: " + want + "'");
      else if (!same_carriers(layout, prof_.carriers))
        report_at(DiagKind::BadHeader, header_line("Carriers"),
                  "machine '" + prof_.name + "' needs exactly ';;Carriers: " + want + "', got ';;Carriers: " +
                      std::string(*have) + "'");
    }
    if (auto pos = prog_.header("Position"); pos && prof_.bounded() && *pos != "Left" && *pos != "Center" &&
                                              *pos != "Right" && *pos != "Keep")
      report_at(DiagKind::BadHeader, header_line("Position"),
                "machine '" + prof_.name + "' cannot place a program at Position '" + std::string(*pos) +
                    "' (Left, Center, Right or Keep)");
    if (auto m = prog_.header("Machine"); m && !prof_.machine.empty() && !same_name(*m, prof_.machine))
      report_at(DiagKind::MachineMismatch, header_line("Machine"),
                "program is for machine '" + std::string(*m) + "', profile '" + prof_.name + "' is '" +
                    prof_.machine + "'");
    if (auto g = prog_.header("Gauge")) {
      double v = std::strtod(std::string(*g).c_str(), nullptr);
      if (v > 0 && std::fabs(v - prof_.gauge) > 1e-9)
        report_at(DiagKind::MachineMismatch, header_line("Gauge"),
                  "program is for gauge " + std::string(*g) + ", profile '" + prof_.name + "' is gauge " +
                      fmt_num(prof_.gauge));
    }
  }
  // Backends split the header on runs of spaces, so "1  2" equals "1 2".
  static bool same_carriers(const std::optional<std::vector<CarrierRail>>& layout,
                            const std::vector<std::string>& names) {
    if (!layout || layout->size() != names.size()) return false;
    for (std::size_t i = 0; i < names.size(); ++i) {
      const CarrierRail& r = (*layout)[i];
      if (r.names.size() != 1 || r.split >= 0 || r.names[0] != names[i]) return false;
    }
    return true;
  }
  static bool same_name(std::string_view a, std::string_view b) {
    return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
             return std::tolower(static_cast<unsigned char>(x)) == std::tolower(static_cast<unsigned char>(y));
           });
  }
  std::uint32_t header_line(std::string_view name) const {
    for (std::size_t i = 0; i < prog_.headers.size(); ++i)
      if (prog_.headers[i].name == name) return static_cast<std::uint32_t>(i + 2);
    return 1;
  }
  static std::string fmt_num(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", v);
    return buf;
  }

  // ---------------------------------------------------------------- needles
  static int bed_index(Bed b) { return static_cast<int>(b); }
  static bool back_side(Bed b) { return !is_front_side(b); }

  double position(Needle n) const { return back_side(n.bed) ? n.index + racking_ : n.index; }
  double position_of(const Loop& l) const { return position(loop_at_[l.id]); }

  // Checks range and slider availability; reports and returns false if unusable.
  bool usable(Needle n, const Line& l) {
    if (is_slider(n.bed) && !prof_.has_sliders) {
      report(DiagKind::NoSliders, l, "needle " + to_string(n) + ": machine '" + prof_.name + "' has no sliders");
      return false;
    }
    if (prof_.bounded()) {
      if (keep_position_) {
        if (!prof_.needle_in_range(n.index)) {
          report(DiagKind::NeedleOutOfRange, l,
                 "needle " + to_string(n) + " is outside the bed of machine '" + prof_.name + "' (" +
                     std::to_string(*prof_.min_needle) + ".." + std::to_string(*prof_.max_needle) +
                     " with ;;Position: Keep)");
          return false;
        }
      } else {
        // The backend places the program on the bed; its width must fit.
        std::int64_t s = n.index + (back_side(n.bed) ? static_cast<std::int64_t>(std::floor(racking_)) : 0);
        std::int64_t lo = any_slot_ ? std::min(slot_min_, s) : s;
        std::int64_t hi = any_slot_ ? std::max(slot_max_, s) : s;
        if (hi - lo + 1 > prof_.bed_width()) {
          report(DiagKind::NeedleOutOfRange, l,
                 "needle " + to_string(n) + " makes the program " + std::to_string(hi - lo + 1) +
                     " needles wide; machine '" + prof_.name + "' has " + std::to_string(prof_.bed_width()));
          return false;
        }
        slot_min_ = lo;
        slot_max_ = hi;
        any_slot_ = true;
      }
    }
    if (!stats_any_needle_) {
      sim_.stats.min_needle = sim_.stats.max_needle = n.index;
      stats_any_needle_ = true;
    } else {
      sim_.stats.min_needle = std::min(sim_.stats.min_needle, n.index);
      sim_.stats.max_needle = std::max(sim_.stats.max_needle, n.index);
    }
    return slot_ptr(n, l) != nullptr;
  }

  Slot* slot_ptr(Needle n, const Line& l) {
    BedLine& b = beds_[bed_index(n.bed)];
    std::int64_t i = n.index;
    if (b.slots.empty()) {
      b.offset = i;
      b.slots.resize(1);
    }
    if (i < b.offset) {
      std::int64_t grow = b.offset - i;
      if (b.slots.size() + grow > static_cast<std::size_t>(kMaxBedSpan)) return span_error(n, l);
      // Grow geometrically so walking leftwards stays amortised O(1).
      grow = std::max<std::int64_t>(
          grow, std::min<std::int64_t>(static_cast<std::int64_t>(b.slots.size()), kMaxBedSpan - b.slots.size()));
      b.slots.insert(b.slots.begin(), static_cast<std::size_t>(grow), Slot{});
      b.offset -= grow;
    } else if (i >= b.offset + static_cast<std::int64_t>(b.slots.size())) {
      std::int64_t need = i - b.offset + 1;
      if (need > kMaxBedSpan) return span_error(n, l);
      b.slots.resize(static_cast<std::size_t>(std::max<std::int64_t>(need, std::min<std::int64_t>(
                                                                            kMaxBedSpan, b.slots.size() * 2))));
    }
    return &b.slots[static_cast<std::size_t>(i - b.offset)];
  }
  Slot* span_error(Needle n, const Line& l) {
    report(DiagKind::NeedleOutOfRange, l,
           "needle " + to_string(n) + " is more than " + std::to_string(kMaxBedSpan) +
               " needles from the others on its bed");
    return nullptr;
  }
  Slot& slot(Needle n) {  // precondition: usable(n) returned true
    BedLine& b = beds_[bed_index(n.bed)];
    return b.slots[static_cast<std::size_t>(n.index - b.offset)];
  }

  // ---------------------------------------------------------------- carriers
  // Checks a carrier set before a knit/tuck/split/miss. Reports problems; the
  // operation still goes ahead so one mistake does not cascade.
  void use_carriers(std::span<const CarrierId> cs, const Line& l, bool forms_loop, Needle n) {
    if (prof_.max_carriers_per_set > 0 && cs.size() > static_cast<std::size_t>(prof_.max_carriers_per_set))
      report(DiagKind::TooManyCarriers, l,
             std::to_string(cs.size()) + " carriers in one operation; machine '" + prof_.name + "' combines at most " +
                 std::to_string(prof_.max_carriers_per_set));
    for (CarrierId c : cs) {
      CarrierInfo& ci = carriers_[c];
      if ((ci.state == CarrierState::PendingIn || ci.state == CarrierState::PendingHook) && !ci.in_set_checked) {
        // Backends attach the gripper/hook action to the first operation with
        // these carriers, so it must name exactly the set brought in together.
        auto in_set = prog_.carriers(*ci.in_op);
        if (!std::equal(in_set.begin(), in_set.end(), cs.begin(), cs.end()))
          report(DiagKind::InSetMismatch, l,
                 "first use of " + set_name(cs) + " does not match the set brought in at line " +
                     std::to_string(ci.in_line) + " (" + set_name(in_set) + ")");
        for (CarrierId o : in_set) carriers_[o].in_set_checked = true;
        for (CarrierId o : cs) carriers_[o].in_set_checked = true;
      }
    }
    for (CarrierId c : cs) {
      CarrierInfo& ci = carriers_[c];
      if (!ci.known) {
        report(DiagKind::UnknownCarrier, l, unknown_carrier_message(c));
        ci.known = true;  // once per carrier
      }
      switch (ci.state) {
        case CarrierState::Out:
          report(DiagKind::CarrierNotIn, l, cname(c) + " is used before 'in' or 'inhook'");
          ci.state = CarrierState::In;
          ci.in_line = l.line_number;
          break;
        case CarrierState::PendingIn:
          ci.state = CarrierState::In;
          if (prof_.carriers_enter_left && l.dir == Direction::Minus)
            report(DiagKind::FirstPassLeftward, l,
                   cname(c) + " moves leftward on its first pass after 'in' at line " + std::to_string(ci.in_line) +
                       ", but on machine '" + prof_.name +
                       "' carriers come in from the left of the bed: start it rightward (e.g. 'miss + " + to_string(n) +
                       " ...' first)");
          break;
        case CarrierState::PendingHook:
          {
            ci.state = CarrierState::Hooked;
            if (!hook_holding_) {
              hook_holding_ = true;
              hook_pos_ = position(n);
              hook_dir_ = l.dir;
              hook_line_ = l.line_number;
            }
          }
          break;
        case CarrierState::In:
        case CarrierState::Hooked: break;
      }
      ci.used = ci.ever_used = true;
      if (forms_loop) ci.stitched = true;
      ci.parked = true;
      ci.park_needle = n;
      ci.park_side = l.dir;
    }
    if (forms_loop && !hook_set_.empty() && std::any_of(cs.begin(), cs.end(), [&](CarrierId c) {
          return std::find(hook_set_.begin(), hook_set_.end(), c) != hook_set_.end();
        }))
      hook_stitched_ = true;
  }

  std::string unknown_carrier_message(CarrierId c) const {
    std::string name(prog_.carrier_name(c));
    if (!prof_.has_carrier(name)) {
      std::string list;
      for (const auto& x : prof_.carriers) list += (list.empty() ? "" : " ") + x;
      return "carrier " + name + " does not exist on machine '" + prof_.name + "' (carriers: " + list + ")";
    }
    return "carrier " + name + " is not named in the ;;Carriers: header";
  }

  // The yarn-inserting hook, while it holds a yarn end, sits just outside the
  // first stitch made with it, on the side the carrier came from. A needle
  // operation on the hook's side of that stitch, within the clearance, would
  // catch the hook or the loose yarn end it holds.
  void check_hook(Needle n, const Line& l) {
    if (!hook_holding_ || prof_.hook_clearance_needles <= 0) return;
    double p = position(n);
    // Carrier moving '-' came from the right: the hook is to the right of the first stitch.
    bool interferes = hook_dir_ == Direction::Minus ? (p > hook_pos_ && p <= hook_pos_ + prof_.hook_clearance_needles)
                                                    : (p < hook_pos_ && p >= hook_pos_ - prof_.hook_clearance_needles);
    if (interferes)
      report(DiagKind::HookInterference, l,
             "needle " + to_string(n) + " is in the way of the yarn-inserting hook, which holds the yarn end "
             "beside the first stitch at line " + std::to_string(hook_line_) + " until 'releasehook'");
  }

  void carrier_op(const Line& l) {
    auto cs = prog_.carriers(l);
    const bool hook_op = l.op == OpCode::Inhook || l.op == OpCode::Releasehook || l.op == OpCode::Outhook;
    if (hook_op && !prof_.has_hook) {
      report(DiagKind::NoHook, l,
             std::string(opcode_name(l.op)) + ": machine '" + prof_.name + "' has no yarn-inserting hook");
    }
    for (CarrierId c : cs)
      if (!carriers_[c].known) {
        report(DiagKind::UnknownCarrier, l, unknown_carrier_message(c));
        carriers_[c].known = true;
      }
    switch (l.op) {
      case OpCode::In:
      case OpCode::Inhook: {
        const bool hook = l.op == OpCode::Inhook && prof_.has_hook;
        if (hook && !hook_set_.empty()) {
          report(DiagKind::HookBusy, l,
                 "inhook: the hook still holds the yarn of " + set_name(hook_set_) + " (inhook at line " +
                     std::to_string(hook_set_line_) + "); releasehook first");
        }
        for (CarrierId c : cs) {
          CarrierInfo& ci = carriers_[c];
          if (ci.state != CarrierState::Out) {
            report(DiagKind::CarrierAlreadyIn, l,
                   cname(c) + " is already in (since line " + std::to_string(ci.in_line) + ")");
            continue;
          }
          ci.state = hook ? CarrierState::PendingHook : CarrierState::PendingIn;
          ci.in_line = l.line_number;
          ci.in_op = &l;
          ci.in_set_checked = false;
          ci.stitched = ci.used = false;
          ci.parked = false;
          ci.has_last = false;
          ci.last_loop = kNoLoop;
        }
        if (hook && hook_set_.empty()) {
          hook_set_.assign(cs.begin(), cs.end());
          hook_set_line_ = l.line_number;
          hook_stitched_ = false;
          hook_holding_ = false;
        }
        break;
      }
      case OpCode::Releasehook: {
        if (!prof_.has_hook) break;
        if (hook_set_.empty() || !same_set(cs, hook_set_)) {
          report(DiagKind::ReleasehookWithoutInhook, l,
                 "releasehook " + set_name(cs) + ": the hook " +
                     (hook_set_.empty() ? std::string("holds no yarn")
                                        : "holds " + set_name(hook_set_) + " (inhook at line " +
                                              std::to_string(hook_set_line_) + ")"));
          break;
        }
        if (!hook_stitched_) {
          report(DiagKind::ReleasehookBeforeStitch, l,
                 "releasehook " + set_name(cs) + " before any stitch was made with it (inhook at line " +
                     std::to_string(hook_set_line_) + ")");
        }
        for (CarrierId c : cs)
          if (carriers_[c].state == CarrierState::Hooked || carriers_[c].state == CarrierState::PendingHook)
            carriers_[c].state = carriers_[c].state == CarrierState::Hooked ? CarrierState::In
                                                                             : CarrierState::PendingIn;
        hook_set_.clear();
        hook_holding_ = false;
        break;
      }
      case OpCode::Out:
      case OpCode::Outhook: {
        if (l.op == OpCode::Outhook && prof_.has_hook && !hook_set_.empty() && !same_set(cs, hook_set_))
          report(DiagKind::HookBusy, l,
                 "outhook: the hook still holds the yarn of " + set_name(hook_set_) + " (inhook at line " +
                     std::to_string(hook_set_line_) + ")");
        for (CarrierId c : cs) {
          CarrierInfo& ci = carriers_[c];
          const std::string op(opcode_name(l.op));
          switch (ci.state) {
            case CarrierState::Out:
              report(DiagKind::OutNotIn, l, op + ": " + cname(c) + " is not in");
              continue;
            case CarrierState::PendingIn:
            case CarrierState::PendingHook:
              report(DiagKind::OutNeverStitched, l,
                     op + ": " + cname(c) + " was brought in at line " + std::to_string(ci.in_line) +
                         " but never made a stitch");
              break;
            case CarrierState::Hooked:
              report(DiagKind::OutWhileHooked, l,
                     op + ": " + cname(c) + " is still held by the hook; releasehook first");
              break;
            case CarrierState::In:
              if (!ci.stitched)
                report(DiagKind::OutNeverStitched, l,
                       op + ": " + cname(c) + " never made a stitch since it came in at line " +
                           std::to_string(ci.in_line));
              break;
          }
          if (ci.state == CarrierState::Hooked || ci.state == CarrierState::PendingHook) {
            auto it = std::find(hook_set_.begin(), hook_set_.end(), c);
            if (it != hook_set_.end()) hook_set_.erase(it);
            if (hook_set_.empty()) hook_holding_ = false;
          }
          ci.state = CarrierState::Out;
          ci.parked = false;
          ci.has_last = false;
          ci.last_loop = kNoLoop;
        }
        break;
      }
      default: break;
    }
  }

  static bool same_set(std::span<const CarrierId> a, const std::vector<CarrierId>& b) {
    if (a.size() != b.size()) return false;
    for (CarrierId c : a)
      if (std::find(b.begin(), b.end(), c) == b.end()) return false;
    return true;
  }
  std::string set_name(std::span<const CarrierId> cs) const {
    std::string s = cs.size() == 1 ? "carrier" : "carriers";
    for (CarrierId c : cs) {
      s += ' ';
      s += prog_.carrier_name(c);
    }
    return s;
  }

  // ---------------------------------------------------------------- loops
  LoopId new_loop(const Line& l, Needle n, std::span<const CarrierId> cs) {
    LoopId id = static_cast<LoopId>(sim_.loops.size());
    Loop& lp = sim_.loops.emplace_back();
    lp.id = id;
    lp.made_by = l.op;
    lp.dir = l.dir;
    lp.line = l.line_number;
    lp.yarns = {static_cast<std::uint32_t>(sim_.yarn_pool.size()), static_cast<std::uint32_t>(cs.size())};
    sim_.yarn_pool.insert(sim_.yarn_pool.end(), cs.begin(), cs.end());
    lp.first_visit = lp.last_visit = kNone;
    loop_at_.push_back(n);
    pair_head_.push_back(kNone);
    visit(id, n, l.line_number);
    ++sim_.stats.loops_formed;
    return id;
  }

  void visit(LoopId id, Needle n, std::uint32_t line) {
    loop_at_[id] = n;
    if (!opt_.track_history) return;
    auto v = static_cast<std::uint32_t>(sim_.visits.size());
    sim_.visits.push_back({n, line, kNone});
    Loop& lp = sim_.loops[id];
    if (lp.first_visit == kNone) lp.first_visit = v;
    else sim_.visits[lp.last_visit].next = v;
    lp.last_visit = v;
  }

  // Pulls a new loop through the loops on `n` (knit, split); returns the parents.
  void set_parents(LoopId child, std::vector<LoopId>& parents, const Line& l, bool leave_needle) {
    Loop& c = sim_.loops[child];
    c.parents = {static_cast<std::uint32_t>(sim_.parent_pool.size()), static_cast<std::uint32_t>(parents.size())};
    sim_.parent_pool.insert(sim_.parent_pool.end(), parents.begin(), parents.end());
    for (LoopId p : parents) {
      Loop& pl = sim_.loops[p];
      pl.child = child;
      if (leave_needle) {
        pl.fate = LoopFate::KnitThrough;
        pl.end_line = l.line_number;
        live_[p] = false;
      }
    }
  }

  void check_stack(Needle n, const Line& l) {
    if (prof_.max_loops_per_needle > 0 && slot(n).loops.size() > static_cast<std::size_t>(prof_.max_loops_per_needle))
      report(DiagKind::TooManyLoops, l,
             "needle " + to_string(n) + " holds " + std::to_string(slot(n).loops.size()) +
                 " loops; machine '" + prof_.name + "' allows " + std::to_string(prof_.max_loops_per_needle));
  }

  // Yarn length, floats, slack pairs: everything that follows from carrier c
  // laying loop `id` at needle n.
  void lay_yarn(CarrierId c, LoopId id, Needle n, const Line& l, bool tuck) {
    CarrierInfo& ci = carriers_[c];
    const double p = position(n);
    const bool back = back_side(n.bed);
    double travel = 0;
    if (ci.has_last) {
      travel = std::fabs(p - ci.last_pos) + (back != ci.last_back ? 1.0 : 0.0);
      if (prof_.float_warning_needles > 0 && travel > prof_.float_warning_needles + 1)
        report(DiagKind::LongFloat, l,
               cname(c) + " floats " + fmt_num(travel - 1) + " needles since its last stitch (limit " +
                   std::to_string(prof_.float_warning_needles) + ")");
    }
    double loop_pitches = tuck ? prof_.yarn.tuck_loop_pitches : prof_.yarn.knit_loop_pitches;
    ci.yarn_mm += (travel + loop_pitches) * prof_.pitch_mm();
    if (ci.stats_slot < 0) {
      ci.stats_slot = static_cast<int>(sim_.stats.yarn_mm_per_carrier.size());
      sim_.stats.yarn_mm_per_carrier.emplace_back(std::string(prog_.carrier_name(c)), 0.0);
    }
    if (slack_ && ci.last_loop != kNoLoop && live_[ci.last_loop] && ci.last_loop != id) {
      double d0 = std::max(1.0, distance(ci.last_loop, id));
      add_pair(ci.last_loop, id, d0);
    }
    ci.has_last = true;
    ci.last_pos = p;
    ci.last_back = back;
    ci.last_loop = id;
  }

  // ---------------------------------------------------------------- slack (Property 4.1)
  double distance(LoopId a, LoopId b) const {
    Needle na = loop_at_[a], nb = loop_at_[b];
    return std::fabs(position(na) - position(nb)) + (back_side(na.bed) != back_side(nb.bed) ? 1.0 : 0.0);
  }
  void add_pair(LoopId a, LoopId b, double d0) {
    auto idx = static_cast<std::uint32_t>(pairs_.size());
    pairs_.push_back({a, b, d0, pair_head_[a], pair_head_[b], false});
    pair_head_[a] = idx;
    pair_head_[b] = idx;
  }
  void check_slack(LoopId id, const Line& l) {
    for (std::uint32_t pi = pair_head_[id]; pi != kNone;) {
      SlackPair& sp = pairs_[pi];
      std::uint32_t next = sp.a == id ? sp.next_a : sp.next_b;
      if (!sp.reported && live_[sp.a] && live_[sp.b]) {
        double d = distance(sp.a, sp.b);
        if (d > slack_factor_ * sp.d0 + 1e-9) {
          sp.reported = true;
          report(DiagKind::SlackExceeded, l,
                 "yarn between loops made at lines " + std::to_string(sim_.loops[sp.a].line) + " and " +
                     std::to_string(sim_.loops[sp.b].line) + " is stretched to " + fmt_num(d) +
                     " needle spacings (made " + fmt_num(sp.d0) + " apart; slack factor " +
                     fmt_num(slack_factor_) + ")");
        }
      }
      pi = next;
    }
  }
  void check_slack_on(Needle n, const Line& l) {
    if (!slack_) return;
    for (LoopId id : slot(n).loops) check_slack(id, l);
  }

  // ---------------------------------------------------------------- passes
  void end_pass() {
    if (pass_ == PassKind::None) return;
    double span = pass_max_ - pass_min_ + 1;
    const TimingModel& t = prof_.timing;
    sim_.stats.machine_seconds += (pass_ == PassKind::Knit ? t.knit_pass_seconds : t.transfer_pass_seconds) +
                                  span * t.needle_seconds;
    pass_ = PassKind::None;
  }
  void start_pass(PassKind k) {
    end_pass();
    pass_ = k;
    ++pass_stamp_;
    pass_min_ = std::numeric_limits<double>::infinity();
    pass_max_ = -pass_min_;
    ++sim_.stats.passes;
    if (k == PassKind::Knit) ++sim_.stats.knit_passes;
    else if (k == PassKind::Transfer) ++sim_.stats.transfer_passes;
    else ++sim_.stats.drop_passes;
  }
  void touch_pass(Needle n) {
    Slot& s = slot(n);
    s.pass_stamp = pass_stamp_;
    double p = position(n);
    pass_min_ = std::min(pass_min_, p);
    pass_max_ = std::max(pass_max_, p);
  }
  void knit_pass(const Line& l, std::span<const CarrierId> cs) {
    double p = position(l.needle);
    bool same = pass_ == PassKind::Knit && pass_dir_ == l.dir && slot(l.needle).pass_stamp != pass_stamp_ &&
                std::equal(cs.begin(), cs.end(), pass_carriers_.begin(), pass_carriers_.end()) &&
                (l.dir == Direction::Plus ? p >= pass_last_ : p <= pass_last_);
    if (!same) {
      start_pass(PassKind::Knit);
      pass_dir_ = l.dir;
      pass_carriers_.assign(cs.begin(), cs.end());
    }
    pass_last_ = p;
    touch_pass(l.needle);
  }
  void transfer_pass(Needle from) {
    bool front = is_front_side(from.bed);
    if (!(pass_ == PassKind::Transfer && pass_from_front_ == front && slot(from).pass_stamp != pass_stamp_)) {
      start_pass(PassKind::Transfer);
      pass_from_front_ = front;
    }
    touch_pass(from);
  }
  void drop_pass(Needle n) {
    if (!(pass_ == PassKind::Drop && slot(n).pass_stamp != pass_stamp_)) start_pass(PassKind::Drop);
    touch_pass(n);
  }

  // ---------------------------------------------------------------- operations
  void step(const Line& l) {
    ++sim_.stats.lines;
    ++sim_.stats.op_counts[static_cast<int>(l.op)];
    if (l.op == OpCode::None) return;
    ++sim_.stats.operations;
    switch (l.op) {
      case OpCode::Knit:
      case OpCode::Tuck:
      case OpCode::Miss:
      case OpCode::Split: stitch_op(l); break;
      case OpCode::Drop: drop_op(l, l.needle); break;
      case OpCode::Amiss: amiss_op(l, l.needle); break;
      case OpCode::Xfer: xfer_op(l, l.needle, l.needle2); break;
      case OpCode::Rack: rack_op(l); break;
      case OpCode::In:
      case OpCode::Inhook:
      case OpCode::Releasehook:
      case OpCode::Out:
      case OpCode::Outhook:
        end_pass();
        sim_.stats.machine_seconds += prof_.timing.carrier_seconds;
        carrier_op(l);
        break;
      case OpCode::Pause:
        end_pass();
        sim_.stats.machine_seconds += prof_.timing.pause_seconds;
        break;
      case OpCode::Stitch:
      case OpCode::XStitchNumber:
      case OpCode::XSpeedNumber:
      case OpCode::XPresserMode:
      case OpCode::XSubRollerNumber:
      case OpCode::XOther: end_pass(); break;
      case OpCode::None: break;
    }
  }

  // A rack only takes effect on the machine when an operation runs at it
  // (backends set the racking per pass), so its checks wait until then.
  void rack_op(const Line& l) {
    end_pass();
    racking_ = l.value;
    rack_line_ = &l;
  }

  void settle_rack() {
    if (!rack_line_) return;
    const Line& l = *rack_line_;
    rack_line_ = nullptr;
    const double r = racking_;
    if (std::fabs(r) > prof_.max_racking + 1e-9) {
      report(DiagKind::RackingTooFar, l,
             "racking " + fmt_num(r) + " is beyond the limit of machine '" + prof_.name + "' (" +
                 fmt_num(prof_.max_racking) + ")");
    } else if (!prof_.racking_allowed(r)) {
      std::string fr;
      for (double f : prof_.racking_fractions) fr += (fr.empty() ? "" : ", ") + fmt_num(f);
      report(DiagKind::RackingFraction, l,
             "racking " + fmt_num(r) + ": machine '" + prof_.name + "' " +
                 (fr.empty() ? std::string("racks by whole needles only")
                             : "allows only whole racks plus " + fr));
    }
    if (r == used_racking_) return;
    used_racking_ = r;
    ++sim_.stats.racks;
    sim_.stats.machine_seconds += prof_.timing.rack_seconds;
    sim_.stats.max_racking = std::max(sim_.stats.max_racking, std::fabs(r));
    if (slack_) {
      // Racking moves every back-side loop against every front-side one.
      for (int b : {bed_index(Bed::Back), bed_index(Bed::BackSlider)})
        for (Slot& sl : beds_[b].slots)
          for (LoopId id : sl.loops) check_slack(id, l);
    }
  }

  void stitch_op(const Line& l) {
    auto cs = prog_.carriers(l);
    const Needle n = l.needle;
    // Without carriers, knit is a drop, tuck an amiss and split a transfer;
    // those do their own checks.
    if (cs.empty()) switch (l.op) {
        case OpCode::Knit: return drop_op(l, n);
        case OpCode::Tuck: return amiss_op(l, n);
        case OpCode::Split: return xfer_op(l, n, l.needle2);
        default: break;
      }
    settle_rack();
    if (!usable(n, l)) return;
    if (l.op == OpCode::Split && !usable(l.needle2, l)) return;
    if (cs.empty()) {
      report(DiagKind::MissWithoutCarriers, l, "miss needs at least one carrier");
      return;
    }
    // Sliders hold transferred loops; they cannot form one. A miss only moves carriers.
    if (is_slider(n.bed) && l.op != OpCode::Miss) {
      report(DiagKind::KnitOnSlider, l,
             std::string(opcode_name(l.op)) + " on slider needle " + to_string(n) + ": sliders only hold transferred loops");
      return;
    }
    if (l.op == OpCode::Split && !transfer_ok(l, n, l.needle2)) return;
    knit_pass(l, cs);
    check_hook(n, l);
    const bool forms = l.op != OpCode::Miss;
    use_carriers(cs, l, forms, n);
    if (!forms) return;

    Slot& s = slot(n);
    if (l.op == OpCode::Knit && s.loops.empty())
      report(DiagKind::KnitEmptyNeedle, l, "knit on empty needle " + to_string(n) + " (no loop to knit through)");
    LoopId id = new_loop(l, n, cs);
    live_.push_back(true);
    if (l.op == OpCode::Tuck) {
      s.loops.push_back(id);
      check_stack(n, l);
    } else {
      parents_tmp_.assign(s.loops.begin(), s.loops.end());
      const bool split = l.op == OpCode::Split;
      set_parents(id, parents_tmp_, l, !split);
      s.loops.clear();
      s.loops.push_back(id);
      if (split) {
        Slot& t = slot(l.needle2);
        for (LoopId p : parents_tmp_) {
          t.loops.push_back(p);
          visit(p, l.needle2, l.line_number);
        }
        move_parked(n, l.needle2, cs);
        check_stack(l.needle2, l);
      }
    }
    for (CarrierId c : cs) lay_yarn(c, id, n, l, l.op == OpCode::Tuck);
    if (slack_ && l.op == OpCode::Split) check_slack_on(l.needle2, l);
  }

  void drop_op(const Line& l, Needle n) {
    settle_rack();
    if (!usable(n, l)) return;
    if (is_slider(n.bed)) {
      report(DiagKind::KnitOnSlider, l, "drop on slider needle " + to_string(n));
      return;
    }
    drop_pass(n);
    Slot& s = slot(n);
    for (LoopId id : s.loops) {
      Loop& lp = sim_.loops[id];
      lp.fate = LoopFate::Dropped;
      lp.end_line = l.line_number;
      live_[id] = false;
      ++sim_.stats.loops_dropped;
    }
    s.loops.clear();
  }

  void amiss_op(const Line& l, Needle n) {
    settle_rack();
    if (!usable(n, l)) return;
    if (is_slider(n.bed)) {
      report(DiagKind::KnitOnSlider, l, "amiss on slider needle " + to_string(n));
      return;
    }
    drop_pass(n);
  }

  bool transfer_ok(const Line& l, Needle a, Needle b) {
    const char* what = l.op == OpCode::Xfer ? "xfer" : "split";
    if (is_front_side(a.bed) == is_front_side(b.bed)) {
      report(DiagKind::XferSameBed, l,
             std::string(what) + " " + to_string(a) + " " + to_string(b) +
                 ": both needles are on the same side; transfers go between front and back");
      return false;
    }
    if (is_slider(a.bed) && is_slider(b.bed)) {
      report(DiagKind::SliderToSlider, l,
             std::string(what) + " " + to_string(a) + " " + to_string(b) + ": cannot transfer between two sliders");
      return false;
    }
    if (racking_ != std::floor(racking_)) {
      report(DiagKind::XferFractionalRacking, l,
             std::string(what) + " " + to_string(a) + " " + to_string(b) + " at fractional racking " +
                 fmt_num(racking_) + ": needles only align at whole rackings");
      return false;
    }
    Needle f = is_front_side(a.bed) ? a : b;
    Needle bk = is_front_side(a.bed) ? b : a;
    if (static_cast<double>(f.index) != bk.index + racking_) {
      double need = f.index - bk.index;
      report(DiagKind::XferNotAligned, l,
             std::string(what) + " " + to_string(a) + " " + to_string(b) + ": not aligned at racking " +
                 fmt_num(racking_) + " (they align at racking " + fmt_num(need) + ")");
      return false;
    }
    return true;
  }

  void xfer_op(const Line& l, Needle a, Needle b) {
    settle_rack();
    if (!usable(a, l) || !usable(b, l)) return;
    if (!transfer_ok(l, a, b)) return;
    transfer_pass(a);
    ++sim_.stats.transfers;
    Slot& s = slot(a);
    if (!s.loops.empty()) {
      Slot& t = slot(b);
      for (LoopId id : s.loops) {
        t.loops.push_back(id);
        visit(id, b, l.line_number);
      }
      sim_.stats.loops_transferred += s.loops.size();
      s.loops.clear();
      check_stack(b, l);
      check_slack_on(b, l);
    }
    move_parked(a, b, {});
  }

  // The specification's motion rule: carriers parked at `from` (not in `cs`) follow to `to`.
  void move_parked(Needle from, Needle to, std::span<const CarrierId> cs) {
    for (std::size_t c = 0; c < carriers_.size(); ++c) {
      CarrierInfo& ci = carriers_[c];
      if (ci.parked && ci.park_needle == from &&
          std::find(cs.begin(), cs.end(), static_cast<CarrierId>(c)) == cs.end())
        ci.park_needle = to;
    }
  }

  // ---------------------------------------------------------------- end of program
  void finish() {
    std::uint32_t last_line = prog_.lines.empty() ? 1 : prog_.lines.back().line_number;
    for (std::size_t c = 0; c < carriers_.size(); ++c) {
      const CarrierInfo& ci = carriers_[c];
      if ((ci.state == CarrierState::PendingIn || ci.state == CarrierState::PendingHook) && !ci.used)
        report_at(DiagKind::CarrierInNotUsed, ci.in_line,
                  cname(static_cast<CarrierId>(c)) + " is brought in here but never used");
      if (ci.state != CarrierState::Out)
        report_at(DiagKind::CarrierLeftIn, last_line,
                  cname(static_cast<CarrierId>(c)) + " is still in at the end of the program (brought in at line " +
                      std::to_string(ci.in_line) + "); take it out with 'out' or 'outhook'");
      if (ci.ever_used || ci.stats_slot >= 0) ++sim_.stats.carriers_used;
      if (ci.stats_slot >= 0) {
        sim_.stats.yarn_mm_per_carrier[ci.stats_slot].second = ci.yarn_mm;
        sim_.stats.yarn_mm += ci.yarn_mm;
      }
    }
    std::uint64_t left = 0;
    std::uint32_t needles = 0;
    for (int b = 0; b < 4; ++b) {
      const BedLine& bl = beds_[b];
      for (std::size_t i = 0; i < bl.slots.size(); ++i) {
        const Slot& s = bl.slots[i];
        if (s.loops.empty()) continue;
        left += s.loops.size();
        ++needles;
        sim_.final_needles.push_back(
            {Needle{static_cast<Bed>(b), static_cast<std::int32_t>(bl.offset + static_cast<std::int64_t>(i))},
             s.loops});
      }
    }
    sim_.stats.loops_left = left;
    sim_.stats.any_needle = stats_any_needle_;
    if (left > 0)
      report_at(DiagKind::LoopsLeftOnNeedles, last_line,
                std::to_string(left) + " loops are still on " + std::to_string(needles) +
                    " needles at the end of the program (drop or bind off)");
    sim_.final_racking = racking_;
  }

  const Program& prog_;
  const MachineProfile& prof_;
  const SimulationOptions& opt_;
  Simulation sim_;
  const double slack_factor_ = opt_.slack_factor >= 0 ? opt_.slack_factor : prof_.slack_factor;
  const bool slack_ = slack_factor_ > 0;

  std::array<BedLine, 4> beds_;
  std::vector<CarrierInfo> carriers_;
  BigVector<Needle> loop_at_;          // current (or last) needle of each loop
  std::vector<bool> live_;             // loop is on a needle
  BigVector<std::uint32_t> pair_head_;
  BigVector<SlackPair> pairs_;
  std::vector<LoopId> parents_tmp_;
  double racking_ = 0;
  double used_racking_ = 0;            // the racking the last needle operation ran at
  const Line* rack_line_ = nullptr;    // a rack not yet used by an operation
  bool stats_any_needle_ = false;
  const bool keep_position_ = prog_.header("Position") == std::optional<std::string_view>("Keep");
  std::int64_t slot_min_ = 0, slot_max_ = 0;
  bool any_slot_ = false;

  std::vector<CarrierId> hook_set_;    // carriers inhooked and not yet released
  std::uint32_t hook_set_line_ = 0;
  bool hook_stitched_ = false;         // a stitch was made with them since inhook
  bool hook_holding_ = false;          // the hook holds their yarn end
  double hook_pos_ = 0;
  Direction hook_dir_ = Direction::None;
  std::uint32_t hook_line_ = 0;

  PassKind pass_ = PassKind::None;
  std::uint32_t pass_stamp_ = 0;
  Direction pass_dir_ = Direction::None;
  std::vector<CarrierId> pass_carriers_;
  double pass_last_ = 0, pass_min_ = 0, pass_max_ = 0;
  bool pass_from_front_ = true;
};

}  // namespace

Simulation simulate(const Program& program, const MachineProfile& profile, const SimulationOptions& options) {
  return Machine(program, profile, options).run();
}

}  // namespace knitd::knitout
