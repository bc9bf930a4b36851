// Edits of the augmented stitch mesh (thesis 5.2) and their legality check:
// each edit on a small traced tube passes check() and does what it says;
// the illegal edits of Figure 5.10 (gluing or reversing into a dependency
// cycle) are refused with the cycle's faces named and the input unchanged;
// edit scripts and their errors.
#include "core/asm/edit.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <tuple>

#include "core/asm/edit_script.hpp"
#include "core/knitout/machine_profile.hpp"
#include "core/schedule/compile.hpp"
#include "core/trace/trace.hpp"
#include "tests/knitgraph/graphs.hpp"

namespace knitd::stitchmesh {
namespace {

const FaceLibrary& lib() { return builtin_library(); }

StitchMesh tube_mesh(int around = 8, int rows = 4) {
  auto t = trace::trace(test::tube(around, rows));
  EXPECT_TRUE(t) << t.error().to_string();
  auto m = from_traced(*t, lib());
  EXPECT_TRUE(m) << m.error().to_string();
  return *m;
}

std::string errors_text(const std::vector<Error>& es) {
  std::string s;
  for (const auto& e : es) s += e.to_string() + "\n";
  return s;
}

void expect_valid(const StitchMesh& m) {
  EXPECT_TRUE(check(m, lib()).empty()) << errors_text(check(m, lib()));
  EXPECT_TRUE(topological_order(m).has_value());
}

int edge_of(const StitchMesh& m, FaceId f, EdgeDir dir, EdgeType type) {
  const CodeFace* c = lib().find_code(m.faces[f].code);
  for (std::size_t e = 0; e < c->edges.size(); ++e)
    if (c->edges[e].dir == dir && c->edges[e].type == type) return static_cast<int>(e);
  return -1;
}

// The connection on an edge, or nullptr.
const Connection* conn_at(const StitchMesh& m, FaceId f, int e) {
  for (const auto& c : m.connections)
    if ((c.from == f && static_cast<int>(c.from_edge) == e) || (c.to == f && static_cast<int>(c.to_edge) == e)) return &c;
  return nullptr;
}

std::int64_t yarn_next(const StitchMesh& m, FaceId f) {
  const int e = edge_of(m, f, EdgeDir::Out, EdgeType::Yarn);
  if (e < 0) return -1;
  const Connection* c = conn_at(m, f, e);
  return c ? static_cast<std::int64_t>(c->to) : -1;
}

// The faces along the yarn from the yarn-in face 0.
std::vector<FaceId> along_yarn(const StitchMesh& m, FaceId start) {
  std::vector<FaceId> v{start};
  for (std::int64_t f = yarn_next(m, start); f >= 0 && v.size() <= m.faces.size(); f = yarn_next(m, static_cast<FaceId>(f)))
    v.push_back(static_cast<FaceId>(f));
  return v;
}

std::vector<Connection> sorted(std::vector<Connection> cs) {
  std::sort(cs.begin(), cs.end(), [](const Connection& a, const Connection& b) {
    return std::tie(a.from, a.from_edge, a.to, a.to_edge) < std::tie(b.from, b.from_edge, b.to, b.to_edge);
  });
  return cs;
}

bool same_mesh(const StitchMesh& a, const StitchMesh& b) {
  if (a.faces.size() != b.faces.size()) return false;
  for (std::size_t f = 0; f < a.faces.size(); ++f)
    if (a.faces[f].code != b.faces[f].code || a.faces[f].geometry != b.faces[f].geometry || a.faces[f].yarn != b.faces[f].yarn)
      return false;
  return sorted(a.connections) == sorted(b.connections);
}

// Index into along_yarn() of the first face of course 1 (after the cast-ons).
std::size_t first_knit(const StitchMesh& m, const std::vector<FaceId>& y) {
  for (std::size_t i = 0; i < y.size(); ++i)
    if (m.faces[y[i]].code == "knit-r") return i;
  return 0;
}

TEST(Edit, SetTypeKnitToPurlKeepsConnections) {
  const StitchMesh m = tube_mesh();
  const auto y = along_yarn(m, 0);
  const std::size_t k = first_knit(m, y);
  const std::vector<FaceId> faces{y[k], y[k + 2]};
  auto r = edits::set_type(m, lib(), faces, "purl-r");
  ASSERT_TRUE(r) << r.error().to_string();
  expect_valid(*r);
  EXPECT_EQ(r->faces[y[k]].code, "purl-r");
  EXPECT_EQ(r->faces[y[k]].geometry, "purl-r");
  EXPECT_EQ(r->faces[y[k + 1]].code, "knit-r");
  EXPECT_EQ(r->faces[y[k + 2]].code, "purl-r");
  EXPECT_EQ(r->connections, m.connections);
  EXPECT_EQ(m.faces[y[k]].code, "knit-r");  // the input is not changed
  // And back, and to a tuck (same family, identical edges).
  auto back = edits::set_type(*r, lib(), faces, "knit-r");
  ASSERT_TRUE(back);
  EXPECT_TRUE(same_mesh(*back, m));
  EXPECT_TRUE(edits::set_type(m, lib(), faces, "tuck-r"));
}

TEST(Edit, SetTypeRefusesIncompatibleFaces) {
  const StitchMesh m = tube_mesh();
  const auto y = along_yarn(m, 0);
  const FaceId f = y[first_knit(m, y)];
  const std::vector<FaceId> one{f};
  auto a = edits::set_type(m, lib(), one, "cast-on-r");  // another family, other edges
  ASSERT_FALSE(a);
  EXPECT_NE(a.error().message.find("face " + std::to_string(f)), std::string::npos) << a.error().message;
  EXPECT_EQ(a.error().where.face, f);
  auto b = edits::set_type(m, lib(), one, "knit-l");  // same family, yarn edges the other way
  ASSERT_FALSE(b);
  EXPECT_NE(b.error().message.find("edges differ"), std::string::npos) << b.error().message;
  EXPECT_FALSE(edits::set_type(m, lib(), one, "no-such-face"));
  const std::vector<FaceId> out_of_range{static_cast<FaceId>(m.faces.size())};
  auto c = edits::set_type(m, lib(), out_of_range, "purl-r");
  ASSERT_FALSE(c);
  EXPECT_NE(c.error().message.find("does not exist"), std::string::npos);
}

TEST(Edit, UnsoundMeshesAreRefusedNotEdited) {
  StitchMesh m = tube_mesh();
  m.connections.push_back({0, 7, 99999, 3});  // no such edge, no such face
  const std::vector<FaceId> one{5};
  for (auto r : {edits::set_type(m, lib(), one, "knit-r"), edits::reverse_row(m, lib(), 5), edits::cut_yarn(m, lib(), 5),
                 edits::remove_cable(m, lib(), 5), edits::contract_row(m, lib(), 5), edits::move_decrease_up(m, lib(), 5)}) {
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().message.find("fails the structural check"), std::string::npos) << r.error().message;
  }
}

// Figure 5.10: reversing a yarn that climbs the tube makes it run against
// its own loops.
TEST(Edit, ReversingASpiralYarnIsRefusedWithTheCycle) {
  const StitchMesh m = tube_mesh();
  const StitchMesh copy = m;
  const auto y = along_yarn(m, 0);
  auto r = edits::reverse_row(m, lib(), y[first_knit(m, y)]);
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("dependency cycle"), std::string::npos) << r.error().message;
  EXPECT_NE(r.error().message.find("(knit-l)"), std::string::npos) << r.error().message;
  EXPECT_GE(r.error().where.face, 0);
  EXPECT_TRUE(same_mesh(m, copy));
}

