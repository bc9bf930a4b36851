#include "core/remesh/remesh.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <tuple>

#include "core/field/time_field.hpp"
#include "core/io/files.hpp"
#include "core/remesh/level_set.hpp"
#include "core/remesh/link.hpp"
#include "core/remesh/trim.hpp"

namespace knitd::remesh {
namespace {

using mesh::TriMesh;

// A flat n x n grid of unit squares split into triangles, in the z = 0 plane.
TriMesh grid(int n) {
  TriMesh m;
  std::vector<TriMesh::VertexHandle> v;
  for (int y = 0; y <= n; ++y)
    for (int x = 0; x <= n; ++x) v.push_back(m.add_vertex({double(x), double(y), 0}));
  auto id = [&](int x, int y) { return v[y * (n + 1) + x]; };
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      m.add_face(id(x, y), id(x + 1, y), id(x + 1, y + 1));
      m.add_face(id(x, y), id(x + 1, y + 1), id(x, y + 1));
    }
  return m;
}

// Two lists of curves are the same, point by point (face, barycentric
// coordinates, position); adds the points compared to `compared`.
void expect_same_curves(const std::vector<SurfaceCurve>& a, const std::vector<SurfaceCurve>& b, double level, int& compared) {
  ASSERT_EQ(a.size(), b.size()) << level;
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].closed, b[i].closed);
    ASSERT_EQ(a[i].points.size(), b[i].points.size()) << level;
    for (std::size_t q = 0; q < a[i].points.size(); ++q) {
      EXPECT_EQ(a[i].points[q].face, b[i].points[q].face);
      EXPECT_EQ(a[i].points[q].bary, b[i].points[q].bary);
      EXPECT_EQ(a[i].points[q].position, b[i].points[q].position);
    }
    compared += static_cast<int>(a[i].points.size());
  }
}

TEST(LevelSet, StraightLineAcrossAGridIsOneOrientedChain) {
  TriMesh m = grid(4);
  std::vector<double> f;
  for (auto v : m.vertices()) f.push_back(m.point(v)[1]);  // f = y
  auto curves = level_set(m, f, 2.5);
  ASSERT_EQ(curves.size(), 1u);
  const SurfaceCurve& c = curves[0];
  EXPECT_FALSE(c.closed);
  EXPECT_NEAR(c.length(), 4.0, 1e-9);
  for (const auto& p : c.points) EXPECT_NEAR(p.position[1], 2.5, 1e-12);
  // f > level (y > 2.5) on the left, normals along +z: the curve runs in +x.
  EXPECT_LT(c.points.front().position[0], c.points.back().position[0]);
}

TEST(LevelSet, CircleAroundACentreIsOneClosedLoop) {
  TriMesh m = grid(10);
  std::vector<double> f;
  for (auto v : m.vertices()) f.push_back((m.point(v) - OpenMesh::Vec3d(5, 5, 0)).norm());
  auto curves = level_set(m, f, 3.0);
  ASSERT_EQ(curves.size(), 1u);
  EXPECT_TRUE(curves[0].closed);
  EXPECT_NEAR(curves[0].length(), 2 * M_PI * 3.0, 0.5);
  auto pts = resample(m, curves[0], 19);
  ASSERT_EQ(pts.size(), 19u);
  for (const auto& p : pts) {
    EXPECT_NEAR((p.position - OpenMesh::Vec3d(5, 5, 0)).norm(), 3.0, 0.15);
    // The barycentric coordinates reproduce the position.
    OpenMesh::Vec3d q(0, 0, 0);
    int k = 0;
    for (auto fv : m.fv_range(TriMesh::FaceHandle(p.face))) q += m.point(fv) * p.bary[k++];
    EXPECT_NEAR((q - p.position).norm(), 0.0, 1e-9);
  }
  EXPECT_TRUE(level_set(m, f, 100.0).empty());
}

// The index visits only the faces near a level and finds the same curves as
// the scan of every face: the same points in the same order, chains and
// loops alike (levels through a grid's vertices too, which count as above);
// a function with a NaN falls back to the scan.
TEST(LevelSet, AnIndexFindsTheSameCurvesAsTheWholeScan) {
  TriMesh m = grid(12);
  std::vector<double> f;
  for (auto v : m.vertices()) {
    const auto p = m.point(v);
    f.push_back(std::hypot(p[0] - 4.0, p[1] - 5.5) + 0.1 * std::sin(3 * p[0]));
  }
  LevelSetIndex index(m, f);
  int compared = 0;
  for (double level = -0.5; level < 16; level += 0.37) {
    expect_same_curves(level_set(m, f, level), index.level_set(level), level, compared);
  }
  EXPECT_GT(compared, 500);
  EXPECT_EQ(index.level_set(3.0).size(), level_set(m, f, 3.0).size());
  std::vector<double> g(f.size(), 1.0);
  for (std::size_t v = 0; v < g.size(); ++v) g[v] = m.point(TriMesh::VertexHandle(static_cast<int>(v)))[0];
  g[7] = std::nan("");
  LevelSetIndex with_nan(m, g);
  EXPECT_EQ(with_nan.level_set(5.5).size(), level_set(m, g, 5.5).size());
  EXPECT_FALSE(with_nan.level_set(5.5).empty());
}

TEST(LevelSet, CornersReadOnceFindTheSameCurvesAsTheMesh) {
  TriMesh m = grid(9);
  const FaceCorners corners = face_corners(m);
  ASSERT_EQ(corners.size(), m.n_faces());
  for (auto fh : m.faces()) {
    int k = 0;
    for (auto fv : m.fv_range(fh)) EXPECT_EQ(corners[fh.idx()][k++], fv.idx());
  }
  int compared = 0;
  for (int shift = 0; shift < 3; ++shift) {
    // A new function each time, as the incremental remesh has every level.
    std::vector<double> f;
    for (auto v : m.vertices()) {
      const auto p = m.point(v);
      f.push_back(std::hypot(p[0] - 3.0 - shift, p[1] - 4.5) + 0.2 * std::cos(2 * p[1]));
    }
    for (double level = 0.2; level < 9; level += 0.61) {
      expect_same_curves(level_set(m, f, level), level_set(m, corners, f, level), level, compared);
    }
  }
  EXPECT_GT(compared, 300);
}

