#include "core/remesh/remesh.hpp"

#include <algorithm>
#include <array>
#include <functional>
#include <initializer_list>
#include <map>
#include <cmath>
#include <cstdlib>
#include <optional>
#include <set>
#include <cstdio>
#include <string>
#include <limits>
#include <numeric>

#include "core/remesh/level_set.hpp"
#include "core/remesh/link.hpp"
#include "core/remesh/point_grid.hpp"
#include "core/remesh/trim.hpp"

namespace knitd::remesh {

namespace {

// Row placement: node parameters along a loop (cyclic, length L) that keep
// even spacing (row edges near l_r) while staying near where the previous
// row's nodes project (straight columns): the minimiser of
//   sum_k (p_k+1 - p_k - L/m)^2 + mu sum_k (p_k - t_k)^2,
// by Gauss-Seidel. Smaller mu favours even rows, larger straight columns.
// mu = 0.05 measured best over the shared meshes (bench/remesh_bench).
constexpr double kAnchor = 0.05;
// A node moves from the tightest place of a row to its widest gap when that
// cuts the row's summed spacing error by at least this many stitch widths
// (small: any real gain; 0.02 measured best over the shared meshes against
// 0.1, 0.25 and 0.5).
constexpr double kBalanceGain = 0.02;
// At most this many such moves per row. 4 against 2 (measured with
// `remesh_bench --size 150`, then `--compile swg091n2`): gen-sock's rows go
// from 0.896 to 0.920 within 10% and its columns from 0.897 to 0.903, the
// duck's rows from 0.798 to 0.880, the bunny's from 0.840 to 0.858, and
// every mesh that compiled still does. 8 is no better and leaves the duck
// more transfers. (With 2 the cap was for gen-elbow's course 111, which the
// staged roll now plans.)
constexpr int kBalanceMoves = 4;
// A move takes no node from within this many stitch widths of an earlier
// move's new node, and puts none there beside an earlier move's hole.
constexpr double kBalanceApart = 3.0;
// A whole row linked to the one before with a link longer than this many
// rows is taken for a pinched loop (about to split or close), whose nodes
// carry over 1-1 instead. 3 against 2.5: the row after a merge or a split,
// whose columns by the saddle run up to about 2.6 rows whatever is done,
// is linked (with shaping) instead of carried over and stretched further.
// Measured with remesh_bench --size 150 --compile swg091n2: columns within
// 10% duck 0.859 -> 0.869, double torus 0.881 -> 0.890, pants 0.917 ->
// 0.924, the rest the same; over sizes 100-250 mm (65 runs) the same
// programs compile and columns go 0.928 -> 0.930 on average (3.5 measured
// the same).
constexpr double kPinchedLink = 3.0;
// Rounds of settling a row where its links put its nodes' parents, and
// linking again (refit_to_links). Measured with remesh_bench --size 150 on
// the shared meshes, rows within 10% on average: 0.918 without, 0.924 with
// one round (a first version of this), 0.930 with 4; columns 0.905, 0.907,
// 0.907. The bunny's rows: 0.866, 0.876, 0.901.
constexpr int kRefitPasses = 4;

// `t`: where each node is anchored (empty: where it is now).
void settle_row(std::vector<double>& p, double L, std::vector<double> t = {}) {
  const int n = static_cast<int>(p.size());
  if (n < 3) return;
  if (t.size() != p.size()) t = p;
  const double mu = kAnchor;
  for (int it = 0; it < 400; ++it) {
    double change = 0;
    for (int k = 0; k < n; ++k) {
      double before = k > 0 ? p[k - 1] : p[n - 1] - L;
      double after = k + 1 < n ? p[k + 1] : p[0] + L;
      double v = (before + after + mu * t[k]) / (2 + mu);
      change = std::max(change, std::fabs(v - p[k]));
      p[k] = v;
    }
    if (change < 1e-6 * L) break;
  }
}

Error unsupported(const std::string& msg, int face = -1) {
  Where w;
  w.face = face;
  return make_error(ErrorCode::Unsupported, "remesh: " + msg, std::move(w));
}

// Joins nodes, in row order, into a cycle of row edges.
void join_cycle(knitgraph::KnitGraph& g, const std::vector<int>& ids) {
  for (std::size_t i = 0; i < ids.size(); ++i) g.rows.push_back({ids[i], ids[(i + 1) % ids.size()]});
}

// Adds a row of nodes (a cycle) to the graph; returns the node indices.
// Without `row_edges` only the nodes (their row is joined later).
std::vector<int> add_row(knitgraph::KnitGraph& g, const std::vector<SurfacePoint>& pts, bool row_edges = true) {
  std::vector<int> ids;
  for (const auto& p : pts) {
    knitgraph::Node n;
    n.position = {p.position[0], p.position[1], p.position[2]};
    n.face = p.face;
    n.bary = p.bary;
    n.time = p.value;
    ids.push_back(static_cast<int>(g.nodes.size()));
    g.nodes.push_back(n);
  }
  if (row_edges) join_cycle(g, ids);
  return ids;
}

// Rotates a closed curve to start at its point nearest to `p`, so that a row
// sampled from it starts beside the previous row's first node and columns run
// straight instead of drifting by a fraction of a stitch. Curve points are at
// most an edge apart, so the start is off by less than half an edge.
SurfaceCurve start_near(const SurfaceCurve& c, const OpenMesh::Vec3d& p) {
  if (!c.closed || c.points.size() < 2) return c;
  std::size_t best = 0;
  for (std::size_t i = 1; i < c.points.size(); ++i)
    if ((c.points[i].position - p).sqrnorm() < (c.points[best].position - p).sqrnorm()) best = i;
  SurfaceCurve out;
  out.closed = true;
  out.points.insert(out.points.end(), c.points.begin() + static_cast<std::ptrdiff_t>(best), c.points.end());
  out.points.insert(out.points.end(), c.points.begin(), c.points.begin() + static_cast<std::ptrdiff_t>(best));
  return out;
}

// Adaptive sampling of the next row: its nodes start where the previous
// row's nodes project onto it, so columns run straight; where the row must
// lose nodes, neighbouring projections merge, and where it must gain them, a
// node goes between two; a few passes of smoothing along the row then spread
// the uneven spacing this leaves over the neighbours. Falls back to even
// spacing when the projections do not keep their order (a fold).
// Where the previous row's columns converge on one side of the loop and
// spread on the other (a bend), one node moves from the tightest place to the
// widest gap, as often as that brings the settled row's spacing nearer
// l = L / count: a decrease where the columns converge and an increase where
// they spread, so the row stays even and the columns straight (1-2 and 2-1
// links). Settled judges each move after settle_row, which spreads a move's
// effect over its neighbours (it evens out smooth convergence too); Local
// judges it by the three gaps it changes alone (fewer moves).
enum class Balance { Settled, Local, Off };
const char* to_string(Balance b) { return b == Balance::Settled ? "settled" : b == Balance::Local ? "local" : "off"; }

// Returns how many nodes it moved.
int balance_spacing(std::vector<double>& p, double L, Balance mode) {
  if (mode == Balance::Off) return 0;
  const int n = static_cast<int>(p.size());
  if (n < 6) return 0;
  int moves = 0;
  const double target = L / n;
  auto gap = [&](const std::vector<double>& q, int k) { return k + 1 < n ? q[k + 1] - q[k] : q[0] + L - q[n - 1]; };
  auto error = [&](std::vector<double> q) {
    settle_row(q, L);
    double e = 0;
    for (int k = 0; k < n; ++k) e += std::fabs(gap(q, k) - target);
    return e;
  };
  double now = error(p);
  std::vector<double> holes, added;  // where earlier moves took a node from and put it
  auto near = [&](const std::vector<double>& at, double x) {
    for (double y : at)
      if (std::fabs(std::remainder(x - y, L)) < kBalanceApart * target) return true;
    return false;
  };
  for (int round = 0; round < std::min(n / 4, kBalanceMoves); ++round) {
    // Settled: the places are looked for in the row as settle_row leaves it;
    // in the row as it is, the last move's hole (two gaps joined) would be
    // the widest gap, and the next move would undo it. Nor near an earlier
    // move: its hole, settled, is wider than the tight place round it, and
    // its new node tighter than the gap round it.
    std::vector<double> s = p;
    if (mode == Balance::Settled) settle_row(s, L);
    int widest = -1, tightest = -1;
    double best_pair = std::numeric_limits<double>::infinity();
    for (int k = 0; k < n; ++k) {
      const double gk = gap(s, k);
      if ((widest < 0 || gk > gap(s, widest)) && !near(holes, s[k] + 0.5 * gk)) widest = k;
      // Removing node k joins its two gaps.
      const double pair = gap(s, (k + n - 1) % n) + gk;
      if (k != 0 && pair < best_pair && !near(added, s[k])) best_pair = pair, tightest = k;  // node 0 stays (it starts the row)
    }
    if (tightest < 0 || widest < 0) return moves;
    if (widest == (tightest + n - 1) % n || widest == tightest) return moves;
    const double mid = widest + 1 < n ? 0.5 * (s[widest] + s[widest + 1]) : s[widest] + 0.5 * gap(s, widest);
    std::vector<double> q = p;
    q.erase(q.begin() + tightest);
    const double x = mid >= L + q[0] ? mid - L : mid;
    q.insert(std::upper_bound(q.begin(), q.end(), x), x);
    if (mode == Balance::Local) {
      const double gw = gap(p, widest), g1 = gap(p, (tightest + n - 1) % n), g2 = gap(p, tightest);
      const double before = std::fabs(gw - target) + std::fabs(g1 - target) + std::fabs(g2 - target);
      const double after = 2 * std::fabs(gw / 2 - target) + std::fabs(g1 + g2 - target);
      if (after > before - kBalanceGain * target) return moves;
      p = std::move(q);
      ++moves;
      continue;
    }
    const double then = error(q);
    if (then > now - kBalanceGain * target) return moves;
    holes.push_back(s[tightest]);
    added.push_back(x);
    p = std::move(q);
    ++moves;
    now = then;
  }
  return moves;
}

// A row being placed on its loop: node parameters along the loop measured
// from s0, and where the previous row's nodes project (the same measure).
struct NextRow {
  double s0 = 0, length = 0;
  std::vector<double> at;       // the nodes, increasing from 0
  std::vector<double> prev_at;  // the previous row's projections (empty: they fold)
  int balance_moves = 0;        // nodes balance_spacing moved (a decrease and an increase each)
};

NextRow sample_next_row(const SurfaceCurve& cv, const std::vector<SurfacePoint>& prev, int count, Balance balance) {
  const int n = static_cast<int>(prev.size());
  const double L = cv.length();
  std::vector<double> d(n + 1);
  const CurveProjector onto(cv);
  const double s0 = onto(prev[0].position).parameter;
  bool monotone = true;
  for (int i = 0; i < n; ++i) {
    double s = std::fmod(onto(prev[i].position).parameter - s0 + 2 * L, L);
    if (i > 0 && s < d[i - 1]) monotone = false;
    d[i] = s;
  }
  d[n] = L;
  std::vector<double> p;
  if (!monotone || count < (n + 1) / 2 || count > 2 * n) {
    for (int k = 0; k < count; ++k) p.push_back(L * k / count);
  } else if (count <= n) {
    // Merge the closest neighbours (each node at most once), so the spacing
    // evens out instead of compounding row after row.
    const int merges = n - count;
    std::vector<int> order(n);
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(), [&](int a, int b) { return d[a + 1] - d[a] < d[b + 1] - d[b]; });
    std::vector<bool> taken(n + 1, false), merge_at(n, false);
    int done = 0;
    for (int i : order) {
      if (done == merges) break;
      if (i == n - 1 || taken[i] || taken[i + 1]) continue;  // the pair (n-1, 0) would move the first node
      merge_at[i] = true;
      taken[i] = taken[i + 1] = true;
      ++done;
    }
    if (done < merges) {
      p.clear();
      for (int k = 0; k < count; ++k) p.push_back(L * k / count);
    } else {
      for (int i = 0; i < n; ++i) {
        if (merge_at[i]) {
          p.push_back(0.5 * (d[i] + d[i + 1]));
          ++i;
        } else {
          p.push_back(d[i]);
        }
      }
    }
  } else {
    // Split the widest gaps, one node per gap.
    const int inserts = count - n;
    std::vector<int> order(n);
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(), [&](int a, int b) { return d[a + 1] - d[a] > d[b + 1] - d[b]; });
    std::vector<bool> insert_after(n, false);
    for (int k = 0; k < inserts; ++k) insert_after[order[k]] = true;
    for (int i = 0; i < n; ++i) {
      p.push_back(d[i]);
      if (insert_after[i]) p.push_back(0.5 * (d[i] + d[i + 1]));
    }
  }
  const int moves = balance_spacing(p, L, balance);
  settle_row(p, L);
  NextRow out{s0, L, std::move(p), {}, moves};
  if (monotone) out.prev_at.assign(d.begin(), d.end() - 1);
  return out;
}