TEST(Edit, CutYarnThenReverseOneClosedCourse) {
  const StitchMesh m = tube_mesh(8, 4);
  const auto y = along_yarn(m, 0);
  const std::size_t k = first_knit(m, y);
  // Cut the yarn before course 1 and after it: course 1 becomes its own yarn.
  auto c1 = edits::cut_yarn(m, lib(), y[k - 1]);
  ASSERT_TRUE(c1) << c1.error().to_string();
  expect_valid(*c1);
  EXPECT_EQ(c1->faces.size(), m.faces.size() + 2);
  EXPECT_EQ(c1->faces[m.faces.size()].code, "yarn-out-r");
  EXPECT_EQ(c1->faces[m.faces.size() + 1].code, "yarn-in-r");
  EXPECT_EQ(c1->faces[y[k - 1]].yarn, 1u);
  EXPECT_EQ(c1->faces[y[k]].yarn, 2u);
  auto c2 = edits::cut_yarn(*c1, lib(), y[k + 7]);
  ASSERT_TRUE(c2) << c2.error().to_string();
  expect_valid(*c2);
  EXPECT_EQ(c2->faces[y[k + 8]].yarn, 3u);
  // Reversing course 1 is legal: it uses loops of course 0 only and feeds course 2.
  auto r = edits::reverse_row(*c2, lib(), y[k + 3]);
  ASSERT_TRUE(r) << r.error().to_string();
  expect_valid(*r);
  for (std::size_t i = k; i < k + 8; ++i) EXPECT_EQ(r->faces[y[i]].code, "knit-l");
  EXPECT_EQ(r->faces[y[k - 1]].code, "cast-on-r");
  EXPECT_EQ(r->faces[y[k + 8]].code, "knit-r");
  EXPECT_EQ(r->faces[m.faces.size() + 1].code, "yarn-out-l");  // was the yarn-in triangle
  EXPECT_EQ(r->faces[m.faces.size() + 2].code, "yarn-in-l");   // was the yarn-out triangle
  // The yarn now runs from the course's last face to its first.
  EXPECT_EQ(yarn_next(*r, y[k + 4]), static_cast<std::int64_t>(y[k + 3]));
  // Reversing twice gives the mesh back.
  auto rr = edits::reverse_row(*r, lib(), y[k + 3]);
  ASSERT_TRUE(rr) << rr.error().to_string();
  EXPECT_TRUE(same_mesh(*rr, *c2));
  // A yarn of two courses cannot be reversed (its second course uses its first's loops).
  auto two = edits::reverse_row(*c1, lib(), y[k + 3]);
  ASSERT_FALSE(two);
  EXPECT_NE(two.error().message.find("dependency cycle"), std::string::npos);
}

TEST(Edit, CutYarnRefusesEnds) {
  const StitchMesh m = tube_mesh();
  EXPECT_FALSE(edits::cut_yarn(m, lib(), 0));  // the yarn-in triangle: an empty yarn
  const auto y = along_yarn(m, 0);
  auto r = edits::cut_yarn(m, lib(), y[y.size() - 2]);  // the last stitch: the yarn ends there already
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("already ends"), std::string::npos) << r.error().message;
}

TEST(Edit, InsertAndRemoveCable) {
  const StitchMesh m = tube_mesh(8, 4);
  const auto y = along_yarn(m, 0);
  const std::size_t k = first_knit(m, y);
  const FaceId a = y[k + 2], b = y[k + 3];
  const int ea = edge_of(m, a, EdgeDir::Out, EdgeType::Loop), eb = edge_of(m, b, EdgeDir::Out, EdgeType::Loop);
  const Connection above_a = *conn_at(m, a, ea), above_b = *conn_at(m, b, eb);
  const std::vector<FaceId> pair{b, a};  // any order
  auto r = edits::insert_cable(m, lib(), pair, "cable1x1-lr");
  ASSERT_TRUE(r) << r.error().to_string();
  expect_valid(*r);
  const FaceId cf = static_cast<FaceId>(m.faces.size());
  ASSERT_EQ(r->faces.size(), m.faces.size() + 1);
  EXPECT_EQ(r->faces[cf].code, "cable1x1-lr");
  EXPECT_EQ(r->faces[cf].yarn, 0u);
  EXPECT_EQ(r->faces[cf].vertices.size(), 6u);
  // a (left) feeds the cable's loc-0 in edge (0), b its loc-1 in edge (1);
  // the faces above take their loops from the out edges at the same places.
  const Connection* ia = conn_at(*r, a, ea);
  ASSERT_TRUE(ia);
  EXPECT_EQ(ia->to, cf);
  EXPECT_EQ(ia->to_edge, 0u);
  EXPECT_EQ(conn_at(*r, b, eb)->to_edge, 1u);
  const Connection* oa = conn_at(*r, above_a.to, static_cast<int>(above_a.to_edge));
  ASSERT_TRUE(oa);
  EXPECT_EQ(oa->from, cf);
  EXPECT_EQ(oa->from_edge, 4u);  // out loop 0
  EXPECT_EQ(conn_at(*r, above_b.to, static_cast<int>(above_b.to_edge))->from_edge, 3u);  // out loop 1
  auto rl = edits::set_type(*r, lib(), std::vector<FaceId>{cf}, "cable1x1-rl");  // the other crossing
  ASSERT_TRUE(rl) << rl.error().to_string();
  EXPECT_EQ(rl->faces[cf].code, "cable1x1-rl");
  EXPECT_FALSE(edits::set_type(*r, lib(), std::vector<FaceId>{cf}, "cable2x2-lr"));
  auto back = edits::remove_cable(*r, lib(), cf);
  ASSERT_TRUE(back) << back.error().to_string();
  EXPECT_TRUE(same_mesh(*back, m));
  // A 2x2 cable over four faces.
  const std::vector<FaceId> four{y[k + 1], y[k + 2], y[k + 3], y[k + 4]};
  auto r4 = edits::insert_cable(m, lib(), four, "cable2x2-rl");
  ASSERT_TRUE(r4) << r4.error().to_string();
  expect_valid(*r4);
}