// Trimming on a 20 x 20 grid: the last rows lie along y = 4, and a level at
// distance 3 added nodes along y = 7 over x = 0..10 only (the rest waited,
// a short row's step at x = 10).
TEST(Trim, TheLevelCutsOffWhatItPassedAndNotWhatWaited) {
  const TriMesh m = grid(20);
  std::vector<double> from_rows;
  for (auto v : m.vertices()) from_rows.push_back(std::abs(m.point(v)[1] - 4.0));
  std::vector<OpenMesh::Vec3d> added;
  for (int x = 0; x <= 10; ++x) added.push_back({double(x), 7.0, 0.0});
  std::vector<char> knit(m.n_vertices(), 0);
  trim_knit_part(m, from_rows, 3.0, added, 1.0, knit);
  int passed = 0;
  for (auto v : m.vertices()) {
    const auto p = m.point(v);
    const bool is_knit = knit[v.idx()];
    if (p[0] <= 9 && p[1] >= 4 && p[1] < 7) {  // between the rows, where the level went on
      EXPECT_TRUE(is_knit) << p;
      ++passed;
    }
    if (p[0] >= 12) {  // ahead of the rows that waited
      EXPECT_FALSE(is_knit) << p;
    }
    if (p[1] >= 7.5) {  // ahead of the new rows
      EXPECT_FALSE(is_knit) << p;
    }
  }
  EXPECT_EQ(passed, 10 * 3);
  // Sliced, the distance has no level behind the rows any more: at 1 it
  // crossed y = 3 and y = 5; with y < 4 knit, only y = 5 is left.
  std::vector<char> behind(m.n_vertices(), 0);
  for (auto v : m.vertices()) behind[v.idx()] = m.point(v)[1] < 4;
  ASSERT_EQ(level_set(m, from_rows, 1.0).size(), 2u);
  const auto left = level_set(m, trimmed_distance(from_rows, behind, -2.0), 1.0);
  ASSERT_EQ(left.size(), 1u);
  for (const auto& p : left[0].points) EXPECT_NEAR(p.position[1], 5.0, 1e-9);
}

TEST(Trim, WhatNoRowReachesIsCutOff) {
  const TriMesh m = grid(12);
  // Knit: a ring round the square 3..5 x 3..5 (an island inside it), and the row at y = 9.
  std::vector<char> knit(m.n_vertices(), 0);
  for (auto v : m.vertices()) {
    const auto p = m.point(v);
    const double ring = std::max(std::abs(p[0] - 4), std::abs(p[1] - 4));
    knit[v.idx()] = ring == 2;
  }
  const FaceCorners corners = face_corners(m);
  int row_face = -1;  // a face the row lies in, far from the ring
  for (auto f : m.faces())
    if (const auto c = m.calc_face_centroid(f); c[0] > 9 && c[1] > 9) row_face = f.idx();
  ASSERT_GE(row_face, 0);
  trim_cut_off_parts(m, corners, {row_face}, knit);
  for (auto v : m.vertices()) {
    const auto p = m.point(v);
    const double ring = std::max(std::abs(p[0] - 4), std::abs(p[1] - 4));
    EXPECT_EQ(knit[v.idx()] != 0, ring <= 2) << p;  // the island inside the ring too; outside it, nothing
  }
  trim_cut_off_parts(m, corners, {}, knit);  // no rows left: all is knit
  EXPECT_TRUE(std::all_of(knit.begin(), knit.end(), [](char k) { return k != 0; }));
}

// An arc's projections onto a loop of length 300: in order, passing the
// loop's start once, or jittering back near a pinch (taken from a face mask
// at 150 mm, where two small loops split off beside the arc; this used to
// end the remesh with "a row lands on the next loop out of order").
TEST(LevelSet, ArcsUnwrapAlongALoop) {
  std::vector<double> once = {250, 280, 10, 40};
  ASSERT_TRUE(unwrap_along_loop(once, 300));
  EXPECT_EQ(once, (std::vector<double>{250, 280, 310, 340}));
  std::vector<double> jitter = {136, 142, 121, 117, 154, 200, 277, 16, 13, 289, 294, 0};
  ASSERT_TRUE(unwrap_along_loop(jitter, 300));
  EXPECT_TRUE(std::is_sorted(jitter.begin(), jitter.end()));
  EXPECT_EQ(jitter[3], 142);  // stepped back: stays with the node before
  EXPECT_EQ(jitter[4], 154);  // then on from where it really is
  EXPECT_EQ(jitter[7], 316);  // past the start: the shorter way round
  EXPECT_EQ(jitter[8], 316);
  EXPECT_EQ(jitter.back(), 316);  // 0 comes to 300 (289, 294, then 6 on), behind 316
  // Round more than once: out of order.
  std::vector<double> twice = {0, 100, 200, 10, 5, 110, 210, 20};
  EXPECT_FALSE(unwrap_along_loop(twice, 300));
}

TEST(Link, CyclesOfDifferentSizesMeetTheDegreeLimits) {
  auto ring = [](int n, double r, double z) {
    std::vector<OpenMesh::Vec3d> p;
    for (int i = 0; i < n; ++i) p.emplace_back(r * std::cos(2 * M_PI * i / n), r * std::sin(2 * M_PI * i / n), z);
    return p;
  };
  for (auto [n, m] : {std::pair{12, 12}, {12, 17}, {17, 12}, {10, 20}, {20, 10}}) {
    auto links = link_cycles(ring(n, 5, 0), ring(m, 5.0 * m / n, 3));
    ASSERT_FALSE(links.empty()) << n << " " << m;
    std::vector<int> out(n, 0), in(m, 0);
    for (const auto& l : links) ++out[l.from], ++in[l.to];
    for (int k : out) EXPECT_TRUE(k == 1 || k == 2) << n << " " << m;
    for (int k : in) EXPECT_TRUE(k == 1 || k == 2) << n << " " << m;
    EXPECT_EQ(static_cast<int>(links.size()), std::max(n, m));
  }
  EXPECT_TRUE(link_cycles(ring(5, 1, 0), ring(11, 1, 1)).empty());
}

