#include "core/schedule/compile.hpp"

#include <algorithm>
#include <charconv>
#include <climits>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <optional>
#include <numeric>
#include <set>

#include "core/asm/face_program.hpp"
#include "core/knitout/parser.hpp"
#include "core/schedule/bind_off.hpp"
#include "core/schedule/layout_change.hpp"
#include "core/schedule/transfer_plan.hpp"

namespace knitd::schedule {

namespace {

using knitout::Bed;
using knitout::Needle;
using stitchmesh::CodeFace;
using stitchmesh::EdgeDir;
using stitchmesh::EdgeType;
using stitchmesh::FaceId;
using stitchmesh::YarnDir;

using Layout = TubeLayout;

Error face_error(ErrorCode code, FaceId f, const std::string& msg) {
  Where w;
  w.face = static_cast<std::int64_t>(f);
  return make_error(code, msg, w);
}

// A loop resource: out slot `slot` of face `face`.
struct LoopRef {
  FaceId face = 0;
  int slot = 0;
  bool operator<(const LoopRef& o) const { return face != o.face ? face < o.face : slot < o.slot; }
  bool operator==(const LoopRef& o) const { return face == o.face && slot == o.slot; }
};

struct FaceInfo {
  const CodeFace* code = nullptr;
  std::vector<LoopRef> ins;  // producers of the loop-in edges, in slot order
  int outs = 0;              // loop-out edges
  // Slots before the face's own needle (loc 0): an increase whose new loop
  // lies behind the yarn (left of a rightwards face) takes that slot first.
  int anchor = 0;
  // A yarnless face that only moves loops (a cable): out slot s carries the
  // loop of in slot through[s]. Its transfers run just before the course
  // that takes its loops; that course takes them straight from below.
  bool cable = false;
  std::vector<int> through;
  int yarn_next = -1;        // the face its yarn goes to
  bool yarn_start = false;   // has a yarn-out edge and no yarn-in edge
};

// Knitout text with the line number of everything written.
//
// On a machine whose carriers come in from the left of the bed (Kniterate), a
// carrier's first pass must move rightward. Where the schedule starts a yarn
// leftward, the emitter first takes the carrier rightward to that needle with
// a miss: the yarn runs from the left there anyway.
struct Emitter {
  std::string text;
  std::uint32_t line = 0;  // number of the last line written
  bool carriers_enter_left = false;
  std::set<std::string> entering;  // carriers brought in that have not moved yet

  std::uint32_t put(const std::string& s) {
    if (carriers_enter_left) enter_rightward(s);
    text += s;
    text += '\n';
    return ++line;
  }