TEST(Edit, InsertCableRefusals) {
  const StitchMesh m = tube_mesh(8, 4);
  const auto y = along_yarn(m, 0);
  const std::size_t k = first_knit(m, y);
  const std::vector<FaceId> apart{y[k + 1], y[k + 3]};
  auto r = edits::insert_cable(m, lib(), apart, "cable1x1-lr");
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("not consecutive"), std::string::npos) << r.error().message;
  const std::vector<FaceId> three{y[k], y[k + 1], y[k + 2]};
  EXPECT_FALSE(edits::insert_cable(m, lib(), three, "cable1x1-lr"));
  const std::vector<FaceId> two{y[k], y[k + 1]};
  EXPECT_FALSE(edits::insert_cable(m, lib(), two, "knit-r"));  // not a cable face
  EXPECT_FALSE(edits::remove_cable(m, lib(), y[k]));           // not a cable face
}

// G1 on a mesh with one loop connection taken out: gluing the loop back is
// legal; gluing the top course's free loop into it is Figure 5.10's cycle.
TEST(Edit, GlueLoopLegalAndCyclic) {
  StitchMesh m = tube_mesh(8, 4);
  const auto y = along_yarn(m, 0);
  const std::size_t k = first_knit(m, y);
  const FaceId x = y[k + 1];
  const int ex = edge_of(m, x, EdgeDir::Out, EdgeType::Loop);
  const Connection up = *conn_at(m, x, ex);
  const StitchMesh full = m;
  m.connections.erase(std::find(m.connections.begin(), m.connections.end(), up));
  expect_valid(m);
  const StitchMesh copy = m;
  // The last stitch of the yarn has a free loop-out edge (the top course).
  const FaceId top = y[y.size() - 2];
  const int et = edge_of(m, top, EdgeDir::Out, EdgeType::Loop);
  ASSERT_EQ(conn_at(m, top, et), nullptr);
  auto bad = edits::glue_loop(m, lib(), top, static_cast<std::uint32_t>(et), up.to, up.to_edge);
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("dependency cycle"), std::string::npos) << bad.error().message;
  EXPECT_NE(bad.error().message.find(std::to_string(top) + " (knit-r)"), std::string::npos) << bad.error().message;
  EXPECT_NE(bad.error().message.find(std::to_string(up.to) + " (knit-r)"), std::string::npos) << bad.error().message;
  EXPECT_TRUE(same_mesh(m, copy));
  auto good = edits::glue_loop(m, lib(), x, static_cast<std::uint32_t>(ex), up.to, up.to_edge);
  ASSERT_TRUE(good) << good.error().to_string();
  EXPECT_TRUE(same_mesh(*good, full));
  // Edges that are not free loop edges of the right direction.
  EXPECT_FALSE(edits::glue_loop(full, lib(), x, static_cast<std::uint32_t>(ex), up.to, up.to_edge));  // already connected
  EXPECT_FALSE(edits::glue_loop(m, lib(), up.to, up.to_edge, x, static_cast<std::uint32_t>(ex)));     // in to out
}

// G0: a yarn cut in two glued back is legal; gluing the upper yarn's end to
// the lower yarn's start (Figure 5.10's yarn-end/yarn-start pair) is a cycle.
TEST(Edit, GlueYarnLegalAndCyclic) {
  const StitchMesh m = tube_mesh(8, 4);
  const auto y = along_yarn(m, 0);
  const std::size_t k = first_knit(m, y);
  auto cut = edits::cut_yarn(m, lib(), y[k + 7]);
  ASSERT_TRUE(cut) << cut.error().to_string();
  const StitchMesh copy = *cut;
  const FaceId upper_last = y[y.size() - 2], lower_first = y[1];
  auto bad = edits::glue_yarn(*cut, lib(), upper_last, lower_first);
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("dependency cycle"), std::string::npos) << bad.error().message;
  EXPECT_NE(bad.error().message.find(std::to_string(upper_last) + " (knit-r)"), std::string::npos) << bad.error().message;
  EXPECT_NE(bad.error().message.find(std::to_string(lower_first) + " (cast-on-r)"), std::string::npos) << bad.error().message;
  EXPECT_TRUE(same_mesh(*cut, copy));
  // Naming the triangles works as well as naming the stitches.
  auto good = edits::glue_yarn(*cut, lib(), static_cast<FaceId>(m.faces.size()), static_cast<FaceId>(m.faces.size() + 1));
  ASSERT_TRUE(good) << good.error().to_string();
  EXPECT_TRUE(same_mesh(*good, m));
  auto good2 = edits::glue_yarn(*cut, lib(), y[k + 7], y[k + 8]);
  ASSERT_TRUE(good2);
  EXPECT_TRUE(same_mesh(*good2, m));
  // Not at a yarn end.
  auto mid = edits::glue_yarn(*cut, lib(), y[k + 2], y[k + 8]);
  ASSERT_FALSE(mid);
  EXPECT_NE(mid.error().message.find("does not end after face " + std::to_string(y[k + 2])), std::string::npos)
      << mid.error().message;
}

// Y2: a row knit on top of the last course by a new yarn, and removed again.
TEST(Edit, ExtendAndContractARow) {
  const StitchMesh m = tube_mesh(8, 4);
  const auto y = along_yarn(m, 0);
  std::vector<FaceId> top(y.end() - 9, y.end() - 1);  // the last 8 stitches: nothing above them
  std::reverse(top.begin(), top.end());               // any order
  auto r = edits::extend_row(m, lib(), top);
  ASSERT_TRUE(r) << r.error().to_string();
  expect_valid(*r);
  ASSERT_EQ(r->faces.size(), m.faces.size() + 10);
  const FaceId first = static_cast<FaceId>(m.faces.size());
  for (FaceId f = first; f < first + 8; ++f) {
    EXPECT_EQ(r->faces[f].code, "knit-r");
    EXPECT_EQ(r->faces[f].yarn, 2u);
    for (const auto& v : r->faces[f].vertices) EXPECT_TRUE(std::isfinite(v[0]) && std::isfinite(v[2]));
  }
  EXPECT_EQ(r->faces[first + 8].code, "yarn-in-r");
  EXPECT_EQ(r->faces[first + 9].code, "yarn-out-r");
  EXPECT_EQ(conn_at(*r, y[y.size() - 9], 2)->to, first);  // the first of the last course feeds the new row's first
  const auto row = along_yarn(*r, first + 8);
  EXPECT_EQ(row.size(), 10u);
  // The new row sits on the old top (not below it).
  EXPECT_GE(r->faces[first].vertices[3][2], m.faces[y[y.size() - 9]].vertices[3][2]);
  // Contract removes it again; the spiral yarn itself cannot be removed.
  auto back = edits::contract_row(*r, lib(), first + 3);
  ASSERT_TRUE(back) << back.error().to_string();
  EXPECT_TRUE(same_mesh(*back, m));
  auto no = edits::contract_row(*r, lib(), y[3]);
  ASSERT_FALSE(no);
  EXPECT_NE(no.error().message.find("holds a loop"), std::string::npos) << no.error().message;
  // Rows go only on free loops, along one yarn.
  std::vector<FaceId> used{y[3], y[4]};
  EXPECT_FALSE(edits::extend_row(m, lib(), used));
  std::vector<FaceId> gap{y[y.size() - 2], y[y.size() - 4]};
  EXPECT_FALSE(edits::extend_row(m, lib(), gap));
}