struct Built {
  mesh::Mesh mesh;
  knitgraph::KnitGraph graph;
};

Expected<knitgraph::KnitGraph> build(const std::string& name, Built& b, bool incremental = false,
                                     std::vector<double>* time_out = nullptr, double size_mm = 150,
                                     RemeshStats* stats = nullptr, EndChoice* choice = nullptr) {
  auto text = io::read_file(std::string(KNITD_MESHES_DIR) + "/" + name);
  EXPECT_TRUE(text);
  mesh::MeshOptions opt;
  opt.size_mm = size_mm;
  auto m = mesh::load_mesh({reinterpret_cast<const std::byte*>(text->data()), text->size()},
                           *mesh::format_from_name(name), opt, name);
  if (!m) return m.error();
  b.mesh = std::move(*m);
  StitchSize s;
  auto r = mesh::refine(b.mesh, mesh::max_edge_length(s.width_mm, s.height_mm));
  if (!r) return r.error();
  auto solver = field::FieldSolver::create(b.mesh.tri);
  if (!solver) return solver.error();
  auto t = field::time_field(b.mesh.tri, b.mesh.mm_per_unit, {}, *solver);
  if (!t) return t.error();
  if (time_out) *time_out = t->values;
  if (choice) {
    // As pipeline::design does for a Fiedler time function.
    EXPECT_EQ(t->method, "fiedler") << name;
    EXPECT_FALSE(incremental);
    auto c = remesh_from_better_end(b.mesh.tri, t->values, *solver, s);
    if (!c) return c.error();
    *choice = *c;
    if (stats) *stats = c->stats;
    return std::move(c->graph);
  }
  return incremental ? remesh_incremental(b.mesh.tri, t->values, *solver, s, {}, stats)
                     : remesh_by_distance(b.mesh.tri, t->values, *solver, s, {}, stats);
}

class RemeshShared : public ::testing::TestWithParam<std::string> {};

// Shapes the remesher handles well today (single-loop rows, or the glove's
// clean splits into fingers, the sock's heel, the torus's split and merge):
// the graph passes every property and the length goals of issue 3 (90% of
// edges within 10%). The torus meets them since levels where rows shape
// round its bend are cut nearer (columns 0.831 within 10% at first); the
// pants since their wedges' short rows are counted over the surface; blub
// since its three-way split is made as two and its body row, where the
// fins end, is sampled for its length (rows 0.889 before); the elbow since
// the short rows before its slanted end are cut from the levels on (rows
// 0.822 before).
// Closed meshes go through remesh_from_better_end, as pipeline::design does:
// spot meets the goals from its Fiedler vector's other end (columns 0.875
// within 10% from the first, 0.919 from the other).
TEST_P(RemeshShared, PassesPropertiesAndLengthGoals) {
  Built b;
  EndChoice choice;
  const std::set<std::string> closed = {"sphere.obj", "torus.obj", "blub.obj", "bunny-closed.off",
                                        "bob-duck.obj", "double-torus.obj", "spot.obj"};
  auto g = build(GetParam(), b, false, nullptr, 150, nullptr, closed.count(GetParam()) ? &choice : nullptr);
  ASSERT_TRUE(g) << g.error().to_string();
  knitgraph::CheckOptions opt;
  opt.min_close_fraction = 0.0;
  auto vs = knitgraph::check_properties(*g, opt);
  for (const auto& v : vs) ADD_FAILURE() << v.property << ": " << v.message;
  auto s = knitgraph::edge_length_stats(*g);
  RecordProperty("row_within_10pct", std::to_string(s.rows.within_tolerance));
  RecordProperty("column_within_10pct", std::to_string(s.columns.within_tolerance));
  std::printf("%s: %zu nodes, rows %.1f%% within 10%% (mean error %.1f%%), columns %.1f%% (mean %.1f%%)\n",
              GetParam().c_str(), g->nodes.size(), 100 * s.rows.within_tolerance, 100 * s.rows.mean_relative_error,
              100 * s.columns.within_tolerance, 100 * s.columns.mean_relative_error);
  EXPECT_GE(s.rows.within_tolerance, 0.90) << GetParam();
  EXPECT_GE(s.columns.within_tolerance, 0.90) << GetParam();
  EXPECT_GT(g->nodes.size(), 100u);
}

INSTANTIATE_TEST_SUITE_P(SharedMeshes, RemeshShared,
                         ::testing::Values("gen-open-cylinder.obj", "hemisphere.off", "sphere.obj",
                                           "gen-glove.obj", "gen-sock.obj", "torus.obj", "gen-pants.obj",
                                           "blub.obj", "bunny-closed.off", "bob-duck.obj", "double-torus.obj",
                                           "gen-elbow.obj", "spot.obj"),
                         [](const auto& info) {
                           std::string n = info.param;
                           for (char& c : n)
                             if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
                           return n;
                         });

