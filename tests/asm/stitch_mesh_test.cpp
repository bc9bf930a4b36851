// The augmented stitch mesh: conversion from traced yarn (thesis 6.1.4), the
// structural and DAG checks, the JSON format and yarn geometry.
#include "core/asm/stitch_mesh.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "core/asm/yarn_geometry.hpp"
#include "core/trace/trace.hpp"
#include "tests/knitgraph/graphs.hpp"

namespace knitd::stitchmesh {
namespace {

using trace::StitchType;

std::string errors_text(const std::vector<Error>& es) {
  std::string s;
  for (const auto& e : es) s += e.to_string() + "\n";
  return s;
}

trace::TracedYarn traced_tube(int around, int rows) {
  auto t = trace::trace(test::tube(around, rows));
  EXPECT_TRUE(t) << t.error().to_string();
  return t ? *t : trace::TracedYarn{};
}

// Tube with one increase and one decrease (as in the tracer's own test).
trace::TracedYarn traced_shaped() {
  const knitgraph::KnitGraph g = test::shaped_tube();
  auto t = trace::trace(g);
  EXPECT_TRUE(t) << t.error().to_string();
  return t ? *t : trace::TracedYarn{};
}

std::size_t loop_links(const trace::TracedYarn& t) {
  std::size_t n = 0;
  for (const auto& s : t.stitches) n += (s.in[0] != trace::kNone) + (s.in[1] != trace::kNone);
  return n;
}

TEST(StitchMesh, TubeBecomesAValidAcyclicMesh) {
  const auto t = traced_tube(8, 4);
  const auto& lib = builtin_library();
  auto m = from_traced(t, lib);
  ASSERT_TRUE(m) << m.error().to_string();
  // One face per stitch, a yarn-in and a yarn-out triangle per yarn.
  EXPECT_EQ(m->faces.size(), t.stitches.size() + 2);
  EXPECT_EQ(m->connections.size(), (t.stitches.size() + 1) + loop_links(t));
  EXPECT_TRUE(check(*m, lib).empty()) << errors_text(check(*m, lib));
  auto order = topological_order(*m);
  ASSERT_TRUE(order) << order.error().to_string();
  EXPECT_EQ(order->size(), m->faces.size());
  EXPECT_TRUE(find_cycle(*m).empty());
  // Face types follow the stitch types (6.1.4).
  std::map<std::string, int> by_code;
  for (const auto& f : m->faces) by_code[f.code]++;
  EXPECT_EQ(by_code["yarn-in-r"], 1);
  EXPECT_EQ(by_code["yarn-out-r"], 1);
  EXPECT_EQ(by_code["cast-on-r"], 8);
  EXPECT_EQ(by_code["knit-r"], static_cast<int>(t.stitches.size()) - 8);
  for (const auto& f : m->faces)
    for (const auto& v : f.vertices) EXPECT_TRUE(std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]));
  const auto st = stats(*m, lib);
  EXPECT_EQ(st.yarns, 1u);
  EXPECT_EQ(st.knit, t.stitches.size() - 8);
}

TEST(StitchMesh, IncreasesAndDecreasesBecomePentagons) {
  const auto t = traced_shaped();
  const auto& lib = builtin_library();
  auto m = from_traced(t, lib);
  ASSERT_TRUE(m) << m.error().to_string();
  EXPECT_TRUE(check(*m, lib).empty()) << errors_text(check(*m, lib));
  ASSERT_TRUE(topological_order(*m));
  const auto st = stats(*m, lib);
  EXPECT_EQ(st.increases, 1u);
  EXPECT_EQ(st.decreases, 1u);
  for (const auto& f : m->faces) {
    const auto* c = lib.find_code(f.code);
    ASSERT_NE(c, nullptr);
    if (c->family == "increase" || c->family == "decrease") {
      EXPECT_EQ(f.vertices.size(), 5u);
    }
  }
}