// Tube with one increase and one decrease (4, 4 -> 5 -> 4, 4 nodes a row).
StitchMesh shaped_mesh() {
  const knitgraph::KnitGraph g = test::shaped_tube(/*plain_ends=*/true);
  auto t = trace::trace(g);
  EXPECT_TRUE(t) << t.error().to_string();
  auto m = from_traced(*t, lib());
  EXPECT_TRUE(m) << m.error().to_string();
  return *m;
}

std::vector<FaceId> faces_of_family(const StitchMesh& m, const std::string& family) {
  std::vector<FaceId> v;
  for (FaceId f = 0; f < m.faces.size(); ++f)
    if (lib().find_code(m.faces[f].code)->family == family) v.push_back(f);
  return v;
}

// Loop counts: every face's loop edges are used as before (no loop lost).
std::size_t loop_connections(const StitchMesh& m) {
  std::size_t n = 0;
  for (const auto& c : m.connections) n += lib().find_code(m.faces[c.from].code)->edges[c.from_edge].type == EdgeType::Loop;
  return n;
}

TEST(Edit, MoveDecreaseUpSplitsItIntoTwoQuads) {
  const StitchMesh m = shaped_mesh();
  const auto decs = faces_of_family(m, "decrease");
  ASSERT_EQ(decs.size(), 1u);
  const FaceId d = decs[0];
  const int eo = edge_of(m, d, EdgeDir::Out, EdgeType::Loop);
  const FaceId above = conn_at(m, d, eo)->to;
  auto r = edits::move_decrease_up(m, lib(), d);
  ASSERT_TRUE(r) << r.error().to_string();
  expect_valid(*r);
  const FaceId k = static_cast<FaceId>(m.faces.size());
  EXPECT_EQ(r->faces[d].code, "knit-r");
  EXPECT_EQ(r->faces[k].code, "knit-r");
  EXPECT_EQ(r->faces[above].code, "decrease-r");
  EXPECT_EQ(yarn_next(*r, d), static_cast<std::int64_t>(k));
  EXPECT_EQ(faces_of_family(*r, "decrease").size(), 1u);
  EXPECT_EQ(loop_connections(*r), loop_connections(m) + 1);  // one more loop: the new stitch's
  // Both quads feed the new decrease.
  EXPECT_EQ(conn_at(*r, d, 2)->to, above);
  EXPECT_EQ(conn_at(*r, k, 2)->to, above);
  for (FaceId f : {d, k, above}) {
    ASSERT_EQ(r->faces[f].vertices.size(), lib().find_code(r->faces[f].code)->edges.size());
    for (const auto& v : r->faces[f].vertices) EXPECT_TRUE(std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]));
  }
  // Again: the decrease climbs to the last course, then the boundary stops it.
  StitchMesh cur = *r;
  FaceId at = above;
  int moves = 0;
  for (;; ++moves) {
    auto next = edits::move_decrease_up(cur, lib(), at);
    if (!next) {
      EXPECT_NE(next.error().message.find("top boundary"), std::string::npos) << next.error().message;
      break;
    }
    expect_valid(*next);
    const auto ds = faces_of_family(*next, "decrease");
    ASSERT_EQ(ds.size(), 1u);
    at = ds[0];
    cur = std::move(*next);
    ASSERT_LT(moves, 20);
  }
  EXPECT_GT(moves, 0);
}

TEST(Edit, MoveIncreaseDownSplitsItIntoTwoQuads) {
  const StitchMesh m = shaped_mesh();
  const auto incs = faces_of_family(m, "increase");
  ASSERT_EQ(incs.size(), 1u);
  const FaceId i = incs[0];
  const FaceId below = conn_at(m, i, 0)->from;
  auto r = edits::move_increase_down(m, lib(), i);
  ASSERT_TRUE(r) << r.error().to_string();
  expect_valid(*r);
  const FaceId k = static_cast<FaceId>(m.faces.size());
  EXPECT_EQ(r->faces[i].code, "knit-r");
  EXPECT_EQ(r->faces[k].code, "knit-r");
  EXPECT_EQ(r->faces[below].code, "increase-r");
  EXPECT_EQ(conn_at(*r, i, 0)->from, below);
  EXPECT_EQ(conn_at(*r, k, 0)->from, below);
  EXPECT_EQ(loop_connections(*r), loop_connections(m) + 1);
  // Once more reaches the cast-on course, which stops it.
  auto again = edits::move_increase_down(*r, lib(), below);
  if (again) {
    expect_valid(*again);
    const auto is = faces_of_family(*again, "increase");
    ASSERT_EQ(is.size(), 1u);
    auto stop = edits::move_increase_down(*again, lib(), is[0]);
    ASSERT_FALSE(stop);
    EXPECT_NE(stop.error().message.find("not a knit face"), std::string::npos) << stop.error().message;
  } else {
    EXPECT_NE(again.error().message.find("not a knit face"), std::string::npos) << again.error().message;
  }
  // Not an increase.
  EXPECT_FALSE(edits::move_increase_down(m, lib(), below));
  EXPECT_FALSE(edits::move_decrease_up(m, lib(), i));
}

TEST(Edit, MovedPentagonsStillCompile) {
  const StitchMesh m = shaped_mesh();
  auto r = edits::move_decrease_up(m, lib(), faces_of_family(m, "decrease")[0]);
  ASSERT_TRUE(r);
  auto r2 = edits::move_increase_down(*r, lib(), faces_of_family(*r, "increase")[0]);
  ASSERT_TRUE(r2) << r2.error().to_string();
  auto profile = knitout::builtin_profile("swg091n2");
  ASSERT_TRUE(profile);
  auto p = schedule::compile(*r2, lib(), *profile);
  EXPECT_TRUE(p) << p.error().to_string();
}

// The connections as a set of (from, from_edge, to, to_edge), for comparing
// meshes whose connection order differs.
std::multiset<std::array<std::uint32_t, 4>> connection_set(const StitchMesh& m) {
  std::multiset<std::array<std::uint32_t, 4>> s;
  for (const auto& c : m.connections) s.insert({c.from, c.from_edge, c.to, c.to_edge});
  return s;
}

void expect_compiles(const StitchMesh& m) {
  auto profile = knitout::builtin_profile("swg091n2");
  ASSERT_TRUE(profile);
  auto p = schedule::compile(m, lib(), *profile);
  EXPECT_TRUE(p) << p.error().to_string();
}