std::vector<SurfacePoint> points_of(const mesh::TriMesh& m, const SurfaceCurve& cv, const NextRow& r) {
  std::vector<double> p = r.at;
  for (double& x : p) x += r.s0;
  return points_at(m, cv, p);
}

// Settles a linked row again with each node anchored where its parents
// project: a decrease's node between its two, an increase's two nodes half a
// spacing either side of their one, any other over its parent. The first
// placement anchors nodes where the sampler put them, which the linking
// need not follow (it may take a decrease a node or two along), so a row's
// columns slant where it shapes. False when nothing would move.
bool refit_to_links(NextRow& r, const std::vector<Link>& links) {
  const int n = static_cast<int>(r.at.size());
  if (r.prev_at.empty() || n < 3) return false;
  const double L = r.length, gap = L / n;
  std::vector<std::vector<int>> parents(n);
  std::vector<int> kids(r.prev_at.size(), 0);
  for (const auto& l : links) parents[l.to].push_back(l.from), ++kids[l.from];
  std::vector<double> t = r.at;
  for (int k = 0; k < n; ++k) {
    if (parents[k].empty()) continue;
    double sum = 0;
    for (int a : parents[k]) {
      double x = r.prev_at[a];  // unwrapped to lie near the node
      while (x - r.at[k] > L / 2) x -= L;
      while (r.at[k] - x > L / 2) x += L;
      sum += x;
    }
    t[k] = sum / static_cast<double>(parents[k].size());
    if (parents[k].size() == 1 && kids[parents[k][0]] == 2) {
      const int after = (k + 1) % n;  // the pair may wrap round the row's start
      const bool first = parents[after].size() == 1 && parents[after][0] == parents[k][0];
      t[k] += first ? -0.5 * gap : 0.5 * gap;
    }
  }
  std::vector<double> p = r.at;
  settle_row(p, L, t);
  // Node 0 starts the row at the loop's start; the rest keep their order.
  const double shift = p[0];
  double moved = 0;
  for (int k = 0; k < n; ++k) {
    p[k] -= shift;
    if (k > 0 && !(p[k] > p[k - 1])) return false;
    moved = std::max(moved, std::fabs(p[k] - r.at[k]));
  }
  if (!(p[n - 1] < L)) return false;
  r.s0 += shift;
  r.at = std::move(p);
  for (double& x : r.prev_at) x = std::fmod(x - shift + 2 * L, L);
  return moved > 1e-3 * gap;
}

// Nodes for a row of this length: about one per stitch width, at least
// three, and (after a row of `prev` nodes) within the 1-2 / 2-1 linking
// limits of half to twice the previous count.
int row_count(double length, double lr, int prev = 0) {
  int n = std::max(3, static_cast<int>(std::lround(length / lr)));
  return prev > 0 ? std::clamp(n, (prev + 1) / 2, 2 * prev) : n;
}

// The longest link, to catch rows that do not follow each other (a branch of
// the surface ending, or an end boundary the rows are not parallel to).
double longest_link(const std::vector<Link>& links, const std::vector<SurfacePoint>& a,
                    const std::vector<SurfacePoint>& b) {
  double worst = 0;
  for (const auto& l : links) worst = std::max(worst, (a[l.from].position - b[l.to].position).norm());
  return worst;
}

std::vector<OpenMesh::Vec3d> positions(const std::vector<SurfacePoint>& pts) {
  std::vector<OpenMesh::Vec3d> out;
  for (const auto& p : pts) out.push_back(p.position);
  return out;
}

struct ActiveRow {
  std::vector<SurfacePoint> pts;
  std::vector<int> ids;  // graph node of each point
  // Per node, its link flags (link.hpp): kOneLink where it ends a short row
  // (Property 6.4), kTucked where a short row's turn tucks on it; empty when
  // none has any.
  std::vector<char> single;
};

// How far a graph and the remesher's counts had got, to go back to when a
// way of building a part of the graph is given up (the graph only grows).
struct GraphMark {
  GraphMark(const knitgraph::KnitGraph& g, const RemeshStats& st)
      : nodes(g.nodes.size()), rows(g.rows.size()), columns(g.columns.size()), stats(st) {}
  void restore(knitgraph::KnitGraph& g, RemeshStats& st) const {
    g.nodes.resize(nodes), g.rows.resize(rows), g.columns.resize(columns);
    st = stats;
  }
  std::size_t nodes, rows, columns;
  RemeshStats stats;
};

// What fill_wedge leaves for the boundary row: the top node of each column
// and its link flags.
struct WedgeTops {
  std::vector<int> top;
  std::vector<char> flags;
  bool own_order = false;  // the tops are not the row's one each (linked to the boundary from themselves)
};

// The value of a per-vertex function at a surface point.
double value_at(const mesh::TriMesh& m, const SurfacePoint& p, const std::vector<double>& f) {
  if (p.va >= 0) return (1 - p.t) * f[p.va] + p.t * f[p.vb];
  if (p.face < 0) return 0;
  int k = 0;
  double v = 0;
  for (auto vh : m.fv_range(m.face_handle(p.face))) v += p.bary[k++] * f[vh.idx()];
  return v;
}

// The mean length of the column edges from index `first` on; nullopt if none.
std::optional<double> mean_column_length(const knitgraph::KnitGraph& g, std::size_t first) {
  double sum = 0;
  std::size_t count = 0;
  for (std::size_t e = first; e < g.columns.size(); ++e) {
    sum += knitgraph::edge_length(g, g.columns[e]);
    ++count;
  }
  if (!count) return std::nullopt;
  return sum / static_cast<double>(count);
}

// Fills the wedge between a row and the boundary it ends on with short rows
// (thesis 6.1.1: short rows where the time runs ahead on one side). Column i
// of the row, `d_i` from where it meets the boundary (by distance, over the
// surface; incremental, in time), gets k_i = floor(d_i / row - 1/2) extra
// nodes, evened so neighbouring columns differ by at most one. Layer j is then the arcs of columns with k_i >= j: a short row
// each (a chain), or a whole row if it goes all round. Arcs shorter than two
// stitches are dropped (the 2 l_r minimum). Returns the top node of each
// column, for the boundary row to go on from, with its link flags (the
// row's own where a column gets no layer; kTucked where a short row's turn
// tucks on the top, as the tracer's rule 6.4 puts it: on the node before
// the short row's first node's parent, in row order).
Expected<WedgeTops> fill_wedge(knitgraph::KnitGraph& g, const mesh::TriMesh& m, const std::vector<double>& dist,
                               const ActiveRow& a_row, const std::vector<SurfacePoint>& end,
                               const std::vector<Link>& links, double row, RemeshStats& st,
                               const std::vector<double>* row_time = nullptr,
                               const std::vector<double>* end_time = nullptr) {
  // `dist`, the distance over the surface to the boundary: how many short
  // rows a column needs, and where on the surface its nodes go.
  // Vertices in a grid of cells one row across, for nearest-vertex lookups.
  const PointGrid grid(m, row);
  // The vertex near `q` on the level `level` of the distance to the boundary.
  auto on_surface = [&](const OpenMesh::Vec3d& q, double level) {
    int best = grid.nearest(q);
    if (best < 0) return q;
    // Walk over neighbours towards the level, staying near q.
    auto cost = [&](int v) { return std::fabs(dist[v] - level) + 0.25 * (m.point(m.vertex_handle(v)) - q).norm(); };
    for (int step = 0; step < 16; ++step) {
      int next = best;
      for (auto nb : m.vv_range(m.vertex_handle(best)))
        if (cost(nb.idx()) < cost(next)) next = nb.idx();
      if (next == best) break;
      best = next;
    }
    // Then onto the level itself: the crossing of the level on an edge of the
    // triangles round that vertex nearest q (a vertex alone would put two
    // columns that meet it on one point).
    OpenMesh::Vec3d out = m.point(m.vertex_handle(best));
    double out_d = std::numeric_limits<double>::infinity();
    for (auto fh : m.vf_range(m.vertex_handle(best)))
      for (auto heh : m.fh_range(fh)) {
        const int u = m.from_vertex_handle(heh).idx(), v = m.to_vertex_handle(heh).idx();
        const double du = dist[u] - level, dv = dist[v] - level;
        if (du * dv > 0 || du == dv) continue;
        const double s = du / (du - dv);
        const OpenMesh::Vec3d x = m.point(m.vertex_handle(u)) * (1 - s) + m.point(m.vertex_handle(v)) * s;
        if (const double dd = (x - q).sqrnorm(); dd < out_d) out_d = dd, out = x;
      }
    return out;
  };
  const int n = static_cast<int>(a_row.pts.size());
  std::vector<int> partner(n, -1);
  std::vector<double> d(n, 0);
  for (const auto& l : links) {
    const double len = (a_row.pts[l.from].position - end[l.to].position).norm();
    if (partner[l.from] < 0 || len > (a_row.pts[l.from].position - end[partner[l.from]].position).norm()) partner[l.from] = l.to;
  }
  for (int i = 0; i < n; ++i) d[i] = std::max(0.0, value_at(m, a_row.pts[i], dist));
  // A column has as many layers as fit before the boundary with at least
  // half a row to spare. Incremental: measured in time from the row to its
  // boundary node, layers one row apart in time (each short row keeps to
  // one time, Property 6.7). By distance: measured over the surface to the
  // boundary, so that columns are a row long where the boundary slants away
  // (the distance from the start grows slowly along a column that runs
  // across its levels); each layer is given one time, a row on from the
  // layer before.
  const bool by_distance = row_time == nullptr;
  std::vector<int> k(n, 0);
  std::vector<double> span(n, 0);
  for (int i = 0; i < n; ++i) {
    if (partner[i] < 0) return make_error(ErrorCode::Internal, "a column meets no boundary node");
    span[i] = by_distance ? d[i] : end[partner[i]].value - a_row.pts[i].value;
    k[i] = std::max(0, static_cast<int>(std::floor((span[i] - 0.5 * row) / row)));
  }
  // Neighbours differ by at most one (raising, so no gap grows), and every
  // arc of a layer is at least two columns wide (lowering lone columns).
  for (bool changed = true; changed;) {
    changed = false;
    for (int i = 0; i < n; ++i) {
      const int lo = std::max(k[(i + n - 1) % n], k[(i + 1) % n]) - 1;
      if (k[i] < lo) k[i] = lo, changed = true;
      if (k[i] > k[(i + n - 1) % n] && k[i] > k[(i + 1) % n]) k[i] -= 1, changed = true;
    }
  }
  const int layers = *std::max_element(k.begin(), k.end());
  std::vector<int> top = a_row.ids;
  std::vector<char> flags(n, 0);
  if (a_row.single.size() == static_cast<std::size_t>(n)) flags = a_row.single;
  for (int j = 1; j <= layers; ++j) {
    std::vector<int> ids(n, -1);
    for (int i = 0; i < n; ++i) {
      if (k[i] < j) continue;
      // One row per layer, or less where the evening-out above added layers.
      const double step = std::min(row, span[i] / (k[i] + 0.5));
      const double t = span[i] > 0 ? j * step / span[i] : static_cast<double>(j) / (k[i] + 1);
      const auto& a = a_row.pts[i];
      const auto& b = end[partner[i]];
      knitgraph::Node node;
      const OpenMesh::Vec3d p = on_surface(a.position + t * (b.position - a.position), (1 - t) * d[i]);
      node.position = {p[0], p[1], p[2]};
      node.time = by_distance ? a.value + j * row
                  : end_time    ? (*row_time)[i] + t * ((*end_time)[partner[i]] - (*row_time)[i])
                                : a.value + t * (b.value - a.value);
      ids[i] = static_cast<int>(g.nodes.size());
      g.nodes.push_back(node);
      g.columns.push_back({top[i], ids[i]});
      top[i] = ids[i];
      flags[i] = 0;
    }
    // A short row's turn tucks on the column before its first node; that
    // column has no node in this layer (neighbours differ by one), so its
    // top stays the node tucked on.
    for (int i = 0; i < n; ++i)
      if (ids[i] >= 0 && ids[(i + n - 1) % n] < 0) flags[(i + n - 1) % n] |= kTucked;
    // Row edges join neighbouring columns of the layer: a chain along each
    // arc (a short row), or a cycle when the layer goes all round.
    int arcs = 0;
    for (int i = 0; i < n; ++i) {
      if (ids[i] >= 0 && ids[(i + 1) % n] >= 0) g.rows.push_back({ids[i], ids[(i + 1) % n]});
      arcs += ids[i] >= 0 && ids[(i + n - 1) % n] < 0;
    }
    st.short_rows += arcs;
    ++st.rows;
  }
  return WedgeTops{std::move(top), std::move(flags)};
}