TEST(StitchMesh, TuckThenReversedMissIsOneTurnFace) {
  // Two cast-on stitches going right, a turn on the second, then back.
  trace::TracedYarn t;
  auto S = [](StitchType ty, char d, std::int32_t in0, std::int32_t out0, double x, double z) {
    trace::Stitch s;
    s.type = ty;
    s.dir = d == 'a' ? trace::StitchDir::Anticlockwise : trace::StitchDir::Clockwise;
    s.in = {in0, trace::kNone};
    s.out = {out0, trace::kNone};
    s.position = {x, 0, z};
    return s;
  };
  t.stitches = {S(StitchType::Start, 'a', -1, 4, 0, 0), S(StitchType::Start, 'a', -1, 2, 3.66, 0),
                S(StitchType::Tuck, 'a', 1, 3, 3.66, 1.73), S(StitchType::Miss, 'c', 2, 5, 3.66, 1.73),
                S(StitchType::End, 'c', 0, -1, 0, 1.73), S(StitchType::End, 'a', 3, -1, 3.66, 3.46)};
  ASSERT_TRUE(trace::check(t).empty()) << errors_text(trace::check(t));
  const auto& lib = builtin_library();
  auto m = from_traced(t, lib);
  ASSERT_TRUE(m) << m.error().to_string();
  std::vector<std::string> codes;
  for (const auto& f : m->faces) codes.push_back(f.code);
  EXPECT_EQ(codes, (std::vector<std::string>{"yarn-in-r", "cast-on-r", "cast-on-r", "turn-r", "knit-l", "knit-r", "yarn-out-r"}));
  EXPECT_EQ(m->faces[3].stitches, (std::vector<std::int32_t>{2, 3}));
  EXPECT_TRUE(check(*m, lib).empty()) << errors_text(check(*m, lib));
  EXPECT_TRUE(topological_order(*m));
}

TEST(StitchMesh, DependencyCycleIsFoundAndNamed) {
  const auto t = traced_tube(6, 3);
  const auto& lib = builtin_library();
  auto m = from_traced(t, lib);
  ASSERT_TRUE(m);
  // Feed a first-row stitch from the last stitch's free loop-out edge instead
  // of its real parent: a loop needed before it is made.
  const FaceId last = static_cast<FaceId>(m->faces.size() - 2);  // the last stitch, before yarn-out
  const auto* lc = lib.find_code(m->faces[last].code);
  const auto outs = loop_edges_in_slot_order(*lc, EdgeDir::Out);
  ASSERT_EQ(outs.size(), 1u);
  std::size_t victim = 0;
  for (std::size_t k = 0; k < m->connections.size(); ++k) {
    const auto& c = m->connections[k];
    if (c.to == 8 && lib.find_code(m->faces[c.to].code)->edges[c.to_edge].type == EdgeType::Loop) victim = k;
  }
  m->connections[victim].from = last;
  m->connections[victim].from_edge = outs[0];
  EXPECT_TRUE(check(*m, lib).empty()) << errors_text(check(*m, lib));  // locally fine
  auto order = topological_order(*m);
  ASSERT_FALSE(order);
  EXPECT_NE(order.error().message.find("dependency cycle"), std::string::npos);
  const auto cyc = find_cycle(*m);
  ASSERT_GE(cyc.size(), 2u);
  // The cycle is real: each face feeds the next.
  for (std::size_t k = 0; k < cyc.size(); ++k) {
    bool linked = false;
    for (const auto& c : m->connections) linked = linked || (c.from == cyc[k] && c.to == cyc[(k + 1) % cyc.size()]);
    EXPECT_TRUE(linked) << k;
  }
  EXPECT_NE(order.error().message.find(std::to_string(last) + " (knit-r)"), std::string::npos) << order.error().message;
}

TEST(StitchMesh, CheckNamesBrokenConnections) {
  const auto t = traced_tube(6, 2);
  const auto& lib = builtin_library();
  auto m = *from_traced(t, lib);
  StitchMesh bad = m;
  bad.connections.push_back(bad.connections.front());  // an edge in two connections
  EXPECT_NE(errors_text(check(bad, lib)).find("is in two connections"), std::string::npos);
  bad = m;
  std::swap(bad.connections[0].from, bad.connections[0].to);  // in edge used as out
  std::swap(bad.connections[0].from_edge, bad.connections[0].to_edge);
  EXPECT_NE(errors_text(check(bad, lib)).find("is not an out edge"), std::string::npos);
  bad = m;
  bad.faces[3].code = "no-such-face";
  const auto e = check(bad, lib);
  ASSERT_FALSE(e.empty());
  EXPECT_EQ(e[0].where.face, 3);
  bad = m;
  bad.connections.erase(bad.connections.begin());  // the yarn-in triangle's yarn goes nowhere
  EXPECT_NE(errors_text(check(bad, lib)).find("yarn edge"), std::string::npos);
}