TEST(Edit, SlidePentagonAlongTheYarnAndBack) {
  const StitchMesh m = shaped_mesh();
  for (const char* family : {"decrease", "increase"}) {
    SCOPED_TRACE(family);
    const FaceId p = faces_of_family(m, family)[0];
    const FaceId next = static_cast<FaceId>(yarn_next(m, p));
    ASSERT_EQ(lib().find_code(m.faces[next].code)->key.rfind("knit-", 0), 0u);
    auto r = edits::slide_pentagon(m, lib(), p, 1);
    ASSERT_TRUE(r) << r.error().to_string();
    expect_valid(*r);
    EXPECT_EQ(lib().find_code(r->faces[p].code)->family, "quad");
    EXPECT_EQ(lib().find_code(r->faces[next].code)->family, family);
    EXPECT_EQ(r->faces.size(), m.faces.size());
    EXPECT_EQ(loop_connections(*r), loop_connections(m));
    EXPECT_EQ(faces_of_family(*r, family).size(), faces_of_family(m, family).size());
    for (FaceId f : {p, next}) {
      ASSERT_EQ(r->faces[f].vertices.size(), lib().find_code(r->faces[f].code)->edges.size());
      for (const auto& v : r->faces[f].vertices) EXPECT_TRUE(std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]));
    }
    // Sliding back is the inverse: the same faces, types and connections.
    auto back = edits::slide_pentagon(*r, lib(), next, -1);
    ASSERT_TRUE(back) << back.error().to_string();
    EXPECT_EQ(back->faces[p].code, m.faces[p].code);
    EXPECT_EQ(back->faces[next].code, m.faces[next].code);
    EXPECT_EQ(connection_set(*back), connection_set(m));
    expect_compiles(*r);
  }
  // Not a pentagon; a bad step; next to a yarn end.
  const FaceId knit = faces_of_family(m, "quad")[0];
  EXPECT_FALSE(edits::slide_pentagon(m, lib(), knit, 1));
  EXPECT_FALSE(edits::slide_pentagon(m, lib(), faces_of_family(m, "decrease")[0], 2));
  StitchMesh cur = m;
  FaceId at = faces_of_family(m, "decrease")[0];
  int slides = 0;
  for (;; ++slides) {
    auto n = edits::slide_pentagon(cur, lib(), at, 1);
    if (!n) {
      EXPECT_NE(n.error().message.find("not a knit face"), std::string::npos) << n.error().message;
      break;
    }
    at = static_cast<FaceId>(yarn_next(cur, at));
    cur = std::move(*n);
    ASSERT_LT(slides, 200);
  }
  EXPECT_GT(slides, 0);
}

TEST(Edit, PentagonsLeaveAndEnterAtTheBoundary) {
  const StitchMesh m = shaped_mesh();
  // Inside the fabric both are refused, naming why.
  auto inside = edits::eliminate_pentagon(m, lib(), faces_of_family(m, "decrease")[0]);
  ASSERT_FALSE(inside);
  EXPECT_NE(inside.error().message.find("not at the top boundary"), std::string::npos) << inside.error().message;
  // S5 up to the top, then S4 eliminates the decrease: one more free loop at the top.
  StitchMesh cur = m;
  for (int i = 0; i < 30; ++i) {
    auto up = edits::move_decrease_up(cur, lib(), faces_of_family(cur, "decrease")[0]);
    if (!up) break;
    cur = std::move(*up);
  }
  const std::size_t decs = faces_of_family(cur, "decrease").size();
  auto gone = edits::eliminate_pentagon(cur, lib(), faces_of_family(cur, "decrease")[0]);
  ASSERT_TRUE(gone) << gone.error().to_string();
  expect_valid(*gone);
  EXPECT_EQ(faces_of_family(*gone, "decrease").size(), decs - 1);
  EXPECT_EQ(gone->faces.size(), cur.faces.size() + 1);
  expect_compiles(*gone);
  // S7 puts it back: the same faces and connections.
  const FaceId d = faces_of_family(cur, "decrease")[0];
  auto again = edits::introduce_pentagon(*gone, lib(), d, "decrease");
  ASSERT_TRUE(again) << again.error().to_string();
  expect_valid(*again);
  EXPECT_EQ(again->faces.size(), cur.faces.size());
  EXPECT_EQ(again->faces[d].code, cur.faces[d].code);
  EXPECT_EQ(connection_set(*again), connection_set(cur));

  // S1 down to the cast-on, then S3: the cast-on course gains a stitch.
  cur = m;
  for (int i = 0; i < 30; ++i) {
    auto down = edits::move_increase_down(cur, lib(), faces_of_family(cur, "increase")[0]);
    if (!down) break;
    cur = std::move(*down);
  }
  const std::size_t casts = faces_of_family(cur, "cast-on").size();
  auto low = edits::eliminate_pentagon(cur, lib(), faces_of_family(cur, "increase")[0]);
  ASSERT_TRUE(low) << low.error().to_string();
  expect_valid(*low);
  EXPECT_EQ(faces_of_family(*low, "increase").size(), faces_of_family(cur, "increase").size() - 1);
  EXPECT_EQ(faces_of_family(*low, "cast-on").size(), casts + 1);
  expect_compiles(*low);
  // S0 the inverse.
  const FaceId i = faces_of_family(cur, "increase")[0];
  auto back = edits::introduce_pentagon(*low, lib(), i, "increase");
  ASSERT_TRUE(back) << back.error().to_string();
  expect_valid(*back);
  EXPECT_EQ(back->faces.size(), cur.faces.size());
  EXPECT_EQ(connection_set(*back), connection_set(cur));

  // Two knit faces inside the fabric cannot become a pentagon at the boundary.
  const FaceId mid = faces_of_family(m, "quad")[faces_of_family(m, "quad").size() / 2];
  EXPECT_FALSE(edits::introduce_pentagon(m, lib(), mid, "decrease"));
  EXPECT_FALSE(edits::introduce_pentagon(m, lib(), mid, "increase"));
  EXPECT_FALSE(edits::introduce_pentagon(m, lib(), mid, "cable"));
}

// Free loop-out edges of stitch faces (the live loops at the top).
std::size_t free_loops(const StitchMesh& m) {
  std::size_t n = 0;
  for (FaceId f = 0; f < m.faces.size(); ++f) {
    const CodeFace* c = lib().find_code(m.faces[f].code);
    for (std::uint32_t e = 0; e < c->edges.size(); ++e)
      if (c->edges[e].type == EdgeType::Loop && c->edges[e].dir == EdgeDir::Out && !conn_at(m, f, static_cast<int>(e))) ++n;
  }
  return n;
}