// The Fiedler vector's sign is a free choice. Spot's first end (the vector
// oriented up y) gives columns under the goal (0.875 within 10%, the long
// 1-1 columns where its legs split off and its ear closes beside a horn);
// the other end is tried and kept, since it is better. The sphere's first
// graph meets the goals, so it is kept without a second remesh.
TEST(RemeshFromBetterEnd, TriesTheOtherEndOnlyWhenTheFirstFallsShort) {
  auto within = [](const knitgraph::KnitGraph& g) {
    const auto q = knitgraph::edge_length_stats(g);
    return std::min(q.rows.within_tolerance, q.columns.within_tolerance);
  };
  {
    Built b;
    EndChoice c;
    ASSERT_TRUE(build("sphere.obj", b, false, nullptr, 150, nullptr, &c));
    EXPECT_FALSE(c.both_tried);
    EXPECT_FALSE(c.reversed);
  }
  Built first_b, b;
  auto first = build("spot.obj", first_b);  // from the first end only
  ASSERT_TRUE(first) << first.error().to_string();
  EXPECT_LT(within(*first), kGoodWithinFraction);
  EndChoice c;
  ASSERT_TRUE(build("spot.obj", b, false, nullptr, 150, nullptr, &c));
  EXPECT_TRUE(c.both_tried);
  EXPECT_TRUE(c.reversed);
  EXPECT_EQ(c.violations.size(), knitgraph::check_properties(c.graph).size());
  EXPECT_TRUE(c.violations.empty());
  EXPECT_GT(within(c.graph), within(*first));
  EXPECT_GE(within(c.graph), kGoodWithinFraction);
  // Reversed, the graph starts where the time function is highest.
  double lo = 1e300, hi = -1e300;
  for (const auto& n : first->nodes) lo = std::min(lo, n.position[1]), hi = std::max(hi, n.position[1]);
  const auto& start = c.graph.nodes.front().position;
  const auto& first_start = first->nodes.front().position;
  EXPECT_GT(std::hypot(start[0] - first_start[0], start[1] - first_start[1], start[2] - first_start[2]),
            0.5 * (hi - lo));
}

// Incremental rows (thesis 6.1.1) on the torus, whose time function (the
// Fiedler vector) runs round the ring while the distance from its minimum
// grows in circles: the rows follow the time function, short rows filling
// in on the outside of the ring where it lags, and each whole row keeps
// within about two of the time steps a column makes (the thesis' rule keeps
// a row within one, less where a split or merge takes a row whole); rows by
// distance span more than three times as many.
// Every short row has at least two nodes, and properties 6.1 to 6.5 hold
// (no short rows in the two levels before the split and the merge).
TEST(RemeshIncremental, RowsFollowTheTimeFunctionWithShortRows) {
  Built bi, bd;
  std::vector<double> time;
  auto gi = build("torus.obj", bi, true, &time);
  ASSERT_TRUE(gi) << gi.error().to_string();
  auto gd = build("torus.obj", bd, false);
  ASSERT_TRUE(gd) << gd.error().to_string();
  for (const auto& v : knitgraph::check_consistently_oriented(*gi)) ADD_FAILURE() << v.property << ": " << v.message;
  for (const auto& v : knitgraph::check_helix_free(*gi)) ADD_FAILURE() << v.property << ": " << v.message;
  for (const auto& v : knitgraph::check_node_degree(*gi)) ADD_FAILURE() << v.property << ": " << v.message;
  for (const auto& v : knitgraph::check_simple_short_rows(*gi)) ADD_FAILURE() << v.property << ": " << v.message;
  for (const auto& v : knitgraph::check_simple_splits_merges(*gi)) ADD_FAILURE() << v.property << ": " << v.message;
  // Short rows: chains of row edges (a node with no row edge in starts one).
  std::vector<int> row_in(gi->nodes.size(), -1), row_out(gi->nodes.size(), -1);
  for (const auto& e : gi->rows) row_in[e.to] = e.from, row_out[e.from] = e.to;
  int chains = 0;
  for (std::size_t v = 0; v < gi->nodes.size(); ++v) {
    if (row_in[v] >= 0 || row_out[v] < 0) continue;
    ++chains;
    int len = 1;
    for (int x = row_out[v]; x >= 0; x = row_out[x]) ++len;
    EXPECT_GE(len, 2) << "short row from node " << v;
  }
  EXPECT_GE(chains, 3);
  // The widest time range of a whole row (a cycle of row edges; nodes off
  // the surface, in the end boundary's wedge, are left out), in steps of
  // the median time along a column edge.
  auto widest_row = [&](const knitgraph::KnitGraph& g, const mesh::TriMesh& m) {
    std::vector<double> t(g.nodes.size(), std::nan(""));
    for (std::size_t v = 0; v < g.nodes.size(); ++v) {
      if (g.nodes[v].face < 0) continue;
      int k = 0;
      t[v] = 0;
      for (auto vh : m.fv_range(m.face_handle(g.nodes[v].face))) t[v] += g.nodes[v].bary[k++] * time[vh.idx()];
    }
    std::vector<double> steps;
    for (const auto& e : g.columns)
      if (!std::isnan(t[e.from]) && !std::isnan(t[e.to])) steps.push_back(std::fabs(t[e.to] - t[e.from]));
    std::nth_element(steps.begin(), steps.begin() + steps.size() / 2, steps.end());
    const double step = steps[steps.size() / 2];
    std::vector<int> next(g.nodes.size(), -1), prev(g.nodes.size(), -1);
    for (const auto& e : g.rows) next[e.from] = e.to, prev[e.to] = e.from;
    std::vector<char> seen(g.nodes.size(), 0);
    double widest = 0;
    for (std::size_t v = 0; v < g.nodes.size(); ++v) {
      if (seen[v] || next[v] < 0) continue;
      double lo = 1e300, hi = -1e300;
      bool cycle = false, on_surface = true;
      for (int x = static_cast<int>(v); x >= 0 && !seen[x]; x = next[x]) {
        seen[x] = 1;
        on_surface = on_surface && !std::isnan(t[x]);
        lo = std::min(lo, t[x]), hi = std::max(hi, t[x]);
        cycle = next[x] == static_cast<int>(v);
      }
      if (cycle && on_surface) widest = std::max(widest, (hi - lo) / step);
    }
    return widest;
  };
  const double wi = widest_row(*gi, bi.mesh.tri), wd = widest_row(*gd, bd.mesh.tri);
  std::printf("widest whole row, in column time steps: incremental %.2f, by distance %.2f\n", wi, wd);
  EXPECT_LT(wi, 2.5);
  EXPECT_GT(wd, 3 * wi);
}