// By distance, the wedge between a row and the end boundary it meets at an
// angle, filled with short rows cut from the levels after the row's, one
// row apart: layer j is the level `first_level + (j - 1) * row` where it is
// more than half a row from the boundary (`to_end`: the distance to it) and
// at least two stitches long. Each such part lies over a run of the layer
// before's nodes (those that project inside it); the short row spans their
// projections, sampled every stitch width (as near as the nodes below can
// feed: the ends of short rows and the nodes turns tuck on feed one each),
// and is linked to them as a short row is (link_chains: ends 1-1, Property
// 6.4; 1-2 and 2-1 between), its turn tucking on the node before the run
// (the tracer's rule 6.4), which the run must leave. fill_wedge carries the
// row's columns on toward the boundary instead; they run at a slant to the
// levels, so each of its layers moves on less than a row across them, stays
// longer than the level there and keeps a column per node of the row: on
// gen-elbow its short rows' edges grow from 1.0 to 1.3 stitch widths. Cut
// from the levels, the layers shorten as the wedge narrows and take fewer
// nodes (2-1 links). Returns the tops, the nodes nothing is knit on, in row
// order (own_order), for the boundary row; nullopt, and the graph as it
// was, where no layer fits or one does not fit so (a level all round near
// the row, a part over nodes of two layers or of two runs, two short rows
// sharing nodes or tucking on another's).
std::optional<WedgeTops> wedge_by_levels(knitgraph::KnitGraph& g, const mesh::TriMesh& m, const std::vector<double>& to_end,
                                         const std::function<std::vector<SurfaceCurve>(double)>& level_at,
                                         double first_level, const ActiveRow& a_row, double row, double lr,
                                         RemeshStats& st) {
  struct Front {
    int id;
    OpenMesh::Vec3d at;
    int layer;
    char flags;
  };
  const int n = static_cast<int>(a_row.pts.size());
  std::vector<Front> front;
  for (int i = 0; i < n; ++i)
    front.push_back({a_row.ids[i], a_row.pts[i].position, 0,
                     a_row.single.size() == static_cast<std::size_t>(n) ? a_row.single[i] : char{0}});
  const GraphMark mark(g, st);
  auto fail = [&]() -> std::optional<WedgeTops> {
    mark.restore(g, st);
    return std::nullopt;
  };
  for (int j = 1;; ++j) {
    const double level = first_level + (j - 1) * row;
    auto near_below = [&](const OpenMesh::Vec3d& p) {
      for (const Front& f : front)
        if (f.layer == j - 1 && (f.at - p).norm() < 1.6 * row) return true;
      return false;
    };
    // The parts of the level far enough from the boundary, near the layer
    // before (the level's curves elsewhere on the surface are other rows').
    std::vector<SurfaceCurve> parts;
    for (const SurfaceCurve& cv : level_at(level)) {
      const std::size_t np = cv.points.size();
      std::vector<char> far(np);
      bool all = true;
      for (std::size_t i = 0; i < np; ++i) {
        far[i] = value_at(m, cv.points[i], to_end) >= 0.5 * row;
        all = all && far[i];
      }
      if (all && cv.closed) {
        bool near = false;
        for (std::size_t i = 0; i < np && !near; i += 4) near = near_below(cv.points[i].position);
        if (near) return fail();  // a whole row: no wedge
        continue;
      }
      std::size_t start = 0;
      if (cv.closed)
        while (start < np && far[start]) ++start;  // begin at a near point, so no part wraps
      for (std::size_t q = 0; q < np;) {
        const std::size_t i = (start + q) % np;
        if (!far[i]) {
          ++q;
          continue;
        }
        SurfaceCurve part;
        while (q < np && far[(start + q) % np]) part.points.push_back(cv.points[(start + q++) % np]);
        if (part.points.size() < 2 || part.length() < 2 * lr) continue;
        if (near_below(part.points[part.points.size() / 2].position)) parts.push_back(std::move(part));
      }
    }
    if (parts.empty()) break;
    std::set<int> under_ids, tucked_ids;
    for (SurfaceCurve& part : parts) {
      const int nf = static_cast<int>(front.size());
      // The nodes below: the run of the last layer's that project inside
      // the part, near it. The short row spans their projections, so its
      // ends stand straight above theirs.
      const double L = part.length();
      std::vector<CurveProjection> pr(nf);
      std::vector<char> over(nf, 0);
      const CurveProjector onto(part);
      for (int f = 0; f < nf; ++f) {
        if (front[f].layer != j - 1) continue;
        pr[f] = onto(front[f].at);
        over[f] = pr[f].distance < 2.5 * row && pr[f].parameter > 1e-6 * L && pr[f].parameter < (1 - 1e-6) * L;
      }
      // The longest such run (a node or two apart from it, near where the
      // level turns toward the boundary, stay below it as they are).
      std::vector<int> under;
      int other = 0;
      for (int f = 0; f < nf; ++f) {
        if (!over[f] || over[(f + nf - 1) % nf]) continue;
        std::vector<int> run;
        for (int x = f; over[x] && static_cast<int>(run.size()) < nf; x = (x + 1) % nf) run.push_back(x);
        if (run.size() > under.size()) std::swap(run, under);
        other = std::max(other, static_cast<int>(run.size()));
      }
      if (under.empty() || other > 2) return fail();
      // The turn tucks beside the first node's parent (the tracer's rule
      // 6.4): on the node before it in its row, which the first node below
      // must have (a short row's end has none).
      if (front[(under.front() + nf - 1) % nf].layer != j - 1) under.erase(under.begin());
      const int count_under = static_cast<int>(under.size());
      if (count_under < 2) return fail();
      const int first = under.front();
      // The part runs the way of the row below it (Property 6.1).
      double s0 = pr[under.front()].parameter, s1 = pr[under.back()].parameter;
      if (s1 < s0) {
        std::reverse(part.points.begin(), part.points.end());
        s0 = L - s0, s1 = L - s1;
      }
      std::vector<OpenMesh::Vec3d> below;
      std::vector<char> flags;
      for (int f : under) {
        below.push_back(front[f].at), flags.push_back(front[f].flags);
        if (!under_ids.insert(front[f].id).second) return fail();
      }
      // As many nodes as the part's length wants; where the nodes below
      // cannot feed that many (the ends of short rows and the nodes turns
      // tuck on feed one each), nearer the count below, down to one each.
      const int want = std::clamp(static_cast<int>(std::lround((s1 - s0) / lr)) + 1,
                                  std::max(2, (count_under + 1) / 2), 2 * count_under);
      std::vector<SurfacePoint> pts;
      std::vector<Link> links;
      for (int count = want;; count += count < count_under ? 1 : -1) {
        std::vector<double> params;
        for (int y = 0; y < count; ++y) params.push_back(s0 + (s1 - s0) * y / (count - 1));
        pts = points_at(m, part, params);
        links = link_chains(below, positions(pts), flags);
        if (!links.empty() || count == count_under) break;
      }
      if (links.empty()) return fail();
      std::vector<Front> added;
      for (std::size_t y = 0; y < pts.size(); ++y) {
        knitgraph::Node node;
        node.position = {pts[y].position[0], pts[y].position[1], pts[y].position[2]};
        node.face = pts[y].face;
        node.bary = pts[y].bary;
        node.time = level;
        added.push_back({static_cast<int>(g.nodes.size()), pts[y].position, j,
                         y == 0 || y + 1 == pts.size() ? kOneLink : char{0}});
        g.nodes.push_back(node);
        if (y) g.rows.push_back({added[y - 1].id, added[y].id});
      }
      for (const auto& l : links) g.columns.push_back({front[under[l.from]].id, added[l.to].id});
      // The turn tucks on the node before the first node below, in row
      // order (the tracer's rule 6.4): that node goes on no further.
      Front& tuck = front[(first + nf - 1) % nf];
      tuck.flags |= kTucked;
      tucked_ids.insert(tuck.id);
      // The short row takes the place of the nodes below it in the front.
      std::vector<Front> next;
      for (int f = 0; f < nf; ++f) {
        if (f == first) next.insert(next.end(), added.begin(), added.end());
        if (std::find(under.begin(), under.end(), f) == under.end()) next.push_back(front[f]);
      }
      front = std::move(next);
      ++st.short_rows;
    }
    for (int id : tucked_ids)
      if (under_ids.count(id)) return fail();
    ++st.rows;
  }
  if (g.nodes.size() == mark.nodes) return std::nullopt;
  WedgeTops out;
  for (const Front& f : front) out.top.push_back(f.id), out.flags.push_back(f.flags);
  out.own_order = true;
  return out;
}

// The point of triangle abc nearest p, and its barycentric coordinates
// (Ericson, Real-Time Collision Detection 5.1.5).
std::pair<OpenMesh::Vec3d, std::array<double, 3>> closest_in_triangle(const OpenMesh::Vec3d& p, const OpenMesh::Vec3d& a,
                                                                     const OpenMesh::Vec3d& b, const OpenMesh::Vec3d& c) {
  const OpenMesh::Vec3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab | ap, d2 = ac | ap;
  if (d1 <= 0 && d2 <= 0) return {a, {1, 0, 0}};
  const OpenMesh::Vec3d bp = p - b;
  const double d3 = ab | bp, d4 = ac | bp;
  if (d3 >= 0 && d4 <= d3) return {b, {0, 1, 0}};
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    return {a + ab * v, {1 - v, v, 0}};
  }
  const OpenMesh::Vec3d cp = p - c;
  const double d5 = ab | cp, d6 = ac | cp;
  if (d6 >= 0 && d5 <= d6) return {c, {0, 0, 1}};
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    return {a + ac * w, {1 - w, 0, w}};
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {b + (c - b) * w, {0, 1 - w, w}};
  }
  const double denom = 1 / (va + vb + vc);
  const double v = vb * denom, w = vc * denom;
  return {a + ab * v + ac * w, {1 - v - w, v, w}};
}

