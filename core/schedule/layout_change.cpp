// Layout changes between courses; see layout_change.hpp.
#include "core/schedule/layout_change.hpp"

#include <algorithm>
#include <cstdlib>
#include <map>
#include <numeric>
#include <optional>
#include <set>
#include <string>
#include <utility>

namespace knitd::schedule {

namespace {

// Appends plan b to plan a.
void append_plan(TransferPlan& a, const TransferPlan& b) {
  a.steps.insert(a.steps.end(), b.steps.begin(), b.steps.end());
  a.transfers += b.transfers;
  a.passes += b.passes;
  a.racks += b.racks;
}

// Whether no needle holds more loops than the machine allows (limits.held
// counts a loop a turn tucked on as two) at any step of `plan` from `from`.
// The planner's search keeps to that; routes built rather than searched
// (shift_slot_by_slot), and the stack order's mending, are checked with this.
bool holds_fit(const TransferPlan& plan, const std::vector<Needle>& from, const PlanLimits& limits) {
  if (limits.max_held == INT_MAX) return true;
  using Key = std::pair<int, int>;
  auto key = [](Needle n) { return Key{static_cast<int>(n.bed), n.index}; };
  std::map<Key, int> count;
  for (std::size_t i = 0; i < from.size(); ++i) count[key(from[i])] += limits.held.empty() ? 1 : limits.held[i];
  for (const auto& st : plan.steps) {
    auto src = count.find(key(st.from));
    if (src == count.end()) continue;
    const int moving = src->second;
    src->second = 0;
    if ((count[key(st.to)] += moving) > limits.max_held) return false;
  }
  return true;
}

// `plan` from `from` with every (lower, upper) pair of `rules` that it stacks
// left with upper on top: where the lower loop would arrive onto the upper
// one, the upper loop first goes across to a holder on the other side (the
// needle or slider facing its needle at that step's racking, or, if it has
// not moved since the start, the one straight across at racking 0 before
// the plan), which must be free from then on, and comes back onto the lower
// loop after the last step. nullopt when some pair cannot be mended so; the
// plan's slack is the caller's to check again.
std::optional<TransferPlan> mend_stack_order(const TransferPlan& plan, const std::vector<Needle>& from,
                                             const std::vector<std::pair<int, int>>& rules, const PlanLimits& limits) {
  using Key = std::pair<int, int>;
  auto key = [](Needle n) { return Key{static_cast<int>(n.bed), n.index}; };
  std::map<Key, std::vector<int>> held;
  for (int i = 0; i < static_cast<int>(from.size()); ++i) held[key(from[i])].push_back(i);
  std::vector<TransferStep> steps, after;
  std::set<Key> parked;
  for (std::size_t k = 0; k < plan.steps.size(); ++k) {
    const TransferStep& st = plan.steps[k];
    std::vector<int> moving = held[key(st.from)];
    auto& dst = held[key(st.to)];
    for (const auto& [lo, hi] : rules) {
      if (from[lo] == from[hi]) continue;  // stacked from the start: their order is given
      if (std::find(moving.begin(), moving.end(), lo) == moving.end() || std::find(dst.begin(), dst.end(), hi) == dst.end()) continue;
      if (dst.size() != 1) return std::nullopt;  // the top loop is not alone there
      // Where it waits: the needle or slider facing st.to at this racking,
      // on the other side, or, if it has sat on st.to since the start, the
      // one straight across, from the very beginning at racking 0. The
      // holder must be free from then on.
      const bool front = knitout::is_front_side(st.to.bed);
      auto free_from = [&](Needle h, std::size_t q0) {
        if (!within_limits(limits, h) || !held[key(h)].empty() || parked.count(key(h))) return false;
        if (knitout::is_slider(h.bed) && !limits.sliders) return false;
        for (std::size_t q = q0; q < plan.steps.size(); ++q)
          if (key(plan.steps[q].from) == key(h) || key(plan.steps[q].to) == key(h)) return false;
        for (const auto& n : from)
          if (q0 == 0 && key(n) == key(h)) return false;
        return true;
      };
      for (std::size_t q = k + 1; q < plan.steps.size(); ++q)
        if (key(plan.steps[q].from) == key(st.to)) return std::nullopt;  // the lower loop moves on
      const int facing = front ? st.to.index - st.racking : st.to.index + st.racking;
      std::optional<TransferStep> out_of_way;
      for (Bed b : front ? std::vector<Bed>{Bed::Back, Bed::BackSlider} : std::vector<Bed>{Bed::Front, Bed::FrontSlider})
        if (!out_of_way && free_from(Needle{b, facing}, k)) out_of_way = TransferStep{st.to, Needle{b, facing}, st.racking};
      bool since_start = from[hi] == st.to;
      for (std::size_t q = 0; q < k && since_start; ++q)
        since_start = !(key(plan.steps[q].from) == key(st.to) || key(plan.steps[q].to) == key(st.to));
      bool at_start = false;
      if (!out_of_way && since_start)
        for (Bed b : front ? std::vector<Bed>{Bed::Back, Bed::BackSlider} : std::vector<Bed>{Bed::Front, Bed::FrontSlider})
          if (!out_of_way && free_from(Needle{b, st.to.index}, 0)) out_of_way = TransferStep{st.to, Needle{b, st.to.index}, 0}, at_start = true;
      if (!out_of_way) return std::nullopt;
      const Needle aside = out_of_way->to;
      if (at_start) steps.insert(steps.begin(), *out_of_way);
      else steps.push_back(*out_of_way);
      after.push_back({aside, st.to, out_of_way->racking});
      held[key(aside)] = {hi};
      parked.insert(key(aside));
      dst.clear();
    }
    steps.push_back(st);
    auto& d2 = held[key(st.to)];
    for (int i : moving) d2.push_back(i);
    held[key(st.from)].clear();
  }
  if (after.empty()) return plan;
  // The loops come back grouped by racking and side, so they take as few
  // passes as they can (each lands on its own lower loop; order among them
  // does not matter).
  std::stable_sort(after.begin(), after.end(), [](const TransferStep& x, const TransferStep& y) {
    return std::make_pair(x.racking, knitout::is_front_side(x.from.bed)) < std::make_pair(y.racking, knitout::is_front_side(y.from.bed));
  });
  steps.insert(steps.end(), after.begin(), after.end());
  TransferPlan out;
  out.steps = std::move(steps);
  out.transfers = static_cast<int>(out.steps.size());
  out.passes = count_transfer_passes(out.steps);
  int racks = 0, cur = 0;
  for (const auto& st : out.steps)
    if (st.racking != cur) ++racks, cur = st.racking;
  out.racks = racks + (cur != 0 ? 1 : 0);
  if (!keeps_stack_order(out, from, rules)) return std::nullopt;
  return out;
}

// Moves loops within their beds one slot (kPitch needles) per stage, built
// directly rather than searched: a layer's loops that move collapse onto the
// free needles across from them (half gauge keeps those free), the bed racks
// by one slot either way, and they come back one slot over; then the other
// layer. Each stage racks by one slot at most, so yarn stretches by at most
// that much. Fails (Unsupported) when a needle across is taken or a loop
// would land on one that is not its goal's.
Expected<TransferPlan> shift_slot_by_slot(const std::vector<Needle>& from, const std::vector<Needle>& to,
                                          const PlanLimits& limits) {
  std::vector<Needle> at = from;
  TransferPlan plan;
  auto key = [](Needle n) { return std::make_pair(static_cast<int>(n.bed), n.index); };
  auto fail = [](const std::string& m) { return make_error(ErrorCode::Unsupported, "slot-by-slot shift: " + m); };
  for (int guard = 0; at != to; ++guard) {
    if (guard > 64) return fail("too many stages");
    for (Bed layer : {Bed::Front, Bed::Back}) {
      const Bed other = layer == Bed::Front ? Bed::Back : Bed::Front;
      std::map<std::pair<int, int>, std::vector<std::size_t>> held;
      for (std::size_t i = 0; i < at.size(); ++i) held[key(at[i])].push_back(i);
      // Which loops of this layer move, and by how much (one slot at most).
      std::vector<std::pair<std::size_t, int>> moving;
      for (std::size_t i = 0; i < at.size(); ++i)
        if (at[i].bed == layer && to[i].bed == layer && at[i].index != to[i].index)
          moving.push_back({i, std::clamp(to[i].index - at[i].index, -kPitch, kPitch)});
      if (moving.empty()) continue;
      // Collapse: each moving needle's loops go straight across at racking 0.
      std::set<std::pair<int, int>> done;
      for (const auto& [i, d] : moving) {
        const Needle src = at[i];
        if (done.count(key(src))) continue;
        done.insert(key(src));
        const Needle across{other, src.index};
        if (held.count(key(across)) && !held[key(across)].empty()) return fail("the needle across from " + knitout::to_string(src) + " is taken");
        for (std::size_t j : held[key(src)]) {
          auto it = std::find_if(moving.begin(), moving.end(), [&](const auto& m) { return m.first == j; });
          if (it == moving.end() || it->second != d) return fail("loops stacked on " + knitout::to_string(src) + " would part");
        }
        plan.steps.push_back({src, across, 0});
        auto& dst = held[key(across)];
        for (std::size_t j : held[key(src)]) at[j] = across, dst.push_back(j);
        held[key(src)].clear();
      }
      // Return one slot over: racking R puts the loops R needles further
      // along (front: b n -> f n+R; back: f n -> b n-R).
      for (int d : {kPitch, -kPitch, 1, -1}) {
        const int r = layer == Bed::Front ? d : -d;
        if (std::abs(r) > limits.max_racking) return fail("racking " + std::to_string(r) + " is beyond the machine");
        std::set<std::pair<int, int>> back_done;
        for (const auto& [i, di] : moving) {
          if (di != d) continue;
          const Needle src = at[i];
          if (back_done.count(key(src))) continue;
          back_done.insert(key(src));
          const Needle dst{layer, layer == Bed::Front ? src.index + r : src.index - r};
          if (!within_limits(limits, dst)) return fail("a loop would leave the bed");
          for (std::size_t j : held[key(dst)])
            if (!(to[j] == to[i])) return fail("a loop would land on " + knitout::to_string(dst) + ", held by another");
          plan.steps.push_back({src, dst, r});
          auto& hd = held[key(dst)];
          for (std::size_t j : held[key(src)]) at[j] = dst, hd.push_back(j);
          held[key(src)].clear();
        }
      }
      // Loops that moved by less than a slot (odd offsets) or not at all this stage.
      for (const auto& [i, d] : moving)
        if (at[i].bed != layer) return fail("a loop moves by an odd number of needles");
    }
  }
  plan.transfers = static_cast<int>(plan.steps.size());
  // Passes and racks, as the planner counts them.
  int racking = 0;
  for (std::size_t k = 0; k < plan.steps.size(); ++k) {
    const auto& st = plan.steps[k];
    const bool new_pass = k == 0 || st.racking != plan.steps[k - 1].racking ||
                          knitout::is_slider(st.from.bed) != knitout::is_slider(plan.steps[k - 1].from.bed) ||
                          (st.from.bed == Bed::Front) != (plan.steps[k - 1].from.bed == Bed::Front);
    plan.passes += new_pass;
    if (st.racking != racking) ++plan.racks, racking = st.racking;
  }
  if (racking != 0) ++plan.racks;
  return plan;
}

}  // namespace

std::vector<Needle> needles_of(const TubeLayout& L) {
  std::vector<Needle> v;
  v.reserve(static_cast<std::size_t>(std::max(0, L.k)));
  for (int s = 0; s < L.k; ++s) v.push_back(L.needle(s));
  return v;
}

namespace {

// The balanced (or nearly balanced) tube layout of where.size() slots, one
// loop per slot in cycle order, nearest to `where`. With `slide`, a layout
// that would leave the limits' ranges slides along the bed, slot by slot,
// until it fits (a branch beside another's loops).
std::optional<TubeLayout> nearest_tube(const std::vector<Needle>& where, bool rightwards, const PlanLimits& limits,
                                       int max_layer_difference = 1 << 20, bool slide = false,
                                       const std::function<bool(const std::vector<Needle>&)>& acceptable = {}) {
  const int k = static_cast<int>(where.size());
  std::optional<TubeLayout> best;
  std::vector<int> d(where.size());
  // A layer's needles lie between its first and last, so its two ends say
  // whether all lie inside the limits.
  auto inside = [&](const TubeLayout& t) {
    const int back = t.k - t.front;
    if (t.front > 0 && (!within_limits(limits, {Bed::Front, kPitch * t.off_front}) ||
                        !within_limits(limits, {Bed::Front, kPitch * (t.off_front + t.front - 1)})))
      return false;
    return back <= 0 || (within_limits(limits, {Bed::Back, kPitch * t.off_back + 1}) &&
                         within_limits(limits, {Bed::Back, kPitch * (t.off_back + back - 1) + 1}));
  };
  for (int dF = -3; dF <= 3; ++dF) {
    const int F = (k + 1) / 2 + dF;
    if (F < 1 || F >= k || std::abs(F - (k - F)) > max_layer_difference) continue;
    const int extra = F - (k - F);
    std::vector<int> aligns = {extra / 2, (extra + (extra > 0 ? 1 : -1)) / 2, 0, extra};
    std::sort(aligns.begin(), aligns.end());
    aligns.erase(std::unique(aligns.begin(), aligns.end()), aligns.end());
    for (int rot = 0; rot < k; ++rot)
      for (int align : aligns) {
        TubeLayout L;
        L.k = k;
        L.front = F;
        L.rotation = rot;
        L.rightwards = rightwards;
        L.off_back = align;
        for (int i = 0; i < k; ++i) d[i] = where[i].index / kPitch - L.needle(i).index / kPitch;
        std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
        L.off_front = d[d.size() / 2];
        L.off_back = L.off_front + align;
        for (int s = 1; slide && !inside(L) && s <= 2 * k; ++s) {
          const int step = s % 2 ? (s + 1) / 2 : -(s / 2);
          TubeLayout t = L;
          t.off_front += step;
          t.off_back += step;
          if (inside(t)) L = t;
        }
        if (!inside(L)) continue;
        if (acceptable && !acceptable(needles_of(L))) continue;
        L.cost = 0;  // how far the layout is from where the loops are
        for (int i = 0; i < k; ++i) L.cost += slot_move_cost(where[i], L.needle(i));
        if (!best || L.cost < best->cost) best = L;
      }
  }
  return best;
}

}  // namespace

std::vector<BranchRoll> merge_rolls(const std::vector<std::uint32_t>& live_branch, const std::vector<std::size_t>& take_pos,
                                    const std::vector<std::uint32_t>& take_branch) {
  const std::size_t n = live_branch.size(), m = take_pos.size();
  if (m != take_branch.size() || n == 0 || m == 0) return {};
  std::vector<std::size_t> starts;  // where each arc of one branch begins in the cycle
  for (std::size_t i = 0; i < n; ++i)
    if (live_branch[i] != live_branch[(i + n - 1) % n]) starts.push_back(i);
  std::vector<std::size_t> runs;  // where each run of one branch begins in the course
  for (std::size_t i = 0; i < m; ++i)
    if (take_branch[i] != take_branch[(i + m - 1) % m]) runs.push_back(i);
  if (starts.size() != 2 || runs.size() != 2) return {};
  std::vector<BranchRoll> rolls;
  for (std::size_t a = 0; a < 2; ++a) {
    const std::size_t begin = starts[a], len = (starts[1 - a] + n - begin) % n;
    const std::size_t run = take_branch[runs[0]] == live_branch[begin] ? runs[0] : runs[1];
    if (take_branch[run] != live_branch[begin]) return {};
    const std::size_t run_end = run == runs[0] ? runs[1] : runs[0];  // one past its last take, cyclically
    auto in_arc = [&](std::size_t p) -> std::optional<std::size_t> {
      if (p >= n) return std::nullopt;
      const std::size_t q = (p + n - begin) % n;
      return q < len ? std::optional<std::size_t>(q) : std::nullopt;
    };
    const auto first = in_arc(take_pos[run]), last = in_arc(take_pos[(run_end + m - 1) % m]);
    if (!first || !last) return {};
    // The arc may start anywhere after the run's last loop up to its first
    // (the loops between are left by the course); no roll if it does now,
    // else the shortest.
    std::optional<int> best;
    bool none_needed = false;
    for (std::size_t d = (*last + 1) % len;; d = (d + 1) % len) {
      const int signed_d = d <= len / 2 ? static_cast<int>(d) : static_cast<int>(d) - static_cast<int>(len);
      none_needed = none_needed || d == 0;
      if (!best || std::abs(signed_d) < std::abs(*best)) best = signed_d;
      if (d == *first) break;
    }
    if (!none_needed) rolls.push_back({begin, len, *best});
  }
  return rolls;
}

std::optional<TubeLayout> nearest_tube_layout(const std::vector<Needle>& where, bool rightwards, const PlanLimits& limits) {
  return nearest_tube(where, rightwards, limits, 1, true);
}

namespace {

// A big change of layout (a tube that must roll many slots round itself, as
// when a branch's loops have to wrap the corner it closes beside) is beyond
// the planner's search in one go, but the tube can get there through whole
// tube layouts, each a step of one slot from the last: the tube rolls by one,
// or its front or back layer shifts by one, or one corner loop goes round.
// Loops keep their order round the tube, neighbours stay within slack, and
// each step is a small plan. `order` lists the loops in the order they sit
// round the tube now, which the steps keep. The walk goes from the whole
// layout nearest START to the one nearest END; the way there from START and
// the last step to END (in the course's own order, where decreases stack
// loops consecutive in it) are planned like any other layout change. A
// branch rolled beside another (per-bed ranges) may start from its part of a
// wider tube, whose corners are as wide as that tube's: there each pair is
// held to its own slack reference, not the least any pair has.
//
// With `close_first`, START is taken as a whole layout with empty slots
// where loops lie apart on a bed (a column that ended there), and the empty
// slots close and END's stacks (decreases) are made on the way, one a step,
// each to the nearest whole layout of one slot fewer in which no loop moves
// more than a slot; the walk then goes on with stacked loops moving as one.
// A tube that narrows by many gaps or decreases on one side while it rolls
// (both halves of a layer closing in) is too much for one step at either
// end of the walk.
Expected<TransferPlan> roll_through_tube_layouts(const std::vector<Needle>& from, const std::vector<Needle>& to,
                                                 const std::vector<std::size_t>& order, bool rightwards,
                                                 const PlanLimits& limits, bool close_first) {
  auto fail = [](const std::string& m) { return make_error(ErrorCode::Unsupported, "staged roll: " + m); };
  const std::size_t n = from.size();
  if (n < 4 || order.size() != n) return fail("too few loops");
  std::vector<Needle> from_o, to_o, ref_o;
  std::vector<int> held_o;
  for (std::size_t i : order) {
    from_o.push_back(from[i]);
    to_o.push_back(to[i]);
    if (limits.slack_reference.size() == n) ref_o.push_back(limits.slack_reference[i]);
    if (limits.held.size() == n) held_o.push_back(limits.held[i]);
  }
  const int reach = limits.slack * std::max(1, limits.unit);  // the least slack any pair has
  // Beside another branch (per-bed ranges) each pair may stretch as far as
  // its slack reference lets it, and layouts slide to keep to their side.
  const bool beside = bed_range_narrowed(limits);
  // The loops sit in slots, those of one slot consecutive round the tube:
  // slot_of[i] for loop i (round order). A layout gives each slot a needle.
  std::vector<int> slot_of(n);
  std::iota(slot_of.begin(), slot_of.end(), 0);
  auto slots_in = [](const std::vector<int>& so) { return so.empty() ? 0 : so.back() + 1; };
  auto expand = [&](const std::vector<Needle>& v, const std::vector<int>& so) {
    std::vector<Needle> w(n);
    for (std::size_t i = 0; i < n; ++i) w[i] = v[so[i]];
    return w;
  };
  // How far neighbours i and j = i + 1 may lie apart.
  auto pair_reach = [&](std::size_t i, std::size_t j) {
    if (beside && ref_o.size() == n) return limits.slack * std::max(limits.unit, std::abs(ref_o[i].index - ref_o[j].index));
    return reach;
  };
  // Whether a loop goes from `a` to `b` within one slot (a corner loop: to the needle diagonally across).
  auto within_a_slot = [](Needle a, Needle b) { return std::abs(b.index - a.index) <= (b.bed == a.bed ? kPitch : kPitch + 1); };
  // Whether slot needles `v` fit the limits and keep neighbouring slots within slack.
  auto fits_slots = [&](const std::vector<Needle>& v, const std::vector<int>& so) {
    const std::size_t k = v.size();
    for (std::size_t g = 0; g < k; ++g)
      if (!within_limits(limits, v[g])) return false;
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t j = (i + 1) % n;
      if (so[i] == so[j]) continue;
      if (std::abs(v[so[i]].index - v[so[j]].index) > pair_reach(i, j)) return false;
    }
    return true;
  };
  // Where each slot's loops are (its first loop's needle).
  auto slot_needles = [&](const std::vector<Needle>& w, const std::vector<int>& so) {
    std::vector<Needle> v(slots_in(so));
    for (std::size_t i = n; i-- > 0;) v[so[i]] = w[i];
    return v;
  };
  // The stages, loop by loop (round order).
  std::vector<std::vector<Needle>> stages;
  std::optional<TubeLayout> start;
  if (!close_first) {
    start = nearest_tube(from_o, rightwards, limits, 1 << 20, beside,
                         [&](const std::vector<Needle>& v) { return fits_slots(v, slot_of); });
  } else {
    // START as a whole layout with empty slots where its loops lie apart on
    // a bed (the loops of a column that ended there were bound off).
    int k0 = 0;
    std::vector<Needle> where;
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t j = (i + 1) % n;
      slot_of[i] = k0;
      where.push_back(from_o[i]);
      ++k0;
      if (j != 0 && from_o[j] == from_o[i]) {
        --k0, where.pop_back();  // stacked already: one slot
        continue;
      }
      if (from_o[j].bed != from_o[i].bed) continue;
      const int gap = std::abs(from_o[j].index - from_o[i].index) / kPitch - 1;
      const int dir = from_o[j].index > from_o[i].index ? kPitch : -kPitch;
      for (int e = 1; e <= gap; ++e) where.push_back({from_o[i].bed, from_o[i].index + e * dir}), ++k0;
    }
    if (static_cast<int>(where.size()) != k0) return fail("the loops' slots do not add up");
    start = nearest_tube(where, rightwards, limits, 1 << 20, beside);
  }
  if (!start) return fail("no whole tube layout near the loops fits the bed and keeps slack");
  TubeLayout cur = *start;
  stages.push_back(expand(needles_of(cur), slot_of));
  if (close_first) {
    // END's slots: loops stacked there are consecutive round the tube, not across loop 0.
    std::vector<int> end_slot(n, 0);
    for (std::size_t i = 1; i < n; ++i) end_slot[i] = end_slot[i - 1] + (to_o[i] == to_o[i - 1] ? 0 : 1);
    if (to_o[0] == to_o[n - 1]) return fail("a decrease stacks the first loop round the tube with the last");
    {
      std::set<std::pair<int, int>> seen;
      for (std::size_t i = 0; i < n; ++i)
        if ((i == 0 || end_slot[i] != end_slot[i - 1]) && !seen.insert({static_cast<int>(to_o[i].bed), to_o[i].index}).second)
          return fail("a decrease takes loops that are not neighbours round the tube");
      for (std::size_t i = 1; i < n; ++i)
        if (slot_of[i] == slot_of[i - 1] && end_slot[i] != end_slot[i - 1]) return fail("loops stacked at the start part");
    }
    if (cur.k == slots_in(end_slot)) return fail("no decreases or gaps to close first");
    // One slot fewer at a time: an empty slot closes, or a decrease's second
    // loop goes onto the first; no loop moves more than a slot, and no pair
    // of neighbours grows apart beyond slack or what it already is.
    while (cur.k > slots_in(end_slot)) {
      const auto& here = stages.back();
      std::vector<int> used(cur.k, 0);
      for (int so : slot_of) ++used[so];
      std::optional<TubeLayout> best;
      std::vector<int> best_slots;
      for (int gone = 1; gone < cur.k; ++gone) {
        // Slot `gone` goes: empty, or its loops (all stacking with the slot before's) join that one.
        if (used[gone]) {
          const std::size_t first = std::find(slot_of.begin(), slot_of.end(), gone) - slot_of.begin();
          if (first == 0 || slot_of[first - 1] != gone - 1 || end_slot[first] != end_slot[first - 1]) continue;
        }
        std::vector<int> so = slot_of;
        for (int& x : so)
          if (x >= gone) --x;
        std::vector<Needle> where = needles_of(cur);
        where.erase(where.begin() + gone);
        auto moves_a_slot = [&](const std::vector<Needle>& v) {
          for (std::size_t i = 0; i < n; ++i) {
            if (!within_a_slot(here[i], v[so[i]])) return false;
            const std::size_t j = (i + 1) % n;
            if (so[i] == so[j]) continue;
            if (std::abs(v[so[i]].index - v[so[j]].index) > std::max(pair_reach(i, j), std::abs(here[i].index - here[j].index)))
              return false;
          }
          return true;
        };
        auto L = nearest_tube(where, rightwards, limits, 1 << 20, beside, moves_a_slot);
        if (L && (!best || L->cost < best->cost)) best = L, best_slots = so;
      }
      if (!best) return fail("no gap or decrease can be closed within a step of one slot");
      cur = *best;
      slot_of = best_slots;
      stages.push_back(expand(needles_of(cur), slot_of));
    }
    if (slot_of != end_slot) return fail("the slots closed do not make END's");
  }
  auto fits = [&](const std::vector<Needle>& v) { return fits_slots(v, slot_of); };
  auto goal = nearest_tube(slot_needles(to_o, slot_of), rightwards, limits, 1 << 20, beside, fits);
  if (!goal) return fail("no whole tube layout near the loops fits the bed and keeps slack");
  // Each step changes each of the four parameters by at most one while no
  // loop moves more than a slot (a corner loop: to the needle diagonally
  // across), and brings the tube nearer its goal: the bed split and the
  // rotation count four times an offset, so an offset may step away for a
  // while to keep the tube's edges close while the split or rotation moves.
  const int k = cur.k;
  auto rot_dist = [&](int a, int b) {
    const int d = ((b - a) % k + k) % k;
    return std::min(d, k - d);
  };
  auto remaining = [&](const TubeLayout& L) {
    return 4 * (std::abs(L.front - goal->front) + rot_dist(L.rotation, goal->rotation)) + std::abs(L.off_front - goal->off_front) +
           std::abs(L.off_back - goal->off_back);
  };
  const auto goal_needles = needles_of(*goal);
  for (int guard = 0; needles_of(cur) != goal_needles; ++guard) {
    if (guard > 8 * k + 64) return fail("too many steps");
    const auto here = needles_of(cur);
    std::optional<TubeLayout> best;
    int best_left = remaining(cur);
    for (int dF = -1; dF <= 1; ++dF)
      for (int dR = -1; dR <= 1; ++dR)
        for (int dOf = -1; dOf <= 1; ++dOf)
          for (int dOb = -1; dOb <= 1; ++dOb) {
            TubeLayout L = cur;
            L.front += dF;
            L.rotation = ((L.rotation + dR) % k + k) % k;
            L.off_front += dOf;
            L.off_back += dOb;
            if (L.front < 1 || L.front >= k) continue;
            const int left = remaining(L);
            if (left >= best_left) continue;
            const auto v = needles_of(L);
            bool ok = fits(v);
            for (int i = 0; i < k && ok; ++i) ok = within_a_slot(here[i], v[i]);
            if (ok) best = L, best_left = left;
          }
    if (!best) return fail("no step of one slot brings the tube nearer its goal");
    cur = *best;
    stages.push_back(expand(needles_of(cur), slot_of));
  }
  auto always = [](const TransferPlan&) { return true; };
  auto in_course_order = [&](const std::vector<Needle>& v) {
    std::vector<Needle> w(n);
    for (std::size_t j = 0; j < n; ++j) w[order[j]] = v[j];
    return w;
  };
  // The same limits for the loops in round order (the slack reference and
  // the stack rules follow the loops).
  PlanLimits round_limits = limits;
  round_limits.slack_reference = ref_o;
  round_limits.held = held_o;
  {
    std::vector<int> place(n);
    for (std::size_t j = 0; j < n; ++j) place[order[j]] = static_cast<int>(j);
    for (auto& [lo, hi] : round_limits.stack_above) lo = place[lo], hi = place[hi];
    for (auto& sp : round_limits.also_neighbours) sp.a = place[sp.a], sp.b = place[sp.b];
  }
  PlanLimits quick = round_limits;
  quick.max_work = std::min(limits.max_work, limits.quick_work);
  std::vector<std::size_t> identity(n);
  std::iota(identity.begin(), identity.end(), std::size_t{0});
  // Onto or off a whole layout, as any layout change: with the loops in the
  // course's order first, else in their order round the tube (where the
  // course takes them in another order, its neighbours are not the tube's).
  auto change = [&](const std::vector<Needle>& a_o, const std::vector<Needle>& b_o) -> Expected<TransferPlan> {
    auto p = plan_layout_change(in_course_order(a_o), in_course_order(b_o), order, rightwards, limits, always, false);
    if (p) return p;
    auto q = plan_layout_change(a_o, b_o, identity, rightwards, round_limits, always, false);
    return q ? q : p;
  };
  TransferPlan all;
  {
    auto p = change(from_o, stages.front());
    if (!p) return fail("to the first whole layout: " + p.error().message);
    append_plan(all, *p);
  }
  for (std::size_t s = 0; s + 1 < stages.size(); ++s) {
    auto p = plan_cycle_transfers(stages[s], stages[s + 1], quick);
    if (!p) return fail("step " + std::to_string(s) + ": " + p.error().message);
    append_plan(all, *p);
  }
  auto p = change(stages.back(), to_o);
  if (!p) return fail("last step: " + p.error().message);
  append_plan(all, *p);
  return all;
}

}  // namespace