TEST(LinkChains, EndsLinkOneToOne) {
  std::vector<OpenMesh::Vec3d> a, b;
  for (int i = 0; i < 6; ++i) a.push_back({3.66 * i, 0, 0});
  for (int i = 0; i < 9; ++i) b.push_back({3.66 * 5 * i / 8.0, 3.46, 0});
  auto links = link_chains(a, b);
  ASSERT_FALSE(links.empty());
  std::vector<int> out(a.size(), 0), in(b.size(), 0);
  for (const auto& l : links) ++out[l.from], ++in[l.to];
  EXPECT_EQ(out.front(), 1);
  EXPECT_EQ(out.back(), 1);
  EXPECT_EQ(in.front(), 1);
  EXPECT_EQ(in.back(), 1);
  for (int x : out) EXPECT_TRUE(x == 1 || x == 2);
  for (int x : in) EXPECT_TRUE(x == 1 || x == 2);
  // A node marked single feeds one column only.
  std::vector<char> single(a.size(), 1);
  auto strict = link_chains(a, b, single);
  EXPECT_TRUE(strict.empty());  // 6 nodes each feeding one cannot make 9
  EXPECT_TRUE(link_chains({a[0]}, b).empty());
}

// A row of 12 nodes narrowing to 10: the cheapest links decrease twice.
// A row of 72 onto one of 36 must decrease everywhere, its nodes paired
// either 0-1, 2-3, ... or 1-2, 3-4, ...; with tucked pairs at 0-1 and 5-6
// neither pairing keeps two tucked nodes out of one decrease, so no links
// respect the flags (autoknit's split-2-3 model, where its last row meets
// an end boundary half its length). A row with room for one 1-1 link more
// each way round does: 37 or more nodes.
TEST(Link, ARowWithRoomLetsTuckedNodesGoOnOneEach) {
  auto ring = [](int n, double r, double z) {
    std::vector<OpenMesh::Vec3d> p;
    for (int i = 0; i < n; ++i) p.emplace_back(r * std::cos(2 * M_PI * i / n), r * std::sin(2 * M_PI * i / n), z);
    return p;
  };
  const auto a = ring(72, 42, 0);
  std::vector<char> flags(a.size(), 0);
  for (int i : {0, 1, 5, 6}) flags[i] = kTucked;
  ASSERT_FALSE(link_cycles(a, ring(36, 21, 3.4)).empty());
  EXPECT_TRUE(link_cycles(a, ring(36, 21, 3.4), flags).empty());
  std::vector<int> asked;
  const auto got = link_cycles_with_room(
      a, [&](int c) { return asked.push_back(c), ring(c, 21.0 * c / 36, 3.4); }, 36, 10, flags);
  ASSERT_FALSE(got.links.empty());
  EXPECT_GT(got.count, 36);
  EXPECT_EQ(asked.front(), 36);
  EXPECT_EQ(asked.back(), got.count);
  std::vector<int> out(a.size(), 0), into(got.count, 0), tucked_into(got.count, 0);
  for (const auto& l : got.links) ++out[l.from], ++into[l.to], tucked_into[l.to] += flags[l.from] == kTucked;
  for (int i : {0, 1, 5, 6}) EXPECT_EQ(out[i], 1);
  for (int t : tucked_into) EXPECT_LE(t, 1);
  for (int k : into) EXPECT_GE(k, 1);
  // No room within the limit: nothing.
  EXPECT_TRUE(link_cycles_with_room(a, [&](int c) { return ring(c, 21.0 * c / 36, 3.4); }, 36, 0, flags).links.empty());
}

// Two neighbours a short row's turn tucks on (kTucked) may not feed one
// decrease (their needles hold two loops each: four on one needle), nor an
// increase; the links shape elsewhere.
TEST(Link, TwoTuckedNodesNeverFeedOneDecrease) {
  auto ring = [](int n, double r, double z) {
    std::vector<OpenMesh::Vec3d> p;
    for (int i = 0; i < n; ++i) p.emplace_back(r * std::cos(2 * M_PI * i / n), r * std::sin(2 * M_PI * i / n), z);
    return p;
  };
  const auto a = ring(12, 7, 0), b = ring(10, 6, 3.4);
  const auto plain = link_cycles(a, b);
  ASSERT_FALSE(plain.empty());
  // Where the plain links first decrease: that pair of nodes is marked.
  std::vector<int> in(b.size(), 0);
  for (const auto& l : plain) ++in[l.to];
  const auto dec = std::find(in.begin(), in.end(), 2);
  ASSERT_NE(dec, in.end());
  std::vector<int> feeders;
  for (const auto& l : plain)
    if (l.to == dec - in.begin()) feeders.push_back(l.from);
  ASSERT_EQ(feeders.size(), 2u);
  std::vector<char> flags(a.size(), 0);
  for (int i : feeders) flags[i] = kTucked;
  const auto links = link_cycles(a, b, flags);
  ASSERT_FALSE(links.empty());
  std::vector<int> out(a.size(), 0), into(b.size(), 0), tucked_into(b.size(), 0);
  for (const auto& l : links) ++out[l.from], ++into[l.to], tucked_into[l.to] += flags[l.from] == kTucked;
  for (int i : feeders) EXPECT_EQ(out[i], 1);
  for (int t : tucked_into) EXPECT_LE(t, 1);
  // Only the tucked pair is forbidden: one of them may still decrease with
  // its other neighbour.
  int decreases = 0;
  for (int k : into) decreases += k == 2;
  EXPECT_EQ(decreases, 2);
  // kOneLink alone does not forbid the decrease.
  std::fill(flags.begin(), flags.end(), 0);
  for (int i : feeders) flags[i] = kOneLink;
  EXPECT_EQ(link_cycles(a, b, flags).size(), plain.size());
  int same = 0;
  const auto one = link_cycles(a, b, flags);
  for (std::size_t q = 0; q < one.size(); ++q) same += one[q].from == plain[q].from && one[q].to == plain[q].to;
  EXPECT_EQ(same, static_cast<int>(plain.size()));
}