// Time-based accept/discard (thesis 6.1.1): of the next loop `sc` (the level
// one row on from `a_row`), the parts whose time is at most the row's
// latest, t_active, are accepted and the rest is discarded. Accepted parts
// shorter than 2 l_r are dropped. When all of the loop is accepted, or
// nothing is left, the caller takes the whole loop as the next row (nullopt
// here). Otherwise each accepted part becomes a short row (a chain) over
// the run of the row's nodes that project onto it, linked to them with its
// ends 1-1 (Property 6.4), and the returned active row is the row with each
// such run replaced by its short row: the nodes under the discarded parts
// wait for a later level.
std::optional<ActiveRow> short_rows(knitgraph::KnitGraph& g, const mesh::TriMesh& m, const std::vector<double>& time,
                                    const SurfaceCurve& sc, const ActiveRow& a_row, double lr) {
  const std::size_t np = sc.points.size(), n = a_row.pts.size();
  if (np < 3 || n < 4 || !sc.closed) return std::nullopt;
  double t_active = -std::numeric_limits<double>::infinity();
  for (const auto& p : a_row.pts) t_active = std::max(t_active, p.value);
  std::vector<double> par(np, 0);
  std::vector<char> keep(np);
  std::size_t kept = 0;
  for (std::size_t i = 0; i < np; ++i) {
    if (i > 0) par[i] = par[i - 1] + (sc.points[i].position - sc.points[i - 1].position).norm();
    keep[i] = value_at(m, sc.points[i], time) <= t_active;
    kept += keep[i];
  }
  if (kept == 0 || kept == np) return std::nullopt;
  const double L = sc.length();
  // Accepted parts: (start parameter, length), each at least 2 l_r.
  std::vector<std::pair<double, double>> parts;
  std::size_t first = 0;
  while (!(keep[first] && !keep[(first + np - 1) % np])) ++first;
  for (std::size_t q = 0; q < np;) {
    const std::size_t i = (first + q) % np;
    if (!keep[i]) {
      ++q;
      continue;
    }
    std::size_t len = 0;
    while (q + len < np && keep[(first + q + len) % np]) ++len;
    const std::size_t j = (first + q + len - 1) % np;
    const double a = par[i], b = par[j] >= par[i] ? par[j] : par[j] + L;
    if (b - a >= 2 * lr) parts.push_back({a, b - a});
    q += len;
  }
  if (parts.empty()) return std::nullopt;
  // Where the row's nodes project onto the loop.
  std::vector<double> proj(n);
  const CurveProjector onto(sc);
  for (std::size_t i = 0; i < n; ++i) proj[i] = onto(a_row.pts[i].position).parameter;
  struct Run {
    std::size_t begin = 0, length = 0;  // in the row, cyclically
    std::vector<SurfacePoint> pts;
    std::vector<int> ids;
  };
  std::vector<Run> runs;
  std::vector<char> taken(n, 0), tucked_on(n, 0);
  // The tracer turns a short row by tucking on the loop beside its first
  // node's parent (the parent's row predecessor): that node must exist and
  // go on in one column. In this row it is marked to; already linked, its
  // column must be one.
  std::map<int, int> row_prev, col_out;
  for (const auto& e : g.rows) row_prev[e.to] = e.from;
  for (const auto& e : g.columns) ++col_out[e.from];
  std::map<int, std::size_t> in_row;
  for (std::size_t i = 0; i < n; ++i) in_row[a_row.ids[i]] = i;
  auto can_turn = [&](std::size_t b) {
    auto it = row_prev.find(a_row.ids[b]);
    if (it == row_prev.end()) return false;
    auto here = in_row.find(it->second);
    if (here != in_row.end()) return !taken[here->second] && here->second != b;
    auto c = col_out.find(it->second);
    return c != col_out.end() && c->second == 1;
  };
  for (const auto& part : parts) {
    const double a = part.first, len = part.second;  // not a structured binding: clang will not capture one
    auto inside = [&](std::size_t i) { return std::fmod(proj[i] - a + 2 * L, L) <= len; };
    // The longest run of consecutive nodes inside the part.
    std::size_t best_b = 0, best_l = 0;
    for (std::size_t b = 0; b < n; ++b) {
      if (!inside(b) || inside((b + n - 1) % n) || taken[b]) continue;
      std::size_t l = 0;
      while (l < n && inside((b + l) % n) && !taken[(b + l) % n]) ++l;
      // Start where the row can turn.
      std::size_t b2 = b;
      while (l > 0 && !can_turn(b2)) b2 = (b2 + 1) % n, --l;
      if (l > best_l) best_b = b2, best_l = l;
    }
    std::size_t taken_now = 0;
    for (char t : taken) taken_now += t;
    if (best_l < 2 || taken_now + best_l >= n) continue;  // some node must wait (else the row is whole)
    double qa = proj[best_b], qb = proj[(best_b + best_l - 1) % n];
    if (qb < qa) qb += L;
    if (qb - qa < lr) continue;
    const int r = static_cast<int>(best_l);
    const int count = std::clamp(static_cast<int>(std::lround((qb - qa) / lr)) + 1, std::max(2, (r + 1) / 2), 2 * r);
    std::vector<double> params;
    for (int j = 0; j < count; ++j) params.push_back(qa + (qb - qa) * j / (count - 1));
    std::vector<SurfacePoint> pts = points_at(m, sc, params);
    for (auto& p : pts) p.value = value_at(m, p, time);
    std::vector<OpenMesh::Vec3d> from, to;
    std::vector<char> single;
    for (std::size_t q = 0; q < best_l; ++q) {
      const std::size_t i = (best_b + q) % n;
      from.push_back(a_row.pts[i].position);
      single.push_back(a_row.single.empty() ? 0 : a_row.single[i]);
    }
    for (const auto& p : pts) to.push_back(p.position);
    const auto links = link_chains(from, to, single);
    if (links.empty()) continue;
    Run run{best_b, best_l, pts, {}};
    for (const auto& p : pts) {
      knitgraph::Node node;
      node.position = {p.position[0], p.position[1], p.position[2]};
      node.face = p.face;
      node.bary = p.bary;
      node.time = p.value;
      run.ids.push_back(static_cast<int>(g.nodes.size()));
      g.nodes.push_back(node);
    }
    for (std::size_t j = 0; j + 1 < run.ids.size(); ++j) g.rows.push_back({run.ids[j], run.ids[j + 1]});
    for (const auto& l : links) g.columns.push_back({a_row.ids[(best_b + l.from) % n], run.ids[l.to]});
    for (std::size_t q = 0; q < best_l; ++q) taken[(best_b + q) % n] = 1;
    if (auto prev = row_prev.find(a_row.ids[best_b]); prev != row_prev.end())
      if (auto here = in_row.find(prev->second); here != in_row.end()) tucked_on[here->second] = 1;
    runs.push_back(std::move(run));
  }
  if (runs.empty()) return std::nullopt;
  // The next active row: from a node no run takes, round the row, each run
  // replaced by its short row.
  std::size_t start = 0;
  while (taken[start]) ++start;
  ActiveRow out;
  for (std::size_t q = 0; q < n; ++q) {
    const std::size_t i = (start + q) % n;
    if (!taken[i]) {
      out.pts.push_back(a_row.pts[i]);
      out.ids.push_back(a_row.ids[i]);
      out.single.push_back(static_cast<char>((a_row.single.empty() ? 0 : a_row.single[i]) | (tucked_on[i] ? kTucked : 0)));
      continue;
    }
    for (const Run& run : runs)
      if (run.begin == i)
        for (std::size_t j = 0; j < run.ids.size(); ++j) {
          out.pts.push_back(run.pts[j]);
          out.ids.push_back(run.ids[j]);
          out.single.push_back(j == 0 || j + 1 == run.ids.size() ? kOneLink : 0);
        }
  }
  return out;
}

// A run of consecutive nodes of a row (cyclically) that go to one target.
struct Arc {
  int row = 0;
  int first = 0;
  int length = 0;
  int target = -1;
};

// Splits a cyclic sequence of targets into runs of equal targets (-1: the
// node reaches no loop).
std::optional<std::vector<Arc>> split_into_arcs(std::vector<int> t, bool fill_ended_gaps,
                                                const std::map<std::size_t, std::size_t>& mates = {}) {
  const int n = static_cast<int>(t.size());
  // With `fill_ended_gaps` (by distance), at a split: nodes that reach no
  // loop between two runs of nodes that go on to the same loop go on to it
  // too. Ended there, they leave a gap that loop's row must close over as
  // well as over the other branch, and no tube layout has room for both
  // (Property 6.6). So do nodes between runs to two loops that share one
  // row first (`mates`, a split into three made as two), onto the run
  // before them: that row would close over them too.
  if (fill_ended_gaps) {
    std::set<int> loops(t.begin(), t.end());
    loops.erase(-1);
    auto one_row = [&](int a, int b) {
      if (a == b) return true;
      const auto m = mates.find(static_cast<std::size_t>(a));
      return m != mates.end() && static_cast<int>(m->second) == b;
    };
    if (loops.size() > 1)
      for (int i = 0; i < n; ++i) {
        if (t[i] != -1 || t[(i + n - 1) % n] == -1) continue;
        int len = 0;
        while (len < n && t[(i + len) % n] == -1) ++len;
        const int before = t[(i + n - 1) % n];
        if (len < n && one_row(before, t[(i + len) % n]))
          for (int q = 0; q < len; ++q) t[(i + q) % n] = before;
      }
  }
  // Near a saddle, nodes between two loops flicker between them: runs of one
  // or two nodes take the target of the run around them.
  for (bool changed = true; changed && n > 4;) {
    changed = false;
    for (int i = 0; i < n; ++i) {
      int prev = t[(i + n - 1) % n];
      if (t[i] == prev) continue;
      int len = 1;
      while (len < 3 && t[(i + len) % n] == t[i]) ++len;
      int after = t[(i + len) % n];
      if (len <= 2 && after == prev) {
        for (int q = 0; q < len; ++q) t[(i + q) % n] = prev;
        changed = true;
      }
    }
  }
  std::vector<Arc> arcs;
  if (n == 0) return arcs;
  int start = 0;
  while (start < n && t[start] == t[(start + n - 1) % n]) ++start;
  if (start == n) return std::vector<Arc>{{0, 0, n, t[0]}};  // one target all round
  for (int i = 0; i < n;) {
    int first = (start + i) % n, len = 1;
    while (i + len < n && t[(start + i + len) % n] == t[first]) ++len;
    arcs.push_back({0, first, len, t[first]});
    i += len;
  }
  // A loop may take several runs (a bump closing between them, or a small
  // loop splitting off the middle of a run): its nodes are then ordered by
  // where they land on it, and the property checks judge the result.
  return arcs;
}

// A whole row that goes into a merge has no run boundary to start from
// (split_into_arcs starts it at node 0), but it lands on the merged loop as
// an arc running from one side of the saddle round to the other: start it
// after the widest forward step between neighbours' projections, where the
// other rows' arcs come in. Started anywhere else it wraps past them, and
// the merged row interleaves the rows (its columns cross the saddle).
void cut_at_wrap(Arc& arc, const std::vector<SurfacePoint>& row, const SurfaceCurve& loop) {
  const int n = static_cast<int>(row.size());
  if (arc.length != n || n < 2) return;
  const double L = loop.length();
  std::vector<double> s(n);
  const CurveProjector onto(loop);
  for (int i = 0; i < n; ++i) s[i] = onto(row[i].position).parameter;
  int widest = 0;
  double best = -1;
  for (int i = 0; i < n; ++i) {
    const double step = std::fmod(s[(i + 1) % n] - s[i] + 2 * L, L);
    if (step > best) best = step, widest = i;
  }
  arc.first = (widest + 1) % n;
}

// The boundary loop a chain ends on (its end points lie on boundary edges).
int boundary_loop_of(const mesh::TriMesh& m, const std::vector<std::vector<int>>& loops, const SurfaceCurve& chain) {
  (void)m;
  for (const SurfacePoint* p : {&chain.points.front(), &chain.points.back()})
    for (std::size_t l = 0; l < loops.size(); ++l)
      if (std::find(loops[l].begin(), loops[l].end(), p->va) != loops[l].end() ||
          std::find(loops[l].begin(), loops[l].end(), p->vb) != loops[l].end())
        return static_cast<int>(l);
  return -1;
}