// Plans the move from one layout to the next. The planner's search grows
// fast with the number of distinct moves, so when one plan is too hard the
// move is made in stages, each of which it finds quickly: one layer at a
// time, and each layer in steps of at most `step` needles.
namespace {
Expected<TransferPlan> plan_layout_change_in_place(const std::vector<Needle>& from, const std::vector<Needle>& to,
                                                   const std::vector<std::size_t>& order, bool rightwards,
                                                   const PlanLimits& limits,
                                                   const std::function<bool(const TransferPlan&)>& accept_plan,
                                                   bool staged_roll);
}  // namespace

Expected<TransferPlan> plan_layout_change(const std::vector<Needle>& from, const std::vector<Needle>& to,
                                          const std::vector<std::size_t>& order, bool rightwards,
                                          const PlanLimits& limits,
                                          const std::function<bool(const TransferPlan&)>& accept_plan, bool staged_roll) {
  // Leaning decreases: plan the move as if the stack order were free, then
  // mend the plan where a decrease's loops would stack the wrong way up (the
  // loop meant for the bottom arriving onto the one meant for the top): the
  // top loop steps across, out of the way, just before, and comes back onto
  // the other loop at the end. Only where the planner cannot be mended does
  // it search for an arrival order itself.
  if (!limits.stack_above.empty()) {
    PlanLimits free_order = limits;
    free_order.stack_above.clear();
    auto mended_ok = [&](const TransferPlan& p) {
      auto m = mend_stack_order(p, from, limits.stack_above, limits);
      return m && holds_fit(*m, from, limits) && accept_plan(*m);
    };
    auto plain = plan_layout_change_in_place(from, to, order, rightwards, free_order, mended_ok, staged_roll);
    if (plain)
      if (auto m = mend_stack_order(*plain, from, limits.stack_above, limits)) return *m;
  }
  return plan_layout_change_in_place(from, to, order, rightwards, limits, accept_plan, staged_roll);
}

