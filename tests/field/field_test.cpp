#include "core/field/field.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <algorithm>
#include <array>
#include <limits>
#include <map>
#include <numeric>
#include <span>

#include "core/io/files.hpp"

namespace knitd::field {
namespace {

using mesh::TriMesh;

// A capsule: a cylinder of radius r and length len along z with hemispherical
// caps, as latitude rings joined to poles. Outward oriented.
TriMesh capsule(double r, double len, int around, int cap_rings, int body_rings) {
  TriMesh m;
  std::vector<std::vector<TriMesh::VertexHandle>> rings;
  auto ring = [&](double z, double radius) {
    std::vector<TriMesh::VertexHandle> vs;
    for (int i = 0; i < around; ++i) {
      double a = 2 * M_PI * i / around;
      vs.push_back(m.add_vertex({radius * std::cos(a), radius * std::sin(a), z}));
    }
    rings.push_back(vs);
  };
  auto bottom = m.add_vertex({0, 0, -len / 2 - r});
  for (int k = 1; k <= cap_rings; ++k) {
    double phi = M_PI / 2 * k / cap_rings;  // from the pole
    ring(-len / 2 - r * std::cos(phi), r * std::sin(phi));
  }
  for (int k = 1; k < body_rings; ++k) ring(-len / 2 + len * k / body_rings, r);
  for (int k = cap_rings; k >= 1; --k) {
    double phi = M_PI / 2 * k / cap_rings;
    ring(len / 2 + r * std::cos(phi), r * std::sin(phi));
  }
  auto top = m.add_vertex({0, 0, len / 2 + r});
  for (int i = 0; i < around; ++i) {
    int j = (i + 1) % around;
    m.add_face(bottom, rings.front()[j], rings.front()[i]);
    m.add_face(top, rings.back()[i], rings.back()[j]);
  }
  for (std::size_t k = 0; k + 1 < rings.size(); ++k)
    for (int i = 0; i < around; ++i) {
      int j = (i + 1) % around;
      m.add_face(rings[k][i], rings[k][j], rings[k + 1][j]);
      m.add_face(rings[k][i], rings[k + 1][j], rings[k + 1][i]);
    }
  return m;
}

double correlation(const std::vector<double>& a, const std::vector<double>& b) {
  double ma = std::accumulate(a.begin(), a.end(), 0.0) / a.size();
  double mb = std::accumulate(b.begin(), b.end(), 0.0) / b.size();
  double sab = 0, saa = 0, sbb = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  return sab / std::sqrt(saa * sbb);
}

TEST(Fiedler, CapsuleVectorFollowsItsAxis) {
  TriMesh m = capsule(1.0, 6.0, 24, 6, 24);
  auto solver = FieldSolver::create(m);
  ASSERT_TRUE(solver) << solver.error().to_string();
  auto f = solver->fiedler();
  ASSERT_TRUE(f) << f.error().to_string();
  std::vector<double> z;
  for (auto v : m.vertices()) z.push_back(m.point(v)[2]);
  EXPECT_GT(std::fabs(correlation(*f, z)), 0.95);
  // Monotone along the axis: the ends take the extreme values.
  double lo = *std::min_element(f->begin(), f->end()), hi = *std::max_element(f->begin(), f->end());
  double bottom = (*f)[0], top = (*f)[m.n_vertices() - 1];
  EXPECT_NEAR(std::min(bottom, top), lo, 1e-9 + 1e-3 * (hi - lo));
  EXPECT_NEAR(std::max(bottom, top), hi, 1e-9 + 1e-3 * (hi - lo));
}

TEST(HeatMethod, SphereDistanceWithinTwoPercentOfGreatCircle) {
  auto text = io::read_file(std::string(KNITD_MESHES_DIR) + "/sphere.obj");
  ASSERT_TRUE(text);
  auto loaded = mesh::load_mesh({reinterpret_cast<const std::byte*>(text->data()), text->size()},
                                mesh::MeshFormat::Obj, {}, "sphere.obj");
  ASSERT_TRUE(loaded) << loaded.error().to_string();
  const TriMesh& m = loaded->tri;
  OpenMesh::Vec3d c(0, 0, 0);
  for (auto v : m.vertices()) c += m.point(v);
  c /= static_cast<double>(m.n_vertices());
  double R = 0;
  for (auto v : m.vertices()) R += (m.point(v) - c).norm();
  R /= static_cast<double>(m.n_vertices());

  auto solver = FieldSolver::create(m);
  ASSERT_TRUE(solver);
  for (int source : {0, 777, 2000}) {
    int src[] = {source};
    auto d = solver->geodesic_distance(src);
    ASSERT_TRUE(d);
    OpenMesh::Vec3d s = (m.point(TriMesh::VertexHandle(source)) - c).normalized();
    double err = 0;
    int n = 0;
    for (auto v : m.vertices()) {
      double exact = R * std::acos(std::clamp(((m.point(v) - c).normalized() | s), -1.0, 1.0));
      if (exact < 2 * solver->mean_edge_length()) continue;  // relative error is meaningless at the source
      err += std::fabs((*d)[v.idx()] - exact) / exact;
      ++n;
    }
    EXPECT_LT(err / n, 0.02) << "source " << source;
    EXPECT_DOUBLE_EQ((*d)[source], 0.0);
  }
}

TEST(Harmonic, OpenCylinderInterpolatesBetweenItsBoundaries) {
  // An open cylinder: drop the caps of a capsule by building rings only.
  TriMesh m;
  const int around = 20, rings = 15;
  std::vector<std::vector<TriMesh::VertexHandle>> rs;
  for (int k = 0; k < rings; ++k) {
    std::vector<TriMesh::VertexHandle> vs;
    for (int i = 0; i < around; ++i) {
      double a = 2 * M_PI * i / around;
      vs.push_back(m.add_vertex({std::cos(a), std::sin(a), 0.3 * k}));
    }
    rs.push_back(vs);
  }
  for (int k = 0; k + 1 < rings; ++k)
    for (int i = 0; i < around; ++i) {
      int j = (i + 1) % around;
      m.add_face(rs[k][i], rs[k][j], rs[k + 1][j]);
      m.add_face(rs[k][i], rs[k + 1][j], rs[k + 1][i]);
    }
  auto loops = boundary_loops(m);
  ASSERT_EQ(loops.size(), 2u);
  auto solver = FieldSolver::create(m);
  ASSERT_TRUE(solver);
  std::vector<VertexValue> cons;
  for (auto v : rs.front()) cons.push_back({v.idx(), 0.0});
  for (auto v : rs.back()) cons.push_back({v.idx(), 1.0});
  auto u = solver->harmonic(cons);
  ASSERT_TRUE(u) << u.error().to_string();
  for (auto v : m.vertices()) {
    double expect = m.point(v)[2] / (0.3 * (rings - 1));
    EXPECT_NEAR((*u)[v.idx()], expect, 1e-6);
  }
  // Conflicting constraints are an error naming the vertex.
  cons.push_back({rs.front()[0].idx(), 0.5});
  auto bad = solver->harmonic(cons);
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().where.vertex, rs.front()[0].idx());
}

// Weighted sources: all the heat on one vertex is that vertex's distance;
// heat shared between the two ends of an edge measures from between them
// (both ends about as far from the source, which from one end they are
// not); a weight that is not positive and finite is refused.
TEST(HeatMethod, WeightedSourcesShareTheHeatBetweenVertices) {
  TriMesh m = capsule(10, 20, 24, 6, 8);
  auto solver = FieldSolver::create(m);
  ASSERT_TRUE(solver);
  const auto heh = m.halfedge_handle(m.edge_handle(40), 0);
  const int a = m.from_vertex_handle(heh).idx(), b = m.to_vertex_handle(heh).idx();
  const double edge = (m.point(TriMesh::VertexHandle(a)) - m.point(TriMesh::VertexHandle(b))).norm();
  const int plain[] = {a};
  const WeightedSource one[] = {{a, 2.5}};
  auto d_plain = solver->geodesic_distance(plain);
  auto d_one = solver->geodesic_distance(std::span<const WeightedSource>(one));
  ASSERT_TRUE(d_plain);
  ASSERT_TRUE(d_one);
  for (std::size_t v = 0; v < d_plain->size(); ++v) EXPECT_NEAR((*d_plain)[v], (*d_one)[v], 1e-9);
  const WeightedSource half[] = {{a, 0.5}, {b, 0.5}};
  auto d_half = solver->geodesic_distance(std::span<const WeightedSource>(half));
  ASSERT_TRUE(d_half);
  EXPECT_NEAR((*d_half)[a], (*d_half)[b], 0.1 * edge);
  EXPECT_GT((*d_plain)[b] - (*d_plain)[a], 0.5 * edge);
  const WeightedSource bad[] = {{a, -1.0}};
  EXPECT_FALSE(solver->geodesic_distance(std::span<const WeightedSource>(bad)));
  const WeightedSource nan[] = {{a, std::nan("")}};
  EXPECT_FALSE(solver->geodesic_distance(std::span<const WeightedSource>(nan)));
}

TEST(FieldSolver, RejectsBadInput) {
  TriMesh empty;
  EXPECT_FALSE(FieldSolver::create(empty));
  TriMesh m = capsule(1, 2, 8, 2, 2);
  auto s = FieldSolver::create(m);
  ASSERT_TRUE(s);
  std::vector<int> none;
  EXPECT_FALSE(s->geodesic_distance(none));
  int bad[] = {static_cast<int>(m.n_vertices()) + 5};
  EXPECT_FALSE(s->geodesic_distance(bad));
}

}  // namespace
}  // namespace knitd::field