std::string fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f", v);
  return buf;
}

}  // namespace

namespace {

// A row sampled on a loop of this level before it is linked (by shapes(),
// kept so that the row is not sampled twice).
struct SampledRow {
  int curve = -1, count = 0;
  NextRow row;
};

// Whether some active row will shape on the level `curves`: it reaches one
// loop that no other row reaches, whose length wants another count of nodes,
// or where the sampler would move a node from where columns converge to
// where they spread (a bend: a decrease and an increase). Splits, merges and
// closing branches carry nodes over 1-1, without shaping. The rows it
// samples go into `sampled` (one per active row).
bool shapes(const std::vector<ActiveRow>& active, const std::vector<std::vector<int>>& target,
            const std::vector<SurfaceCurve>& curves, double lr, Balance balance,
            std::vector<std::optional<SampledRow>>& sampled) {
  sampled.assign(active.size(), std::nullopt);
  std::vector<int> rows_reaching(curves.size(), 0);
  std::vector<int> only(active.size(), -2);
  for (std::size_t r = 0; r < active.size(); ++r) {
    for (int t : target[r]) only[r] = only[r] == -2 || only[r] == t ? t : -1;
    std::set<int> reached(target[r].begin(), target[r].end());
    for (int t : reached)
      if (t >= 0) ++rows_reaching[t];
  }
  for (std::size_t r = 0; r < active.size(); ++r) {
    const int t = only[r];
    if (t < 0 || rows_reaching[t] != 1 || !curves[t].closed) continue;
    const int n = static_cast<int>(active[r].pts.size());
    if (row_count(curves[t].length(), lr, n) != n) return true;
    sampled[r] = SampledRow{t, n, sample_next_row(start_near(curves[t], active[r].pts[0].position), active[r].pts, n, balance)};
    if (sampled[r]->row.balance_moves > 0) return true;
  }
  return false;
}

Expected<knitgraph::KnitGraph> remesh_once(const mesh::TriMesh& m, const std::vector<double>& time,
                                           field::FieldSolver& solver, const StitchSize& stitch,
                                           const Progress& progress, RemeshStats* stats, Balance balance,
                                           bool incremental) {
  if (!(stitch.width_mm > 0) || !(stitch.height_mm > 0))
    return make_error(ErrorCode::InvalidArgument, "remesh: stitch width and height must be positive");
  if (time.size() != m.n_vertices())
    return make_error(ErrorCode::InvalidArgument, "remesh: the time function needs one value per vertex");
  const double lr = stitch.width_mm, row = 2.0 * stitch.height_mm;
  RemeshStats st;

  // --- where knitting starts
  auto loops = field::boundary_loops(m);
  std::vector<int> sources;
  int start_loop = -1;
  if (!loops.empty()) {
    double best = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < loops.size(); ++i) {
      double mean = 0;
      for (int v : loops[i]) mean += time[v];
      mean /= static_cast<double>(loops[i].size());
      if (mean < best) best = mean, start_loop = static_cast<int>(i);
    }
    sources = loops[start_loop];
    st.start = "boundary loop";
  } else {
    sources = {static_cast<int>(std::min_element(time.begin(), time.end()) - time.begin())};
    st.start = "time minimum";
  }
  auto dist = solver.geodesic_distance(sources);
  if (!dist) return dist.error();
  std::vector<double>& d = *dist;
  if (start_loop >= 0)
    for (int v : sources) d[v] = 0;  // the start loop is the zero level exactly
  st.max_distance_mm = *std::max_element(d.begin(), d.end());
  // By distance every level is one of d: found from the faces near it.
  std::optional<LevelSetIndex> d_levels;
  if (!incremental) d_levels.emplace(m, d);
  auto level_of_d = [&](double c) { return d_levels ? d_levels->level_set(c) : level_set(m, d, c); };
  if (!report(progress, 0.0, "geodesic distance from the start"))
    return make_error(ErrorCode::Cancelled, "remesh: cancelled");

  knitgraph::KnitGraph g;
  g.stitch_width_mm = stitch.width_mm;
  g.stitch_height_mm = stitch.height_mm;
  // Incremental: nodes carry the time function (rows are judged by it); by
  // distance they carry the distance from the start their row was cut at.
  auto timed = [&](std::vector<SurfacePoint> pts) {
    if (incremental)
      for (auto& p : pts) p.value = value_at(m, p, time);
    return pts;
  };

  // --- the first row
  std::vector<SurfacePoint> prev_pts;
  double level = 0;
  if (start_loop >= 0) {
    SurfaceCurve c = boundary_curve(m, loops[start_loop], d);
    int count = row_count(c.length(), lr);
    prev_pts = timed(resample(m, c, count));
  } else {
    // Around a point: the first row is the smallest level set with room for
    // a ring of stitches (a circle of circumference about 5 l_r).
    level = 5.0 * lr / (2 * M_PI);
    auto curves = level_of_d(level);
    if (curves.size() != 1 || !curves[0].closed)
      return unsupported("the first row around the start is not a single loop");
    int count = row_count(curves[0].length(), lr);
    prev_pts = timed(resample(m, curves[0], count));
  }
  st.start_level_mm = level;
  std::vector<ActiveRow> active;
  active.push_back({prev_pts, add_row(g, prev_pts), {}});
  st.rows = 1;
  std::vector<bool> loop_used(loops.size(), false);
  if (start_loop >= 0) loop_used[start_loop] = true;

