// Transfer planning; the algorithm is described in transfer_plan.hpp.
#include "core/schedule/transfer_plan.hpp"

#include <algorithm>
#include <bitset>
#include <cstdlib>
#include <limits>
#include <map>
#include <numeric>
#include <optional>
#include <tuple>
#include <utility>

namespace knitd::schedule {
namespace {

// Sides: 0 = front side (f, fs), 1 = back side (b, bs).
int side_of(Bed b) { return knitout::is_front_side(b) ? 0 : 1; }
Bed needle_bed(int side) { return side == 0 ? Bed::Front : Bed::Back; }
Bed slider_bed(int side) { return side == 0 ? Bed::FrontSlider : Bed::BackSlider; }

struct Class {
  int s_side, t_side, delta;  // start side, end side, end index - start index
  friend bool operator==(const Class&, const Class&) = default;
};

// A yarn-wise pair (i, j = i+1). Pairs with equal fields behave alike.
struct PairType {
  int ci, cj;     // classes of i and j
  int off0;       // x_i - x_j at START
  int allowed;    // largest |x_i - x_j|
  bool tied;      // stacked at START: always move together
  int order;      // END stacks them with j above i (+1), i above j (-1), or no rule (0)
  friend bool operator==(const PairType&, const PairType&) = default;
};

struct Problem {
  bool cycle = true;
  int n = 0;
  std::vector<Needle> from, to;
  std::vector<int> cls;        // class of each loop
  std::vector<Class> classes;
  // Pairs that keep slack: first the neighbours (p, p+1 mod n), then the
  // limits' also_neighbours; pair_type[p] is the type of pair p.
  std::vector<std::pair<int, int>> pairs;
  int neighbour_pairs = 0;
  std::vector<int> pair_type;
  std::vector<PairType> types;
  PlanLimits lim;
  int lower_bound = 0;  // transfers no plan can go below (one per START needle and bed change)
};

struct Pass {
  int side;  // source side
  int r;     // racking
};

// One loop's flip set for a given racking sequence.
struct Schedule {
  std::uint32_t flips = 0;  // bit k: flips sides at pass k
  std::uint32_t back = 0;   // bit e: on the back side during rack event e (e = 0..m)
  int count = 0;
};

// A reachable state of a pair after some passes: each loop's side and
// index change, and their horizontal offset. Packed into one integer in
// the fields' order of comparison (each offset to unsigned), so the many
// sorts of a level's states compare integers.
class Joint {
 public:
  Joint(int si, int sj, int di, int dj, int off)
      : key_(static_cast<std::uint64_t>(static_cast<std::uint8_t>(si)) << 56 |
             static_cast<std::uint64_t>(static_cast<std::uint8_t>(sj)) << 48 |
             static_cast<std::uint64_t>(static_cast<std::uint16_t>(di + 32768)) << 32 |
             static_cast<std::uint64_t>(static_cast<std::uint16_t>(dj + 32768)) << 16 |
             static_cast<std::uint64_t>(static_cast<std::uint16_t>(off + 32768))) {}
  int si() const { return static_cast<std::int8_t>(key_ >> 56); }
  int sj() const { return static_cast<std::int8_t>(key_ >> 48); }
  int di() const { return static_cast<int>(static_cast<std::uint16_t>(key_ >> 32)) - 32768; }
  int dj() const { return static_cast<int>(static_cast<std::uint16_t>(key_ >> 16)) - 32768; }
  int off() const { return static_cast<int>(static_cast<std::uint16_t>(key_)) - 32768; }
  friend bool operator<(const Joint& a, const Joint& b) { return a.key_ < b.key_; }
  friend bool operator==(const Joint& a, const Joint& b) { return a.key_ == b.key_; }

