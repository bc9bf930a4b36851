#include "core/remesh/remesh.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <numeric>

#include "core/remesh/level_set.hpp"
#include "core/remesh/link.hpp"

namespace knitd::remesh {

namespace {

// Passes of spacing smoothing along a new row: fewer keep columns straighter,
// more keep row edges closer to l_r (32 measured best on the shared meshes).
constexpr int kRowSmoothing = 32;

Error unsupported(const std::string& msg, int face = -1) {
  Where w;
  w.face = face;
  return make_error(ErrorCode::Unsupported, "remesh: " + msg, std::move(w));
}

// Adds a row of nodes (a cycle) to the graph; returns the node indices.
std::vector<int> add_row(knitgraph::KnitGraph& g, const std::vector<SurfacePoint>& pts) {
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
  for (std::size_t i = 0; i < ids.size(); ++i) g.rows.push_back({ids[i], ids[(i + 1) % ids.size()]});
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
std::vector<SurfacePoint> sample_next_row(const mesh::TriMesh& m, const SurfaceCurve& cv,
                                          const std::vector<SurfacePoint>& prev, int count) {
  const int n = static_cast<int>(prev.size());
  const double L = cv.length();
  std::vector<double> d(n + 1);
  const double s0 = closest_parameter(cv, prev[0].position);
  bool monotone = true;
  for (int i = 0; i < n; ++i) {
    double s = std::fmod(closest_parameter(cv, prev[i].position) - s0 + 2 * L, L);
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
  // Smoothing along the row (cyclic), first node held so the phase stays.
  const int m_count = static_cast<int>(p.size());
  for (int it = 0; it < kRowSmoothing; ++it) {
    std::vector<double> q = p;
    for (int k = 1; k < m_count; ++k) {
      double before = p[k - 1];
      double after = k + 1 < m_count ? p[k + 1] : p[0] + L;
      q[k] = p[k] + 0.5 * (0.5 * (before + after) - p[k]);
    }
    p = std::move(q);
  }
  for (double& x : p) x += s0;
  return points_at(m, cv, p);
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

}  // namespace

Expected<knitgraph::KnitGraph> remesh_by_distance(const mesh::TriMesh& m, const std::vector<double>& time,
                                                  field::FieldSolver& solver, const StitchSize& stitch,
                                                  const Progress& progress, RemeshStats* stats) {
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
  if (!report(progress, 0.0, "geodesic distance from the start"))
    return make_error(ErrorCode::Cancelled, "remesh: cancelled");

  knitgraph::KnitGraph g;
  g.stitch_width_mm = stitch.width_mm;
  g.stitch_height_mm = stitch.height_mm;

  // --- the first row
  std::vector<SurfacePoint> prev_pts;
  double level = 0;
  if (start_loop >= 0) {
    SurfaceCurve c = boundary_curve(m, loops[start_loop], d);
    int count = std::max(3, static_cast<int>(std::lround(c.length() / lr)));
    prev_pts = resample(m, c, count);
  } else {
    // Around a point: the first row is the smallest level set with room for
    // a ring of stitches (a circle of circumference about 5 l_r).
    level = 5.0 * lr / (2 * M_PI);
    auto curves = level_set(m, d, level);
    if (curves.size() != 1 || !curves[0].closed)
      return unsupported("the first row around the start is not a single loop");
    int count = std::max(3, static_cast<int>(std::lround(curves[0].length() / lr)));
    prev_pts = resample(m, curves[0], count);
  }
  st.start_level_mm = level;
  std::vector<int> prev = add_row(g, prev_pts);
  st.rows = 1;

  // --- one row every 2 l_c
  const double end = st.max_distance_mm;
  const double span = end - level;
  for (int k = 1;; ++k) {
    const double c = level + k * row;
    if (c >= end - 0.25 * row) break;
    auto curves = level_set(m, d, c);
    if (curves.empty()) break;
    bool chain = false;
    for (const auto& cv : curves) chain |= !cv.closed;
    if (chain) {
      // The row runs into a boundary: knitting ends at that boundary.
      if (loops.size() == 2) {
        const auto& last = loops[1 - start_loop];
        SurfaceCurve bc = start_near(boundary_curve(m, last, d, /*surface_on_left=*/false), prev_pts[0].position);
        int count = std::max(3, static_cast<int>(std::lround(bc.length() / lr)));
        count = std::clamp(count, (static_cast<int>(prev.size()) + 1) / 2, 2 * static_cast<int>(prev.size()));
        auto pts = resample(m, bc, count);
        auto links = link_cycles(positions(prev_pts), positions(pts));
        if (links.empty()) return unsupported("cannot link the last row to the end boundary");
        if (longest_link(links, prev_pts, pts) > 2.5 * row)
          return unsupported("the end boundary is not parallel to the rows (it needs short rows, not handled yet)",
                             pts[0].face);
        std::vector<int> ids = add_row(g, pts);
        for (const auto& l : links) g.columns.push_back({prev[l.from], ids[l.to]});
        ++st.rows;
        st.end_level_mm = c;
      } else {
        int face = curves[0].points.empty() ? -1 : curves[0].points[0].face;
        return unsupported("at " + std::to_string(c) + " mm from the start a row runs into a boundary of a mesh with " +
                               std::to_string(loops.size()) + " boundary loops (not handled yet)",
                           face);
      }
      break;
    }
    if (curves.size() > 1) {
      int face = curves[1].points.empty() ? -1 : curves[1].points[0].face;
      return unsupported("at " + std::to_string(c) + " mm from the start the row splits into " +
                             std::to_string(curves.size()) + " loops; splits and merges are not handled yet",
                         face);
    }
    const SurfaceCurve cv = start_near(curves[0], prev_pts[0].position);
    int count = std::max(3, static_cast<int>(std::lround(cv.length() / lr)));
    count = std::clamp(count, (static_cast<int>(prev.size()) + 1) / 2, 2 * static_cast<int>(prev.size()));
    auto pts = sample_next_row(m, cv, prev_pts, count);
    auto links = link_cycles(positions(prev_pts), positions(pts));
    if (links.empty()) return unsupported("cannot link row " + std::to_string(k) + " to the one before it");
    if (longest_link(links, prev_pts, pts) > 2.5 * row)
      return unsupported("at " + std::to_string(c) + " mm from the start part of the row ends (a branch of the "
                         "surface closes; splits, merges and bind-offs there are not handled yet)",
                         pts[0].face);
    std::vector<int> ids = add_row(g, pts);
    for (const auto& l : links) g.columns.push_back({prev[l.from], ids[l.to]});
    prev = std::move(ids);
    prev_pts = std::move(pts);
    ++st.rows;
    st.end_level_mm = c;
    if (!report(progress, std::min(1.0, (c - level) / span), "row " + std::to_string(k)))
      return make_error(ErrorCode::Cancelled, "remesh: cancelled");
  }
  report(progress, 1.0, "rows done");
  if (stats) *stats = st;
  return g;
}

}  // namespace knitd::remesh