  // --- one level every 2 l_c; each active row goes on to the loop(s) it meets
  const double end = st.max_distance_mm;
  const double span = end - level;
  const double t_lo = *std::min_element(time.begin(), time.end()), t_hi = *std::max_element(time.begin(), time.end());
  // Incremental: the distance over the surface from the active rows (thesis
  // 6.1.1), by the heat method (one solve on the prefactored solver per
  // level), shifted to 0 at the rows' nodes on average. The heat starts on
  // the rows (their nodes and the straight row edges between them, sampled
  // every half mesh edge and put on the surface in barycentric shares) and
  // back along each node's columns into it: heat on one side of a row only,
  // so that the distance ahead is measured from the row itself (heat on the
  // row alone turns back across it). The thesis measures it on the mesh
  // with the knit part trimmed off; here that part is cut off for slicing
  // only (trim.hpp).
  const double h = solver.mean_edge_length();
  std::optional<PointGrid> grid;
  if (incremental) grid.emplace(m, 2 * h);
  const FaceCorners corners = incremental ? face_corners(m) : FaceCorners{};
  auto nearest_to = [&](const OpenMesh::Vec3d& q) { return grid ? grid->nearest(q) : -1; };
  std::vector<double> front_d;
  // Incremental, per level: each active node's column parents (the heat
  // goes back along them; a node takes no level behind where it came from).
  std::map<int, std::vector<int>> active_parents;
  auto find_active_parents = [&] {
    active_parents.clear();
    std::set<int> in_rows;
    for (const auto& a : active) in_rows.insert(a.ids.begin(), a.ids.end());
    for (const auto& e : g.columns)
      if (in_rows.count(e.to)) active_parents[e.to].push_back(e.from);
  };
  // Trimming (thesis 6.1.1, trim.hpp): what is knit is cut off for
  // slicing, each level's curves taken from the distance with knit vertices
  // two rows below the rows.
  std::vector<char> knit(incremental ? m.n_vertices() : 0, 0);
  auto to_slice = [&](const std::vector<double>& dist) { return trimmed_distance(dist, knit, -2 * row); };
  auto front_distance = [&]() -> std::optional<Error> {
    std::map<int, double> heat;
    auto add = [&](const OpenMesh::Vec3d& q, double w) {
      const int v = nearest_to(q);
      if (v < 0) return;
      double best = std::numeric_limits<double>::infinity();
      std::array<int, 3> tri{v, v, v};
      std::array<double, 3> bary{1, 0, 0};
      for (auto fh : m.vf_range(m.vertex_handle(v))) {
        std::array<int, 3> t{};
        int k = 0;
        for (auto vh : m.fv_range(fh)) t[k++] = vh.idx();
        const auto [x, b] = closest_in_triangle(q, m.point(m.vertex_handle(t[0])), m.point(m.vertex_handle(t[1])),
                                                m.point(m.vertex_handle(t[2])));
        if (const double dd = (x - q).sqrnorm(); dd < best) best = dd, tri = t, bary = b;
      }
      for (int k = 0; k < 3; ++k)
        if (bary[k] > 1e-9) heat[tri[k]] += w * bary[k];
    };
    auto add_segment = [&](const OpenMesh::Vec3d& p, const OpenMesh::Vec3d& q) {
      const int steps = std::max(1, static_cast<int>(std::ceil((q - p).norm() / (0.5 * h))));
      const double w = (q - p).norm() / steps;
      for (int j = 0; j < steps; ++j) add(p + (q - p) * ((j + 0.5) / steps), w);
    };
    for (const ActiveRow& a : active) {
      const std::size_t n = a.pts.size();
      for (std::size_t i = 0; i < n; ++i) {
        add_segment(a.pts[i].position, a.pts[(i + 1) % n].position);
        if (auto it = active_parents.find(a.ids[i]); it != active_parents.end())
          for (int pa : it->second) {
            const auto& pp = g.nodes[pa].position;
            add_segment(a.pts[i].position, OpenMesh::Vec3d(pp[0], pp[1], pp[2]));
          }
      }
    }
    std::vector<field::WeightedSource> src;
    for (const auto& [v, w] : heat) src.push_back({v, w});
    auto dd = solver.geodesic_distance(std::span<const field::WeightedSource>(src));
    if (!dd) return dd.error();
    double mean = 0;
    std::size_t count = 0;
    for (const ActiveRow& a : active)
      for (const auto& p : a.pts) mean += value_at(m, p, *dd), ++count;
    mean /= static_cast<double>(std::max<std::size_t>(count, 1));
    for (double& x : *dd) x -= mean;
    front_d = std::move(*dd);
    return std::nullopt;
  };
  // A guard for the incremental walk: each level moves some row on.
  const int max_levels = incremental ? 16 * static_cast<int>(end / row + 1) + 64 : 0;
  // And a guard on the graph's growth: a stitch covers l_r x 2 l_c of the
  // surface, so twenty times the nodes that fit on it means the rows have
  // run away (a level set gone wrong), not a pattern. Stopped here, before
  // memory runs out.
  double area = 0;
  for (double a : solver.vertex_areas()) area += a;
  const double max_nodes = 20.0 * area / (lr * row) + 10000.0;
  int last_face = -1;  // where the last level's first row lay
  // By distance, a level where some row will shape (its next loop wants
  // another count of nodes, or a bend a decrease and an increase) is cut
  // nearer: see shaping_row_spacing() in remesh.hpp.
  const double shaping_step = shaping_row_spacing(stitch);
  double last_level = level;
  // By distance, the mean length of the last level's column edges over the
  // distance between the two levels: 1 where columns run straight from level
  // to level, more where the linking slants them (round a bend, at shaping).
  // The next level is nearer by as much, so that column edges keep 2 l_c on
  // average; never nearer than a shaping level. Measured with remesh_bench
  // (columns within 10%, then rows): at 150 mm 11 of 13 shared meshes meet
  // 90/90 (9 before; the duck's columns 0.869 -> 0.913, the double torus
  // 0.890 -> 0.902, spot 0.882 -> 0.875), at 100-250 mm 48 of 65 (41), columns
  // 0.930 -> 0.941 and rows 0.955 -> 0.954 on average, 0.8% more nodes. As
  // low as 0.91 or 0.95 of a row instead of a shaping level's 0.93: 47 and 48 of 65.
  double slant = 1.0;
  for (int k = 1; !active.empty(); ++k) {
    double c = incremental ? row : last_level + row * std::clamp(1.0 / slant, shaping_step / row, 1.0);
    const double from_level = last_level;
    const std::size_t first_column = g.columns.size(), first_node = g.nodes.size(), rows_before = active.size();
    if (!incremental && c >= end - 0.25 * row) break;
    last_face = active[0].pts[0].face;
    if (static_cast<double>(g.nodes.size()) > max_nodes)
      return unsupported("the rows grow without bound (" + std::to_string(g.nodes.size()) + " nodes after " + std::to_string(k - 1) +
                             " levels, where about " + std::to_string(static_cast<long>(area / (lr * row))) + " fit on the surface)",
                         last_face);
    if (incremental) {
      if (k > max_levels) return unsupported("the rows stop moving on (" + std::to_string(k) + " levels)", active[0].pts[0].face);
      find_active_parents();
      if (k == 1)  // inside the first row (round a start point) all is knit
        for (std::size_t v = 0; v < d.size(); ++v)
          if (d[v] < level) knit[v] = 1;
      if (auto e = front_distance()) return *e;
    }
    const std::vector<double>& f = incremental ? front_d : d;
    // Incremental: the distance as it is sliced (trimmed), made again only
    // where the distance is rescaled below.
    std::vector<double> sliced = incremental ? to_slice(front_d) : std::vector<double>{};
    std::vector<SurfaceCurve> curves = incremental ? level_set(m, corners, sliced, c) : level_of_d(c);
    // Which curve each node of each active row reaches (-1: none near, the
    // row's branch of the surface closes there), and how far it is.
    std::vector<std::vector<int>> target(active.size());
    std::vector<std::vector<double>> reach(active.size());
    // Incremental: where each node came from (a parent's position), so that
    // a level behind it (the distance also grows back over what is knit)
    // is not taken where the time barely changes (near a maximum of the
    // time, say), and noise would make the curve behind look later.
    std::map<int, OpenMesh::Vec3d> came_from;
    for (const auto& [id, from] : active_parents) {
      const auto& q = g.nodes[from.front()].position;
      came_from[id] = OpenMesh::Vec3d(q[0], q[1], q[2]);
    }
    auto find_targets = [&] {
      std::vector<CurveProjector> onto_curve;  // (curves is made again between calls)
      onto_curve.reserve(curves.size());
      for (const SurfaceCurve& cv : curves) onto_curve.emplace_back(cv);
      for (std::size_t r = 0; r < active.size(); ++r) {
        target[r].clear();
        reach[r].clear();
        for (std::size_t pi = 0; pi < active[r].pts.size(); ++pi) {
          const auto& p = active[r].pts[pi];
          const auto from = came_from.find(active[r].ids[pi]);
          int best = -1;
          double best_d = 1.6 * row;
          // Incremental: the level runs both ahead of the rows and back over
          // what is knit; of the curves near enough, the one furthest on in
          // time (and not behind the node).
          double best_t = p.value - 1e-9 * (t_hi - t_lo), at_d = 0;
          for (std::size_t ci = 0; ci < curves.size(); ++ci) {
            const auto pr = onto_curve[ci](p.position);
            if (!incremental) {
              if (pr.distance < best_d) best_d = pr.distance, best = static_cast<int>(ci);
              continue;
            }
            if (pr.distance >= 1.6 * row) continue;
            const auto q = points_at(m, curves[ci], {pr.parameter})[0];
            if (from != came_from.end() && ((q.position - p.position) | (p.position - from->second)) < 0) continue;
            const double tq = value_at(m, q, time);
            if (tq > best_t) best_t = tq, best = static_cast<int>(ci), at_d = pr.distance;
          }
          target[r].push_back(best);
          reach[r].push_back(best >= 0 ? at_d : std::numeric_limits<double>::quiet_NaN());
        }
      }
    };
    find_targets();
    std::vector<std::optional<SampledRow>> sampled(active.size());
    if (!incremental) {
      if (shaping_step < row && shapes(active, target, curves, lr, balance, sampled)) {
        c = last_level + shaping_step;
        curves = level_of_d(c);
        find_targets();
        sampled.assign(active.size(), std::nullopt);  // sampled on the level not taken
      }
      last_level = c;
    }
    // Incremental: the heat method's distance this close to its source is a
    // few percent off, and not by the same everywhere (a tube's one side
    // would run ahead of the other, more every row). Each node's distance to
    // the level it reaches, averaged along its row over a few stitches,
    // rescales the distance round it, and the level is taken again.
    if (incremental) {
      PointGrid near(row);
      std::vector<double> scales;  // of each point of `near`
      for (std::size_t r = 0; r < active.size(); ++r) {
        const std::size_t n = active[r].pts.size();
        for (std::size_t i = 0; i < n; ++i) {
          double sum = 0;
          int cnt = 0;
          for (int o = -3; o <= 3; ++o) {
            const double x = reach[r][(i + n + static_cast<std::size_t>(o + 3) - 3) % n];
            if (!std::isnan(x)) sum += x, ++cnt;
          }
          if (!cnt) continue;
          const double scale = std::clamp(sum / cnt / row, 0.8, 1.25);
          near.add(active[r].pts[i].position);
          scales.push_back(scale);
        }
      }
      if (!scales.empty()) {
        for (std::size_t v = 0; v < front_d.size(); ++v) {
          if (!(front_d[v] > -2 * row && front_d[v] < 3 * row)) continue;
          // The nearest node within two cells (a row each) sets the scale here.
          const int i = near.nearest(m.point(m.vertex_handle(static_cast<int>(v))), {2});
          if (i >= 0) front_d[v] *= scales[i];
        }
        sliced = to_slice(front_d);
        curves = level_set(m, corners, sliced, c);
        find_targets();
      }
    }
    // Incremental: no short rows in a row that splits or merges within the
    // next two levels, so the row that does is whole (Property 6.5: rows at
    // splits and merges are complete cycles). Looked for in the distance
    // from the rows this level, three rows on (a split or merge two levels
    // on is one there too).
    std::vector<char> no_short(active.size(), 0);
    if (incremental) {
      for (int ahead : {3}) {
        const auto further = level_set(m, corners, sliced, ahead * row);
        std::vector<CurveProjector> onto_further;
        onto_further.reserve(further.size());
        for (const SurfaceCurve& cv : further) onto_further.emplace_back(cv);
        std::vector<std::set<int>> reached(active.size());
        std::map<int, std::set<std::size_t>> reached_by;
        for (std::size_t r = 0; r < active.size(); ++r)
          for (std::size_t i = 0; i < active[r].pts.size(); i += 2) {
            const auto& p = active[r].pts[i];
            int best = -1;
            double best_t = p.value - 1e-9 * (t_hi - t_lo);
            for (std::size_t ci = 0; ci < further.size(); ++ci) {
              const auto pr = onto_further[ci](p.position);
              if (pr.distance >= (ahead + 0.6) * row) continue;
              const double tq = value_at(m, points_at(m, further[ci], {pr.parameter})[0], time);
              if (tq > best_t) best_t = tq, best = static_cast<int>(ci);
            }
            if (best >= 0) reached[r].insert(best), reached_by[best].insert(r);
          }
        for (std::size_t r = 0; r < active.size(); ++r) {
          if (reached[r].size() > 1) no_short[r] = 1;
          for (int ci : reached[r])
            if (reached_by[ci].size() > 1) no_short[r] = 1;
        }
      }
    }
    std::vector<ActiveRow> next;
    // Arcs: maximal runs of equal targets around each active row.
    std::vector<std::vector<Arc>> arcs_to(curves.size());
    for (std::size_t r = 0; r < active.size(); ++r) {
      auto arcs = split_into_arcs(target[r], !incremental);
      if (!arcs) return unsupported("at " + fmt(c) + " mm a row meets the next level in a tangled way", active[r].pts[0].face);
      for (Arc& arc : *arcs) {
        arc.row = static_cast<int>(r);
        if (arc.target >= 0) arcs_to[arc.target].push_back(arc);
      }
    }
    // Rows that reach chains (the level runs into a boundary) end on that
    // boundary when all they reach is chains on one unused boundary loop.
    std::vector<bool> curve_done(curves.size(), false);
    for (std::size_t r = 0; r < active.size(); ++r) {
      std::set<int> reached(target[r].begin(), target[r].end());
      reached.erase(-1);
      bool any_chain = false, all_chains = !reached.empty();
      int loop = -2;
      for (int ci : reached) {
        if (curves[ci].closed) {
          all_chains = false;
          continue;
        }
        any_chain = true;
        int l = boundary_loop_of(m, loops, curves[ci]);
        if (loop == -2) loop = l;
        else if (loop != l) loop = -1;
      }
      if (!any_chain) continue;
      for (int ci : reached)
        if (arcs_to[ci].size() > 1) all_chains = false;  // shared with another row
      if (!all_chains || loop < 0 || loop_used[loop])
        return unsupported("at " + fmt(c) + " mm a row runs into a boundary it cannot end on",
                           active[r].pts[0].face);
      loop_used[loop] = true;
      for (int ci : reached) curve_done[ci] = true;
      const ActiveRow& a_row = active[r];
      SurfaceCurve bc = start_near(boundary_curve(m, loops[loop], f, /*surface_on_left=*/false), a_row.pts[0].position);
      int n = static_cast<int>(a_row.pts.size());
      int count = row_count(bc.length(), lr, n);
      auto pts = resample(m, bc, count);
      auto links = link_cycles(positions(a_row.pts), positions(pts), a_row.single);
      if (links.empty())
        return unsupported("the last row cannot be linked to the end boundary", pts[0].face);
      // Where the boundary lies at an angle to the rows, short rows fill the
      // wedge between the last row and the boundary: column i of the row
      // gets k_i extra nodes, evenly between the row and where it meets the
      // boundary (fill_wedge), or, by distance where those spread apart,
      // they are cut from the levels on (wedge_by_levels).
      std::vector<int> top = a_row.ids;  // the node each column goes on from
      if (longest_link(links, a_row.pts, pts) > 2.5 * row) {
        // Incremental: the wedge is measured in distance from this row, its
        // nodes timed between the row's and the boundary's.
        ActiveRow measured = a_row;
        std::vector<double> row_time, end_time;
        if (incremental) {
          for (auto& p : measured.pts) row_time.push_back(p.value), p.value = value_at(m, p, f);
          for (const auto& p : pts) end_time.push_back(value_at(m, p, time));
        }
        // Distances over the surface to the boundary, for either way of
        // filling the wedge.
        auto to_end = solver.geodesic_distance(loops[loop]);
        if (!to_end) return to_end.error();
        auto fill = [&] {
          return fill_wedge(g, m, *to_end, measured, pts, links, row, st, incremental ? &row_time : nullptr,
                            incremental ? &end_time : nullptr);
        };
        const GraphMark mark(g, st);
        Expected<WedgeTops> filled = fill();
        // By distance, where the row's columns carried on spread apart (their
        // short rows' edges over 5% long on average: gen-elbow's 1.16 to
        // 1.22 at 100-290 mm, gen-pants' legs 0.97 to 1.04), the short rows
        // are cut from the levels instead (wedge_by_levels).
        if (filled && !incremental && g.rows.size() > mark.rows) {
          double sum = 0;
          for (std::size_t e = mark.rows; e < g.rows.size(); ++e) sum += knitgraph::edge_length(g, g.rows[e]);
          const double mean = sum / static_cast<double>(g.rows.size() - mark.rows) / lr;
          if (mean > 1.05) {
            mark.restore(g, st);
            if (auto by_levels = wedge_by_levels(g, m, *to_end, level_of_d, c, a_row, row, lr, st)) filled = std::move(*by_levels);
            else filled = fill();
          }
        }
        if (!filled)
          return unsupported("the end boundary is at an angle to the rows and the short rows to fill it do not fit: " +
                                 filled.error().message,
                             pts[0].face);
        top = std::move(filled->top);
        const auto& fl = filled->flags;
        if (filled->own_order) {
          // Layers cut afresh: the boundary row is placed from the tops, each
          // linked to the point of the boundary nearest it. The turns' ends
          // and tucks feed one node each (Property 6.4), so where the
          // short rows step toward the boundary at a slant their tops stand
          // further apart along it than a stitch width; a top free to
          // increase feeds a second node where the gap to the next is wider
          // than a stitch width. The nodes are then evened out along the
          // boundary, held to those places (settle_row). Measured on
          // gen-elbow at 150 mm: the boundary row's edges 1.26 stitch widths
          // on average and its columns 1.38 rows (1.42 and 1.20 with a
          // second node only past gaps of 1.5 widths, 1.11 and 1.50 with one
          // at every top free to increase).
          const double L = bc.length();
          const int nt = static_cast<int>(top.size());
          std::vector<double> at(nt);
          const CurveProjector onto(bc);
          for (int i = 0; i < nt; ++i) {
            const auto& q = g.nodes[top[i]].position;
            at[i] = onto(OpenMesh::Vec3d(q[0], q[1], q[2])).parameter;
          }
          const double s0 = at[0];
          for (int i = 0; i < nt; ++i) {
            at[i] = std::fmod(at[i] - s0 + 2 * L, L);
            if (i && at[i] < at[i - 1]) {
              if (at[i - 1] - at[i] > 0.5 * L) return unsupported("the short rows filling the wedge wrap round the end boundary", pts[0].face);
              at[i] = at[i - 1];  // noise where tops stand side by side
            }
          }
          std::vector<double> params;
          links.clear();
          for (int i = 0; i < nt; ++i) {
            params.push_back(at[i]);
            links.push_back({i, static_cast<int>(params.size()) - 1});
            const double next = i + 1 < nt ? at[i + 1] : L;
            if (!(fl[i] & kOneLink) && next - at[i] > lr) {
              params.push_back(0.5 * (at[i] + next));
              links.push_back({i, static_cast<int>(params.size()) - 1});
            }
          }
          if (params.size() < 3) return unsupported("the short rows filling the wedge leave the end boundary too few nodes", pts[0].face);
          const double tiny = 1e-6 * L;
          for (std::size_t q = 1; q < params.size(); ++q) params[q] = std::max(params[q], params[q - 1] + tiny);
          settle_row(params, L);
          for (double& x : params) x += s0;
          pts = points_at(m, bc, params);
        }
        n = static_cast<int>(top.size());
        // The links were made from the row; the wedge's turns tuck on some
        // of the tops, which may then neither increase nor share a decrease.
        auto is = [&](int i, char f) { return (fl[i] & f) == f; };
        std::vector<int> out_links(n, 0), tucked_in(pts.size(), 0);
        for (const auto& l : links) ++out_links[l.from], tucked_in[l.to] += is(l.from, kTucked);
        bool clash = false;
        for (const auto& l : links) clash = clash || (is(l.from, kOneLink) && out_links[l.from] > 1) || tucked_in[l.to] > 1;
        // Linked again as before (from the row, which the wedge's columns
        // leave in the same order), now with the tops' flags. Where the row
        // must decrease beside tops that may not, that can find no links:
        // then the boundary row takes more nodes, up to a quarter more (its
        // edges shorter), so fewer tops share one. autoknit's split-2-3
        // model at 150 mm: 72 tops onto a boundary of 36 nodes find links
        // with 45 (edges 0.8 stitch widths; with the first links two tucked
        // tops fed one node, four loops on a needle, more than the Kniterate
        // holds). Should none of that link, the first links stay, and such
        // a machine refuses the program.
        if (clash && !filled->own_order) {
          std::vector<SurfacePoint> roomier;  // the last boundary row tried with more nodes
          auto cycle_of = [&](int c) {
            if (c == count) return positions(pts);
            roomier = resample(m, bc, c);
            return positions(roomier);
          };
          auto relinked = link_cycles_with_room(positions(a_row.pts), cycle_of, count, count / 4 + 1, fl);
          if (!relinked.links.empty()) {
            links = std::move(relinked.links);
            if (relinked.count != count) pts = std::move(roomier);  // the one it linked to
          }
        }
      }
      // By distance the end boundary is one level of time, the last, as the
      // end constraint of a time function puts it: the distance from the
      // start along a boundary that slants to the rows changes between
      // neighbours by more than a row may (Property 6.7).
      if (!incremental) {
        double last = -std::numeric_limits<double>::infinity();
        for (const auto& p : pts) last = std::max(last, p.value);
        for (int id : top) last = std::max(last, g.nodes[id].time + row);
        for (auto& p : pts) p.value = last;
      }
      std::vector<int> ids = add_row(g, timed(pts));
      for (const auto& l : links) g.columns.push_back({top[l.from], ids[l.to]});
      ++st.rows;
      for (auto& arcs : arcs_to)
        arcs.erase(std::remove_if(arcs.begin(), arcs.end(), [&](const Arc& a) { return a.row == static_cast<int>(r); }),
                   arcs.end());
    }
    // A row that splits into three loops at once has no tube layout that
    // keeps each loop's row unstretched (6.6: two branches can each wrap an
    // edge of the tube, a third cannot). Two of them take one row first,
    // which splits in two at the next level (thesis 6.1.1: the layout is
    // balanced locally): the row of all the nodes but one loop's arc, in the
    // order they have along the row before, joined across that arc. The arc
    // left out is the one whose join is shortest.
    std::map<std::size_t, std::size_t> paired;  // curve -> the curve it shares a row with
    std::map<std::size_t, int> paired_row;       // curve -> the row splitting
    for (std::size_t r = 0; r < active.size(); ++r) {
      std::vector<std::size_t> reached;
      bool pure = true;
      for (std::size_t ci = 0; ci < curves.size(); ++ci) {
        int from_r = 0, nodes = 0;
        bool other = false;
        for (const Arc& a : arcs_to[ci]) {
          if (a.row == static_cast<int>(r)) ++from_r, nodes += a.length;
          else other = true;
        }
        if (!from_r) continue;
        reached.push_back(ci);
        if (other || !curves[ci].closed || nodes < 3) pure = false;
      }
      if (!pure || reached.size() != 3) continue;
      const ActiveRow& a_row = active[r];
      const int n = static_cast<int>(a_row.pts.size());
      double best = std::numeric_limits<double>::infinity();
      int left = -1;
      for (int x = 0; x < 3; ++x) {
        if (arcs_to[reached[x]].size() != 1) continue;  // only a loop one arc reaches can be left out
        const Arc& a = arcs_to[reached[x]][0];
        const auto& before = a_row.pts[(a.first + n - 1) % n].position;
        const auto& after = a_row.pts[(a.first + a.length) % n].position;
        if (const double jump = (after - before).norm(); jump < best) best = jump, left = x;
      }
      if (left < 0) continue;
      const std::size_t u = reached[(left + 1) % 3], v = reached[(left + 2) % 3];
      paired[u] = v, paired[v] = u;
      paired_row[u] = paired_row[v] = static_cast<int>(r);
      if (incremental) continue;
      // Nodes ended between the pair's runs go on with them (split_into_arcs).
      auto refilled = split_into_arcs(target[r], true, {{u, v}, {v, u}});
      if (!refilled) continue;
      for (auto& to : arcs_to)
        to.erase(std::remove_if(to.begin(), to.end(), [&](const Arc& a) { return a.row == static_cast<int>(r); }),
                 to.end());
      for (Arc& arc : *refilled) {
        arc.row = static_cast<int>(r);
        if (arc.target >= 0) arcs_to[arc.target].push_back(arc);
      }
    }
    std::map<std::size_t, ActiveRow> pair_rows;  // the first of a pair's rows, waiting for the second
    std::map<std::pair<int, int>, int> pair_child;  // (row, node) of a splitting row -> the node it goes on to
    for (std::size_t ci = 0; ci < curves.size(); ++ci) {
      auto& arcs = arcs_to[ci];
      if (arcs.empty() || curve_done[ci]) continue;  // a loop no row reaches yet, or a finished chain
      const SurfaceCurve& cv = curves[ci];
      const bool whole_row = arcs.size() == 1 && arcs[0].length == static_cast<int>(active[arcs[0].row].pts.size());
      if (!cv.closed)
        return unsupported("at " + fmt(c) + " mm a branching row runs into a boundary", cv.points[0].face);
      ActiveRow out;
      if (whole_row) {
        // The ordinary case: one row on to one loop; counts follow the length.
        const ActiveRow& a_row = active[arcs[0].row];
        const SurfaceCurve sc = start_near(cv, a_row.pts[0].position);
        int n = static_cast<int>(a_row.pts.size());
        if (incremental && !no_short[arcs[0].row]) {
          if (auto shorter = short_rows(g, m, time, sc, a_row, lr)) {
            next.push_back(std::move(*shorter));
            ++st.rows;
            continue;
          }
        }
        int count = row_count(sc.length(), lr, n);
        const auto& pre = sampled[arcs[0].row];
        NextRow placed = pre && pre->curve == static_cast<int>(ci) && pre->count == count
                             ? pre->row
                             : sample_next_row(sc, a_row.pts, count, balance);
        out.pts = timed(points_of(m, sc, placed));
        auto links = link_cycles(positions(a_row.pts), positions(out.pts), a_row.single);
        // Settled again where the links put each node's parents, and linked
        // again, a few times: each linking can move a shaping node on.
        for (int pass = 0; pass < kRefitPasses && !links.empty(); ++pass) {
          NextRow again = placed;
          if (!refit_to_links(again, links)) break;
          auto pts = timed(points_of(m, sc, again));
          auto relinked = link_cycles(positions(a_row.pts), positions(pts), a_row.single);
          if (relinked.empty()) break;
          placed = std::move(again);
          out.pts = std::move(pts);
          links = std::move(relinked);
        }
        if (!links.empty() && longest_link(links, a_row.pts, out.pts) <= kPinchedLink * row) {
          out.ids = add_row(g, out.pts);
          for (const auto& l : links) g.columns.push_back({a_row.ids[l.from], out.ids[l.to]});
          next.push_back(std::move(out));
          ++st.rows;
          continue;
        }
        // The loop is pinched (about to split or close): carry nodes over 1-1.
        out = ActiveRow{};
      }
      // A row partly closing: one arc of one row goes on to this loop and
      // the rest of that row's nodes reach no loop (they end). No topology
      // changes (one cycle goes on to one), so where the loop is shorter
      // than the arc it takes as many nodes as its length wants, linked to
      // the arc as a short row is (ends 1-1), instead of every node carried
      // over 1-1 and pressed together (blub's body, where its fins end: row
      // edges 0.82 stitch widths). Not where the loop is longer: at 220 and
      // 250 mm gen-pants' legs then had a course no transfer plan reached
      // within 8 passes.
      if (cv.closed && arcs.size() == 1 && !paired.count(ci) && arcs[0].length >= 3) {
        const Arc& arc = arcs[0];
        const ActiveRow& a_row = active[arc.row];
        const int n = static_cast<int>(a_row.pts.size());
        bool rest_ends = true;
        for (std::size_t cj = 0; cj < curves.size(); ++cj)
          if (cj != ci)
            for (const Arc& a : arcs_to[cj]) rest_ends = rest_ends && a.row != arc.row;
        const double L = cv.length();
        const int count = row_count(L, lr, arc.length);
        if (rest_ends && count < arc.length) {
          std::vector<OpenMesh::Vec3d> from, to;
          std::vector<char> single;
          for (int q = 0; q < arc.length; ++q) {
            const int i = (arc.first + q) % n;
            from.push_back(a_row.pts[i].position);
            single.push_back(a_row.single.empty() ? 0 : a_row.single[i]);
          }
          // From where the arc's first node projects, the way round the
          // loop (the row's orientation) to where its last does.
          const double s0 = project(cv, from.front()).parameter;
          const double span = std::fmod(project(cv, from.back()).parameter - s0 + 2 * L, L);
          std::vector<double> params;
          for (int k = 0; k < count; ++k) params.push_back(s0 + span * k / (count - 1));
          auto pts = timed(points_at(m, cv, params));
          for (const auto& p : pts) to.push_back(p.position);
          const auto links = link_chains(from, to, single);
          if (!links.empty() && span > 0.5 * L) {
            out.pts = std::move(pts);
            out.ids = add_row(g, out.pts);
            for (const auto& l : links) g.columns.push_back({a_row.ids[(arc.first + l.from) % n], out.ids[l.to]});
            next.push_back(std::move(out));
            ++st.rows;
            continue;
          }
        }
      }
      {
        // A split, a merge or a row partly closing: nodes carry over 1-1
        // (Property 6.5), placed where they project onto the loop.
        std::vector<std::pair<double, std::pair<int, int>>> placed;  // parameter, (row, node)
        const double L = cv.length();
        if (arcs.size() > 1)
          for (Arc& arc : arcs) cut_at_wrap(arc, active[arc.row].pts, cv);
        const CurveProjector onto(cv);
        for (const Arc& arc : arcs) {
          const ActiveRow& a_row = active[arc.row];
          const int n = static_cast<int>(a_row.pts.size());
          for (int q = 0; q < arc.length; ++q) {
            int node = (arc.first + q) % n;
            placed.push_back({onto(a_row.pts[node].position).parameter, {arc.row, node}});
          }
        }
        if (placed.size() < 3) {
          // A branch's tip under three stitches round (a short loop that one
          // or two nodes reach) cannot be knit as a tube: its columns end
          // here (compile binds their loops off) and the rest of the tip is
          // left out. A longer loop so reached is a fold of the level, not a
          // tip: an error.
          // Incremental: so is a loop that one or two nodes of a closing
          // row reach (most of its nodes reach no loop: the branch ends
          // within a row), where the level near a tip breaks into pieces.
          // A fragment, shorter than a third of that row.
          bool closing = false;
          if (incremental)
            for (const Arc& arc : arcs) {
              const auto& t = target[arc.row];
              closing = closing || (2 * std::count(t.begin(), t.end(), -1) >= static_cast<std::ptrdiff_t>(t.size()) &&
                                    3 * L < static_cast<double>(t.size()) * lr);
            }
          if (L < 3 * lr || closing) {
            curve_done[ci] = true;
            ++st.tips_cut;
            continue;
          }
          return unsupported("at " + fmt(c) + " mm a branch is narrower than three stitches", cv.points[0].face);
        }
        // Order along the loop, starting where the first arc starts.
        const double s0 = placed[0].first;
        for (auto& pl : placed) pl.first = std::fmod(pl.first - s0 + 2 * L, L);
        // Each arc keeps its own order (its nodes come from one stretch of a
        // row; sorting them one by one by where they project lets noise near
        // a seam twist the row, its columns crossing), and the arcs follow
        // each other in the order they start along the loop.
        struct Span {
          std::size_t begin, length;
          double start;
        };
        std::vector<Span> spans;
        {
          std::size_t b = 0;
          std::vector<double> along;
          for (const Arc& arc : arcs) {
            // In order along the loop (same orientation), round it at most once.
            along.clear();
            for (int q = 0; q < arc.length; ++q) along.push_back(placed[b + q].first);
            if (!unwrap_along_loop(along, L))
              return unsupported("at " + fmt(c) + " mm a row lands on the next loop out of order", cv.points[0].face);
            for (int q = 0; q < arc.length; ++q) placed[b + q].first = along[q];
            spans.push_back({b, static_cast<std::size_t>(arc.length), placed[b].first});
            b += static_cast<std::size_t>(arc.length);
          }
        }
        std::stable_sort(spans.begin(), spans.end(), [](const Span& x, const Span& y) { return x.start < y.start; });
        decltype(placed) ordered;
        for (const Span& sp : spans)
          for (std::size_t q = 0; q < sp.length; ++q) ordered.push_back(placed[sp.begin + q]);
        placed = std::move(ordered);
        std::vector<double> params;
        const double base = placed[0].first, tiny = 1e-6 * L;
        for (const auto& pl : placed) params.push_back(std::max(pl.first - base, params.empty() ? 0.0 : params.back() + tiny));
        const double n_pl = static_cast<double>(params.size());
        if (params.back() > L * (1 - 1 / n_pl))
          for (double& x : params) x *= L * (1 - 1 / n_pl) / params.back();
        settle_row(params, L);
        for (double& x : params) x += s0 + base;
        out.pts = timed(points_at(m, cv, params));
        // A paired loop's nodes are joined into one row with its mate's below.
        out.ids = add_row(g, out.pts, /*row_edges=*/!paired.count(ci));
        ++st.carried_rows;
        for (std::size_t q = 0; q < placed.size(); ++q) {
          const auto [r, node] = placed[q].second;
          g.columns.push_back({active[r].ids[node], out.ids[q]});
        }
        if (auto mate = paired.find(ci); mate != paired.end()) {
          // Which node of the row before each of this loop's nodes goes on from.
          for (std::size_t q = 0; q < placed.size(); ++q) pair_child[placed[q].second] = out.ids[q];
          auto waiting = pair_rows.find(mate->second);
          if (waiting == pair_rows.end()) {
            pair_rows[ci] = std::move(out);
            continue;
          }
          // One row of both loops' nodes, in the order of the row before,
          // from a node after the arc left out round to the one before it.
          std::map<int, SurfacePoint> point_of;
          for (const ActiveRow* x : {&waiting->second, &out})
            for (std::size_t q = 0; q < x->ids.size(); ++q) point_of[x->ids[q]] = x->pts[q];
          pair_rows.erase(waiting);
          const int r = paired_row[ci], n = static_cast<int>(active[r].pts.size());
          int start = 0;
          auto has = [&](int node) { return pair_child.count({r, node}) > 0; };
          while (start < n && !(has(start) && !has((start + n - 1) % n))) ++start;
          ActiveRow joined;
          for (int q = 0; q < n; ++q)
            if (auto it = pair_child.find({r, (start + q) % n}); it != pair_child.end())
              joined.ids.push_back(it->second), joined.pts.push_back(point_of[it->second]);
          join_cycle(g, joined.ids);
          out = std::move(joined);
          ++st.paired_splits;
        }
      }
      next.push_back(std::move(out));
      ++st.rows;
    }
    // Should a pair's second loop not come, the first loop's row goes on
    // alone rather than being lost (its nodes were added without row edges).
    for (auto& [ci, waiting] : pair_rows) {
      join_cycle(g, waiting.ids);
      next.push_back(std::move(waiting)), ++st.rows;
    }
    active = std::move(next);
    if (incremental) {
      std::vector<OpenMesh::Vec3d> added;
      std::vector<int> row_faces;
      for (const auto& a : active)
        for (std::size_t i = 0; i < a.pts.size(); ++i) {
          row_faces.push_back(a.pts[i].face);
          if (static_cast<std::size_t>(a.ids[i]) >= first_node) added.push_back(a.pts[i].position);
        }
      trim_knit_part(m, front_d, c, added, lr, knit);
      if (active.size() < rows_before) trim_cut_off_parts(m, corners, row_faces, knit);
    }
    if (!incremental && c > from_level)
      if (const auto mean = mean_column_length(g, first_column)) slant = *mean / (c - from_level);
    st.end_level_mm = c;
    double done = (c - level) / span;
    if (incremental) {
      double t_now = t_lo;
      for (const ActiveRow& a : active)
        for (const auto& p : a.pts) t_now = std::max(t_now, p.value);
      done = t_hi > t_lo ? (t_now - t_lo) / (t_hi - t_lo) : 1.0;
    }
    if (!report(progress, std::clamp(done, 0.0, 1.0), "level " + std::to_string(k)))
      return make_error(ErrorCode::Cancelled, "remesh: cancelled");
  }
  // The rows can run out before the surface does (an incremental walk whose
  // last rows close early): a graph that covers under half the surface is
  // not a pattern for it. On the shared meshes at 150 mm the nodes cover
  // 0.75-1.10 of it (each l_r x 2 l_c); autoknit's teddy by incremental
  // rows stopped at 0.21 with no error.
  if (const double covered = static_cast<double>(g.nodes.size()) * lr * row / area; covered < 0.5)
    return unsupported("the rows end having covered about " + std::to_string(static_cast<int>(std::lround(100 * covered))) +
                           "% of the surface (their last level ended near this face; the rest was never reached)",
                       last_face);
  report(progress, 1.0, "rows done");
  if (stats) *stats = st;
  return g;
}

}  // namespace