TEST(RemeshShared, EndBoundaryAtAnAngleIsReachedWithShortRows) {
  // The legs end at boundaries the rows meet at an angle: short rows fill the
  // wedge between the last row and each boundary.
  for (const char* name : {"gen-pants.obj", "gen-elbow.obj"}) {
    Built b;
    auto g = build(name, b);
    ASSERT_TRUE(g) << name << ": " << g.error().to_string();
    EXPECT_TRUE(knitgraph::check_structure(*g).empty()) << name;
    EXPECT_TRUE(knitgraph::check_node_degree(*g).empty()) << name;
    // Some rows are chains (short rows): a node with no row edge into it.
    std::vector<int> into(g->nodes.size(), 0);
    for (const auto& e : g->rows) ++into[e.to];
    int chain_starts = 0;
    for (int c : into) chain_starts += c == 0;
    EXPECT_GT(chain_starts, 0) << name;
    // Each short row is at least two stitches long (the 2 l_r minimum).
    std::vector<int> next(g->nodes.size(), -1);
    for (const auto& e : g->rows) next[e.from] = e.to;
    for (std::size_t v = 0; v < g->nodes.size(); ++v)
      if (into[v] == 0) {
        EXPECT_GE(next[v], 0) << name << ": a one-node short row at node " << v;
      }
  }
}

TEST(RemeshShared, RowsStayEvenWhereTheTubeBends) {
  // Round a bend the columns that follow the distance field converge on the
  // inside and spread on the outside; each row moves nodes from the one to
  // the other (a decrease and an increase), so row edges stay near the
  // stitch width. Before that, 77% (torus) and 81% (sock) were within 10%.
  // The tightest place and the widest gap are looked for in the row as
  // settled: in the row as it is, the hole a move leaves is the widest gap,
  // and the next move undid the first (the sock's rows round its heel ran
  // from 0.77 to 1.14 stitch widths, 90% within 10%).
  for (const auto& [name, rows, columns] : {std::tuple{"torus.obj", 0.90, 0.78}, std::tuple{"gen-sock.obj", 0.97, 0.88}}) {
    Built b;
    auto g = build(name, b);
    ASSERT_TRUE(g) << name << ": " << g.error().to_string();
    auto s = knitgraph::edge_length_stats(*g);
    EXPECT_GE(s.rows.within_tolerance, rows) << name;
    EXPECT_GE(s.columns.within_tolerance, columns) << name;
    EXPECT_TRUE(knitgraph::check_node_degree(*g).empty()) << name;
  }
}

// By distance, a level where rows shape is cut nearer (shaping_row_spacing),
// so that the slanting columns of increases and decreases are not all long:
// with rows a full 2 l_c apart, 40% of the sphere's shaping columns were
// within 10%, the rest about 13% long. Levels without shaping (the
// cylinder's) stay 2 l_c apart. Node times are the levels' distances.
TEST(RemeshShared, LevelsWhereRowsShapeAreCutNearer) {
  const StitchSize s;
  const double row = 2 * s.height_mm, near = shaping_row_spacing(s);
  EXPECT_NEAR(near / row, 0.93, 0.005);
  for (const auto& [name, shaping] : {std::pair{"sphere.obj", true}, std::pair{"gen-open-cylinder.obj", false}}) {
    Built b;
    auto g = build(name, b);
    ASSERT_TRUE(g) << name << ": " << g.error().to_string();
    std::set<double> levels;
    for (const auto& n : g->nodes) levels.insert(n.time);
    // Levels further apart than a shaping level's are a row apart, or a
    // little less where the last level's columns slanted.
    int further = 0, nearer = 0;
    for (auto it = std::next(levels.begin()); it != levels.end(); ++it) {
      const double step = *it - *std::prev(it);
      if (step > near + 1e-6 && step < row + 1e-6) ++further;
      if (std::fabs(step - near) < 1e-6) ++nearer;
    }
    if (shaping) {
      EXPECT_GT(nearer, 50) << name;
      EXPECT_GT(nearer, 10 * further) << name;
    } else {
      EXPECT_EQ(nearer, 0) << name;
      EXPECT_GT(further, 30) << name;
    }
    if (!shaping) continue;
    // The shaping columns (from a node with two, or into a node with two).
    std::vector<int> out(g->nodes.size(), 0), in(g->nodes.size(), 0);
    for (const auto& e : g->columns) ++out[e.from], ++in[e.to];
    int shaping_columns = 0, close = 0;
    for (const auto& e : g->columns) {
      if (out[e.from] < 2 && in[e.to] < 2) continue;
      ++shaping_columns;
      const auto& a = g->nodes[e.from].position;
      const auto& c = g->nodes[e.to].position;
      const double len = std::hypot(c[0] - a[0], c[1] - a[1], c[2] - a[2]);
      if (std::fabs(len / row - 1) <= 0.1) ++close;
    }
    ASSERT_GT(shaping_columns, 100) << name;
    EXPECT_GE(static_cast<double>(close) / shaping_columns, 0.85) << name;
  }
}

// The duck's column edges run long on average where the linking slants
// them (3.2% over 2 l_c with every level a row on; 13% of them more than 10%
// long). Each level comes nearer by the last level's slant, down to a
// shaping level's spacing: the columns keep 2 l_c on average, 90% of them
// within 10%.
TEST(RemeshShared, LevelsComeNearerWhereColumnsSlant) {
  Built b;
  auto g = build("bob-duck.obj", b);
  ASSERT_TRUE(g) << g.error().to_string();
  const StitchSize s;
  const double row = 2 * s.height_mm, near = shaping_row_spacing(s);
  double sum = 0;
  for (const auto& e : g->columns) {
    const auto& a = g->nodes[e.from].position;
    const auto& c = g->nodes[e.to].position;
    sum += std::hypot(c[0] - a[0], c[1] - a[1], c[2] - a[2]);
  }
  EXPECT_NEAR(sum / static_cast<double>(g->columns.size()) / row, 1.0, 0.02);
  EXPECT_GE(knitgraph::edge_length_stats(*g).columns.within_tolerance, 0.90);
  // Where they slant that much (7% and more), the next level is a shaping
  // level's spacing on: few levels are further apart (18 of 51 were a row).
  std::set<double> levels;
  for (const auto& n : g->nodes) levels.insert(n.time);
  int further = 0;
  for (auto it = std::next(levels.begin()); it != levels.end(); ++it) further += *it - *std::prev(it) > near + 1e-6;
  EXPECT_LT(further, 6);
  EXPECT_TRUE(knitgraph::check_properties(*g).empty());
}