 private:
  std::uint64_t key_;
};
struct CState {
  std::int8_t s;
  std::int16_t d;
  auto key() const { return std::tie(s, d); }
  friend bool operator<(const CState& a, const CState& b) { return a.key() < b.key(); }
  friend bool operator==(const CState& a, const CState& b) { return a.key() == b.key(); }
};

std::string name(Needle n) { return knitout::to_string(n); }

std::string loop_move(const Problem& p, int i) {
  return "loop " + std::to_string(i) + " (" + name(p.from[i]) + " -> " + name(p.to[i]) + ")";
}

int count_passes(const std::vector<TransferStep>& steps) {
  int passes = 0;
  for (std::size_t k = 0; k < steps.size(); ++k) {
    if (k == 0 || steps[k].racking != steps[k - 1].racking ||
        knitout::is_front_side(steps[k].from.bed) != knitout::is_front_side(steps[k - 1].from.bed))
      ++passes;
  }
  return passes;
}

int count_racks(const std::vector<TransferStep>& steps) {
  int racks = 0, cur = 0;
  for (const auto& s : steps)
    if (s.racking != cur) {
      ++racks;
      cur = s.racking;
    }
  return racks + (cur != 0 ? 1 : 0);
}

// Which of two loops that end on one needle lies above the other, from their
// flip sets: the one that flipped last where the sets differ arrived onto the
// other (after that pass they move together). +1 when `b` is above `a`, -1
// when `a` is. Loops that start apart and end together never have equal
// sets (equal flips keep them apart); 0 then.
int above_from_flips(std::uint32_t a, std::uint32_t b) {
  const std::uint32_t diff = a ^ b;
  if (diff == 0) return 0;
  const int top = 31 - __builtin_clz(diff);
  return (b >> top & 1u) ? 1 : -1;
}

// Whether the stacks `held` (bottom to top) keep every ordered pair of the problem.
// Pairs stacked at START (`from`) are left out: their order is what it was.
bool stack_rules_kept(const std::vector<std::pair<int, int>>& rules, std::span<const Needle> from,
                      const std::vector<Needle>& at, const std::map<std::pair<int, int>, std::vector<int>>& held) {
  for (const auto& [lo, hi] : rules) {
    if (!(at[lo] == at[hi]) || from[lo] == from[hi]) continue;
    const auto it = held.find({static_cast<int>(at[hi].bed), at[hi].index});
    if (it == held.end()) return false;
    const auto& v = it->second;
    if (std::find(v.begin(), v.end(), hi) < std::find(v.begin(), v.end(), lo)) return false;
  }
  return true;
}

// ------------------------------------------------------------------ replay
// Assigns needles and sliders for the chosen flip sets and replays the plan
// with every rule checked. `prefer_slider`: a loop that is not yet on its last
// flip goes to a free slider before a free needle.
std::optional<TransferPlan> build_plan(const Problem& p, const std::vector<Pass>& tmpl,
                                       const std::vector<const Schedule*>& choice, bool prefer_slider) {
  using Key = std::pair<int, int>;  // (bed, index)
  auto key = [](Needle n) { return Key{static_cast<int>(n.bed), n.index}; };
  std::map<Key, std::vector<int>> held;
  std::vector<Needle> at(p.from.begin(), p.from.end());
  for (int i = 0; i < p.n; ++i) held[key(at[i])].push_back(i);
  const int m = static_cast<int>(tmpl.size());
  TransferPlan plan;
  auto slack_ok = [&](int r) {
    for (std::size_t q = 0; q < p.pairs.size(); ++q) {
      const auto [i, j] = p.pairs[q];
      int xi = at[i].index + (side_of(at[i].bed) == 1 ? r : 0);
      int xj = at[j].index + (side_of(at[j].bed) == 1 ? r : 0);
      if (std::abs(xi - xj) > p.types[p.pair_type[q]].allowed) return false;
    }
    return true;
  };
  for (int k = 0; k < m; ++k) {
    const Pass ps = tmpl[k];
    // Sources of this pass: every holder whose loops flip now.
    std::vector<Key> sources;
    for (int i = 0; i < p.n; ++i)
      if (choice[i]->flips >> k & 1u) sources.push_back(key(at[i]));
    if (sources.empty()) continue;
    if (!slack_ok(ps.r)) return std::nullopt;
    std::sort(sources.begin(), sources.end());
    sources.erase(std::unique(sources.begin(), sources.end()), sources.end());
    // Sliders first: their loops can only land on needles.
    std::stable_sort(sources.begin(), sources.end(), [](const Key& a, const Key& b) {
      return knitout::is_slider(static_cast<Bed>(a.first)) > knitout::is_slider(static_cast<Bed>(b.first));
    });
    for (const Key& src : sources) {
      std::vector<int> moving = held[src];
      const Bed sb = static_cast<Bed>(src.first);
      if (side_of(sb) != ps.side) return std::nullopt;
      for (int i : moving)
        if (!(choice[i]->flips >> k & 1u) || (choice[i]->flips >> (k + 1)) != (choice[moving[0]]->flips >> (k + 1)))
          return std::nullopt;  // stacked loops that would have to part
      const int tside = 1 - ps.side;
      const int tidx = ps.side == 0 ? src.second - ps.r : src.second + ps.r;
      if (!within_limits(p.lim, Needle{needle_bed(tside), tidx})) return std::nullopt;
      const bool last = (choice[moving[0]]->flips >> (k + 1)) == 0;
      auto fits = [&](Needle t) {
        auto it = held.find(key(t));
        if (it == held.end() || it->second.empty()) return true;
        if (it->second.size() + moving.size() > static_cast<std::size_t>(p.lim.max_stack)) return false;
        for (int o : it->second)
          if (!(p.to[o] == p.to[moving[0]]) || (choice[o]->flips >> (k + 1)) != (choice[moving[0]]->flips >> (k + 1)))
            return false;
        return true;
      };
      auto empty = [&](Needle t) {
        auto it = held.find(key(t));
        return it == held.end() || it->second.empty();
      };
      const Needle nd{needle_bed(tside), tidx}, sl{slider_bed(tside), tidx};
      std::optional<Needle> target;
      if (knitout::is_slider(sb) || last) {
        if (fits(nd)) target = nd;
      } else if (!p.lim.sliders) {
        if (fits(nd)) target = nd;
      } else if (prefer_slider) {
        if (empty(sl)) target = sl;
        else if (empty(nd)) target = nd;
        else if (fits(nd)) target = nd;
        else if (fits(sl)) target = sl;
      } else {
        if (empty(nd)) target = nd;
        else if (empty(sl)) target = sl;
        else if (fits(nd)) target = nd;
        else if (fits(sl)) target = sl;
      }
      if (!target) return std::nullopt;
      if (last)
        for (int i : moving)
          if (!(*target == p.to[i])) return std::nullopt;
      const Needle from{sb, src.second};
      plan.steps.push_back({from, *target, ps.r});
      auto& dst = held[key(*target)];
      for (int i : moving) {
        dst.push_back(i);
        at[i] = *target;
      }
      held[src].clear();
    }
  }
  for (int i = 0; i < p.n; ++i)
    if (!(at[i] == p.to[i])) return std::nullopt;
  if (!slack_ok(0)) return std::nullopt;
  if (!stack_rules_kept(p.lim.stack_above, p.from, at, held)) return std::nullopt;
  plan.transfers = static_cast<int>(plan.steps.size());
  plan.passes = count_passes(plan.steps);
  plan.racks = count_racks(plan.steps);
  return plan;
}

// ------------------------------------------------------------------ search
// One bit per pass (side, racking) of a level: 2 * (2 * 64 + 1) at most.
using PassSet = std::bitset<2 * (2 * 64 + 1)>;

class Search {
 public:
  explicit Search(const Problem& p) : p_(p), L_(p.lim.max_racking) {
    for (const Class& c : p.classes) reach_ = std::max(reach_, std::abs(c.delta) + 1);
    // Beside another branch (a bed's range narrowed), a loop may have to
    // cross to the other bed past that branch's edge to make room: a slot
    // (two needles) more. (The torus at 180 mm: its branch's back layer
    // shifts a slot while the front needles beyond it belong to the other
    // branch, which only a racking of 4 clears.)
    if (bed_range_narrowed(p.lim)) reach_ = std::min(L_, reach_ + 2);
    make_windows();
    for (int side = 0; side < 2; ++side)
      for (int r = -L_; r <= L_; ++r) {
        all_passes_.set(pass_index(side, r));
        if (std::abs(r) <= reach_) tried_passes_.set(pass_index(side, r));
      }
  }