namespace {

// Row balancing moves nodes; near a split that can leave a branch too few
// of them (or a row landing out of order). Then the rows are made again
// with gentler balancing, and last with none, before giving up.
Expected<knitgraph::KnitGraph> remesh_with_retries(const mesh::TriMesh& m, const std::vector<double>& time,
                                                   field::FieldSolver& solver, const StitchSize& stitch,
                                                   const Progress& progress, RemeshStats* stats, bool incremental) {
  std::optional<Error> first;
  for (Balance b : {Balance::Settled, Balance::Local, Balance::Off}) {
    RemeshStats st;
    auto g = remesh_once(m, time, solver, stitch, progress, &st, b, incremental);
    if (g) {
      st.balance = to_string(b);
      if (stats) *stats = st;
      return g;
    }
    if (g.error().code != ErrorCode::Unsupported) return g.error();
    if (!first) first = g.error();
  }
  return *first;
}

}  // namespace

double shaping_row_spacing(const StitchSize& stitch) {
  const double row = 2.0 * stitch.height_mm;
  const double d = 0.5 * stitch.width_mm / row;  // half a stitch width, in rows
  return std::clamp(1.0 - 0.25 * d * d, 0.85, 1.0) * row;
}

Expected<knitgraph::KnitGraph> remesh_by_distance(const mesh::TriMesh& m, const std::vector<double>& time,
                                                  field::FieldSolver& solver, const StitchSize& stitch,
                                                  const Progress& progress, RemeshStats* stats) {
  return remesh_with_retries(m, time, solver, stitch, progress, stats, false);
}