TEST(RemeshShared, SplitsAndMergesGiveGraphsWithValidStructure) {
  // The torus splits around its hole and merges on the far side.
  Built b;
  auto g = build("torus.obj", b);
  ASSERT_TRUE(g) << g.error().to_string();
  EXPECT_TRUE(knitgraph::check_structure(*g).empty());
  EXPECT_TRUE(knitgraph::check_node_degree(*g).empty());
  EXPECT_TRUE(knitgraph::check_helix_free(*g).empty());
  EXPECT_TRUE(knitgraph::check_simple_splits_merges(*g).empty());
}

// By distance, gen-elbow's end boundary slants to the rows: the distance
// from the start along it spans about 25 rows. Short rows fill the wedge
// before it (AWedgesShortRowsKeepToTheStitchWidth), each layer has one time, and
// the boundary row is one time, the last (as a time function's end
// constraint puts it; its nodes' distances from the start broke Property
// 6.7 on 51 row edges). The same holds for gen-pants' legs (17 row edges
// broke 6.7 there).
TEST(RemeshShared, AWedgeBeforeASlantedEndBoundaryKeepsColumnsARowLong) {
  for (const char* name : {"gen-elbow.obj", "gen-pants.obj"}) {
    Built b;
    auto g = build(name, b);
    ASSERT_TRUE(g) << name << ": " << g.error().to_string();
    for (const auto& v : knitgraph::check_properties(*g)) ADD_FAILURE() << name << ": " << v.property << ": " << v.message;
    const auto stats = knitgraph::edge_length_stats(*g, 0.1);
    EXPECT_GE(stats.columns.within_tolerance, 0.9) << name;
  }
  // The elbow's one end boundary: one cycle, all at the graph's last time.
  Built b;
  auto g = build("gen-elbow.obj", b);
  ASSERT_TRUE(g) << g.error().to_string();
  double last = -1;
  for (const auto& n : g->nodes) last = std::max(last, n.time);
  std::vector<char> on_end(g->nodes.size(), 0);
  std::size_t end_nodes = 0;
  for (std::size_t i = 0; i < g->nodes.size(); ++i)
    if (g->nodes[i].time == last) on_end[i] = 1, ++end_nodes;
  EXPECT_GT(end_nodes, 50u);
  for (const auto& e : g->rows) EXPECT_EQ(on_end[e.from], on_end[e.to]);
}

// By distance, gen-elbow's wedge before its slanted end boundary. Carried
// on as the last row's columns (fill_wedge), which run at a slant to the
// levels, its short rows stayed longer than the levels there with a column
// per node of the row: their edges grew from 1.0 to 1.3 stitch widths on
// average, and 82% of the graph's row edges were within 10%. Cut from the
// levels on and sampled every stitch width (wedge_by_levels), the short rows
// take fewer nodes as the wedge narrows (2-1 links from one short row to the
// next) and keep their edges near a stitch width.
TEST(RemeshShared, AWedgesShortRowsKeepToTheStitchWidth) {
  Built b;
  auto g = build("gen-elbow.obj", b);
  ASSERT_TRUE(g) << g.error().to_string();
  for (const auto& v : knitgraph::check_properties(*g)) ADD_FAILURE() << v.property << ": " << v.message;
  // Nodes of short rows: those of row components with an end (chains).
  const std::size_t n = g->nodes.size();
  std::vector<int> into(n, 0), next(n, -1);
  for (const auto& e : g->rows) ++into[e.to], next[e.from] = e.to;
  std::vector<char> in_chain(n, 0);
  for (std::size_t v = 0; v < n; ++v)
    if (into[v] == 0)
      for (int x = static_cast<int>(v); x >= 0 && !in_chain[x]; x = next[x]) in_chain[x] = 1;
  const double w = g->stitch_width_mm;
  int chain_edges = 0, within = 0;
  for (const auto& e : g->rows) {
    if (!in_chain[e.from]) continue;
    ++chain_edges;
    within += std::fabs(knitgraph::edge_length(*g, e) / w - 1) <= 0.1;
  }
  ASSERT_GT(chain_edges, 500);
  EXPECT_GE(static_cast<double>(within) / chain_edges, 0.9) << within << " of " << chain_edges;
  // Decreases from one short row to the next.
  std::vector<int> in_from_chain(n, 0);
  for (const auto& e : g->columns)
    if (in_chain[e.from] && in_chain[e.to]) ++in_from_chain[e.to];
  EXPECT_GE(std::count(in_from_chain.begin(), in_from_chain.end(), 2), 10);
}

// Incremental, spot and blub at 150 mm. The front's distance also grows
// back over what is knit; where the time barely changes (near its maximum)
// a level behind a row looked later than the row to some nodes, which took
// it as a loop only they reached ("a branch is narrower than three
// stitches"): a node no longer takes a level behind where it came from, and
// the knit part is trimmed off for slicing (trim.hpp). Spot still has a
// level loop under three stitches round, left out as a tip. (Before
// the trimming, the level near blub's fin tip broke into pieces, one left
// out as a tip; trimmed, no shared mesh at 100-250 mm has such pieces.)
TEST(RemeshShared, IncrementalRowsKeepToLevelsAhead) {
  for (const char* name : {"spot.obj", "blub.obj"}) {
    Built b;
    RemeshStats st;
    auto g = build(name, b, true, nullptr, 150, &st);
    ASSERT_TRUE(g) << name << ": " << g.error().to_string();
    EXPECT_TRUE(knitgraph::check_structure(*g).empty()) << name;
    EXPECT_TRUE(knitgraph::check_node_degree(*g).empty()) << name;
    EXPECT_GT(g->nodes.size(), 1000u) << name;
    if (std::string(name) == "spot.obj") {
      EXPECT_GE(st.tips_cut, 1);
    }
  }
}