  // Best plan with exactly m template passes (fewer if some go unused), if any.
  std::optional<TransferPlan> run(int m) {
    m_ = m;
    best_.reset();
    done_ = false;
    tmpl_.assign(m, {0, 0});
    jlev_.assign(m + 1, std::vector<std::vector<Joint>>(p_.types.size()));
    clev_.assign(m + 1, std::vector<std::vector<CState>>(p_.classes.size()));
    live_.resize(m + 1);  // sized once: dfs holds a level's while deeper levels fill theirs
    for (std::size_t t = 0; t < p_.types.size(); ++t) {
      const PairType& pt = p_.types[t];
      jlev_[0][t] = {Joint(p_.classes[pt.ci].s_side, p_.classes[pt.cj].s_side, 0, 0, pt.off0)};
    }
    for (std::size_t c = 0; c < p_.classes.size(); ++c)
      clev_[0][c] = {CState{static_cast<std::int8_t>(p_.classes[c].s_side), 0}};
    dfs(0, 0);
    return best_;
  }
  bool out_of_work() const { return work_ > p_.lim.max_work; }
  std::int64_t work() const { return work_; }

 private:
  // Whether a loop of class c on side s, its index changed by d so far, can
  // still reach its END in rem more passes: with none left it must be
  // there; each flip moves it at most L; on its END side but elsewhere it
  // needs two flips. Read from windows_ (the d each side allows), made once.
  bool component_ok(int c, int s, int d, int rem) const {
    const Window& w = window(c, rem);
    return d >= w.lo[s] && d <= w.hi[s];
  }
  struct Window {
    int lo[2], hi[2];
  };
  const Window& window(int c, int rem) const {
    return windows_[static_cast<std::size_t>(rem) * p_.classes.size() + static_cast<std::size_t>(c)];
  }
  void make_windows() {
    const std::size_t nc = p_.classes.size();
    windows_.assign((static_cast<std::size_t>(std::max(0, p_.lim.max_passes)) + 1) * nc, Window{});
    for (int rem = 0; rem <= std::max(0, p_.lim.max_passes); ++rem)
      for (std::size_t c = 0; c < nc; ++c) {
        const Class& k = p_.classes[c];
        Window& w = windows_[static_cast<std::size_t>(rem) * nc + c];
        for (int s = 0; s < 2; ++s) {
          if (rem == 0 || (rem == 1 && s == k.t_side)) {
            w.lo[s] = s == k.t_side ? k.delta : 1;  // an empty window where it cannot be
            w.hi[s] = s == k.t_side ? k.delta : 0;
          } else {
            w.lo[s] = k.delta - L_ * rem;
            w.hi[s] = k.delta + L_ * rem;
          }
        }
      }
  }

  void dfs(int k, int r_prev) {
    if (done_ || out_of_work()) return;
    if (k == m_) {
      leaf();
      return;
    }
    const int rem = m_ - k - 1;
    if (k == 0) mark_live_passes(k, rem);  // deeper levels' were marked by advance()
    const PassSet& live = live_[k];
    for (int a = 0; a <= 2 * L_; ++a) {
      const int r = (a % 2 == 0) ? a / 2 : -(a + 1) / 2;  // 0, -1, 1, -2, 2, ...
      // A racking beyond the longest move a loop makes (+1) is not tried:
      // within the same budget the search then finds plans of fewer passes.
      if (std::abs(r) > reach_) continue;
      for (int side = 0; side < 2; ++side) {
        if (k > 0 && tmpl_[k - 1].side == side && tmpl_[k - 1].r == r) continue;
        ++work_;
        if (done_ || out_of_work()) return;
        if (!live.test(pass_index(side, r))) continue;  // advance() would find a class that cannot finish
        tmpl_[k] = {side, r};
        work_ += kJudgeWork;
        if (!advance(k, r_prev, side, r, rem)) continue;
        dfs(k + 1, r);
      }
    }
  }

  int pass_index(int side, int r) const { return side * (2 * L_ + 1) + r + L_; }

  // live_[k][pass_index(side, r)]: whether every class keeps a state that
  // can finish through pass (side, r) after level k, as advance() asks
  // first. Most passes the search tries fail there (a class that must flip
  // now, and only at one racking): judged here once per level, for all of
  // them, they cost nothing each. A class with a state that may stay where
  // it is survives every pass. The rackings a state may flip at are one
  // interval (component_ok bounds |delta - d| by L * rem, or pins d).
  void mark_live_passes(int k, int rem) {
    PassSet& live = live_[k];
    live = all_passes_;
    for (std::size_t c = 0; c < p_.classes.size(); ++c) {
      PassSet mine;
      if (!class_passes(static_cast<int>(c), clev_[k][c], rem, mine)) live &= mine;
    }
  }

  // The passes after which class c, in one of `states`, can still finish
  // with rem more passes: into `mine`, or true when a state may stay put
  // (every pass will do).
  bool class_passes(int c, const std::vector<CState>& states, int rem, PassSet& mine) const {
    for (const CState& st : states)
      if (component_ok(c, st.s, st.d, rem)) return true;
    const Window& w = window(c, rem);
    for (const CState& st : states) {
      const int s2 = 1 - st.s, sign = st.s == 0 ? -1 : 1;  // after the flip d2 = d + sign * r
      int lo = w.lo[s2] - st.d, hi = w.hi[s2] - st.d;       // of sign * r, as component_ok allows d2
      if (lo > hi) continue;                                // it cannot be on s2 then
      if (sign < 0) std::swap(lo, hi), lo = -lo, hi = -hi;
      lo = std::max(lo, -L_);
      hi = std::min(hi, L_);
      for (int r = lo; r <= hi; ++r) mine.set(pass_index(st.s, r));
    }
    return false;
  }