TEST(Edit, MoveLoneYarnEndZipsStitchesOutAndIn) {
  const StitchMesh m = tube_mesh(8, 4);
  const auto y = along_yarn(m, 0);
  const FaceId tail = y.back();  // the yarn-out triangle at the top
  ASSERT_EQ(lib().find_code(m.faces[tail].code)->family, "yarn-out");
  const std::size_t stitches = y.size() - 2, live = free_loops(m);
  // Back by 3: the last three stitches come out, the loops they were knit
  // through are live again (as many live loops as before).
  auto out = edits::move_yarn_end(m, lib(), tail, -3);
  ASSERT_TRUE(out) << out.error().to_string();
  expect_valid(*out);
  EXPECT_EQ(out->faces.size(), m.faces.size() - 3);
  EXPECT_EQ(free_loops(*out), live);
  const FaceId t2 = tail - 3;  // the triangle, after the three removed faces before it
  ASSERT_EQ(lib().find_code(out->faces[t2].code)->family, "yarn-out");
  EXPECT_EQ(along_yarn(*out, 0).size() - 2, stitches - 3);
  expect_compiles(*out);
  // Forwards by 3 knits them again on the same loops: the same fabric.
  auto in = edits::move_yarn_end(*out, lib(), t2, 3);
  ASSERT_TRUE(in) << in.error().to_string();
  expect_valid(*in);
  EXPECT_EQ(in->faces.size(), m.faces.size());
  EXPECT_EQ(free_loops(*in), live);
  EXPECT_EQ(along_yarn(*in, 0).size(), y.size());
  expect_compiles(*in);
  // Forwards on the original: the spiral goes on, onto the top course's first loop.
  auto on = edits::move_yarn_end(m, lib(), tail, 2);
  ASSERT_TRUE(on) << on.error().to_string();
  expect_valid(*on);
  EXPECT_EQ(on->faces.size(), m.faces.size() + 2);
  EXPECT_EQ(free_loops(*on), live);
  EXPECT_EQ(along_yarn(*on, 0).size(), y.size() + 2);
  expect_compiles(*on);
  // Where the yarn was cut, the loop after its end is the next yarn's: in use.
  const std::size_t k = first_knit(m, y);
  auto cut = edits::cut_yarn(m, lib(), y[k + 11]);
  ASSERT_TRUE(cut);
  const FaceId cut_end = static_cast<FaceId>(yarn_next(*cut, y[k + 11]));
  auto past = edits::move_yarn_end(*cut, lib(), cut_end, 1);
  ASSERT_FALSE(past);
  EXPECT_NE(past.error().message.find("no free loop"), std::string::npos) << past.error().message;
  // The start: its first stitches are cast-ons, which this edit does not take out.
  auto start = edits::move_yarn_end(m, lib(), y.front(), 1);
  ASSERT_FALSE(start);
  EXPECT_NE(start.error().message.find("not a plain stitch"), std::string::npos) << start.error().message;
  // Not a yarn end; by 0.
  EXPECT_FALSE(edits::move_yarn_end(m, lib(), y[5], 1));
  EXPECT_FALSE(edits::move_yarn_end(m, lib(), tail, 0));
  // Unzipping the whole top course and one more stitch is fine (the top
  // course's loops come free first); taking out a stitch that carries
  // another is refused: the cut yarn's last stitch carries the next yarn.
  auto deep = edits::move_yarn_end(m, lib(), tail, -9);
  ASSERT_TRUE(deep) << deep.error().to_string();
  EXPECT_EQ(deep->faces.size(), m.faces.size() - 9);
  auto held = edits::move_yarn_end(*cut, lib(), cut_end, -1);
  ASSERT_FALSE(held);
  EXPECT_NE(held.error().message.find("uses its loop"), std::string::npos) << held.error().message;
}

// The mesh as numbering-free data: each face named by (yarn id, place along
// its yarn from the yarn-in face), with its code, and the connections
// between such names. Two meshes that differ only in face numbers are equal.
struct Canonical {
  std::set<std::tuple<std::uint32_t, std::size_t, std::string>> faces;
  std::multiset<std::tuple<std::uint32_t, std::size_t, std::uint32_t, std::uint32_t, std::size_t, std::uint32_t>> conns;
  bool operator==(const Canonical&) const = default;
};
Canonical canonical(const StitchMesh& m) {
  std::vector<std::pair<std::uint32_t, std::size_t>> name(m.faces.size(), {0, SIZE_MAX});
  for (FaceId f = 0; f < m.faces.size(); ++f) {
    if (lib().find_code(m.faces[f].code)->family != "yarn-in") continue;
    const auto run = along_yarn(m, f);
    for (std::size_t i = 0; i < run.size(); ++i) name[run[i]] = {m.faces[f].yarn, i};
  }
  Canonical c;
  for (FaceId f = 0; f < m.faces.size(); ++f) c.faces.insert({name[f].first, name[f].second, m.faces[f].code});
  for (const auto& k : m.connections)
    c.conns.insert({name[k.from].first, name[k.from].second, k.from_edge, name[k.to].first, name[k.to].second, k.to_edge});
  return c;
}