// The sock at 180 mm: one level reaches the very tip of a branch (its toe)
// with one or two nodes. Too thin to knit as a tube, the tip is left out and
// its column ends there (it used to stop the remesher: "a branch is narrower
// than three stitches"); the graph keeps every property. (First seen on the
// bunny at 200 mm, then at 180 and 250; where the levels fall moves with how
// rows are cut and settled.)
TEST(RemeshShared, ABranchTipUnderThreeStitchesIsLeftOut) {
  Built b;
  RemeshStats st;
  auto g = build("gen-sock.obj", b, false, nullptr, 180, &st);
  ASSERT_TRUE(g) << g.error().to_string();
  EXPECT_GE(st.tips_cut, 1);
  EXPECT_TRUE(knitgraph::check_properties(*g).empty());
}

// Spot, by distance: where a leg splits off, nodes by the crotch reach no
// loop of the next level, between nodes that go on to the body's loop.
// Ended there, they leave a gap the body's row has to close over as well as
// over the leg, and no tube layout has room for both (6.6). They go on to
// the body's loop, and the graph keeps every property. First seen at 150 mm
// (eleven nodes); with the levels where rows shape cut nearer, the case is
// at 120 mm (without the rule: one 6.6 violation).
TEST(RemeshShared, NodesBetweenRunsToOneLoopGoOnToIt) {
  Built b;
  auto g = build("spot.obj", b, false, nullptr, 120);
  ASSERT_TRUE(g) << g.error().to_string();
  EXPECT_TRUE(knitgraph::check_feasible_splits_merges(*g).empty());
  for (const auto& v : knitgraph::check_properties(*g)) ADD_FAILURE() << v.property << ": " << v.message;
}

// Blub's two fins leave its body at one level, and so do two of spot's
// legs (at 120 mm; where the levels fall moves with how rows are cut): a
// row splits into three loops at once, which has no tube layout
// that leaves every loop's row unstretched (6.6: two branches can each wrap
// an edge of the tube, a third cannot). Two of the loops take one row
// first, which splits in two a level later; both graphs keep every
// property (each had one 6.6 violation). At 220 mm blub's row has nodes
// that reach no loop between the runs of the two loops sharing a row: they go
// on with those runs, or that row closes over them as well as over the loop
// left out (one property violation before).
TEST(RemeshShared, ASplitIntoThreeLoopsIsMadeAsTwo) {
  for (const auto& [name, size] :
       {std::pair{"blub.obj", 150.0}, std::pair{"spot.obj", 120.0}, std::pair{"blub.obj", 220.0}}) {
    Built b;
    RemeshStats st;
    auto g = build(name, b, false, nullptr, size, &st);
    ASSERT_TRUE(g) << name << ": " << g.error().to_string();
    EXPECT_GE(st.paired_splits, 1) << name;
    for (const auto& v : knitgraph::check_properties(*g)) ADD_FAILURE() << name << ": " << v.property << ": " << v.message;
  }
}

TEST(RemeshShared, MergeOfWholeRowsKeepsColumnsShort) {
  // The duck's two branches merge with every node of both rows going on (no
  // node ends at the saddle). Each row must land as one arc from one side of
  // the saddle round to the other; cut anywhere else it wrapped past the
  // other row's arc and the merged row's columns ran across the body (93 mm).
  // Nodes carried over 1-1 by the saddle can land up to about three rows
  // away, by where the merged level falls against the saddle (10.3 mm with
  // the levels where rows shape cut nearer; 8.6 before).
  Built b;
  auto g = build("bob-duck.obj", b);
  ASSERT_TRUE(g) << g.error().to_string();
  const int n = static_cast<int>(g->nodes.size());
  std::vector<int> next(n, -1), row(n, -1);
  for (const auto& e : g->rows) next[e.from] = e.to;
  int rows = 0;
  for (int v = 0; v < n; ++v)
    if (row[v] < 0) {
      for (int u = v; u >= 0 && row[u] < 0; u = next[u]) row[u] = rows;
      ++rows;
    }
  std::vector<std::set<int>> fed_by(rows);
  for (const auto& e : g->columns) fed_by[row[e.to]].insert(row[e.from]);
  int merges = 0;
  double longest = 0;
  for (const auto& e : g->columns) {
    if (fed_by[row[e.to]].size() < 2) continue;
    const auto& a = g->nodes[e.from].position;
    const auto& c = g->nodes[e.to].position;
    longest = std::max(longest, std::hypot(a[0] - c[0], a[1] - c[1], a[2] - c[2]));
  }
  for (const auto& f : fed_by) merges += f.size() >= 2;
  EXPECT_GE(merges, 1);
  EXPECT_LT(longest, 3.5 * 2 * g->stitch_height_mm);
}

TEST(Remesh, CancelledByProgress) {
  Built b;
  auto text = io::read_file(std::string(KNITD_MESHES_DIR) + "/gen-open-cylinder.obj");
  ASSERT_TRUE(text);
  mesh::MeshOptions opt;
  opt.size_mm = 150;
  auto m = mesh::load_mesh({reinterpret_cast<const std::byte*>(text->data()), text->size()}, mesh::MeshFormat::Obj,
                           opt, "c.obj");
  ASSERT_TRUE(m);
  auto solver = field::FieldSolver::create(m->tri);
  ASSERT_TRUE(solver);
  auto t = field::time_field(m->tri, m->mm_per_unit, {}, *solver);
  ASSERT_TRUE(t);
  int calls = 0;
  auto g = remesh_by_distance(m->tri, t->values, *solver, {}, [&](double, std::string_view) { return ++calls < 3; });
  ASSERT_FALSE(g);
  EXPECT_EQ(g.error().code, ErrorCode::Cancelled);
}

}  // namespace
}  // namespace knitd::remesh