  // Level k -> k+1 through the rack r_prev -> r and pass (side, r). False if
  // some pair or class can no longer finish.
  bool advance(int k, int r_prev, int side, int r, int rem) {
    const int dr = r - r_prev;
    bool any_flip = false;  // a pass nobody can use adds nothing (fewer passes would do)
    // The next level's passes, class by class: where none is left (nearly
    // always, a level before the last) the rest need not be looked at. The
    // classes go in the order of their last such failure, most recent first.
    const bool judge_next = k + 1 < m_;
    PassSet next = tried_passes_;
    next.reset(pass_index(side, r));  // the same pass twice is never tried
    if (class_order_.size() != p_.classes.size()) {
      class_order_.resize(p_.classes.size());
      std::iota(class_order_.begin(), class_order_.end(), 0);
    }
    for (std::size_t ci = 0; ci < class_order_.size(); ++ci) {
      const int c = class_order_[ci];
      auto& out = clev_[k + 1][c];
      out.clear();
      for (const CState& st : clev_[k][c]) {
        if (component_ok(static_cast<int>(c), st.s, st.d, rem)) out.push_back(st);
        if (st.s == side) {
          int s2 = 1 - side, d2 = st.d + (side == 0 ? -r : r);
          if (component_ok(static_cast<int>(c), s2, d2, rem)) {
            out.push_back({static_cast<std::int8_t>(s2), static_cast<std::int16_t>(d2)});
            any_flip = true;
          }
        }
      }
      if (out.empty()) return false;
      if (judge_next) {
        PassSet mine;
        if (!class_passes(c, out, rem - 1, mine)) {
          next &= mine;
          if (next.none()) {
            std::rotate(class_order_.begin(), class_order_.begin() + static_cast<std::ptrdiff_t>(ci),
                        class_order_.begin() + static_cast<std::ptrdiff_t>(ci) + 1);
            return false;
          }
        }
      }
      std::sort(out.begin(), out.end());
      out.erase(std::unique(out.begin(), out.end()), out.end());
    }
    if (!any_flip) return false;
    if (judge_next) live_[k + 1] = next;
    // Pair types in the order of their last failure, most recent first: the
    // DFS tries many siblings that fail on the same pair, and the answer
    // does not depend on the order.
    if (type_order_.size() != p_.types.size()) {
      type_order_.resize(p_.types.size());
      std::iota(type_order_.begin(), type_order_.end(), 0);
    }
    for (std::size_t ti = 0; ti < type_order_.size(); ++ti) {
      const int t = type_order_[ti];
      const PairType& pt = p_.types[t];
      auto& out = jlev_[k + 1][t];
      out.clear();
      const int mv = side == 0 ? -r : r;  // a flip's change of index
      for (const Joint& st : jlev_[k][t]) {
        const int si = st.si(), sj = st.sj(), di = st.di(), dj = st.dj();
        const int off = st.off() + dr * (si - sj);
        if (std::abs(off) > pt.allowed) continue;
        // Each loop's two ways on (sit out, flip), judged once for the four pairings.
        const bool ok[2][2] = {{component_ok(pt.ci, si, di, rem), si == side && component_ok(pt.ci, 1 - si, di + mv, rem)},
                               {component_ok(pt.cj, sj, dj, rem), sj == side && component_ok(pt.cj, 1 - sj, dj + mv, rem)}};
        for (int fi = 0; fi < 2; ++fi) {
          if (!ok[0][fi]) continue;
          for (int fj = 0; fj < 2; ++fj) {
            if (!ok[1][fj] || (pt.tied && fi != fj)) continue;
            out.emplace_back(fi ? 1 - si : si, fj ? 1 - sj : sj, di + (fi ? mv : 0), dj + (fj ? mv : 0), off);
          }
        }
      }
      if (out.empty()) {
        std::rotate(type_order_.begin(), type_order_.begin() + static_cast<std::ptrdiff_t>(ti),
                    type_order_.begin() + static_cast<std::ptrdiff_t>(ti) + 1);
        return false;
      }
      std::sort(out.begin(), out.end());
      out.erase(std::unique(out.begin(), out.end()), out.end());
    }
    return true;
  }

  // Every flip set of class c that reaches its END under the current template.
  void schedules_of(int c, std::vector<Schedule>& out) const {
    out.clear();
    const Class& k = p_.classes[c];
    struct Frame {
      int pass, s, d;
      Schedule sc;
    };
    std::vector<Frame> stack{{0, k.s_side, 0, Schedule{0, static_cast<std::uint32_t>(k.s_side), 0}}};
    while (!stack.empty()) {
      Frame f = stack.back();
      stack.pop_back();
      if (f.pass == m_) {
        if (f.s == k.t_side && f.d == k.delta) out.push_back(f.sc);
        continue;
      }
      const int rem = m_ - f.pass - 1;
      const Pass ps = tmpl_[f.pass];
      Frame stay = f;
      stay.pass += 1;
      stay.sc.back |= static_cast<std::uint32_t>(f.s) << (f.pass + 1);
      if (component_ok(c, stay.s, stay.d, rem)) stack.push_back(stay);
      if (f.s == ps.side) {
        Frame flip = f;
        flip.pass += 1;
        flip.s = 1 - f.s;
        flip.d += ps.side == 0 ? -ps.r : ps.r;
        flip.sc.flips |= 1u << f.pass;
        flip.sc.count += 1;
        flip.sc.back |= static_cast<std::uint32_t>(flip.s) << (f.pass + 1);
        if (component_ok(c, flip.s, flip.d, rem)) stack.push_back(flip);
      }
    }
    std::sort(out.begin(), out.end(), [](const Schedule& a, const Schedule& b) {
      return std::tie(a.count, a.flips) < std::tie(b.count, b.flips);
    });
    // Flip sets far above the fewest are never worth their transfers.
    if (!out.empty()) {
      const int cap = out.front().count + 2;
      while (out.back().count > cap) out.pop_back();
    }
  }

  bool compatible(const PairType& pt, const Schedule& a, const Schedule& b) const {
    if (pt.tied && a.flips != b.flips) return false;
    if (pt.order != 0 && above_from_flips(a.flips, b.flips) != pt.order) return false;
    int off = pt.off0;
    for (int e = 0; e <= m_; ++e) {
      const int r0 = e == 0 ? 0 : tmpl_[e - 1].r;
      const int r1 = e == m_ ? 0 : tmpl_[e].r;
      off += (r1 - r0) * (static_cast<int>(a.back >> e & 1u) - static_cast<int>(b.back >> e & 1u));
      if (std::abs(off) > pt.allowed) return false;
    }
    return true;
  }