// Y2 inside the fabric and Y3: a one-stitch yarn spliced between two rows,
// zipped wider stitch by stitch (each column it passes gains a stitch), then
// zipped back and extracted: the original fabric again.
TEST(Edit, InsertedYarnZipsBetweenRowsAndOutAgain) {
  const StitchMesh m = tube_mesh(8, 5);
  const auto y = along_yarn(m, 0);
  const std::size_t k = first_knit(m, y);
  const FaceId below = y[k + 10];  // a knit face in the second course, its loop used above
  const auto above = conn_at(m, below, 2);
  ASSERT_TRUE(above);
  const FaceId up = above->to;
  // Y2: the new yarn's one stitch goes between `below` and `up`.
  auto ins = edits::insert_yarn(m, lib(), below);
  ASSERT_TRUE(ins) << ins.error().to_string();
  expect_valid(*ins);
  ASSERT_EQ(ins->faces.size(), m.faces.size() + 3);  // knit, yarn-in, yarn-out
  const FaceId n = static_cast<FaceId>(m.faces.size());
  std::uint32_t new_yarn = 0;
  for (const auto& f : m.faces) new_yarn = std::max(new_yarn, f.yarn + 1);
  const std::uint32_t main_yarn = m.faces[below].yarn;
  EXPECT_EQ(ins->faces[n].yarn, new_yarn);
  EXPECT_EQ(conn_at(*ins, below, 2)->to, n);
  EXPECT_EQ(conn_at(*ins, n, 2)->to, up);
  EXPECT_EQ(free_loops(*ins), free_loops(m));
  // Y3: its yarn-out triangle zips 3 stitches on, over the next columns.
  const FaceId tail = n + 2;
  ASSERT_EQ(lib().find_code(ins->faces[tail].code)->family, "yarn-out");
  auto zip = edits::zip_yarn_end(*ins, lib(), tail, 3);
  ASSERT_TRUE(zip) << zip.error().to_string();
  expect_valid(*zip);
  EXPECT_EQ(zip->faces.size(), ins->faces.size() + 3);
  EXPECT_EQ(along_yarn(*zip, n + 1).size(), 6u);  // in, 4 stitches, out
  EXPECT_EQ(free_loops(*zip), free_loops(m));
  // Each of the four columns has the new yarn's stitch between its two rows.
  for (std::size_t i = 0; i < 4; ++i) {
    const FaceId b = y[k + 10 + i];
    const auto c1 = conn_at(*zip, b, 2);
    ASSERT_TRUE(c1) << i;
    EXPECT_EQ(zip->faces[c1->to].yarn, new_yarn) << i;
    const auto c2 = conn_at(*zip, c1->to, 2);
    ASSERT_TRUE(c2) << i;
    EXPECT_EQ(zip->faces[c2->to].yarn, main_yarn) << i;
  }
  // The start zips the other way: backwards grows it at the start.
  auto wider = edits::zip_yarn_end(*zip, lib(), n + 1, -1);
  ASSERT_TRUE(wider) << wider.error().to_string();
  EXPECT_EQ(along_yarn(*wider, n + 1).size(), 7u);
  auto narrower = edits::zip_yarn_end(*wider, lib(), n + 1, 1);
  ASSERT_TRUE(narrower) << narrower.error().to_string();
  EXPECT_EQ(canonical(*narrower), canonical(*zip));
  // Back by 3 and out: the mesh it started from (up to face numbering).
  const FaceId tail2 = along_yarn(*zip, n + 1).back();
  auto unzip = edits::zip_yarn_end(*zip, lib(), tail2, -3);
  ASSERT_TRUE(unzip) << unzip.error().to_string();
  EXPECT_EQ(canonical(*unzip), canonical(*ins));
  auto past = edits::zip_yarn_end(*unzip, lib(), along_yarn(*unzip, n + 1).back(), -1);
  ASSERT_FALSE(past);
  EXPECT_NE(past.error().message.find("extract-yarn"), std::string::npos) << past.error().message;
  auto longer = edits::extract_yarn(*zip, lib(), n);
  ASSERT_FALSE(longer);
  EXPECT_NE(longer.error().message.find("has 4 stitches"), std::string::npos) << longer.error().message;
  auto gone = edits::extract_yarn(*unzip, lib(), n);
  ASSERT_TRUE(gone) << gone.error().to_string();
  EXPECT_EQ(canonical(*gone), canonical(m));
  // Refusals: a free loop on top (that is Y2 extend-row / Y4 move-yarn-end's
  // business), not a yarn end, and zipping along the top boundary.
  auto top = edits::insert_yarn(m, lib(), y[y.size() - 2]);
  ASSERT_FALSE(top);
  EXPECT_NE(top.error().message.find("is free"), std::string::npos) << top.error().message;
  EXPECT_FALSE(edits::zip_yarn_end(*ins, lib(), n, 1));
  auto along_top = edits::zip_yarn_end(m, lib(), y.back(), 1);
  ASSERT_FALSE(along_top);
  EXPECT_NE(along_top.error().message.find("no loop in use"), std::string::npos) << along_top.error().message;
  // The zipped fabric compiles (the inserted yarn is knit between the two rows).
  expect_compiles(*zip);
}

TEST(Edit, CutTurnAndJoinItAgain) {
  auto t = trace::trace(test::tube_with_short_row());
  ASSERT_TRUE(t) << t.error().to_string();
  auto made = from_traced(*t, lib());
  ASSERT_TRUE(made);
  const StitchMesh m = *made;
  const auto turns = faces_of_family(m, "turn");
  ASSERT_FALSE(turns.empty());
  const FaceId turn = turns[0];
  const std::uint32_t yarns = static_cast<std::uint32_t>(faces_of_family(m, "yarn-in").size());
  // Y1 Cut: the turn goes, its yarn is now two.
  auto cut = edits::cut_turn(m, lib(), turn);
  ASSERT_TRUE(cut) << cut.error().to_string();
  expect_valid(*cut);
  EXPECT_EQ(faces_of_family(*cut, "turn").size(), turns.size() - 1);
  EXPECT_EQ(faces_of_family(*cut, "yarn-in").size(), yarns + 1);
  EXPECT_EQ(loop_connections(*cut), loop_connections(m) - 1);  // the tuck's loop is gone
  expect_compiles(*cut);
  // Y1 Turn joins the two yarns back through a turn where the tracer put it.
  FaceId end = 0, start = 0;
  for (FaceId f = 0; f < cut->faces.size(); ++f) {
    const auto& fam = lib().find_code(cut->faces[f].code)->family;
    if (fam == "yarn-out" && cut->faces[f].yarn == m.faces[turn].yarn) end = f;
    if (fam == "yarn-in" && cut->faces[f].yarn == m.faces[turn].yarn + 1) start = f;
  }
  auto joined = edits::join_turn(*cut, lib(), end, start);
  ASSERT_TRUE(joined) << joined.error().to_string();
  expect_valid(*joined);
  EXPECT_TRUE(canonical(*joined) == canonical(m));
  expect_compiles(*joined);
  // Not a turn; two yarns running the same way.
  EXPECT_FALSE(edits::cut_turn(m, lib(), faces_of_family(m, "quad")[0]));
  const StitchMesh tube = tube_mesh(8, 4);
  const auto y = along_yarn(tube, 0);
  const std::size_t k = first_knit(tube, y);
  auto two = edits::cut_yarn(tube, lib(), y[k + 11]);
  ASSERT_TRUE(two);
  auto same = edits::join_turn(*two, lib(), y[k + 11], y[k + 12]);
  ASSERT_FALSE(same);
  EXPECT_NE(same.error().message.find("running the other way"), std::string::npos) << same.error().message;
}

TEST(Edit, MoveYarnBreakAlongTheYarn) {
  const StitchMesh m = tube_mesh(8, 4);
  const auto y = along_yarn(m, 0);
  const std::size_t k = first_knit(m, y);
  auto cut = edits::cut_yarn(m, lib(), y[k + 7]);  // yarn 1 ends after y[k+7], yarn 2 starts at y[k+8]
  ASSERT_TRUE(cut);
  auto fwd = edits::move_yarn_break(*cut, lib(), y[k + 7], y[k + 8], 3);
  ASSERT_TRUE(fwd) << fwd.error().to_string();
  expect_valid(*fwd);
  EXPECT_EQ(fwd->faces[y[k + 10]].yarn, 1u);
  EXPECT_EQ(fwd->faces[y[k + 11]].yarn, 2u);
  EXPECT_EQ(fwd->faces.size(), cut->faces.size());
  auto back = edits::move_yarn_break(*cut, lib(), static_cast<FaceId>(m.faces.size()), y[k + 8], -2);  // by the triangle
  ASSERT_TRUE(back) << back.error().to_string();
  EXPECT_EQ(back->faces[y[k + 5]].yarn, 1u);
  EXPECT_EQ(back->faces[y[k + 6]].yarn, 2u);
  EXPECT_FALSE(edits::move_yarn_break(*cut, lib(), y[k + 7], y[k + 8], 0));
  EXPECT_FALSE(edits::move_yarn_break(*cut, lib(), y[k + 7], y[k + 8], 10000));
  EXPECT_FALSE(edits::move_yarn_break(*cut, lib(), y[k + 3], y[k + 8], 1));  // not a yarn end
}