Expected<knitgraph::KnitGraph> remesh_incremental(const mesh::TriMesh& m, const std::vector<double>& time,
                                                  field::FieldSolver& solver, const StitchSize& stitch,
                                                  const Progress& progress, RemeshStats* stats) {
  return remesh_with_retries(m, time, solver, stitch, progress, stats, true);
}

Expected<EndChoice> remesh_from_better_end(const mesh::TriMesh& m, const std::vector<double>& time,
                                           field::FieldSolver& solver, const StitchSize& stitch,
                                           const Progress& progress) {
  auto from = [&](const std::vector<double>& t, const Progress& p) -> Expected<EndChoice> {
    EndChoice c;
    auto g = remesh_with_retries(m, t, solver, stitch, p, &c.stats, /*incremental=*/false);
    if (!g) return g.error();
    c.graph = std::move(*g);
    c.violations = knitgraph::check_properties(c.graph);
    return c;
  };
  // The worse of the row and column fractions within 10%.
  auto within = [](const EndChoice& c) {
    const auto q = knitgraph::edge_length_stats(c.graph);
    return std::min(q.rows.within_tolerance, q.columns.within_tolerance);
  };
  auto first = from(time, progress);
  if (!first && first.error().code == ErrorCode::Cancelled) return first;
  if (first && first->violations.empty() && within(*first) >= kGoodWithinFraction) return first;

  std::vector<double> reversed(time.size());
  std::transform(time.begin(), time.end(), reversed.begin(), [](double t) { return -t; });
  const Progress again = [&](double f, std::string_view msg) {
    return !progress || progress(f, "from the other end: " + std::string(msg));
  };
  auto second = from(reversed, again);
  if (!second) {
    if (second.error().code == ErrorCode::Cancelled) return second;
    if (!first) return first;  // both failed: the first one's error
    first->both_tried = true;
    return first;
  }
  second->reversed = second->both_tried = true;
  if (!first) return second;
  first->both_tried = true;
  const auto nf = first->violations.size(), ns = second->violations.size();
  const bool keep_second = ns < nf || (ns == nf && within(*second) > within(*first));
  return keep_second ? std::move(second) : std::move(first);
}

}  // namespace knitd::remesh