 private:
  void enter_rightward(const std::string& s) {
    std::vector<std::string> w;
    for (std::size_t i = 0; i < s.size();) {
      const std::size_t e = std::min(s.find(' ', i), s.size());
      if (e > i) w.push_back(s.substr(i, e - i));
      i = e + 1;
    }
    if (w.empty()) return;
    if (w[0] == "in") {
      entering.insert(w.begin() + 1, w.end());
      return;
    }
    const std::size_t first_carrier = w[0] == "split" ? 4 : (w[0] == "knit" || w[0] == "tuck" || w[0] == "miss") ? 3 : 0;
    if (first_carrier == 0 || w.size() <= first_carrier) return;
    bool enters = false;
    for (std::size_t i = first_carrier; i < w.size(); ++i) enters = entering.erase(w[i]) > 0 || enters;
    if (!enters || w[1] != "-") return;
    std::string miss = "miss + " + w[2];
    for (std::size_t i = first_carrier; i < w.size(); ++i) miss += " " + w[i];
    text += miss;
    text += '\n';
    ++line;
  }
};

bool forms_loop(const std::string& op) { return op == "knit" || op == "tuck" || op == "split"; }

std::string fmt_needle(Needle n) { return (n.bed == Bed::Front ? "f" : "b") + std::to_string(n.index); }

// The needle of a stitch line the scheduler wrote ("knit + f12 3").
std::optional<Needle> needle_of_line(const std::string& l) {
  const auto a = l.find(' ');
  const auto b = a == std::string::npos ? a : l.find(' ', a + 1);
  if (b == std::string::npos || b + 2 > l.size() || (l[b + 1] != 'f' && l[b + 1] != 'b')) return std::nullopt;
  const auto e = l.find(' ', b + 1);
  const std::string num = l.substr(b + 2, e == std::string::npos ? std::string::npos : e - b - 2);
  int index = 0;
  const auto [end, ec] = std::from_chars(num.data(), num.data() + num.size(), index);
  if (num.empty() || ec != std::errc{} || end != num.data() + num.size()) return std::nullopt;
  return Needle{l[b + 1] == 'f' ? Bed::Front : Bed::Back, index};
}



// The machine's slack rule (the simulator's, Property 4.1 with the profile's
// k): loops one yarn made one after the other stay within k * max(1, the
// distance they were made at), counting one more across the beds. The
// planner keeps slack round the cycle; this checks every such pair, also
// those the cycle does not hold next to each other (at splits).
bool back_of(Bed b) { return b == Bed::Back || b == Bed::BackSlider; }

// How far apart two loops on needles are as the slack rule measures it
// (and the proof's simulator): needles apart, +1 across the beds.
double spacing(Needle a, Needle b) { return std::abs(a.index - b.index) + (a.bed != b.bed ? 1.0 : 0.0); }

// The largest spacing yarn made `made` apart may reach on a machine of
// slack factor `factor` (k of Property 4.1).
double slack_reach(double factor, double made) { return factor * std::max(1.0, made) + 1e-9; }

// The widest the yarn from a loop that stays on `still` gets while a chain
// bind-off moves the loop on `first` onto `next` or the needle across from it.
double widest_chain_step(Needle still, Needle first, Needle next) {
  return std::max(widest_spacing_while_moving(still, first, next), widest_spacing_while_moving(still, first, across(next)));
}

struct YarnPair {
  LoopRef a, b;
  double made = 1;
};

bool keeps_machine_slack(const TransferPlan& plan, const std::vector<LoopRef>& loops, const std::vector<Needle>& from,
                         const std::vector<YarnPair>& pairs, double factor) {
  if (factor <= 0 || plan.steps.empty()) return true;
  std::map<LoopRef, std::size_t> index;
  for (std::size_t i = 0; i < loops.size(); ++i) index[loops[i]] = i;
  std::vector<std::pair<std::size_t, std::size_t>> watch;
  std::vector<double> made;
  std::vector<std::vector<std::size_t>> pairs_of(loops.size());
  for (const auto& p : pairs) {
    auto ia = index.find(p.a), ib = index.find(p.b);
    if (ia == index.end() || ib == index.end()) continue;
    pairs_of[ia->second].push_back(watch.size());
    pairs_of[ib->second].push_back(watch.size());
    watch.push_back({ia->second, ib->second});
    made.push_back(p.made);
  }
  if (watch.empty()) return true;
  std::vector<Needle> at = from;
  std::map<std::pair<int, int>, std::vector<std::size_t>> held;
  for (std::size_t i = 0; i < at.size(); ++i) held[{static_cast<int>(at[i].bed), at[i].index}].push_back(i);
  int racking = 0;
  auto position = [&](Needle n) { return n.index + (back_of(n.bed) ? racking : 0); };
  auto ok_pair = [&](std::size_t w) {
    const Needle na = at[watch[w].first], nb = at[watch[w].second];
    const double d = std::abs(position(na) - position(nb)) + (back_of(na.bed) != back_of(nb.bed) ? 1.0 : 0.0);
    return d <= slack_reach(factor, made[w]);
  };
  auto all_ok = [&]() {
    for (std::size_t w = 0; w < watch.size(); ++w)
      if (!ok_pair(w)) return false;
    return true;
  };
  for (const auto& st : plan.steps) {
    // A rack moves every back-side loop against every front-side one.
    if (st.racking != racking) {
      racking = st.racking;
      if (!all_ok()) return false;
    }
    auto& src = held[{static_cast<int>(st.from.bed), st.from.index}];
    std::vector<std::size_t> moving;
    moving.swap(src);
    auto& dst = held[{static_cast<int>(st.to.bed), st.to.index}];
    for (std::size_t i : moving) {
      at[i] = st.to;
      dst.push_back(i);
    }
    for (std::size_t i : moving)
      for (std::size_t w : pairs_of[i])
        if (!ok_pair(w)) return false;
  }
  racking = 0;  // and the plan ends at racking 0
  return all_ok();
}

// What the scheduler wrote, as the proof needs it.
struct ChainLoop {
  std::uint32_t line = 0;
  std::vector<std::uint32_t> parents;  // lines of the loops it is pulled through
};
struct ScheduleRecord {
  std::vector<std::vector<std::vector<std::uint32_t>>> made;  // per face and out slot: the lines that made its loops
  std::vector<std::uint32_t> face_line;                        // per face: its first loop-making line, for errors and order
  std::vector<std::string> face_carrier;                       // per face: its yarn's carrier
  std::map<std::uint32_t, FaceId> line_face;                   // any emitted line -> the face it belongs to
  std::vector<ChainLoop> chain_loops;                          // bind-off chains
  std::map<FaceId, std::vector<std::uint32_t>> chain_held_by;  // a face's stitch also pulls through these chain loops
};

// The proof, on every compile before a program is returned: `text` is
// simulated on `profile` and must give zero errors, and its loop graph must
// match the stitch mesh: every loop-making face makes exactly its loops, in
// yarn order, in its yarn's carrier, each pulled through exactly the loops of
// the faces that feed its loop-in edges (and any bind-off chain it holds);
// a leaning face's named loop lies on top; every bind-off loop is pulled
// through its ended loop and the chain before it; nothing is left on the
// needles. Returns the simulation's statistics, or the first failure, naming
// the face.
Expected<knitout::Statistics> prove(const std::string& text, const knitout::MachineProfile& profile, const std::vector<FaceInfo>& info,
                                    const std::vector<std::vector<FaceId>>& yarns, const ScheduleRecord& rec) {
  const auto& made = rec.made;
  const auto& face_line = rec.face_line;
  const auto& face_carrier = rec.face_carrier;
  const auto& chain_loops = rec.chain_loops;
  const auto& chain_held_by = rec.chain_held_by;
  auto face_of_line = [&](std::uint32_t ln) {
    auto it = rec.line_face.find(ln);
    return it == rec.line_face.end() ? FaceId{0} : it->second;
  };
  auto parsed = knitout::parse(text);
  if (!parsed.ok())
    return make_error(ErrorCode::Internal, "the scheduler wrote a line the parser refuses: " + knitout::format(parsed.diagnostics.front()));
  knitout::SimulationOptions sopt;
  // The profile's own checks, slack included: the proof is what the machine would accept.
  auto sim = knitout::simulate(parsed.program, profile, sopt);
  if (!sim.ok()) {
    for (const auto& d : sim.diagnostics) {
      if (d.severity != knitout::Severity::Error) continue;
      auto it = rec.line_face.upper_bound(d.line);
      FaceId f = 0;
      if (it != rec.line_face.begin()) f = std::prev(it)->second;
      const auto lf = rec.line_face.find(d.line);
      if (lf != rec.line_face.end()) f = lf->second;
      return face_error(ErrorCode::Internal, f, "the scheduled program fails on machine '" + profile.name + "': " + knitout::format(d));
    }
  }
  std::map<std::uint32_t, knitout::LoopId> loop_at;
  for (const auto& l : sim.loops) loop_at[l.line] = l.id;
  auto loops_of = [&](const std::vector<std::uint32_t>& lines, std::vector<knitout::LoopId>& outv) {
    for (auto ln : lines) {
      auto it = loop_at.find(ln);
      if (it == loop_at.end()) return false;
      outv.push_back(it->second);
    }
    return true;
  };
  for (const auto& walk : yarns) {
    std::uint32_t last = 0;
    for (FaceId f : walk) {
      if (made[f].empty()) continue;
      if (face_line[f] && face_line[f] <= last)
        return face_error(ErrorCode::Internal, f, "the program knits this face out of yarn order");
      if (face_line[f]) last = face_line[f];
      // The loops this face pulls its own loop through (and a bind-off chain it holds).
      std::vector<knitout::LoopId> want;
      for (const auto& r : info[f].ins)
        if (!loops_of(made[r.face][r.slot], want))
          return face_error(ErrorCode::Internal, f, "a loop feeding this face was never made");
      if (auto h = chain_held_by.find(f); h != chain_held_by.end() && !loops_of(h->second, want))
        return face_error(ErrorCode::Internal, f, "the bind-off chain this face holds made no loop");
      std::sort(want.begin(), want.end());
      for (std::size_t s = 0; s < made[f].size(); ++s) {
        for (auto ln : made[f][s]) {
          if (face_of_line(ln) != f) continue;  // passed on from below
          auto it = loop_at.find(ln);
          if (it == loop_at.end()) return face_error(ErrorCode::Internal, f, "line " + std::to_string(ln) + " made no loop");
          const auto& loop = sim.loops.at(it->second);
          auto ps = sim.parents(loop);
          std::vector<knitout::LoopId> got(ps.begin(), ps.end());
          std::sort(got.begin(), got.end());
          const bool is_knit = loop.made_by != knitout::OpCode::Tuck;
          if (is_knit && got != want) {
            auto lines = [&](const std::vector<knitout::LoopId>& ids) {
              std::string t;
              for (auto id : ids) t += (t.empty() ? "" : ", ") + std::to_string(sim.loops.at(id).line);
              return t.empty() ? std::string("none") : t;
            };
            return face_error(ErrorCode::Internal, f,
                              "line " + std::to_string(ln) + ": the loop is pulled through the loops of lines " + lines(got) +
                                  ", but the stitch mesh says " + lines(want));
          }
          if (!is_knit && !got.empty()) return face_error(ErrorCode::Internal, f, "line " + std::to_string(ln) + ": a tuck loop with parents");
          // A leaning decrease: its top loop's loops lie above the others on the needle it knits.
          if (is_knit && info[f].code->on_top >= 0) {
            const auto in_edges = stitchmesh::loop_edges_in_slot_order(*info[f].code, EdgeDir::In);
            const auto top_at = std::find(in_edges.begin(), in_edges.end(), static_cast<std::uint32_t>(info[f].code->on_top)) - in_edges.begin();
            std::vector<knitout::LoopId> top;
            if (top_at < static_cast<std::ptrdiff_t>(info[f].ins.size())) {
              const LoopRef r = info[f].ins[top_at];
              loops_of(made[r.face][r.slot], top);
            }
            std::size_t lowest_top = ps.size(), highest_other = 0;
            bool any_other = false;
            for (std::size_t q = 0; q < ps.size(); ++q) {
              if (std::find(top.begin(), top.end(), ps[q]) != top.end()) lowest_top = std::min(lowest_top, q);
              else highest_other = q, any_other = true;
            }
            if (top.empty() || lowest_top == ps.size() || (any_other && highest_other > lowest_top))
              return face_error(ErrorCode::Internal, f,
                                "line " + std::to_string(ln) + ": '" + info[f].code->key + "' needs the loop of its edge " +
                                    std::to_string(info[f].code->on_top) + " on top of the stack it knits, and it is not");
          }
          auto ys = sim.yarns(loop);
          if (ys.size() != 1 || sim.carrier_names.at(ys[0]) != face_carrier[f])
            return face_error(ErrorCode::Internal, f, "line " + std::to_string(ln) + ": the loop is not made by carrier " + face_carrier[f]);
        }
      }
    }
  }
  // Every bind-off loop is pulled through its ended loop and the chain's loop before it.
  for (const auto& cl : chain_loops) {
    auto it = loop_at.find(cl.line);
    std::vector<knitout::LoopId> want;
    if (it == loop_at.end() || !loops_of(cl.parents, want))
      return face_error(ErrorCode::Internal, face_of_line(cl.line), "line " + std::to_string(cl.line) + ": a bind-off stitch made no loop");
    const auto ps = sim.parents(sim.loops.at(it->second));
    std::vector<knitout::LoopId> got(ps.begin(), ps.end());
    std::sort(got.begin(), got.end());
    std::sort(want.begin(), want.end());
    if (got != want)
      return face_error(ErrorCode::Internal, face_of_line(cl.line),
                        "line " + std::to_string(cl.line) + ": a bind-off stitch is not pulled through the loops it binds off");
  }
  // Everything the program made was knit through or secured and dropped.
  if (sim.stats.loops_left != 0)
    return make_error(ErrorCode::Internal, std::to_string(sim.stats.loops_left) +
                                               " loops are still on needles at the end: the program does not make the stitch mesh");
  return sim.stats;
}
// A course's loops as the layout choice sees them, in course order: where
// each is now and where it was made, and the slot it must reach.
struct CourseLayoutInput {
  int k = 0;
  bool rightwards = true;
  bool fresh = false;           // nothing on the needles yet (a cast-on)
  std::vector<Needle> now, made;
  std::vector<int> slot;
  std::vector<int> pair_slots;  // increases: first slots of two that must stay on one bed
  struct JumpPair {
    Needle made_a, made_b;
    int slot_a = 0, slot_b = 0;
  };
  std::vector<JumpPair> jumps;                  // yarn-wise neighbours across a jump
  // Loops a yarn made one after the other that are not neighbours in the
  // course: they end within the machine's slack (`slack_factor` times the
  // distance they were made at, +1 across the beds, as the proof measures).
  struct YarnReach {
    int slot_a = 0, slot_b = 0;
    double made = 1;
  };
  std::vector<YarnReach> yarn_reach;
  double slack_factor = 0;
  std::vector<std::pair<int, int>> face_slots;  // per face: its first slot and how many it takes
};

struct LayoutChoice {
  std::vector<TubeLayout> candidates;  // best first
  int refused_slack = 0, refused_bed = 0, refused_pairs = 0;
};

// The tube layouts a course may take, best first: balanced bed splits (a
// little imbalance lets increases sit whole on one bed), every rotation,
// offsets at the median of the loops' moves; those that keep slack (against
// where the loops were made, jump pairs too) and lie in the bed
// (`in_bed`), ordered by how far the loops move plus `branch_cost` (the
// branch layouts after a split). First of all comes the layout that keeps
// every loop on its bed, where `branch_cost` allows it. A fresh course (a
// cast-on) gets one balanced layout centred on `center_x`.
LayoutChoice choose_layouts(const CourseLayoutInput& in, int center_x, const PlanLimits& limits,
                            const std::function<bool(const TubeLayout&)>& in_bed,
                            const std::function<double(const TubeLayout&)>& branch_cost) {
  using Layout = TubeLayout;
  LayoutChoice out;
  const int k = in.k;
  // The bed split and rotation of a layout; false where an increase's two
  // slots would lie across the beds (at a corner).
  auto start_layout = [&](int F, int rot, Layout& L) {
    L = Layout{};
    L.k = k;
    L.front = F;
    L.rotation = rot;
    L.rightwards = in.rightwards;
    for (int s : in.pair_slots) {
      const int q = L.cycle_pos(s);
      if (q == L.front - 1 || q == k - 1) return false;
    }
    return true;
  };
  if (in.fresh) {
    for (int F : {(k + 1) / 2, (k + 1) / 2 + 1, (k + 1) / 2 - 1}) {
      if (F < 1 || F > k || !out.candidates.empty()) continue;
      for (int rot = 0; rot < k && out.candidates.empty(); ++rot) {
        Layout L;
        if (!start_layout(F, rot, L)) continue;
        L.off_front = center_x - L.front / 2;
        L.off_back = L.off_front + (L.front - (k - L.front)) / 2;
        out.candidates.push_back(L);
      }
    }
  } else {
    // Balanced bed splits first; a little imbalance lets increases sit whole on one bed.
    std::vector<int> fronts;
    for (int d : {0, 1, -1, 2, -2})
      if (int F = (k + 1) / 2 + d; F >= 1 && F < k && std::find(fronts.begin(), fronts.end(), F) == fronts.end())
        fronts.push_back(F);
    if (k == 1) fronts = {1};
    std::vector<int> d;  // each loop's move to its slot, for the median
    for (int F : fronts) {
      for (int rot = 0; rot < k; ++rot) {
        Layout L;
        if (!start_layout(F, rot, L)) {
          ++out.refused_pairs;
          continue;
        }
        // The two layers stay centred on each other (so the tube's
        // corners stay one needle apart); the shift is the median of how
        // far the loops are from their slots.
        // Where the shorter layer sits against the longer one decides
        // how far apart the tube's corners are.
        const int extra = F - (k - F);
        std::vector<int> aligns = {extra / 2, (extra + (extra > 0 ? 1 : -1)) / 2, 0, extra};
        std::sort(aligns.begin(), aligns.end());
        aligns.erase(std::unique(aligns.begin(), aligns.end()), aligns.end());
        for (int align : aligns) {
          L.off_front = 0;
          L.off_back = align;
          // Neighbours may end at most slack * max(unit, the distance they were made at) apart.
          // Distances between slots do not change as both layers slide
          // together, so this is judged before the layout is placed.
          bool slack_ok = true;
          auto within = [&](Needle ma, Needle mb, int sa, int sb) {
            const int ref = std::abs(ma.index - mb.index);
            const int then = std::abs(L.needle(sa).index - L.needle(sb).index);
            return then <= limits.slack * std::max(limits.unit, ref);
          };
          for (std::size_t i = 0; i < in.slot.size() && slack_ok; ++i) {
            const std::size_t j = (i + 1) % in.slot.size();
            slack_ok = within(in.made[i], in.made[j], in.slot[i], in.slot[j]);
          }
          // Yarn-wise neighbours across a jump (a branch's two ends, with
          // another branch between them in the cycle) keep slack too.
          for (const auto& jp : in.jumps)
            if (slack_ok) slack_ok = within(jp.made_a, jp.made_b, jp.slot_a, jp.slot_b);
          for (const auto& yr : in.yarn_reach) {
            if (!slack_ok || in.slack_factor <= 0) break;
            slack_ok = spacing(L.needle(yr.slot_a), L.needle(yr.slot_b)) <= slack_reach(in.slack_factor, yr.made);
          }
          if (!slack_ok) {
            ++out.refused_slack;
            continue;
          }
          d.resize(in.slot.size());
          for (std::size_t i = 0; i < in.slot.size(); ++i)
            d[i] = in.now[i].index / kPitch - L.needle(in.slot[i]).index / kPitch;
          std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
          L.off_front = d[d.size() / 2];
          L.off_back = L.off_front + align;
          if (!in_bed(L)) {
            ++out.refused_bed;
            continue;
          }
          double cost = 0;
          for (std::size_t i = 0; i < in.slot.size(); ++i) cost += slot_move_cost(in.now[i], L.needle(in.slot[i]));
          L.cost = cost + 2.0 * std::abs(extra) + branch_cost(L);
          out.candidates.push_back(L);
        }
      }
    }
    std::sort(out.candidates.begin(), out.candidates.end(), [](const Layout& a, const Layout& b) { return a.cost < b.cost; });
    // First choice: every loop stays on its bed (no roll, the planner's
    // hardest move); the front layer is the arc of slots whose loops are
    // on the front now.
    {
      int first = -1, last = -1;
      const std::size_t n = in.slot.size();
      for (std::size_t i = 0; i < n; ++i) {
        const bool f_now = in.now[i].bed == Bed::Front;
        const bool f_prev = in.now[(i + n - 1) % n].bed == Bed::Front;
        if (f_now && !f_prev) first = static_cast<int>(i);
        if (!f_now && f_prev) last = static_cast<int>((i + n - 1) % n);
      }
      if (first >= 0 && last >= 0) {
        // Slot span of the front arc, decreases' two loops sharing one slot.
        const int s0 = in.slot[first];
        int s1 = in.slot[last];
        // The last front loop's face may take two slots (an increase).
        for (const auto& [slot, width] : in.face_slots)
          if (slot == s1) s1 += width - 1;
        const int F = ((s1 - s0 + k) % k) + 1;
        for (const Layout& c : std::vector<Layout>(out.candidates)) {
          if (c.front != F || c.cycle_pos(s0) != 0 || branch_cost(c) >= 1e5) continue;
          Layout keep = c;
          keep.cost = -1;  // before everything else
          out.candidates.insert(out.candidates.begin(), keep);
          break;
        }
      }
    }
  }
  return out;
}

Expected<CompileResult> compile_once(const stitchmesh::StitchMesh& mesh, const stitchmesh::FaceLibrary& lib,
                                     const knitout::MachineProfile& profile, const CompileOptions& options,
                                     const Progress& progress, double branch_balance) {
  const std::size_t nf = mesh.faces.size();
  if (nf == 0) return make_error(ErrorCode::InvalidArgument, "the stitch mesh has no faces");

  // --- index the mesh -------------------------------------------------------
  std::vector<FaceInfo> info(nf);
  std::vector<std::vector<int>> conn_into(nf), conn_from(nf);
  for (std::size_t f = 0; f < nf; ++f) {
    info[f].code = lib.find_code(mesh.faces[f].code);
    if (!info[f].code) return face_error(ErrorCode::InvalidArgument, f, "unknown code face '" + mesh.faces[f].code + "'");
    conn_into[f].assign(info[f].code->edges.size(), -1);
    conn_from[f].assign(info[f].code->edges.size(), -1);
  }
  for (std::size_t c = 0; c < mesh.connections.size(); ++c) {
    const auto& k = mesh.connections[c];
    if (k.from >= nf || k.to >= nf || k.from_edge >= conn_from[k.from].size() || k.to_edge >= conn_into[k.to].size())
      return make_error(ErrorCode::InvalidArgument, "connection " + std::to_string(c) + " names a face or edge that does not exist");
    conn_from[k.from][k.from_edge] = static_cast<int>(c);
    conn_into[k.to][k.to_edge] = static_cast<int>(c);
  }
  std::vector<std::vector<std::uint32_t>> out_slots(nf);
  for (std::size_t f = 0; f < nf; ++f) out_slots[f] = stitchmesh::loop_edges_in_slot_order(*info[f].code, EdgeDir::Out);
  for (std::size_t f = 0; f < nf; ++f) {
    const CodeFace& c = *info[f].code;
    const auto counts = stitchmesh::count_edges(c);
    if (counts.yarn_in + counts.yarn_out == 0) {
      // Where each loop ends, by following the face's transfers.
      std::map<std::pair<bool, int>, std::vector<int>> holds;
      const auto ins = stitchmesh::loop_edges_in_slot_order(c, EdgeDir::In);
      for (std::size_t i = 0; i < ins.size(); ++i) holds[{false, c.edges[ins[i]].loc}].push_back(static_cast<int>(i));
      for (const auto* part : {&c.pre, &c.main, &c.post})
        for (const auto& line : *part) {
          auto op = stitchmesh::parse_fragment_line(line);
          if (!op || op->op != "xfer" || op->needles.size() != 2)
            return face_error(ErrorCode::Unsupported, f, "'" + c.key + "' has no yarn and does more than move loops ('" + line +
                                                             "'); such faces are not scheduled");
          auto& src = holds[{op->needles[0].opposite, op->needles[0].offset}];
          auto& dst = holds[{op->needles[1].opposite, op->needles[1].offset}];
          dst.insert(dst.end(), src.begin(), src.end());
          src.clear();
        }
      info[f].cable = true;
      for (std::uint32_t e : out_slots[f]) {
        const auto& h = holds[{false, c.edges[e].loc}];
        if (h.size() != 1)
          return face_error(ErrorCode::Unsupported, f, "'" + c.key + "' leaves " + std::to_string(h.size()) + " loops on its out edge " +
                                                           std::to_string(e) + "; a cable passes one loop to each");
        info[f].through.push_back(h[0]);
      }
    }
    info[f].yarn_start = counts.yarn_in == 0 && counts.yarn_out == 1;
    info[f].outs = counts.loop_out;
    for (const auto& e : c.edges)
      if (e.type == EdgeType::Loop && e.dir == EdgeDir::Out)
        info[f].anchor = std::max(info[f].anchor, c.yarn == YarnDir::Left ? e.loc : -e.loc);
    for (std::uint32_t e : stitchmesh::loop_edges_in_slot_order(c, EdgeDir::In)) {
      const int ci = conn_into[f][e];
      if (ci < 0) return face_error(ErrorCode::InvalidArgument, f, "loop-in edge " + std::to_string(e) + " of '" + c.key + "' has no loop feeding it");
      const auto& k = mesh.connections[ci];
      const auto& slots = out_slots[k.from];
      const auto it = std::find(slots.begin(), slots.end(), k.from_edge);
      if (it == slots.end()) return face_error(ErrorCode::InvalidArgument, f, "is fed by an edge of face " + std::to_string(k.from) + " that is no loop-out edge");
      info[f].ins.push_back({k.from, static_cast<int>(it - slots.begin())});
    }
    for (std::size_t e = 0; e < c.edges.size(); ++e)
      if (c.edges[e].type == EdgeType::Yarn && c.edges[e].dir == EdgeDir::Out && conn_from[f][e] >= 0)
        info[f].yarn_next = static_cast<int>(mesh.connections[conn_from[f][e]].to);
  }

  // Cables: a face above one takes its loops straight from below, crossed;
  // cables_under[f] lists the cables its loops pass through, lowest first.
  std::vector<std::vector<FaceId>> cables_under(nf);
  for (std::size_t f = 0; f < nf; ++f) {
    for (auto& r : info[f].ins) {
      std::vector<FaceId> chain;
      while (info[r.face].cable) {
        if (chain.size() > nf) return face_error(ErrorCode::InvalidArgument, f, "its loop comes through a cycle of cables");
        chain.push_back(r.face);
        r = info[r.face].ins[info[r.face].through[r.slot]];
      }
      for (auto it = chain.rbegin(); it != chain.rend(); ++it)
        if (std::find(cables_under[f].begin(), cables_under[f].end(), *it) == cables_under[f].end()) cables_under[f].push_back(*it);
    }
  }

  // --- yarns: walks from each yarn start ------------------------------------
  std::vector<std::vector<FaceId>> yarns;
  std::vector<int> yarn_of(nf, -1);
  for (std::size_t f = 0; f < nf; ++f) {
    if (!info[f].yarn_start) continue;
    std::vector<FaceId> walk;
    for (int g = static_cast<int>(f); g >= 0; g = info[g].yarn_next) {
      if (yarn_of[g] >= 0) return face_error(ErrorCode::InvalidArgument, g, "two yarns run through this face");
      yarn_of[g] = static_cast<int>(yarns.size());
      walk.push_back(static_cast<FaceId>(g));
    }
    yarns.push_back(std::move(walk));
  }
  for (std::size_t f = 0; f < nf; ++f)
    if (yarn_of[f] < 0 && !info[f].cable) return face_error(ErrorCode::InvalidArgument, f, "no yarn reaches this face from a yarn-in face");
  // Yarns in the order they must be knit: a yarn after every yarn whose loops it uses.
  std::sort(yarns.begin(), yarns.end(), [&](const auto& a, const auto& b) { return mesh.faces[a.front()].yarn < mesh.faces[b.front()].yarn; });

  // --- carriers -----------------------------------------------------------------
  std::vector<std::string> carriers = options.yarn_carriers;
  std::string waste = options.waste_carrier;
  if (waste.empty() && !profile.carriers.empty()) waste = profile.carriers.back();
  if (waste.empty()) waste = "10";
  if (carriers.empty()) {
    for (const auto& c : profile.carriers)
      if (c != waste) carriers.push_back(c);
    if (profile.any_carriers && carriers.empty())
      for (int i = 1; i <= 9; ++i) carriers.push_back(std::to_string(i));
  }
  if (carriers.empty()) return make_error(ErrorCode::InvalidArgument, "machine '" + profile.name + "' has no carrier for the yarn besides the waste carrier");
  for (const auto& c : carriers)
    if (c == waste) return make_error(ErrorCode::InvalidArgument, "carrier " + c + " is both a yarn carrier and the waste carrier");
  for (const auto& c : carriers)
    if (!profile.any_carriers && !profile.has_carrier(c))
      return make_error(ErrorCode::InvalidArgument, "machine '" + profile.name + "' has no carrier '" + c + "'");
  if (options.secure_end == SecureEnd::Waste && !profile.any_carriers && !profile.has_carrier(waste))
    return make_error(ErrorCode::InvalidArgument, "machine '" + profile.name + "' has no waste carrier '" + waste + "'");

  // --- the bed ------------------------------------------------------------------
  const int bed_min = profile.min_needle ? *profile.min_needle : 0;
  const int bed_max = profile.max_needle ? *profile.max_needle : 2000;
  const int center_x = (bed_min + bed_max) / (2 * kPitch);
  const int max_rack = std::isfinite(profile.max_racking) ? static_cast<int>(std::floor(profile.max_racking)) : 16;
  auto in_bed = [&](const Layout& L) {
    const int lo = kPitch * std::min(L.off_front, L.off_back);
    const int hi = kPitch * std::max(L.off_front + L.front, L.off_back + (L.k - L.front)) + 1;
    return lo >= bed_min && hi <= bed_max;
  };

  Emitter out;
  out.carriers_enter_left = profile.carriers_enter_left;
  out.put(";!knitout-2");
  out.put(";;Machine: " + profile.machine);
  {
    char g[32];
    std::snprintf(g, sizeof g, "%g", profile.gauge);
    out.put(std::string(";;Gauge: ") + g);
  }
  std::string carrier_header;
  if (!profile.any_carriers) {
    for (const auto& c : profile.carriers) carrier_header += (carrier_header.empty() ? "" : " ") + c;
  } else {
    std::set<std::string> used(carriers.begin(), carriers.end());
    used.insert(waste);
    for (const auto& c : used) carrier_header += (carrier_header.empty() ? "" : " ") + c;
  }
  out.put(";;Carriers: " + carrier_header);
  if (profile.min_needle) out.put(";;Position: Keep");
  if (options.stitch_number >= 0) out.put("x-stitch-number " + std::to_string(options.stitch_number));

  // Per face: the lines that made each out slot's loops (a miss passes its in loop on).
  ScheduleRecord rec;
  rec.made.resize(nf);
  rec.face_line.assign(nf, 0);
  rec.face_carrier.resize(nf);
  auto& made = rec.made;
  auto& face_line = rec.face_line;
  auto& face_carrier = rec.face_carrier;
  auto& line_face = rec.line_face;
  CompileResult result;
  result.yarns = static_cast<int>(yarns.size());
  int min_needle_used = std::numeric_limits<int>::max(), max_needle_used = std::numeric_limits<int>::min();
  auto note_needle = [&](Needle n) {
    min_needle_used = std::min(min_needle_used, n.index);
    max_needle_used = std::max(max_needle_used, n.index);
  };

  PlanLimits limits;
  limits.max_racking = max_rack;
  // Slack (Property 4.1) with the scheduler's own k, stricter than the
  // machine's, against where each pair of loops was made (not where they are,
  // or moves would stretch yarn a little more every course).
  limits.slack = options.slack;
  limits.max_stack = profile.max_loops_per_needle > 0 ? std::min(2, profile.max_loops_per_needle) : 2;
  if (profile.max_loops_per_needle > 0) limits.max_held = profile.max_loops_per_needle;
  limits.min_needle = bed_min;
  limits.max_needle = bed_max;
  limits.unit = kPitch;
  limits.sliders = profile.has_sliders;
  // Search steps per candidate layout, the same for each. On the shared
  // meshes the one-go searches that found a plan beyond 400,000 steps (3 of
  // 34, after more than 1,200,000) saved at most 8 passes against the staged
  // moves tried next; the 29 that found none took 3,000,000 steps each. A
  // course no candidate reaches so is tried again with kLongSearch.
  limits.max_work = 400000;
  constexpr std::int64_t kLongSearch = 3000000;
  // The first one-go try and each stage of a staged move: 150,000 against
  // 200,000 costs 0.7% more machine time on the shared meshes and saves 30%
  // of compile's time (bunny: 1.9 s -> 1.4 s).
  limits.quick_work = 150000;
  // The same layout change is often planned again (a second round of
  // candidates, stages two routes share); the cache answers it.
  TransferPlanCache plan_cache;
  limits.cache = &plan_cache;

  // The loops on a live loop's needle as the machine counts them (with a
  // short row's tuck on it, two).
  auto loops_held = [&](const LoopRef& r) {
    if (r.face >= made.size() || r.slot < 0 || static_cast<std::size_t>(r.slot) >= made[r.face].size()) return 1;
    return std::max<int>(1, static_cast<int>(made[r.face][r.slot].size()));
  };

  // The xfers and racks of a plan, as lines of `face`.
  auto emit_plan = [&](const TransferPlan& plan, FaceId face) {
    int racking = 0;
    for (const auto& st : plan.steps) {
      if (st.racking != racking) {
        line_face[out.put("rack " + std::to_string(st.racking))] = face;
        racking = st.racking;
      }
      line_face[out.put("xfer " + knitout::to_string(st.from) + " " + knitout::to_string(st.to))] = face;
      note_needle(st.from);
      note_needle(st.to);
    }
    if (racking != 0) line_face[out.put("rack 0")] = face;
  };

  // Loops no face takes: the tops of columns that end (inside the fabric, or
  // where a yarn's tube ends). Cables pass their loops on, so a loop a cable
  // takes counts as taken.
  std::set<LoopRef> taken_ever;
  std::map<LoopRef, int> taker_yarn;  // the yarn of the face that takes it (-1: a cable)
  for (std::size_t f = 0; f < nf; ++f)
    for (const auto& r : info[f].ins) taken_ever.insert(r), taker_yarn[r] = yarn_of[f];

  // Chain bind-off (thesis 6.1.1's bind-off rows): each ended loop is knit,
  // and its new loop moved onto the next ended loop, which is knit through
  // both. The chain's last loop is held by the stitch after it in the course
  // (moved onto that stitch's loop, as a hand knitter's last pass-over), or,
  // where the yarn ends, by a tail of `bind_off_tail` chain stitches on its
  // needle, dropped after the yarn is out (the tail is tied off by hand).
  // The proof checks every chain loop's parents.
  auto& chain_loops = rec.chain_loops;
  auto& chain_held_by = rec.chain_held_by;
  auto can_move = [&](Needle a, Needle b) { return can_move_loops(a, b, max_rack); };
  auto move_loops = [&](Needle a, Needle b, FaceId face) {
    for (const auto& l : move_loops_lines(a, b)) line_face[out.put(l)] = face;
    note_needle(across(a));
  };
  // Binds off `loops` (chain_bind_off, bind_off.hpp, with `tail` stitches)
  // and records each chain loop's parents for the proof. Returns the chain's
  // last loop's line and needle (the caller holds it, or drops the tail).
  struct ChainEnd {
    std::uint32_t line = 0;
    Needle needle;
  };
  auto bind_off = [&](const std::vector<std::pair<LoopRef, Needle>>& loops, Needle from, Needle after, const std::string& carrier,
                      int tail) {
    std::vector<Needle> needles;
    for (const auto& [r, n] : loops) needles.push_back(n);
    const ChainBindOff chain = chain_bind_off(needles, from, after, carrier, tail);
    std::vector<std::uint32_t> line_of(chain.lines.size());
    for (std::size_t i = 0; i < chain.lines.size(); ++i) {
      line_of[i] = out.put(chain.lines[i]);
      line_face[line_of[i]] = loops[chain.owner[i]].first.face;
    }
    std::uint32_t prev = 0;
    for (std::size_t i = 0; i < loops.size(); ++i) {
      const LoopRef r = loops[i].first;
      ChainLoop cl;
      cl.line = line_of[chain.knit_at[i]];
      cl.parents = made[r.face][r.slot];
      if (prev) cl.parents.push_back(prev);
      chain_loops.push_back(cl);
      prev = cl.line;
    }
    for (std::size_t t : chain.tail_at) {
      chain_loops.push_back({line_of[t], {prev}});
      prev = line_of[t];
    }
    for (const Needle n : needles) {
      note_needle(n);
      note_needle(across(n));
    }
    return ChainEnd{prev, chain.last};
  };

  std::size_t faces_done = 0;
  // Live loops in cycle order and where they are. The cycle outlives a yarn:
  // at a split one branch's yarn ends and the next yarn takes the other
  // branch's loops (an arc of the cycle), and a merge's course takes both.
  std::vector<LoopRef> live;
  std::map<LoopRef, Needle> at, made_at;  // where each live loop is, and where it was made
  std::vector<YarnPair> yarn_pairs;       // loops a yarn made one after the other
  // Whether a chain bind-off step moving a loop from `moving` onto `next` (or
  // the needle across) racks the beds so far that the yarn between two loops
  // waiting on opposite beds stretches beyond slack. `where` gives a loop's
  // needle (nothing: not on one, or not to be judged).
  auto chain_step_racks_waiting_yarn = [&](Needle moving, Needle next,
                                           const std::function<std::optional<Needle>(const LoopRef&)>& where) {
    if (profile.slack_factor <= 0) return false;
    std::set<int> racks;
    for (const Needle to : {next, across(next)})
      if (const int r = move_racking(moving, to); r != 0) racks.insert(r);
    if (racks.empty()) return false;
    for (const auto& p : yarn_pairs) {
      const auto na = where(p.a), nb = where(p.b);
      if (!na || !nb || na->bed == nb->bed) continue;
      const Needle front = na->bed == Bed::Front ? *na : *nb, back = na->bed == Bed::Front ? *nb : *na;
      for (const int rack : racks)
        if (std::abs(front.index - (back.index + rack)) + 1.0 > slack_reach(profile.slack_factor, p.made)) return true;
    }
    return false;
  };
  std::map<std::string, std::pair<LoopRef, Needle>> last_made;
  Layout layout;
  // Courses of each yarn: a face starts a new course when it pulls through a
  // loop of the current one.
  std::vector<std::vector<std::vector<FaceId>>> yarn_courses(yarns.size());
  std::vector<std::pair<std::size_t, std::size_t>> course_of(nf, {SIZE_MAX, 0});  // face -> (yarn, course)
  for (std::size_t y = 0; y < yarns.size(); ++y) {
    const auto& walk = yarns[y];
    // Stitch faces (with loop edges) and the yarn's own in/out faces.
    std::vector<FaceId> stitches;
    for (FaceId f : walk)
      if (!info[f].ins.empty() || info[f].outs > 0) stitches.push_back(f);
    if (stitches.empty()) return face_error(ErrorCode::InvalidArgument, walk.front(), "a yarn with no stitches");
    auto& courses = yarn_courses[y];
    std::set<FaceId> current;
    for (FaceId f : stitches) {
      bool fresh = courses.empty();
      for (const auto& r : info[f].ins) fresh = fresh || current.count(r.face);
      if (fresh) {
        courses.emplace_back();
        current.clear();
      }
      courses.back().push_back(f);
      current.insert(f);
      course_of[f] = {y, courses.size() - 1};
    }
  }
  // The order courses are knit in: each after the courses whose loops it
  // takes and after its yarn's previous course; among those ready, the one
  // whose yarn has the fewest faces left (or the earlier yarn, by option),
  // where a carrier is free for a yarn that starts. A branch's yarn (or an
  // inserted piece's, Y2/Y3 edits) then runs while the longer yarn waits.
  std::vector<std::pair<std::size_t, std::size_t>> course_order;
  {
    std::map<std::pair<std::size_t, std::size_t>, std::set<std::pair<std::size_t, std::size_t>>> needs, needed_by;
    std::set<std::pair<std::size_t, std::size_t>> ready;
    for (std::size_t y = 0; y < yarns.size(); ++y)
      for (std::size_t c = 0; c < yarn_courses[y].size(); ++c) {
        auto& n = needs[{y, c}];
        if (c > 0) n.insert({y, c - 1});
        for (FaceId f : yarn_courses[y][c])
          for (const auto& r : info[f].ins) {
            // A loop passed up through faces that make none (stitchless) counts from where it was made.
            if (course_of[r.face].first == SIZE_MAX || course_of[r.face] == std::pair{y, c}) continue;
            n.insert(course_of[r.face]);
          }
        for (const auto& d : n) needed_by[d].insert({y, c});
        if (n.empty()) ready.insert({y, c});
      }
    // Faces left in each yarn from each of its courses on.
    std::vector<std::vector<std::size_t>> left(yarns.size());
    for (std::size_t y = 0; y < yarns.size(); ++y) {
      left[y].assign(yarn_courses[y].size() + 1, 0);
      for (std::size_t c = yarn_courses[y].size(); c-- > 0;) left[y][c] = left[y][c + 1] + yarn_courses[y][c].size();
    }
    std::size_t in_action = 0;  // yarns started and not ended
    while (!ready.empty()) {
      // A yarn may start only while a carrier is free for it (else the
      // earliest ready course goes, and the carriers' error says why).
      auto can_go = [&](const std::pair<std::size_t, std::size_t>& yc) {
        return yc.second > 0 || in_action < carriers.size();
      };
      auto pick = ready.end();
      for (auto it = ready.begin(); it != ready.end(); ++it) {
        if (!can_go(*it)) continue;
        if (pick == ready.end()) pick = it;
        if (!options.shortest_yarn_first) break;
        if (left[it->first][it->second] < left[pick->first][pick->second]) pick = it;
      }
      if (pick == ready.end()) pick = ready.begin();
      const auto next = *pick;
      ready.erase(pick);
      if (next.second == 0) ++in_action;
      if (next.second + 1 == yarn_courses[next.first].size() && in_action > 0) --in_action;
      course_order.push_back(next);
      for (const auto& later : needed_by[next]) {
        auto& n = needs[later];
        n.erase(next);
        if (n.empty()) ready.insert(later);
      }
    }
    std::size_t total = 0;
    for (const auto& cs : yarn_courses) total += cs.size();
    if (course_order.size() != total)
      return make_error(ErrorCode::InvalidArgument, "the courses of the yarns depend on each other in a cycle (the stitch mesh is not acyclic)");
  }
  // Carriers: a yarn takes one when it starts and gives it back when it
  // ends, the y-th yarn preferring the y-th carrier (so yarns knit one after
  // the other use the carriers in turn); two yarns in action at once need two.
  std::vector<std::string> yarn_carrier(yarns.size());
  std::set<std::string> carriers_in_action;
  std::vector<char> yarn_released(yarns.size(), 0);
  // A cable's transfers, on its loops where they lie now: side by side on
  // one bed, a slot apart (the face's program moves them; the loops keep
  // their places in the cycle, swapped).
  std::vector<char> cable_done(nf, 0);
  std::map<LoopRef, std::size_t> branch_retry_at;  // waiting loops no branch layout reached: when to try again
  auto run_cable = [&](FaceId cab) -> std::optional<Error> {
    cable_done[cab] = 1;
    const CodeFace& cc = *info[cab].code;
    const auto ins = stitchmesh::loop_edges_in_slot_order(cc, EdgeDir::In);
    std::vector<LoopRef> loops;
    for (LoopRef r : info[cab].ins) {
      while (info[r.face].cable) r = info[r.face].ins[info[r.face].through[r.slot]];
      if (!at.count(r)) return face_error(ErrorCode::InvalidArgument, cab, "a loop this cable crosses is not on the needles");
      loops.push_back(r);
    }
    const Needle n0 = at[loops[0]];
    const bool front = n0.bed == Bed::Front;
    const int step = front ? kPitch : -kPitch;
    stitchmesh::FacePlacement p;
    p.front = front;
    p.pitch = kPitch;
    p.mirrored = !front;
    p.carrier = "";
    p.needle = n0.index - cc.edges[ins[0]].loc * step;
    for (std::size_t i = 0; i < loops.size(); ++i) {
      const Needle ni = at[loops[i]];
      if (ni.bed != n0.bed || ni.index != p.needle + cc.edges[ins[i]].loc * step)
        return face_error(ErrorCode::Unsupported, cab,
                          "the loops this cable crosses are not side by side on one bed (" + knitout::to_string(n0) + ", " +
                              knitout::to_string(ni) + "); a cable round the tube's edge is not scheduled");
    }
    auto ex = stitchmesh::expand(cc, p);
    if (!ex) return face_error(ErrorCode::InvalidArgument, cab, ex.error().message);
    for (const auto* part : {&ex->pre, &ex->main, &ex->post})
      for (const auto& l : *part) line_face[out.put(l)] = cab;
    // Where each loop is now, and its place in the cycle.
    std::map<int, std::size_t> live_at;  // needle index -> place in live
    for (std::size_t q = 0; q < live.size(); ++q)
      if (at[live[q]].bed == n0.bed) live_at[at[live[q]].index] = q;
    std::vector<std::pair<std::size_t, LoopRef>> moved;
    for (std::size_t s2 = 0; s2 < out_slots[cab].size(); ++s2) {
      const LoopRef r = loops[info[cab].through[s2]];
      const Needle to{n0.bed, p.needle + cc.edges[out_slots[cab][s2]].loc * step};
      if (!live_at.count(to.index)) return face_error(ErrorCode::Internal, cab, "a cable's loop lands where no loop was");
      moved.push_back({live_at[to.index], r});
      at[r] = to;
      note_needle(to);
    }
    for (const auto& [q, r] : moved) live[q] = r;
    return std::nullopt;
  };
  for (const auto& [y, ci] : course_order) {
    const auto& walk = yarns[y];
    const auto& courses = yarn_courses[y];
    const bool hook = profile.has_hook;
    if (ci == 0) {
      yarn_carrier[y].clear();
      for (std::size_t k = 0; k < carriers.size() && yarn_carrier[y].empty(); ++k) {
        const std::string& c = carriers[(y + k) % carriers.size()];
        if (!carriers_in_action.count(c)) yarn_carrier[y] = c;
      }
      if (yarn_carrier[y].empty())
        return face_error(ErrorCode::Unsupported, walk.front(),
                          "this yarn starts while " + std::to_string(carriers_in_action.size()) +
                              " others are in action, and machine '" + profile.name + "' has no carrier left for it");
      carriers_in_action.insert(yarn_carrier[y]);
      yarn_released[y] = !hook;
    }
    const std::string carrier = yarn_carrier[y];
    bool released = yarn_released[y];
    // The hook lets go of the yarn end (once), at face `f`.
    auto release_hook = [&](FaceId f) {
      if (released) return;
      line_face[out.put("releasehook " + carrier)] = f;
      released = true;
    };
    {
      const auto& course = courses[ci];
      const CodeFace& first_code = *info[course.front()].code;
      const bool rightwards = first_code.yarn != YarnDir::Left;
      for (FaceId f : course)
        if ((info[f].code->yarn != YarnDir::Left) != rightwards)
          return face_error(ErrorCode::Unsupported, f, "the yarn changes direction inside a course without a turn face");
      // Cables under this course's faces cross their loops first.
      for (FaceId f : course)
        for (FaceId cab : cables_under[f])
          if (!cable_done[cab])
            if (auto e = run_cable(cab)) return *e;
      // A leftward course (the way back of a short row) goes round the cycle
      // the other way: it is laid out mirrored on the reversed cycle, which is
      // the same arrangement of needles, and the cycle is turned back after.
      if (!rightwards) std::reverse(live.begin(), live.end());
      // Slots: each face takes as many slots as it makes loops (at least one).
      std::vector<int> slot_of(course.size());
      int k = 0;
      for (std::size_t j = 0; j < course.size(); ++j) {
        slot_of[j] = k;
        k += std::max(1, info[course[j]].outs);
      }
      // The loops the course takes, in order, and the slot each must reach.
      std::vector<LoopRef> takes;
      std::vector<int> take_slot;
      for (std::size_t j = 0; j < course.size(); ++j)
        for (const auto& r : info[course[j]].ins) takes.push_back(r), take_slot.push_back(slot_of[j] + info[course[j]].anchor);
      // The live loops it leaves alone (a course may take just an arc of the
      // cycle: the spiral's seam, columns that ended); they follow its own
      // loops round the cycle.
      std::vector<LoopRef> stays;
      std::vector<int> stay_slot;
      std::vector<std::pair<std::size_t, std::vector<LoopRef>>> stay_groups;  // (insert before face j, loops)
      std::map<std::size_t, std::vector<LoopRef>> ordered_ins;                 // face j's loops in cycle order
      const bool fresh = live.empty();  // nothing on the needles: a new tube
      CourseStats rolled;                // transfers made before the course's layout change
      // Rolls one branch's arc of the live cycle round its own tube: its
      // loops move only on their own side of the other branch's loops on each
      // bed (else the yarns would cross), keeping slack like any layout change.
      auto roll_branch = [&](const BranchRoll& roll) -> Expected<TransferPlan> {
        const std::size_t n = live.size();
        std::vector<LoopRef> arc;
        std::set<LoopRef> in_arc;
        for (std::size_t i = 0; i < roll.len; ++i) arc.push_back(live[(roll.begin + i) % n]), in_arc.insert(arc.back());
        const int L = static_cast<int>(roll.len);
        std::vector<Needle> from;
        for (int i = 0; i < L; ++i) from.push_back(at[arc[i]]);
        // Which side of the other branch the arc is on, bed by bed.
        int mine_lo[2] = {INT_MAX, INT_MAX}, mine_hi[2] = {INT_MIN, INT_MIN}, other_lo[2] = {INT_MAX, INT_MAX},
            other_hi[2] = {INT_MIN, INT_MIN};
        for (const auto& r : live) {
          const Needle nd = at[r];
          const int b = nd.bed == Bed::Front ? 0 : 1;
          int* lo = in_arc.count(r) ? mine_lo : other_lo;
          int* hi = in_arc.count(r) ? mine_hi : other_hi;
          lo[b] = std::min(lo[b], nd.index);
          hi[b] = std::max(hi[b], nd.index);
        }
        int side = 0;  // -1: left of the other branch, +1: right of it
        for (int b = 0; b < 2; ++b) {
          if (mine_lo[b] == INT_MAX || other_lo[b] == INT_MAX) continue;
          const int here = mine_hi[b] < other_lo[b] ? -1 : mine_lo[b] > other_hi[b] ? 1 : 0;
          if (here == 0 || (side != 0 && here != side))
            return make_error(ErrorCode::Unsupported, "the two branches do not sit side by side on the beds (their loops interleave on the " +
                                                          std::string(b == 0 ? "front" : "back") + " bed)");
          side = here;
        }
        PlanLimits lim = limits;
        for (int b = 0; b < 2; ++b) {
          if (other_lo[b] == INT_MAX) continue;
          int& lo = b == 0 ? lim.front_min : lim.back_min;
          int& hi = b == 0 ? lim.front_max : lim.back_max;
          if (side < 0) hi = other_lo[b] - 1;
          if (side > 0) lo = other_hi[b] + 1;
        }
        for (const auto& r : arc) lim.slack_reference.push_back(made_at[r]), lim.held.push_back(loops_held(r));
        // Where it goes: the whole tube layout nearest where it is, slot i
        // taking the loop `shift` on from the arc's i-th.
        const auto tube = nearest_tube_layout(from, rightwards, lim);
        if (!tube) return make_error(ErrorCode::Unsupported, "no tube layout of the branch fits beside the other branch");
        const auto slots = needles_of(*tube);
        std::vector<Needle> to;
        for (int i = 0; i < L; ++i) to.push_back(slots[((i - roll.shift) % L + L) % L]);
        // Yarn-wise neighbours that would end beyond the machine's slack (say
        // with loops the branch's courses ran past, columns that ended at the
        // split, carried round between them): no plan can make that roll.
        {
          std::map<LoopRef, Needle> end;
          for (const auto& r : live) end[r] = at[r];
          for (int i = 0; i < L; ++i) end[arc[i]] = to[i];
          for (const auto& p : yarn_pairs) {
            if (!in_arc.count(p.a) && !in_arc.count(p.b)) continue;
            auto ea = end.find(p.a), eb = end.find(p.b);
            if (ea == end.end() || eb == end.end()) continue;
            const double d = spacing(ea->second, eb->second);
            if (profile.slack_factor > 0 && d > slack_reach(profile.slack_factor, p.made))
              return make_error(ErrorCode::Unsupported,
                                "faces " + std::to_string(p.a.face) + " and " + std::to_string(p.b.face) + ", made " +
                                    std::to_string(static_cast<int>(p.made)) + " needles apart, would end " +
                                    std::to_string(static_cast<int>(d)) + " apart, beyond the machine's slack (the loops "
                                    "between them round the tube, left there by the branch's courses, go round with it)");
          }
        }
        std::vector<std::size_t> order(arc.size());
        std::iota(order.begin(), order.end(), std::size_t{0});
        // Two moves: onto the whole layout as the loops lie (its corners
        // close), then round it, which the staged roll can make slot by slot.
        std::vector<Needle> mid(slots.begin(), slots.end());
        TransferPlan plan;
        for (const auto* goal : {&mid, &to}) {
          const std::vector<Needle> here = goal == &mid ? from : mid;
          if (here == *goal) continue;
          std::vector<Needle> all_here;
          for (const auto& r : live) all_here.push_back(in_arc.count(r) ? here[std::find(arc.begin(), arc.end(), r) - arc.begin()] : at[r]);
          auto step = plan_layout_change(here, *goal, order, rightwards, lim, [&](const TransferPlan& tp) {
            return keeps_machine_slack(tp, live, all_here, yarn_pairs, profile.slack_factor);
          }, true);
          if (!step) return make_error(step.error().code, std::string(goal == &mid ? "closing its corners: " : "rolling it: ") + step.error().message);
          for (const auto& st : step->steps)
            if (!within_limits(lim, st.from) || !within_limits(lim, st.to))
              return make_error(ErrorCode::Internal, "the roll's plan reaches " + knitout::to_string(st.to) + ", on the other branch's side");
          plan.steps.insert(plan.steps.end(), step->steps.begin(), step->steps.end());
          plan.transfers += step->transfers;
          plan.passes += step->passes;
          plan.racks += step->racks;
        }
        std::vector<LoopRef> turned(arc.size());
        for (int i = 0; i < L; ++i) turned[i] = arc[((i + roll.shift) % L + L) % L];
        for (int i = 0; i < L; ++i) {
          live[(roll.begin + i) % n] = turned[i];
          at[arc[i]] = to[i];
        }
        return plan;
      };
      if (fresh) {
        if (!takes.empty())
          return face_error(ErrorCode::InvalidArgument, course.front(), "pulls through loops that are not on the needles");
      } else if (takes.empty()) {
        return face_error(ErrorCode::Unsupported, course.front(),
                          "a new tube starts while another is on the needles (separate parts are not scheduled yet)");
      } else {
        // A face that takes two loops (a decrease) may list them against the
        // cycle's order where it wraps; they end stacked either way.
        {
          std::map<LoopRef, std::size_t> pos;
          for (std::size_t i = 0; i < live.size(); ++i) pos[live[i]] = i;
          for (std::size_t i = 0; i + 1 < takes.size(); ++i) {
            if (take_slot[i] != take_slot[i + 1] || !pos.count(takes[i]) || !pos.count(takes[i + 1])) continue;
            if ((pos[takes[i + 1]] + 1) % live.size() == pos[takes[i]]) std::swap(takes[i], takes[i + 1]);
          }
        }
        // A merge whose branches rolled against each other since their
        // split: each branch's tube rolls first, in its own needles beside
        // the other's, so that the course takes the cycle in order.
        {
          std::vector<std::uint32_t> live_branch, take_branch;
          for (const auto& r : live) live_branch.push_back(mesh.faces[r.face].yarn);
          for (const auto& r : takes) take_branch.push_back(mesh.faces[r.face].yarn);
          std::map<LoopRef, std::size_t> at_pos;
          for (std::size_t i = 0; i < live.size(); ++i) at_pos[live[i]] = i;
          std::vector<std::size_t> take_pos;
          for (const auto& r : takes) take_pos.push_back(at_pos.count(r) ? at_pos[r] : live.size());
          for (const BranchRoll& roll : merge_rolls(live_branch, take_pos, take_branch)) {
            auto plan = roll_branch(roll);
            if (!plan)
              return face_error(plan.error().code, course.front(),
                                "course " + std::to_string(ci + 1) + " of yarn " + std::to_string(mesh.faces[course.front()].yarn) +
                                    " merges branches that have rolled against each other since their split, and the branch "
                                    "tube cannot roll " + std::to_string(std::abs(roll.shift)) + " of its " + std::to_string(roll.len) +
                                    " loops round first: " + plan.error().message);
            emit_plan(*plan, course.front());
            rolled.transfers += plan->transfers;
            rolled.transfer_passes += plan->passes;
          }
        }
        // What it takes must follow the live cycle in order, leaving out at
        // most one arc: the loops of another branch (after a split, each
        // branch's course skips the other's loops) or of the spiral's seam.
        // The left-out loops keep their place in the cycle, where the course
        // jumps over them.
        std::map<LoopRef, std::size_t> pos;
        for (std::size_t i = 0; i < live.size(); ++i) pos[live[i]] = i;
        const std::size_t n = live.size(), m = takes.size();
        bool ok = m <= n;
        std::set<LoopRef> seen;
        for (const auto& t : takes) ok = ok && pos.count(t) && seen.insert(t).second;
        // A decrease's two loops may come in either order; take the order
        // that goes round the cycle most directly (at a branch's closing seam
        // its two ends are far apart in the parent cycle).
        auto total_gap = [&]() {
          std::size_t g = 0;
          for (std::size_t i = 0; i < m; ++i) {
            if (!pos.count(takes[i]) || !pos.count(takes[(i + 1) % m])) return n * m;
            g += (pos[takes[(i + 1) % m]] + n - pos[takes[i]] - 1) % n;
          }
          return g;
        };
        if (ok && m > 1) {
          for (std::size_t i = 0; i + 1 < m; ++i) {
            if (take_slot[i] != take_slot[i + 1]) continue;
            const std::size_t before = total_gap();
            std::swap(takes[i], takes[i + 1]);
            if (total_gap() >= before) std::swap(takes[i], takes[i + 1]);
          }
        }
        // Where the rows twist at a split's seam the course takes two loops in
        // the other order from the cycle's (the loop after the other branch
        // before the one before it). Those two loops sit across the beds at
        // the seam, so they can trade places: the cycle takes the course's order.
        if (ok && m > 1) {
          for (std::size_t i = 0; i + 1 < m; ++i) {
            if (take_slot[i] == take_slot[i + 1]) continue;
            const std::size_t before = total_gap();
            const std::size_t pa = pos[takes[i]], pb = pos[takes[i + 1]];
            std::swap(pos[takes[i]], pos[takes[i + 1]]);
            if (total_gap() < before) {
              std::swap(live[pa], live[pb]);
            } else {
              std::swap(pos[takes[i]], pos[takes[i + 1]]);
            }
          }
        }
        // Jumps: where the course skips an arc of loops it leaves (one per
        // other branch of a split, or the seam). takes[i] -> takes[i+1]
        // must go forward round the cycle, once round in all.
        std::vector<std::pair<std::size_t, std::size_t>> jumps;  // (index in takes after which, skipped count)
        std::size_t skipped = 0;
        for (std::size_t i = 0; ok && i < m; ++i) {
          const std::size_t a = pos[takes[i]], b = pos[takes[(i + 1) % m]];
          const std::size_t gap = (b + n - a - 1) % n;  // loops strictly between a and b
          if (m == 1) {
            if (n > 1) jumps.push_back({0, n - 1});
            skipped = n - 1;
            break;
          }
          if (gap == 0) continue;
          jumps.push_back({i, gap});
          skipped += gap;
        }
        ok = ok && skipped == n - m;
        // A merge (loops of two yarns' branches) out of order: the branches'
        // tubes have rolled against each other since they split, so the cycle
        // holds them side by side at another place than where the merged row
        // joins them. One branch's tube would have to roll first.
        std::set<std::uint32_t> branch_yarns;
        for (const auto& t : takes) branch_yarns.insert(mesh.faces[t.face].yarn);
        if (!ok && branch_yarns.size() > 1)
          return face_error(ErrorCode::Unsupported, course.front(),
                            "course " + std::to_string(ci + 1) + " of yarn " + std::to_string(mesh.faces[course.front()].yarn) +
                                " merges branches that have rolled against each other since their split (the merged row "
                                "joins them elsewhere than where they sit side by side); rolling one branch's tube before "
                                "a merge is not scheduled yet");
        if (!ok)
          return face_error(ErrorCode::Unsupported, course.front(),
                            "course " + std::to_string(ci + 1) + " of yarn " + std::to_string(mesh.faces[course.front()].yarn) +
                                " does not take the live loops in order round the tube "
                                "(short rows, and splits or merges whose branches interleave, are not scheduled yet)");
        // Each skipped arc keeps its place: it goes in after the face that
        // takes the loop before it (a decrease astride a jump: after that face).
        std::vector<std::size_t> face_of_take;
        for (std::size_t j = 0; j < course.size(); ++j)
          for (std::size_t q = 0; q < info[course[j]].ins.size(); ++q) face_of_take.push_back(j);
        for (std::size_t i = 0; i < m; ++i) ordered_ins[face_of_take[i]].push_back(takes[i]);
        for (const auto& [i, gap] : jumps) {
          const std::size_t a = pos[takes[i]];
          std::vector<LoopRef> arc;
          for (std::size_t q = 1; q <= gap; ++q) arc.push_back(live[(a + q) % n]);
          const std::size_t after_face = face_of_take[i];
          stay_groups.push_back({after_face + 1, std::move(arc)});
        }
      }
      // Slots again, with the left-out loops at their place in the course.
      {
        k = 0;
        takes.clear();
        take_slot.clear();
        for (std::size_t j = 0; j <= course.size(); ++j) {
          for (const auto& [before, arc] : stay_groups)
            if (before == j)
              for (const auto& r : arc) {
                stays.push_back(r);
                stay_slot.push_back(k);
                takes.push_back(r);
                take_slot.push_back(k++);
              }
          if (j == course.size()) break;
          slot_of[j] = k;
          for (const auto& r : ordered_ins.count(j) ? ordered_ins[j] : info[course[j]].ins)
            takes.push_back(r), take_slot.push_back(k + info[course[j]].anchor);
          k += std::max(1, info[course[j]].outs);
        }
      }
      // The loop pairs on either side of each jump, with their slots.
      std::vector<std::tuple<LoopRef, LoopRef, int, int>> jump_pairs;
      {
        std::vector<std::pair<LoopRef, int>> in_course;
        for (std::size_t j = 0; j < course.size(); ++j)
          for (const auto& r : ordered_ins.count(j) ? ordered_ins[j] : info[course[j]].ins)
            in_course.push_back({r, slot_of[j] + info[course[j]].anchor});
        std::map<LoopRef, std::size_t> cyc;
        for (std::size_t i = 0; i < takes.size(); ++i) cyc[takes[i]] = i;
        for (std::size_t i = 0; i + 1 < in_course.size(); ++i) {
          const auto& [a, sa] = in_course[i];
          const auto& [b, sb] = in_course[i + 1];
          if (cyc[b] != cyc[a] + 1 && cyc[b] != cyc[a]) jump_pairs.emplace_back(a, b, sa, sb);
        }
      }
      // Increases need their second slot beside the first on the same bed.
      std::vector<int> pair_slots;
      for (std::size_t j = 0; j < course.size(); ++j)
        if (info[course[j]].outs >= 2) pair_slots.push_back(slot_of[j]);

      // Two branches after a split (this yarn's loops and one arc of loops
      // another yarn made or takes later): each must lie round one of the tube's
      // edges, on both beds, to be knit as a tube beside the other (a branch
      // in the middle of one bed would be a flat piece closed by floats, and
      // the other branch's loops could not pass it). Layouts that keep both
      // branches round an edge come first, the waiting arc evenly on both beds.
      std::map<LoopRef, int> slot_of_stay;
      for (std::size_t i = 0; i < stays.size(); ++i) slot_of_stay[stays[i]] = stay_slot[i];
      std::vector<char> waiting(k, 0);
      {
        const int me = yarn_of[course.front()];
        std::vector<const std::vector<LoopRef>*> branch_arcs;
        for (const auto& [before, arc] : stay_groups)
          if (std::any_of(arc.begin(), arc.end(), [&](const LoopRef& r) {
                // Needed later, and made or taken by another yarn (not a spiral's seam).
                auto t = taker_yarn.find(r);
                return t != taker_yarn.end() && t->second >= 0 && (t->second != me || yarn_of[r.face] != me);
              }))
            branch_arcs.push_back(&arc);
        if (branch_arcs.size() == 1)
          for (const auto& r : *branch_arcs.front()) waiting[slot_of_stay[r]] = 1;
      }
      // Once no branch layout could be reached for a waiting branch, the next
      // few courses do not search for one again (they would mostly fail the
      // same way; as the branches change shape, one may be reached later).
      bool two_branches = std::find(waiting.begin(), waiting.end(), 1) != waiting.end();
      std::vector<LoopRef> waiting_loops;
      for (std::size_t i = 0; i < stays.size(); ++i)
        if (waiting[stay_slot[i]]) waiting_loops.push_back(stays[i]);
      if (two_branches) {
        auto it = branch_retry_at.find(waiting_loops.front());
        if (it != branch_retry_at.end() && result.courses.size() < it->second) two_branches = false;
      }
      bool branch_rule = two_branches;
      auto branch_cost = [&](const Layout& L) {
        if (!two_branches || !branch_rule) return 0.0;
        int wf = 0, wb = 0, of = 0, ob = 0;
        for (int s = 0; s < k; ++s) {
          const bool front = L.on_front(s);
          (waiting[s] ? (front ? wf : wb) : (front ? of : ob)) += 1;
        }
        return (wf && wb && of && ob ? 0.0 : 1e5) + branch_balance * std::abs(wf - wb);
      };
      CourseStats cs = rolled;
      cs.stitches = static_cast<int>(course.size());
      bool placed = fresh;
      Error last_error = make_error(ErrorCode::Unsupported, "no transfer plan");
      // With two branches, layouts that keep them round the edges are tried
      // first; if none can be reached, the layouts nearest where the loops are.
      // Where no layout is reached, all that again with a long search.
      const int attempts = two_branches ? 2 : 1;
      for (int round = 0; round < 2 * attempts && (round == 0 || !placed); ++round) {
        const int attempt = round % attempts;
        const bool long_search = round >= attempts;
        branch_rule = attempt == 0;
        // Choose the layout.
        CourseLayoutInput lin;
        lin.k = k;
        lin.rightwards = rightwards;
        lin.fresh = fresh;
        lin.slot = take_slot;
        lin.pair_slots = pair_slots;
        for (const auto& r : takes) {
          lin.now.push_back(fresh ? Needle{} : at[r]);
          lin.made.push_back(fresh ? Needle{} : made_at[r]);
        }
        for (const auto& [a, b, sa, sb] : jump_pairs) lin.jumps.push_back({made_at[a], made_at[b], sa, sb});
        // Loops of the course a yarn made one after the other that are not
        // neighbours in it (the yarn ran across an arc of waiting loops) keep
        // slack too: in the layout chosen, and on the planner's way there (else
        // every plan it finds stretches them). The planner measures along the
        // beds (no +1 across them), as it does for neighbours.
        std::vector<PlanLimits::SlackPair> also_neighbours;
        lin.slack_factor = profile.slack_factor;
        {
          std::map<LoopRef, int> index;
          for (std::size_t i = 0; i < takes.size(); ++i) index.emplace(takes[i], static_cast<int>(i));
          const int n = static_cast<int>(takes.size());
          for (const auto& p : yarn_pairs) {
            auto ia = index.find(p.a), ib = index.find(p.b);
            if (ia == index.end() || ib == index.end()) continue;
            const int d = (ia->second - ib->second + n) % n;
            if (d == 1 || d == n - 1) continue;
            lin.yarn_reach.push_back({take_slot[ia->second], take_slot[ib->second], p.made});
            if (profile.slack_factor > 0)
              also_neighbours.push_back({ia->second, ib->second,
                                         static_cast<int>(std::floor(slack_reach(profile.slack_factor, p.made)))});
          }
        }
        for (std::size_t j = 0; j < course.size(); ++j) lin.face_slots.push_back({slot_of[j], std::max(1, info[course[j]].outs)});
        auto choice = choose_layouts(lin, center_x, limits, in_bed, branch_cost);
        auto& candidates = choice.candidates;
        const int refused_slack = choice.refused_slack, refused_bed = choice.refused_bed, refused_pairs = choice.refused_pairs;
        if (candidates.empty())
          return face_error(ErrorCode::Unsupported, course.front(),
                            "no layout of a " + std::to_string(k) + "-loop course fits machine '" + profile.name + "' (" +
                                std::to_string(refused_slack) + " would stretch yarn beyond slack, " + std::to_string(refused_bed) +
                                " leave the bed, " + std::to_string(refused_pairs) + " split an increase across the beds)");

        // Transfers to the chosen layout (the first candidate the planner can reach).
        if (fresh) layout = candidates.front();
        // The loops in the order they sit round the tube now (the course's own
        // order differs where a decrease takes two loops with an arc between).
        std::vector<std::size_t> round_order(takes.size());
        if (!fresh) {
          std::map<LoopRef, std::size_t> pos;
          for (std::size_t i = 0; i < live.size(); ++i) pos[live[i]] = i;
          std::iota(round_order.begin(), round_order.end(), std::size_t{0});
          const std::size_t n = live.size(), p0 = pos[takes[0]];
          std::sort(round_order.begin(), round_order.end(), [&](std::size_t a, std::size_t b) {
            return (pos[takes[a]] + n - p0) % n < (pos[takes[b]] + n - p0) % n;
          });
        }
        // Leaning decreases: the loop their face puts on top must reach the
        // shared needle last (pairs of indices into takes: lower, upper).
        std::vector<std::pair<int, int>> stack_above;
        for (const FaceId f : course) {
          const CodeFace& c = *info[f].code;
          if (c.on_top < 0 || !options.plan_stack_order) continue;
          const auto in_edges = stitchmesh::loop_edges_in_slot_order(c, EdgeDir::In);
          const auto top_at = std::find(in_edges.begin(), in_edges.end(), static_cast<std::uint32_t>(c.on_top)) - in_edges.begin();
          for (std::size_t q = 0; q < info[f].ins.size(); ++q) {
            if (static_cast<std::ptrdiff_t>(q) == top_at || c.edges[in_edges[q]].loc != c.edges[c.on_top].loc) continue;
            const auto lo = std::find(takes.begin(), takes.end(), info[f].ins[q]) - takes.begin();
            const auto hi = std::find(takes.begin(), takes.end(), info[f].ins[top_at]) - takes.begin();
            if (lo < static_cast<std::ptrdiff_t>(takes.size()) && hi < static_cast<std::ptrdiff_t>(takes.size()))
              stack_above.emplace_back(static_cast<int>(lo), static_cast<int>(hi));
          }
        }
        // The branch layouts get fewer tries: the fallback still has its own.
        const std::size_t tries = branch_rule && two_branches ? 3 : 6;
        // Slack is judged against every live loop, not only this course's:
        // a loop it takes may have been made next to one it leaves where it is.
        std::vector<LoopRef> all_loops = takes;
        std::vector<Needle> all_from;
        for (const auto& r : takes) all_from.push_back(at[r]);
        {
          const std::set<LoopRef> taken(takes.begin(), takes.end());
          for (const auto& [r, n] : at)
            if (!taken.count(r)) all_loops.push_back(r), all_from.push_back(n);
        }
        for (std::size_t c = 0; !placed && c < candidates.size() && c < tries; ++c) {
          std::vector<Needle> from, to;
          for (std::size_t i = 0; i < takes.size(); ++i) {
            from.push_back(at[takes[i]]);
            to.push_back(candidates[c].needle(take_slot[i]));
          }
          if (from == to) {
            layout = candidates[c];
            placed = true;
            break;
          }
          PlanLimits lim = limits;
          if (long_search) lim.max_work = kLongSearch;
          for (const auto& r : takes) lim.slack_reference.push_back(made_at[r]), lim.held.push_back(loops_held(r));
          lim.stack_above = stack_above;
          lim.also_neighbours = also_neighbours;
          auto plan = plan_layout_change(from, to, round_order, rightwards, lim, [&](const TransferPlan& tp) {
            return keeps_machine_slack(tp, all_loops, all_from, yarn_pairs, profile.slack_factor) &&
                   keeps_stack_order(tp, from, stack_above);
          }, true);
          if (!plan) {
            last_error = plan.error();
            continue;
          }
          layout = candidates[c];
          placed = true;
          emit_plan(*plan, course.front());
          cs.transfers += plan->transfers;
          cs.transfer_passes += plan->passes;
        }
      }
      if (two_branches && !branch_rule)
        for (const auto& r : waiting_loops) branch_retry_at[r] = result.courses.size() + 4;
      if (!placed)
        return face_error(last_error.code, course.front(),
                          "no transfer plan brings the loops to course " + std::to_string(ci + 1) + ": " + last_error.message);

      // The course: all pre parts, then the main parts in yarn order, then the posts.
      std::vector<stitchmesh::ExpandedFace> parts(course.size());
      for (std::size_t j = 0; j < course.size(); ++j) {
        const FaceId f = course[j];
        stitchmesh::FacePlacement p;
        const Needle n = layout.needle(slot_of[j] + info[course[j]].anchor);
        p.front = n.bed == Bed::Front;
        p.needle = n.index;
        p.pitch = kPitch;
        p.mirrored = !p.front;
        p.carrier = carrier;
        auto ex = stitchmesh::expand(*info[f].code, p);
        if (!ex) return face_error(ErrorCode::InvalidArgument, f, ex.error().message);
        parts[j] = std::move(*ex);
        note_needle(n);
      }
      // Ended columns the course leaves beside one of its faces are bound
      // off as the yarn passes them, so they are not carried round the tube
      // (they would sit between loops that later stitches join). A run of
      // ended loops just before face j is chained in yarn order onto face j's
      // loop; a run just after face j (before loops another course takes) is
      // chained from its far end back onto face j's loop, before face j
      // knits. Face j must be a stitch with one loop in whose first loop is
      // a knit.
      std::map<std::size_t, std::vector<std::pair<std::vector<std::pair<LoopRef, Needle>>, Needle>>> bind_before;
      std::set<LoopRef> bound;
      {
        const int max_stack = profile.max_loops_per_needle > 0 ? profile.max_loops_per_needle : INT_MAX;
        std::map<std::size_t, int> extra_on;  // chains already held by face j
        // Where face j knits its loop, if it qualifies.
        auto holder = [&](std::size_t j) -> std::optional<Needle> {
          if (j >= course.size() || info[course[j]].ins.size() != 1) return std::nullopt;
          for (const auto& l : parts[j].main) {
            const std::string op = l.substr(0, l.find(' '));
            if (!forms_loop(op)) continue;
            if (op == "knit") return needle_of_line(l);
            break;
          }
          return std::nullopt;
        };
        auto try_run = [&](std::size_t j, const std::vector<LoopRef>& loops) {
          const auto onto = holder(j);
          if (!onto || loops.empty()) return;
          std::vector<std::pair<LoopRef, Needle>> run;
          for (const auto& r : loops) run.push_back({r, layout.needle(slot_of_stay[r])});
          const LoopRef own = info[course[j]].ins[0];
          bool ok = static_cast<int>(made[own.face][own.slot].size()) + 1 + extra_on[j] <= max_stack;
          for (std::size_t i = 0; ok && i < run.size(); ++i) {
            const Needle next = i + 1 < run.size() ? run[i + 1].second : *onto;
            ok = can_move(run[i].second, next) &&
                 (i + 1 == run.size() || static_cast<int>(made[run[i + 1].first.face][run[i + 1].first.slot].size()) + 1 <= max_stack);
          }
          // The chain's first stitch is made beside the previous face's loop,
          // which stays; moving it on to the next loop must keep that yarn
          // within slack.
          if (ok && j > 0 && profile.slack_factor > 0) {
            const Needle from = layout.needle(slot_of[j - 1]), first = run.front().second;
            const Needle next = run.size() > 1 ? run[1].second : *onto;
            ok = widest_chain_step(from, first, next) <= slack_reach(profile.slack_factor, spacing(from, first));
          }
          // Nor may a step rack the beds so far that yarn waiting on opposite
          // beds (where this course's layout puts it) stretches.
          if (ok && profile.slack_factor > 0) {
            std::set<LoopRef> skip = bound;
            for (const auto& rn : run) skip.insert(rn.first);
            std::map<LoopRef, Needle> taken_to;
            for (std::size_t t = 0; t < takes.size(); ++t) taken_to[takes[t]] = layout.needle(take_slot[t]);
            auto where = [&](const LoopRef& q) -> std::optional<Needle> {
              if (skip.count(q)) return std::nullopt;
              if (const auto it = slot_of_stay.find(q); it != slot_of_stay.end()) return layout.needle(it->second);
              if (const auto it = taken_to.find(q); it != taken_to.end()) return it->second;
              if (const auto it = at.find(q); it != at.end()) return it->second;
              return std::nullopt;
            };
            for (std::size_t i = 0; ok && i < run.size(); ++i)
              ok = !chain_step_racks_waiting_yarn(run[i].second, i + 1 < run.size() ? run[i + 1].second : *onto, where);
          }
          if (!ok) return;
          for (const auto& rn : run) bound.insert(rn.first);
          ++extra_on[j];
          bind_before[j].push_back({std::move(run), *onto});
        };
        for (const auto& [before, arc] : stay_groups) {
          std::size_t q = arc.size();
          while (q > 0 && !taken_ever.count(arc[q - 1])) --q;
          try_run(before, std::vector<LoopRef>(arc.begin() + static_cast<std::ptrdiff_t>(q), arc.end()));
          if (before == 0) continue;
          std::vector<LoopRef> lead;
          for (const auto& r : arc) {
            if (taken_ever.count(r) || bound.count(r)) break;
            lead.push_back(r);
          }
          std::reverse(lead.begin(), lead.end());
          try_run(before - 1, lead);
        }
      }
      // The yarn-in face comes before the first stitch.
      if (ci == 0) {
        const std::string in_op = hook ? "inhook " : "in ";
        line_face[out.put(in_op + carrier)] = walk.front();
      }
      for (std::size_t j = 0; j < course.size(); ++j)
        for (const auto& l : parts[j].pre) line_face[out.put(l)] = course[j];
      for (std::size_t j = 0; j < course.size(); ++j) {
        const FaceId f = course[j];
        for (const auto& [run, onto] : bind_before[j]) {
          // The hook lets go before the chain moves loops about, once a
          // stitch holds the yarn: where the yarn has just come in (its
          // first course's first face), after the chain's stitches.
          if (!(ci == 0 && j == 0)) release_hook(f);
          const Needle from = j > 0 ? layout.needle(slot_of[j - 1]) : run.front().second;
          const ChainEnd end = bind_off(run, from, onto, carrier, 0);
          chain_held_by[f].push_back(end.line);
          move_loops(end.needle, onto, f);
          result.bound_off += static_cast<int>(run.size());
          release_hook(f);
        }
        made[f].assign(static_cast<std::size_t>(std::max(1, info[f].outs)), {});
        face_carrier[f] = carrier;
        std::size_t slot = 0;
        for (const auto& l : parts[j].main) {
          const std::uint32_t ln = out.put(l);
          line_face[ln] = f;
          const std::string op = l.substr(0, l.find(' '));
          if (forms_loop(op) && slot < made[f].size()) {
            if (!face_line[f]) face_line[f] = ln;
            made[f][slot++].push_back(ln);
          }
        }
        // A face that makes fewer loops than it passes on (a miss) passes its in loops on.
        // The yarn of a loop passed on is where the face's loop is from now on.
        auto passes_on = [&](const LoopRef& r, const LoopRef& as) {
          for (auto& p : yarn_pairs) {
            if (p.a == r) p.a = as;
            if (p.b == r) p.b = as;
          }
        };
        for (std::size_t s = slot; s < made[f].size() && s < info[f].ins.size(); ++s) {
          const LoopRef r = info[f].ins[s];
          made[f][s] = made[r.face][r.slot];
          passes_on(r, LoopRef{f, static_cast<int>(s)});
        }
        // The hook lets go of the yarn end once a few stitches hold it, and
        // before the yarn turns a corner or jumps (then the next stitches
        // could be on the hook's side).
        const int width = std::max(1, info[f].outs);
        if (j + 1 == course.size() || j >= 3 || layout.on_front(slot_of[j + 1]) != layout.on_front(slot_of[j]) ||
            slot_of[j + 1] != slot_of[j] + width)
          release_hook(f);
        // A face whose only loop is a tuck (tuck, turn) keeps the loop below
        // it on the needle too: what it passes on is both.
        bool only_tucks = slot == 1 && made[f].size() == 1 && info[f].ins.size() == 1;
        for (const auto& l : parts[j].main) {
          const std::string op = l.substr(0, l.find(' '));
          if (forms_loop(op) && op != "tuck") only_tucks = false;
        }
        if (only_tucks) {
          const LoopRef r = info[f].ins[0];
          made[f][0].insert(made[f][0].begin(), made[r.face][r.slot].begin(), made[r.face][r.slot].end());
          passes_on(r, LoopRef{f, 0});
        }
      }
      for (std::size_t j = 0; j < course.size(); ++j)
        for (const auto& l : parts[j].post) line_face[out.put(l)] = course[j];
      release_hook(course.back());
      // The live cycle is now the course's loops and the ones it left, in slot order.
      {
        std::vector<std::pair<int, LoopRef>> by_slot;
        for (std::size_t i = 0; i < stays.size(); ++i) by_slot.push_back({stay_slot[i], stays[i]});
        for (std::size_t j = 0; j < course.size(); ++j) {
          const FaceId f = course[j];
          const auto& c = *info[f].code;
          for (int s = 0; s < info[f].outs; ++s) {
            const int loc = c.edges[out_slots[f][s]].loc;
            by_slot.push_back({slot_of[j] + info[f].anchor + (c.yarn == YarnDir::Left ? -loc : loc), LoopRef{f, s}});
          }
        }
        std::sort(by_slot.begin(), by_slot.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
        live.clear();
        at.clear();
        std::set<LoopRef> left(stays.begin(), stays.end());
        for (const auto& [slot, r] : by_slot) {
          if (bound.count(r)) continue;
          live.push_back(r);
          at[r] = layout.needle(slot);
        }
        for (const auto& [slot, r] : by_slot) {
          if (bound.count(r) || left.count(r)) continue;
          made_at[r] = at[r];
          // The yarn between this loop and the one its carrier made before,
          // from where that one is now if it is still on the needles (this
          // course's layout change may have moved it before the yarn went on).
          if (auto lm = last_made.find(carrier); lm != last_made.end()) {
            auto now = at.find(lm->second.first);
            const Needle pn = now != at.end() ? now->second : lm->second.second;
            yarn_pairs.push_back({lm->second.first, r, spacing(pn, at[r])});
          }
          last_made[carrier] = {r, at[r]};
        }
      }
      if (!rightwards) std::reverse(live.begin(), live.end());
      result.courses.push_back(cs);
      faces_done += course.size();
      if (!report(progress, static_cast<double>(faces_done) / static_cast<double>(nf), "scheduling"))
        return make_error(ErrorCode::Cancelled, "compile cancelled");
    }
    yarn_released[y] = released;
    // The yarn ends.
    if (ci + 1 == courses.size()) {
      // With bind-off ends, or while other loops on the needles are still to
      // be knit (a waste section can only come at the end), the yarn binds
      // off the ended loops first, each run of them round the cycle a chain
      // with a tail.
      std::vector<Needle> tails;
      bool others_wait = false;
      for (const auto& r : live) others_wait = others_wait || taken_ever.count(r);
      if ((options.secure_end == SecureEnd::BindOff || others_wait) && !live.empty()) {
        const std::size_t n = live.size();
        std::vector<char> ended(n);
        for (std::size_t i = 0; i < n; ++i) ended[i] = !taken_ever.count(live[i]);
        // Runs start after a loop still needed (anywhere, if none is).
        std::size_t start = 0;
        for (std::size_t i = 0; i < n; ++i)
          if (!ended[i]) start = (i + 1) % n;
        std::set<LoopRef> done;
        Needle from = last_made.count(carrier) ? last_made[carrier].second : at[live[start]];
        for (std::size_t i = 0; i < n;) {
          if (!ended[(start + i) % n]) {
            ++i;
            continue;
          }
          // A run of ended loops, cut where one cannot reach the next within
          // the racking limit (a wide tube edge), or where the chain's first
          // loop, moving on to the next, would stretch the yarn from the loop
          // made before it (still on its needle) beyond the machine's slack:
          // each part is a chain with its tail.
          std::vector<std::pair<LoopRef, Needle>> run;
          for (; i < n && ended[(start + i) % n]; ++i) {
            const LoopRef r = live[(start + i) % n];
            if (!run.empty() && !can_move(run.back().second, at[r])) break;
            if (!run.empty() && profile.slack_factor > 0) {
              // The chain knits its latest loop and moves the new loop onto
              // this one (or the needle across), the loops it has bound
              // hanging from it: the yarn from the first to the stitch made
              // before it (still on its needle), and from every hanging loop
              // to the loops made beside it that are still on needles, must
              // keep within slack.
              const Needle moving = run.back().second;
              if (run.size() == 1 &&
                  widest_chain_step(from, moving, at[r]) > slack_reach(profile.slack_factor, spacing(from, moving)))
                break;
              std::set<LoopRef> hanging;
              for (const auto& rn : run) hanging.insert(rn.first);
              bool stretches = false;
              for (const auto& p : yarn_pairs) {
                const bool a = hanging.count(p.a) > 0, b = hanging.count(p.b) > 0;
                if (a == b) continue;
                const LoopRef& other = a ? p.b : p.a;
                if (done.count(other) || !at.count(other)) continue;
                stretches = stretches || widest_chain_step(at[other], moving, at[r]) > slack_reach(profile.slack_factor, p.made);
              }
              // A step across the beds racks them, which stretches the yarn
              // between any two loops waiting on opposite beds.
              stretches = stretches || chain_step_racks_waiting_yarn(moving, at[r], [&](const LoopRef& q) -> std::optional<Needle> {
                            const auto it = at.find(q);
                            if (it == at.end() || hanging.count(q) || done.count(q)) return std::nullopt;
                            return it->second;
                          });
              if (stretches) break;
            }
            run.push_back({r, at[r]});
          }
          const Needle last = bind_off(run, from, run.back().second, carrier, options.bind_off_tail).needle;
          for (const auto& rn : run) done.insert(rn.first);
          result.bound_off += static_cast<int>(run.size());
          tails.push_back(last);
          from = last;
        }
        std::vector<LoopRef> still;
        for (const auto& r : live)
          if (!done.count(r)) still.push_back(r);
          else at.erase(r);
        live = std::move(still);
      }
      line_face[out.put((hook ? "outhook " : "out ") + carrier)] = walk.back();
      carriers_in_action.erase(carrier);
      for (const Needle t : tails) line_face[out.put("drop " + fmt_needle(t))] = walk.back();
    }
  }
  // Cables at the top (nothing knit above them) cross their loops before
  // the loops are secured.
  for (std::size_t f = 0; f < nf; ++f)
    if (info[f].cable && !cable_done[f])
      if (auto e = run_cable(static_cast<FaceId>(f))) return *e;
  // The last loops are secured.
  if (options.secure_end == SecureEnd::BindOff && !live.empty())
    return face_error(ErrorCode::Internal, live.front().face, "its loop is still on the needles after every yarn bound off its ended loops");
  {
    const bool hook = profile.has_hook;
    const auto& walk = yarns.back();
    std::vector<Needle> needles;
    for (const auto& r : live) needles.push_back(at[r]);
    std::sort(needles.begin(), needles.end(), [](Needle a, Needle b) {
      return a.bed != b.bed ? a.bed == Bed::Front : a.index < b.index;
    });
    needles.erase(std::unique(needles.begin(), needles.end()), needles.end());
    if (options.secure_end == SecureEnd::Waste && !needles.empty()) {
      line_face[out.put((hook ? "inhook " : "in ") + waste)] = walk.back();
      // The hook lets go of the waste yarn once a stitch holds it.
      bool waste_released = !hook;
      for (int c = 0; c < options.waste_courses; ++c) {
        bool knit_any = false;
        for (const auto& n : needles)
          if (n.bed == Bed::Front) line_face[out.put("knit + " + fmt_needle(n) + " " + waste)] = walk.back(), knit_any = true;
        if (!waste_released && knit_any) line_face[out.put("releasehook " + waste)] = walk.back(), waste_released = true;
        for (auto it = needles.rbegin(); it != needles.rend(); ++it)
          if (it->bed == Bed::Back) line_face[out.put("knit - " + fmt_needle(*it) + " " + waste)] = walk.back(), knit_any = true;
        if (!waste_released && knit_any) line_face[out.put("releasehook " + waste)] = walk.back(), waste_released = true;
      }
      line_face[out.put((hook ? "outhook " : "out ") + waste)] = walk.back();
    }
    for (const auto& n : needles) line_face[out.put("drop " + fmt_needle(n))] = walk.back();
  }

  // --- the proof ------------------------------------------------------------------
  auto stats = prove(out.text, profile, info, yarns, rec);
  if (!stats) return stats.error();
  result.text = std::move(out.text);
  result.stats = *stats;
  result.min_needle = min_needle_used;
  result.max_needle = max_needle_used;
  return result;
}

}  // namespace

Expected<CompileResult> compile(const stitchmesh::StitchMesh& mesh, const stitchmesh::FaceLibrary& lib,
                                const knitout::MachineProfile& profile, const CompileOptions& options,
                                const Progress& progress) {
  if (options.branch_balance.empty())
    return make_error(ErrorCode::InvalidArgument, "compile: CompileOptions::branch_balance lists no weight");
  std::optional<Error> first;
  for (std::size_t i = 0; i < options.branch_balance.size(); ++i) {
    Progress attempt = progress;
    if (i > 0 && progress)
      attempt = [&](double f, std::string_view what) {
        return progress(f, std::string(what) + " (again, branches held nearer balanced)");
      };
    auto r = compile_once(mesh, lib, profile, options, attempt, options.branch_balance[i]);
    if (r) r->branch_balance = options.branch_balance[i];
    // Only a dead end of the schedule is worth another try; bad input,
    // cancellation and the proof's refusals end here.
    if (r || r.error().code != ErrorCode::Unsupported) return r;
    if (!first) first = r.error();
    else first->message += "; again with branches held nearer balanced: " + r.error().message;
  }
  return *first;
}

}  // namespace knitd::schedule