TEST(EditScript, AppliesEditsInOrder) {
  const StitchMesh m = tube_mesh(8, 4);
  const auto y = along_yarn(m, 0);
  const std::size_t k = first_knit(m, y);
  const std::string script = R"({"format":"knitd-edits","version":1,"edits":[
      {"op":"set-type","faces":[)" + std::to_string(y[k]) + "," + std::to_string(y[k + 1]) + R"(],"code":"purl"},
      {"op":"insert-cable","faces":[)" + std::to_string(y[k + 8]) + "," + std::to_string(y[k + 9]) + R"(],"code":"cable1x1-rl"},
      {"op":"cut-yarn","face":)" + std::to_string(y[k + 15]) + R"(, "comment":"course 2 ends here"}]})";
  ScriptLog log;
  auto r = apply_script(m, lib(), script, {}, &log);
  ASSERT_TRUE(r) << r.error().to_string();
  expect_valid(*r);
  EXPECT_EQ(r->faces[y[k]].code, "purl-r");
  EXPECT_EQ(r->faces[y[k + 1]].code, "purl-r");
  EXPECT_EQ(r->faces[m.faces.size()].code, "cable1x1-rl");
  EXPECT_EQ(r->faces.size(), m.faces.size() + 3);
  ASSERT_EQ(log.size(), 3u);
  EXPECT_EQ(log[0].rfind("edit 0 set-type", 0), 0u) << log[0];
}

TEST(EditScript, PentagonEdits) {
  const StitchMesh m = shaped_mesh();
  const FaceId d = faces_of_family(m, "decrease")[0];
  auto r = apply_script(m, lib(), R"({"format":"knitd-edits","version":1,"edits":[
      {"op":"slide-pentagon","face":)" + std::to_string(d) + R"(,"step":1},
      {"op":"slide-pentagon","face":)" + std::to_string(yarn_next(m, d)) + R"(,"step":-1}]})");
  ASSERT_TRUE(r) << r.error().to_string();
  EXPECT_EQ(connection_set(*r), connection_set(m));
  auto bad = apply_script(m, lib(), R"({"format":"knitd-edits","version":1,"edits":[
      {"op":"slide-pentagon","face":)" + std::to_string(d) + R"(,"step":3}]})");
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("\"step\" must be 1 or -1"), std::string::npos) << bad.error().message;
  auto inside = apply_script(m, lib(), R"({"format":"knitd-edits","version":1,"edits":[
      {"op":"eliminate-pentagon","face":)" + std::to_string(d) + R"(}]})");
  ASSERT_FALSE(inside);
  EXPECT_NE(inside.error().message.find("edit 0 (eliminate-pentagon)"), std::string::npos) << inside.error().message;
  EXPECT_FALSE(apply_script(m, lib(), R"({"format":"knitd-edits","version":1,"edits":[
      {"op":"introduce-pentagon","face":)" + std::to_string(d) + R"(,"family":"twist"}]})"));
}

TEST(EditScript, InsertedYarnZippedAndTakenOut) {
  const StitchMesh m = tube_mesh(8, 5);
  const auto y = along_yarn(m, 0);
  const FaceId below = y[first_knit(m, y) + 10];
  const std::string n = std::to_string(m.faces.size());
  const std::string tail = std::to_string(m.faces.size() + 2);
  auto r = apply_script(m, lib(), R"({"format":"knitd-edits","version":1,"edits":[
      {"op":"insert-yarn","face":)" + std::to_string(below) + R"(},
      {"op":"zip-yarn-end","face":)" + tail + R"(,"by":2},
      {"op":"zip-yarn-end","face":)" + tail + R"(,"by":-2},
      {"op":"extract-yarn","face":)" + n + R"(}]})");
  ASSERT_TRUE(r) << r.error().to_string();
  EXPECT_EQ(connection_set(*r), connection_set(m));
  auto bad = apply_script(m, lib(), R"({"format":"knitd-edits","version":1,"edits":[
      {"op":"zip-yarn-end","face":)" + std::to_string(y.back()) + R"(,"by":0}]})");
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("\"by\" must be a non-zero integer"), std::string::npos) << bad.error().message;
}

TEST(EditScript, BadScriptsNameTheEdit) {
  const StitchMesh m = tube_mesh(8, 4);
  const auto y = along_yarn(m, 0);
  const std::string f = std::to_string(y[first_knit(m, y)]);
  auto run = [&](const std::string& edits) {
    return apply_script(m, lib(), R"({"format":"knitd-edits","version":1,"edits":[)" + edits + "]}");
  };
  auto msg = [&](const std::string& edits) {
    auto r = run(edits);
    EXPECT_FALSE(r) << edits;
    return r ? std::string() : r.error().message;
  };
  const std::string ok = R"({"op":"set-type","faces":[)" + f + R"(],"code":"purl-r"},)";
  EXPECT_NE(msg(ok + R"({"op":"twist","faces":[1]})").find("edit 1 (twist): unknown op"), std::string::npos);
  EXPECT_NE(msg(R"({"op":"set-type","code":"purl-r"})").find("edit 0 (set-type): needs \"faces\""), std::string::npos);
  EXPECT_NE(msg(R"({"op":"set-type","faces":[99999],"code":"purl-r"})").find("edit 0 (set-type): face 99999 does not exist"),
            std::string::npos);
  const std::string inc = msg(ok + R"({"op":"set-type","faces":[)" + f + R"(],"code":"cast-on-r"})");
  EXPECT_NE(inc.find("edit 1 (set-type): face " + f), std::string::npos) << inc;
  EXPECT_NE(msg(R"({"op":"reverse-row","face":"x"})").find("edit 0 (reverse-row)"), std::string::npos);
  EXPECT_NE(msg(R"({"op":"set-type","faces":[1],"code":"purl-r","colour":"red"})").find("unknown key \"colour\""),
            std::string::npos);
  EXPECT_NE(msg(R"({"op":"texture","image":"a.png"})").find("edit 0 (texture): no image loader"), std::string::npos);
  EXPECT_NE(msg(R"({"op":"reverse-row","face":)" + f + "}").find("edit 0 (reverse-row): refused: the edit makes a dependency cycle"),
            std::string::npos);
  EXPECT_FALSE(apply_script(m, lib(), R"({"format":"knitd-asm","version":1,"edits":[]})"));
  EXPECT_FALSE(apply_script(m, lib(), "not json"));
}

}  // namespace
}  // namespace knitd::stitchmesh