namespace {

Expected<TransferPlan> plan_layout_change_in_place(const std::vector<Needle>& from, const std::vector<Needle>& to,
                                                   const std::vector<std::size_t>& order, bool rightwards,
                                                   const PlanLimits& limits,
                                                   const std::function<bool(const TransferPlan&)>& accept_plan,
                                                   bool staged_roll) {
  // Whatever a stage builds, no loop may leave the limits' ranges (a branch
  // rolling beside another keeps to its own side, bed by bed).
  auto accept = [&](const TransferPlan& plan) {
    for (const auto& st : plan.steps)
      if (!within_limits(limits, st.from) || !within_limits(limits, st.to)) return false;
    return holds_fit(plan, from, limits) && accept_plan(plan);
  };
  PlanLimits quick = limits;
  quick.max_work = std::min(limits.max_work, limits.quick_work);
  // Every stage keeps slack against the same reference (where the loops were
  // made, or else where they started), so stages cannot stretch yarn step by step.
  if (quick.slack_reference.size() != from.size()) quick.slack_reference = from;
  auto direct = plan_cycle_transfers(from, to, quick);
  if (direct && accept(*direct)) return direct;
  if (!direct && direct.error().code != ErrorCode::Unsupported) return direct;
  // Loops that change beds (a roll at the tube's corners) go first, straight
  // across at racking 0 where the needle across is free (half gauge leaves
  // it so); the rest is then a move within each bed.
  std::vector<Needle> start = from;
  TransferPlan rolled;
  {
    std::set<std::pair<int, int>> used;
    for (const auto& n : from) used.insert({static_cast<int>(n.bed), n.index});
    std::vector<Needle> mid = from;
    bool any = false, ok = true;
    for (std::size_t i = 0; i < from.size(); ++i) {
      if (from[i].bed == to[i].bed) continue;
      const Needle across{from[i].bed == Bed::Front ? Bed::Back : Bed::Front, from[i].index};
      if (used.count({static_cast<int>(across.bed), across.index}) || !within_limits(limits, across)) ok = false;
      mid[i] = across;
      any = true;
    }
    if (any && ok) {
      auto r = plan_cycle_transfers(from, mid, quick);
      if (r) {
        rolled = *r;
        start = mid;
      }
    }
  }
  bool no_roll = true;
  for (std::size_t i = 0; i < from.size(); ++i) no_roll = no_roll && start[i].bed == to[i].bed;
  if (no_roll) {
    // Orders of layers: both together (corners move as one), or one then the other.
    const std::vector<std::vector<int>> orders = {{2}, {0, 1}, {1, 0}};  // 0 front, 1 back, 2 both
    for (int step : {2 * kPitch, kPitch, 1 << 20, 4 * kPitch}) {
      for (const auto& order : orders) {
        TransferPlan all = rolled;
        std::vector<Needle> at = start;
        bool ok = true;
        for (int layer : order) {
          while (ok && at != to) {
            // The next stage: these loops each go at most `step` closer to their goal.
            std::vector<Needle> next = at;
            bool moved = false;
            for (std::size_t i = 0; i < at.size(); ++i) {
              if (layer != 2 && (at[i].bed == Bed::Front) != (layer == 0)) continue;
              const int d = std::clamp(to[i].index - at[i].index, -step, step);
              next[i].index += d;
              moved = moved || d != 0;
            }
            if (!moved) break;
            // Stages must not stack loops that part later: keep to the goal's stacks.
            std::map<std::pair<int, int>, int> goal_of;
            for (std::size_t i = 0; i < next.size() && ok; ++i) {
              auto key = std::make_pair(static_cast<int>(next[i].bed), next[i].index);
              const int goal = to[i].index * 2 + (to[i].bed == Bed::Front ? 0 : 1);
              auto [it, fresh] = goal_of.emplace(key, goal);
              ok = fresh || it->second == goal;
            }
            if (!ok) break;
            auto p = plan_cycle_transfers(at, next, quick);
            if (!p) {
              ok = false;
              break;
            }
            append_plan(all, *p);
            at = next;
          }
        }
        if (ok && at == to && accept(all)) return all;
      }
    }
  }
  // Built rather than searched: after the loops that change beds have gone
  // straight across, every loop moves within its bed one slot at a time.
  if (no_roll) {
    auto stepped = shift_slot_by_slot(start, to, limits);
    if (stepped) {
      TransferPlan all = rolled;
      append_plan(all, *stepped);
      if (accept(all)) return all;
    }
  }
  if (!staged_roll) return make_error(ErrorCode::Unsupported, "no plan for this step");
  // Then the whole search budget on the one-go plan.
  auto deep = plan_cycle_transfers(from, to, limits);
  if (deep && accept(*deep)) return deep;
  // Last: through whole tube layouts, a slot at a time (a long roll).
  auto staged = roll_through_tube_layouts(from, to, order, rightwards, limits, false);
  if (staged && accept(*staged)) return staged;
  // A tube narrowing by gaps or decreases while it rolls: those first, on the way.
  if (auto merged = roll_through_tube_layouts(from, to, order, rightwards, limits, true); merged && accept(*merged))
    return merged;
  if (deep || staged)
    return make_error(ErrorCode::Unsupported, limits.stack_above.empty()
                                                  ? "every transfer plan found stretches yarn beyond the machine's slack"
                                                  : "every transfer plan found stretches yarn beyond the machine's slack "
                                                    "or stacks a leaning decrease the wrong way up");
  if (deep.error().code != ErrorCode::Unsupported) return deep;
  return make_error(ErrorCode::Unsupported, deep.error().message + "; " + staged.error().message);
}

}  // namespace

}  // namespace knitd::schedule