  void leaf() {
    // The final return to racking 0 happens with every loop on its END side.
    const int r_last = m_ == 0 ? 0 : tmpl_[m_ - 1].r;
    for (std::size_t t = 0; t < p_.types.size(); ++t) {
      bool any = false;
      for (const Joint& st : jlev_[m_][t])
        if (std::abs(st.off() - r_last * (st.si() - st.sj())) <= p_.types[t].allowed) {
          any = true;
          break;
        }
      if (!any) return;
    }
    scheds_.resize(p_.classes.size());
    for (std::size_t c = 0; c < p_.classes.size(); ++c) {
      schedules_of(static_cast<int>(c), scheds_[c]);
      if (scheds_[c].empty()) return;
    }
    // Compatibility of flip sets, per pair type.
    compat_.resize(p_.types.size());
    for (std::size_t t = 0; t < p_.types.size(); ++t) {
      const PairType& pt = p_.types[t];
      const auto& A = scheds_[pt.ci];
      const auto& B = scheds_[pt.cj];
      compat_[t].assign(A.size() * B.size(), 0);
      bool any = false;
      for (std::size_t a = 0; a < A.size(); ++a)
        for (std::size_t b = 0; b < B.size(); ++b)
          if (compatible(pt, A[a], B[b])) compat_[t][a * B.size() + b] = 1, any = true;
      if (!any) return;
    }
    work_ += p_.n;
    std::vector<int> pick;
    if (!solve(pick)) return;
    std::vector<const Schedule*> choice(p_.n);
    for (int i = 0; i < p_.n; ++i) choice[i] = &scheds_[p_.cls[i]][pick[i]];
    for (bool prefer_slider : {false, true}) {
      auto plan = build_plan(p_, tmpl_, choice, prefer_slider);
      if (!plan) continue;
      if (!best_ || std::tie(plan->passes, plan->transfers, plan->racks) <
                        std::tie(best_->passes, best_->transfers, best_->racks))
        best_ = std::move(plan);
      if (best_->transfers <= p_.lower_bound) done_ = true;
      break;
    }
  }

  // Chooses one flip set per loop, every pair compatible, fewest flips: a
  // dynamic program along the loops for the neighbours. A pair beyond them
  // (also_neighbours) is kept by fixing its first loop's flip set and
  // admitting only the second's compatible ones, trying every fixing (the
  // cheapest first) until the work budget runs out.
  bool solve(std::vector<int>& pick) {
    fixed_.assign(p_.n, -1);
    int best = chain(pick);
    if (best == kInf || p_.neighbour_pairs == static_cast<int>(p_.pairs.size()) || extras_kept(pick)) return best < kInf;
    std::vector<int> firsts;
    for (std::size_t q = p_.neighbour_pairs; q < p_.pairs.size(); ++q) firsts.push_back(p_.pairs[q].first);
    std::sort(firsts.begin(), firsts.end());
    firsts.erase(std::unique(firsts.begin(), firsts.end()), firsts.end());
    best = kInf;
    std::vector<int> trial;
    // Odometer over the fixings of the first loops.
    std::vector<int> digit(firsts.size(), 0);
    for (;;) {
      for (std::size_t f = 0; f < firsts.size(); ++f) fixed_[firsts[f]] = digit[f];
      work_ += p_.n;
      if (out_of_work()) break;
      const int c = chain(trial);
      if (c < best && extras_kept(trial)) best = c, pick = trial;
      std::size_t f = 0;
      while (f < firsts.size() && ++digit[f] == static_cast<int>(scheds_[p_.cls[firsts[f]]].size())) digit[f++] = 0;
      if (f == firsts.size()) break;
    }
    fixed_.assign(p_.n, -1);
    return best < kInf;
  }

  bool pair_ok(std::size_t q, int a, int b) const {
    const int t = p_.pair_type[q];
    return compat_[t][static_cast<std::size_t>(a) * scheds_[p_.types[t].cj].size() + b] != 0;
  }

  bool extras_kept(const std::vector<int>& pick) const {
    for (std::size_t q = p_.neighbour_pairs; q < p_.pairs.size(); ++q)
      if (!pair_ok(q, pick[p_.pairs[q].first], pick[p_.pairs[q].second])) return false;
    return true;
  }

  // The cheapest choice keeping every neighbour pair and the fixings; its
  // cost (total flips), or kInf.
  int chain(std::vector<int>& pick) const {
    const int n = p_.n;
    auto size_of = [&](int i) { return static_cast<int>(scheds_[p_.cls[i]].size()); };
    // Admitted: the fixed flip set if any, and one compatible with the fixed
    // first loop of each further pair this loop ends.
    auto free = [&](int i, int a) {
      if (fixed_[i] >= 0 && fixed_[i] != a) return false;
      for (std::size_t q = p_.neighbour_pairs; q < p_.pairs.size(); ++q)
        if (p_.pairs[q].second == i && fixed_[p_.pairs[q].first] >= 0 && !pair_ok(q, fixed_[p_.pairs[q].first], a))
          return false;
      return true;
    };
    // Anchor the cycle at loop 0 (a sheet has no closing pair).
    const int anchors = p_.cycle ? size_of(0) : 1;
    int best_cost = kInf;
    std::vector<std::vector<int>> cost(n), from(n);
    for (int s0 = 0; s0 < anchors; ++s0) {
      if (p_.cycle && !free(0, s0)) continue;
      cost[0].assign(size_of(0), kInf);
      if (p_.cycle) cost[0][s0] = scheds_[p_.cls[0]][s0].count;
      else
        for (int a = 0; a < size_of(0); ++a)
          if (free(0, a)) cost[0][a] = scheds_[p_.cls[0]][a].count;
      for (int i = 1; i < n; ++i) {
        cost[i].assign(size_of(i), kInf);
        from[i].assign(size_of(i), -1);
        for (int b = 0; b < size_of(i); ++b) {
          if (!free(i, b)) continue;
          const int own = scheds_[p_.cls[i]][b].count;
          for (int a = 0; a < size_of(i - 1); ++a)
            if (cost[i - 1][a] < kInf && cost[i - 1][a] + own < cost[i][b] && pair_ok(i - 1, a, b)) {
              cost[i][b] = cost[i - 1][a] + own;
              from[i][b] = a;
            }
        }
      }
      for (int b = 0; b < size_of(n - 1); ++b) {
        if (cost[n - 1][b] >= best_cost) continue;
        if (p_.cycle && n > 1 && !pair_ok(n - 1, b, s0)) continue;
        if (p_.cycle && n == 1 && (b != s0 || !pair_ok(0, b, b))) continue;
        best_cost = cost[n - 1][b];
        pick.assign(n, 0);
        int cur = b;
        for (int i = n - 1; i > 0; --i) {
          pick[i] = cur;
          cur = from[i][cur];
        }
        pick[0] = cur;
      }
    }
    return best_cost;
  }

