#include "core/field/time_field.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "core/io/files.hpp"

namespace knitd::field {
namespace {

mesh::Mesh load_shared(const std::string& name, double size_mm = 150) {
  auto text = io::read_file(std::string(KNITD_MESHES_DIR) + "/" + name);
  EXPECT_TRUE(text);
  mesh::MeshOptions opt;
  opt.size_mm = size_mm;
  auto m = mesh::load_mesh({reinterpret_cast<const std::byte*>(text->data()), text->size()},
                           *mesh::format_from_name(name), opt, name);
  EXPECT_TRUE(m) << (m ? "" : m.error().to_string());
  return std::move(*m);
}

TEST(TimeConstraintsJson, RoundTripAndErrors) {
  TimeConstraints c;
  c.constraints.push_back({{{0, 1, 2}, {3, 4, 5}}, 0.0, 0.5});
  c.constraints.push_back({{{9, 9, 9}}, 1.0, 0.0});
  auto back = parse_time_constraints_json(to_json(c), "c.json");
  ASSERT_TRUE(back) << back.error().to_string();
  ASSERT_EQ(back->constraints.size(), 2u);
  EXPECT_EQ(back->constraints[0].chain[1][2], 5.0);
  EXPECT_EQ(back->constraints[0].radius, 0.5);
  EXPECT_EQ(back->constraints[1].value, 1.0);
  EXPECT_TRUE(back->in_mesh_units);
  auto bad = parse_time_constraints_json(
      R"({"format":"knitd-time-constraints","version":1,"constraints":[{"value":0,"points":[[1,2]]}]})", "c.json");
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("constraints[0].points[0]"), std::string::npos) << bad.error().message;
  EXPECT_FALSE(parse_time_constraints_json("{}", "c.json"));
}

TEST(AutoknitCons, RoundTripAndTruncation) {
  TimeConstraints c;
  c.constraints.push_back({{{0, 1, 2}, {3, 4, 5}, {6, 7, 8}}, -1.0, 0.25});
  c.constraints.push_back({{{1, 1, 1}}, 2.0, 0.0});
  auto bytes = to_autoknit_cons(c);
  // u32 N + 4 positions * 12 + u32 M + 2 * 12
  EXPECT_EQ(bytes.size(), 4u + 4 * 12 + 4 + 2 * 12);
  auto back = parse_autoknit_cons(bytes, "x.cons");
  ASSERT_TRUE(back) << back.error().to_string();
  ASSERT_EQ(back->constraints.size(), 2u);
  EXPECT_EQ(back->constraints[0].chain.size(), 3u);
  EXPECT_EQ(back->constraints[0].chain[2][1], 7.0);
  EXPECT_EQ(back->constraints[0].value, -1.0);
  EXPECT_EQ(back->constraints[0].radius, 0.25);
  EXPECT_EQ(back->constraints[1].chain[0][0], 1.0);
  for (std::size_t cut : {std::size_t{0}, std::size_t{3}, std::size_t{30}, bytes.size() - 1}) {
    std::vector<std::byte> t(bytes.begin(), bytes.begin() + static_cast<std::ptrdiff_t>(cut));
    EXPECT_FALSE(parse_autoknit_cons(t, "x.cons")) << "cut at " << cut;
  }
  auto extra = bytes;
  extra.push_back(std::byte{0});
  EXPECT_FALSE(parse_autoknit_cons(extra, "x.cons"));
}

TEST(TimeField, TwoBoundaryLoopsStartAtTheLowest) {
  mesh::Mesh m = load_shared("gen-open-cylinder.obj");  // a tube along y
  auto solver = FieldSolver::create(m.tri);
  ASSERT_TRUE(solver);
  auto t = time_field(m.tri, m.mm_per_unit, {}, *solver);
  ASSERT_TRUE(t) << t.error().to_string();
  EXPECT_EQ(t->method, "boundary loops");
  // Time follows the height: correlation with y close to 1.
  double my = 0, mt = 0;
  std::size_t n = m.tri.n_vertices();
  for (auto v : m.tri.vertices()) {
    my += m.tri.point(v)[1];
    mt += t->values[v.idx()];
  }
  my /= n;
  mt /= n;
  double c = 0, sy = 0, st = 0;
  for (auto v : m.tri.vertices()) {
    double dy = m.tri.point(v)[1] - my, dt = t->values[v.idx()] - mt;
    c += dy * dt;
    sy += dy * dy;
    st += dt * dt;
  }
  EXPECT_GT(c / std::sqrt(sy * st), 0.99);
  for (double x : t->values) {
    EXPECT_GE(x, -1e-9);
    EXPECT_LE(x, 1 + 1e-9);
  }
}

TEST(TimeField, OneLoopGrowsWithDistance) {
  mesh::Mesh m = load_shared("hemisphere.off");
  auto solver = FieldSolver::create(m.tri);
  ASSERT_TRUE(solver);
  auto t = time_field(m.tri, m.mm_per_unit, {}, *solver);
  ASSERT_TRUE(t);
  EXPECT_EQ(t->method, "boundary distance");
  auto loops = boundary_loops(m.tri);
  ASSERT_EQ(loops.size(), 1u);
  // Zero on the loop, to within the mesh resolution (one mean edge length).
  for (int v : loops[0]) EXPECT_NEAR(t->values[v], 0.0, solver->mean_edge_length());
  EXPECT_GT(*std::max_element(t->values.begin(), t->values.end()), 40.0);
}

TEST(TimeField, ClosedMeshFiedlerOrAxis) {
  mesh::Mesh m = load_shared("spot.obj");
  auto solver = FieldSolver::create(m.tri);
  ASSERT_TRUE(solver);
  auto f = time_field(m.tri, m.mm_per_unit, {}, *solver);
  ASSERT_TRUE(f) << f.error().to_string();
  EXPECT_EQ(f->method, "fiedler");
  TimeOptions axis;
  axis.closed = ClosedMeshTime::AxisHeight;
  axis.axis = 2;
  auto h = time_field(m.tri, m.mm_per_unit, {}, *solver, axis);
  ASSERT_TRUE(h);
  EXPECT_EQ(h->method, "axis height");
  EXPECT_DOUBLE_EQ(h->values[5], m.tri.point(mesh::TriMesh::VertexHandle(5))[2]);
}

TEST(TimeField, ConstraintsArePinnedAndInterpolated) {
  mesh::Mesh m = load_shared("gen-open-cylinder.obj");
  auto solver = FieldSolver::create(m.tri);
  ASSERT_TRUE(solver);
  // Pin two points in mesh units: one near the bottom, one near the top.
  auto bb = mesh::bounding_box_size(m.tri);
  (void)bb;
  OpenMesh::Vec3d lo(1e9, 1e9, 1e9), hi(-1e9, -1e9, -1e9);
  for (auto v : m.tri.vertices()) {
    lo.minimize(m.tri.point(v));
    hi.maximize(m.tri.point(v));
  }
  auto unit = [&](const OpenMesh::Vec3d& p) {
    return std::array<double, 3>{p[0] / m.mm_per_unit, p[1] / m.mm_per_unit, p[2] / m.mm_per_unit};
  };
  TimeConstraints c;
  c.constraints.push_back({{unit({hi[0], lo[1], 0.5 * (lo[2] + hi[2])})}, 0.0, 0.0});
  c.constraints.push_back({{unit({hi[0], hi[1], 0.5 * (lo[2] + hi[2])})}, 1.0, 0.0});
  auto t = time_field(m.tri, m.mm_per_unit, c, *solver);
  ASSERT_TRUE(t) << t.error().to_string();
  EXPECT_EQ(t->method, "constraints");
  double tmin = *std::min_element(t->values.begin(), t->values.end());
  double tmax = *std::max_element(t->values.begin(), t->values.end());
  EXPECT_NEAR(tmin, 0.0, 1e-9);  // maximum principle
  EXPECT_NEAR(tmax, 1.0, 1e-9);
  TimeConstraints same;
  same.constraints.push_back({{{0, 0, 0}}, 0.5, 0});
  EXPECT_FALSE(time_field(m.tri, m.mm_per_unit, same, *solver));
}

}  // namespace
}  // namespace knitd::field