TEST(StitchMesh, JsonRoundTrip) {
  const auto t = traced_shaped();
  auto m = from_traced(t, builtin_library());
  ASSERT_TRUE(m);
  const std::string text = write_json(*m);
  auto back = read_json(text, "asm.json");
  ASSERT_TRUE(back) << back.error().to_string();
  ASSERT_EQ(back->faces.size(), m->faces.size());
  EXPECT_EQ(back->connections, m->connections);
  for (std::size_t f = 0; f < m->faces.size(); ++f) {
    EXPECT_EQ(back->faces[f].code, m->faces[f].code);
    EXPECT_EQ(back->faces[f].stitches, m->faces[f].stitches);
    ASSERT_EQ(back->faces[f].vertices.size(), m->faces[f].vertices.size());
    for (std::size_t v = 0; v < m->faces[f].vertices.size(); ++v)
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(back->faces[f].vertices[v][k], m->faces[f].vertices[v][k], 1e-6);
  }
  EXPECT_EQ(write_json(*back), text);
  for (const char* broken : {"{}", "[1]", "{\"format\":\"knitd-asm\",\"version\":2}",
                             "{\"format\":\"knitd-asm\",\"version\":1,\"faces\":[],\"connections\":[[0,0,1,1]]}",
                             "{\"format\":\"knitd-asm\",\"version\":1,\"faces\":[{\"code\":\"knit-r\",\"vertices\":[[1,2]]}],\"connections\":[]}"}) {
    auto r = read_json(broken, "x.json");
    EXPECT_FALSE(r) << broken;
    if (!r) {
      EXPECT_EQ(r.error().where.file, "x.json");
    }
  }
}

TEST(StitchMesh, YarnGeometryFollowsTheFaces) {
  const auto t = traced_tube(8, 3);
  const auto& lib = builtin_library();
  auto m = from_traced(t, lib);
  ASSERT_TRUE(m);
  auto lines = yarn_polylines(*m, lib);
  ASSERT_TRUE(lines) << lines.error().to_string();
  EXPECT_EQ(lines->size(), m->faces.size());  // every face here has one yarn spline
  for (const auto& l : *lines) {
    const Face& f = m->faces[l.face];
    std::array<double, 3> c{};
    double radius = 0;
    for (const auto& v : f.vertices)
      for (int k = 0; k < 3; ++k) c[k] += v[k] / f.vertices.size();
    for (const auto& v : f.vertices) radius = std::max(radius, std::hypot(v[0] - c[0], v[1] - c[1], v[2] - c[2]));
    for (const auto& p : l.points) {
      ASSERT_TRUE(std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]));
      EXPECT_LT(std::hypot(p[0] - c[0], p[1] - c[1], p[2] - c[2]), 2.5 * radius + 1.0) << f.code;
    }
  }
  const std::string obj = write_obj(*lines);
  EXPECT_EQ(obj.find("o yarn1\n") != std::string::npos, true);
  EXPECT_NE(obj.find("\nl 1 2 3"), std::string::npos);
  // Unknown positions are an error naming the face.
  trace::TracedYarn blind = t;
  for (auto& s : blind.stitches) s.position = {NAN, NAN, NAN};
  auto mb = from_traced(blind, lib);
  ASSERT_TRUE(mb);
  auto lb = yarn_polylines(*mb, lib);
  ASSERT_FALSE(lb);
  EXPECT_GE(lb.error().where.face, 0);
}

TEST(StitchMesh, MissingLibraryFaceIsAnErrorNamingTheStitch) {
  const auto t = traced_tube(6, 2);
  FaceLibrary lib = builtin_library();
  lib.code.erase("cast-on-r");
  auto m = from_traced(t, lib);
  ASSERT_FALSE(m);
  EXPECT_NE(m.error().message.find("no code face 'cast-on-r'"), std::string::npos) << m.error().message;
  EXPECT_GT(m.error().where.line, 0);
}

}  // namespace
}  // namespace knitd::stitchmesh