  static constexpr int kInf = std::numeric_limits<int>::max() / 4;
  // Work: one step per pass tried, and this many more for each one advance()
  // judges (what a step costs in time: advance() turns away a level with no
  // pass left before the pairs, so the cheap passes a dead level would have
  // tried no longer pad the count).
  static constexpr int kJudgeWork = 4;
  const Problem& p_;
  const int L_;
  int reach_ = 0;  // largest |racking| tried
  int m_ = 0;
  bool done_ = false;
  std::int64_t work_ = 0;
  std::vector<Pass> tmpl_;
  std::vector<std::vector<std::vector<Joint>>> jlev_;
  std::vector<std::vector<std::vector<CState>>> clev_;
  std::vector<Window> windows_;  // per (rem, class): component_ok's answer
  std::vector<PassSet> live_;  // per level: passes every class survives (mark_live_passes)
  PassSet all_passes_;         // every (side, r) with |r| <= L
  PassSet tried_passes_;       // those with |r| <= reach_
  std::vector<std::vector<Schedule>> scheds_;
  std::vector<std::vector<char>> compat_;
  std::vector<int> fixed_;  // per loop: the one flip set solve() admits, or -1
  std::vector<int> class_order_;  // classes, most recently failed first (advance)
  std::vector<int> type_order_;  // pair types, most recently failed first (advance)
  std::optional<TransferPlan> best_;
};

// ------------------------------------------------------------------ input
Error bad(std::string msg) { return make_error(ErrorCode::InvalidArgument, std::move(msg)); }

// Loops sharing a needle in `layout` must be a run of consecutive loops.
std::optional<Error> check_stacks(const Problem& p, const std::vector<Needle>& layout, const char* which) {
  std::map<std::pair<int, int>, std::vector<int>> on;
  for (int i = 0; i < p.n; ++i) on[{static_cast<int>(layout[i].bed), layout[i].index}].push_back(i);
  for (const auto& [k, loops] : on) {
    if (loops.size() < 2) continue;
    const std::string where = name(layout[loops[0]]);
    int held = 0;
    for (int i : loops) held += p.lim.held.empty() ? 1 : p.lim.held[i];
    if (held > p.lim.max_held)
      return make_error(ErrorCode::Unsupported,
                        std::string(which) + " stacks " + std::to_string(held) + " loops on " + where + " (loops " +
                            std::to_string(loops.front()) + "-" + std::to_string(loops.back()) +
                            " with what they hold, say a short row's tuck); the machine holds " +
                            std::to_string(p.lim.max_held));
    if (loops.size() > static_cast<std::size_t>(p.lim.max_stack))
      return bad(std::string(which) + " stacks " + std::to_string(loops.size()) + " loops on " + where +
                 "; the limit is " + std::to_string(p.lim.max_stack));
    int breaks = 0;
    for (std::size_t a = 0; a < loops.size(); ++a) {
      int i = loops[a];
      int next = i + 1;
      if (p.cycle) next %= p.n;
      bool in = std::binary_search(loops.begin(), loops.end(), next);
      if (!in) ++breaks;
    }
    if (breaks > 1)
      return bad(std::string(which) + " stacks loops " + std::to_string(loops[0]) + " and " +
                 std::to_string(loops[1] == loops[0] + 1 && loops.size() > 2 ? loops.back() : loops[1]) + " on " +
                 where + " but they are not consecutive in yarn order");
  }
  return std::nullopt;
}

Expected<Problem> make_problem(std::span<const Needle> from, std::span<const Needle> to, const PlanLimits& lim,
                               bool cycle) {
  Problem p;
  p.cycle = cycle;
  p.lim = lim;
  if (from.size() != to.size())
    return bad("START has " + std::to_string(from.size()) + " loops but END has " + std::to_string(to.size()));
  if (from.size() > 100000) return bad("too many loops (" + std::to_string(from.size()) + "; at most 100000)");
  if (lim.max_racking < 0 || lim.max_racking > 64)
    return bad("racking limit " + std::to_string(lim.max_racking) + " is outside 0..64");
  if (lim.slack < 1 || lim.slack > 1000) return bad("slack " + std::to_string(lim.slack) + " is outside 1..1000");
  if (lim.max_stack < 1) return bad("stacking limit " + std::to_string(lim.max_stack) + " must be at least 1");
  if (lim.max_held < 1) return bad("loops-per-needle limit " + std::to_string(lim.max_held) + " must be at least 1");
  if (!lim.held.empty() && lim.held.size() != from.size())
    return bad("held has " + std::to_string(lim.held.size()) + " entries for " + std::to_string(from.size()) + " loops");
  for (std::size_t i = 0; i < lim.held.size(); ++i)
    if (lim.held[i] < 1 || lim.held[i] > 1000)
      return bad("loop " + std::to_string(i) + " holds " + std::to_string(lim.held[i]) + " loops; expected 1..1000");
  if (lim.max_passes < 0 || lim.max_passes > 30)
    return bad("pass limit " + std::to_string(lim.max_passes) + " is outside 0..30");
  if (lim.min_needle > lim.max_needle || lim.min_needle < -1000000 || lim.max_needle > 1000000)
    return bad("needle range [" + std::to_string(lim.min_needle) + ", " + std::to_string(lim.max_needle) +
               "] is empty or beyond +-1000000");
  p.n = static_cast<int>(from.size());
  p.from.assign(from.begin(), from.end());
  p.to.assign(to.begin(), to.end());
  for (int i = 0; i < p.n; ++i)
    for (const auto& [layout, which] : {std::pair{&p.from, "START"}, std::pair{&p.to, "END"}}) {
      const Needle nd = (*layout)[i];
      if (knitout::is_slider(nd.bed))
        return bad(std::string(which) + " puts loop " + std::to_string(i) + " on slider " + name(nd) +
                   "; layouts hold loops on needles");
      if (!within_limits(lim, nd))
        return bad(std::string(which) + " puts loop " + std::to_string(i) + " on " + name(nd) +
                   ", outside the needle range [" + std::to_string(lim.min_needle) + ", " +
                   std::to_string(lim.max_needle) + "] or its bed's");
    }
  if (auto e = check_stacks(p, p.from, "START")) return *e;
  if (auto e = check_stacks(p, p.to, "END")) return *e;
  for (int i = 0; i + 1 < p.n || (cycle && i < p.n && p.n > 1); ++i) {
    const int j = (i + 1) % p.n;
    if (p.from[j] == p.from[i] && !(p.to[j] == p.to[i]))
      return bad("loops " + std::to_string(std::min(i, j)) + " and " + std::to_string(std::max(i, j)) + " share " +
                 name(p.from[i]) + " at START but go to " + name(p.to[i]) + " and " + name(p.to[j]) +
                 " at END; stacked loops cannot be parted");
  }
  // Classes and pair types.
  p.cls.resize(p.n);
  for (int i = 0; i < p.n; ++i) {
    Class c{side_of(p.from[i].bed), side_of(p.to[i].bed), p.to[i].index - p.from[i].index};
    auto it = std::find(p.classes.begin(), p.classes.end(), c);
    p.cls[i] = static_cast<int>(it - p.classes.begin());
    if (it == p.classes.end()) p.classes.push_back(c);
  }
  const int neighbours = cycle ? p.n : std::max(0, p.n - 1);
  for (int q = 0; q < neighbours; ++q) p.pairs.push_back({q, (q + 1) % p.n});
  p.neighbour_pairs = neighbours;
  for (const auto& sp : lim.also_neighbours) {
    if (sp.a < 0 || sp.b < 0 || sp.a >= p.n || sp.b >= p.n || sp.a == sp.b || sp.reach < 0)
      return bad("a pair that keeps slack names loops " + std::to_string(sp.a) + " and " + std::to_string(sp.b) +
                 " of " + std::to_string(p.n) + " with reach " + std::to_string(sp.reach));
    p.pairs.push_back({sp.a, sp.b});
  }
  for (std::size_t pq = 0; pq < p.pairs.size(); ++pq) {
    const auto [q, j] = p.pairs[pq];
    const int off0 = p.from[q].index - p.from[j].index;
    const bool ref = lim.slack_reference.size() == static_cast<std::size_t>(p.n);
    const int ref_off = ref ? lim.slack_reference[q].index - lim.slack_reference[j].index : off0;
    const int off1 = p.to[q].index - p.to[j].index;
    const int allowed = pq < static_cast<std::size_t>(neighbours)
                            ? lim.slack * std::max(std::max(1, lim.unit), std::abs(ref_off))
                            : lim.also_neighbours[pq - neighbours].reach;
    if (std::abs(off1) > allowed) {
      const std::string what = "END puts loops " + std::to_string(q) + " and " + std::to_string(j) + " " +
                               std::to_string(std::abs(off1)) + " needles apart (" + name(p.to[q]) + ", " +
                               name(p.to[j]) + "); ";
      // A neighbour pair's slack is the layouts' precondition; a further
      // pair's is a goal some END cannot meet (no plan, like any other).
      if (pq < static_cast<std::size_t>(neighbours))
        return bad(what + "slack " + std::to_string(lim.slack) + " allows " + std::to_string(allowed));
      return make_error(ErrorCode::Unsupported, what + "that pair's reach is " + std::to_string(allowed));
    }
    // Loops stacked at START stay stacked in whatever order they are in,
    // which the plan cannot change (and START does not record it).
    int order = 0;
    if (p.to[q] == p.to[j] && !(p.from[q] == p.from[j]))
      for (const auto& [lo, hi] : lim.stack_above) {
        if (lo == q && hi == j) order = 1;
        if (lo == j && hi == q) order = -1;
      }
    PairType t{p.cls[q], p.cls[j], off0, allowed, p.from[q] == p.from[j], order};
    auto it = std::find(p.types.begin(), p.types.end(), t);
    p.pair_type.push_back(static_cast<int>(it - p.types.begin()));
    if (it == p.types.end()) p.types.push_back(t);
  }
  for (const auto& [lo, hi] : lim.stack_above) {
    if (lo < 0 || hi < 0 || lo >= p.n || hi >= p.n || lo == hi)
      return bad("stacking order names loops " + std::to_string(lo) + " and " + std::to_string(hi) + " of " +
                 std::to_string(p.n));
  }
  std::map<std::pair<int, int>, int> first_xfers;  // a stack moves as one
  for (int i = 0; i < p.n; ++i)
    if (!(p.from[i] == p.to[i]))
      first_xfers[{static_cast<int>(p.from[i].bed), p.from[i].index}] =
          side_of(p.from[i].bed) != side_of(p.to[i].bed) ? 1 : 2;
  for (const auto& [k, v] : first_xfers) p.lower_bound += v;
  return p;
}

// Every input of a plan, as bytes: the cache's key.
std::string cache_key(std::span<const Needle> from, std::span<const Needle> to, const PlanLimits& lim, bool cycle) {
  std::string k;
  auto put = [&](std::int64_t v) { k.append(reinterpret_cast<const char*>(&v), sizeof v); };
  auto needles = [&](std::span<const Needle> v) {
    put(static_cast<std::int64_t>(v.size()));
    for (const Needle& n : v) put(static_cast<std::int64_t>(n.bed) * 4000000 + n.index);
  };
  put(cycle);
  needles(from);
  needles(to);
  needles(lim.slack_reference);
  for (std::int64_t v : {std::int64_t{lim.max_racking}, std::int64_t{lim.slack}, std::int64_t{lim.max_stack},
                         std::int64_t{lim.unit}, std::int64_t{lim.sliders}, std::int64_t{lim.min_needle},
                         std::int64_t{lim.max_needle}, std::int64_t{lim.front_min}, std::int64_t{lim.front_max},
                         std::int64_t{lim.back_min}, std::int64_t{lim.back_max}, std::int64_t{lim.max_passes},
                         lim.max_work, lim.quick_work})
    put(v);
  put(lim.max_held);
  put(static_cast<std::int64_t>(lim.held.size()));
  for (int h : lim.held) put(h);
  put(static_cast<std::int64_t>(lim.stack_above.size()));
  for (const auto& [lo, hi] : lim.stack_above) put(lo), put(hi);
  put(static_cast<std::int64_t>(lim.also_neighbours.size()));
  for (const auto& sp : lim.also_neighbours) put(sp.a), put(sp.b), put(sp.reach);
  return k;
}

Expected<TransferPlan> search_plan(std::span<const Needle> from, std::span<const Needle> to, const PlanLimits& lim,
                                   bool cycle);

Expected<TransferPlan> plan(std::span<const Needle> from, std::span<const Needle> to, const PlanLimits& lim,
                            bool cycle) {
  if (!lim.cache) return search_plan(from, to, lim, cycle);
  std::string key = cache_key(from, to, lim, cycle);
  if (const auto* known = lim.cache->find(key)) return *known;
  auto answer = search_plan(from, to, lim, cycle);
  lim.cache->put(std::move(key), answer);
  return answer;
}

Expected<TransferPlan> search_plan(std::span<const Needle> from, std::span<const Needle> to, const PlanLimits& lim,
                                   bool cycle) {
  auto prob = make_problem(from, to, lim, cycle);
  if (!prob) return prob.error();
  const Problem& p = *prob;
  bool moves = false;
  int worst = -1;
  for (int i = 0; i < p.n; ++i)
    if (!(p.from[i] == p.to[i])) {
      moves = true;
      if (worst < 0 || std::abs(p.to[i].index - p.from[i].index) > std::abs(p.to[worst].index - p.from[worst].index))
        worst = i;
    }
  if (!moves) return TransferPlan{};
  Search search(p);
  for (int m = 1; m <= lim.max_passes; ++m) {
    if (auto best = search.run(m)) return std::move(*best);
    if (search.out_of_work())
      return make_error(ErrorCode::Unsupported,
                        "transfer planning gave up after " + std::to_string(search.work()) + " search steps at " +
                            std::to_string(m) + " passes (racking limit " + std::to_string(lim.max_racking) +
                            ", slack " + std::to_string(lim.slack) + "); hardest move: " + loop_move(p, worst));
  }
  return make_error(ErrorCode::Unsupported,
                    "no transfer plan within " + std::to_string(lim.max_passes) + " passes at racking limit " +
                        std::to_string(lim.max_racking) + ", slack " + std::to_string(lim.slack) +
                        " and stacking limit " + std::to_string(lim.max_stack) + "; hardest move: " +
                        loop_move(p, worst));
}

}  // namespace

const Expected<TransferPlan>* TransferPlanCache::find(const std::string& key) const {
  auto it = answers_.find(key);
  if (it == answers_.end()) return nullptr;
  ++hits_;
  return &it->second;
}

void TransferPlanCache::put(std::string key, Expected<TransferPlan> answer) {
  if (answers_.size() >= capacity_) answers_.clear();
  answers_.insert_or_assign(std::move(key), std::move(answer));
}

Expected<TransferPlan> plan_cycle_transfers(std::span<const Needle> from, std::span<const Needle> to,
                                            const PlanLimits& limits) {
  return plan(from, to, limits, true);
}

Expected<TransferPlan> plan_sheet_transfers(std::span<const Needle> from, std::span<const Needle> to,
                                            const PlanLimits& limits) {
  return plan(from, to, limits, false);
}

int count_transfer_passes(std::span<const TransferStep> steps) {
  return count_passes(std::vector<TransferStep>(steps.begin(), steps.end()));
}

bool keeps_stack_order(const TransferPlan& plan, std::span<const Needle> from,
                       std::span<const std::pair<int, int>> stack_above) {
  using Key = std::pair<int, int>;
  auto key = [](Needle n) { return Key{static_cast<int>(n.bed), n.index}; };
  std::map<Key, std::vector<int>> held;
  std::vector<Needle> at(from.begin(), from.end());
  for (int i = 0; i < static_cast<int>(at.size()); ++i) held[key(at[i])].push_back(i);
  for (const TransferStep& st : plan.steps) {
    auto it = held.find(key(st.from));
    if (it == held.end()) continue;
    std::vector<int> moving = std::move(it->second);
    held.erase(it);
    auto& dst = held[key(st.to)];
    for (int i : moving) {
      dst.push_back(i);
      at[i] = st.to;
    }
  }
  for (const auto& [lo, hi] : stack_above) {
    if (lo < 0 || hi < 0 || lo >= static_cast<int>(at.size()) || hi >= static_cast<int>(at.size())) return false;
  }
  return stack_rules_kept(std::vector<std::pair<int, int>>(stack_above.begin(), stack_above.end()), from, at, held);
}

std::string to_knitout(const TransferPlan& plan) {
  std::string out;
  int cur = 0;
  for (const TransferStep& s : plan.steps) {
    if (s.racking != cur) {
      out += "rack " + std::to_string(s.racking) + "\n";
      cur = s.racking;
    }
    out += "xfer " + knitout::to_string(s.from) + " " + knitout::to_string(s.to) + "\n";
  }
  if (cur != 0) out += "rack 0\n";
  return out;
}

}  // namespace knitd::schedule
