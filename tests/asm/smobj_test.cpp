// The smobj editor's .smobj format: write then read gives the same faces and
// connections; files without knitd's comments; errors name the line. Also
// the JSON round trip of an edited mesh.
#include "core/asm/smobj.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/asm/edit.hpp"
#include "core/trace/trace.hpp"
#include "tests/knitgraph/graphs.hpp"

namespace knitd::stitchmesh {
namespace {

const FaceLibrary& lib() { return builtin_library(); }

StitchMesh tube_mesh(int around, int rows) {
  auto t = trace::trace(test::tube(around, rows));
  EXPECT_TRUE(t) << t.error().to_string();
  auto m = from_traced(*t, lib());
  EXPECT_TRUE(m) << m.error().to_string();
  return *m;
}

void expect_same(const StitchMesh& a, const StitchMesh& b, bool vertices_exact = true) {
  ASSERT_EQ(a.faces.size(), b.faces.size());
  EXPECT_EQ(a.layers, b.layers);
  for (std::size_t f = 0; f < a.faces.size(); ++f) {
    EXPECT_EQ(a.faces[f].code, b.faces[f].code) << f;
    EXPECT_EQ(a.faces[f].geometry, b.faces[f].geometry) << f;
    EXPECT_EQ(a.faces[f].yarn, b.faces[f].yarn) << f;
    EXPECT_EQ(a.faces[f].layer, b.faces[f].layer) << f;
    EXPECT_EQ(a.faces[f].stitches, b.faces[f].stitches) << f;
    ASSERT_EQ(a.faces[f].vertices.size(), b.faces[f].vertices.size()) << f;
    for (std::size_t v = 0; v < a.faces[f].vertices.size(); ++v)
      for (int k = 0; k < 3; ++k) {
        if (vertices_exact) EXPECT_EQ(a.faces[f].vertices[v][k], b.faces[f].vertices[v][k]);
        else EXPECT_NEAR(a.faces[f].vertices[v][k], b.faces[f].vertices[v][k], 1e-6);
      }
  }
  EXPECT_EQ(a.connections, b.connections);
}

// A mesh with several yarns and a cable, to cover more face types.
StitchMesh varied_mesh() {
  StitchMesh m = tube_mesh(8, 4);
  auto c = edits::cut_yarn(m, lib(), 16);
  EXPECT_TRUE(c) << c.error().to_string();
  std::vector<FaceId> two{18, 19};
  auto k = edits::insert_cable(*c, lib(), two, "cable1x1-lr");
  EXPECT_TRUE(k) << k.error().to_string();
  std::vector<FaceId> purls{20, 21, 22};
  auto p = edits::set_type(*k, lib(), purls, "purl-r");
  EXPECT_TRUE(p) << p.error().to_string();
  return *p;
}

TEST(Smobj, RoundTripGivesTheSameMesh) {
  const StitchMesh m = varied_mesh();
  const std::string text = write_smobj(m, lib());
  EXPECT_NE(text.find("L knit+ -lX +yX +lX -yX\n"), std::string::npos) << text.substr(0, 400);
  EXPECT_NE(text.find("L in+ x +yX x\n"), std::string::npos);
  EXPECT_NE(text.find("L cast-on-r x +yX +lX -yX\n"), std::string::npos);
  EXPECT_NE(text.find("L cable1x1-lr -lX -lX x +lX +lX x\n"), std::string::npos);
  auto r = read_smobj(text, lib(), "t.smobj");
  ASSERT_TRUE(r) << r.error().to_string();
  expect_same(m, *r);
  EXPECT_TRUE(check(*r, lib()).empty());
  EXPECT_EQ(write_smobj(*r, lib()), text);  // and byte-identical again
}

// Decreases keep their lean both ways: k2tog is smobj's decrease-right, ssk
// its decrease-left; knitd's unordered decrease is written as decrease-left.
TEST(Smobj, LeaningDecreasesKeepTheirLean) {
  auto t = trace::trace(test::shaped_tube());
  ASSERT_TRUE(t);
  auto m = from_traced(*t, lib());
  ASSERT_TRUE(m);
  std::vector<FaceId> decs;
  for (FaceId f = 0; f < m->faces.size(); ++f)
    if (m->faces[f].code.rfind("decrease-", 0) == 0) decs.push_back(f);
  ASSERT_FALSE(decs.empty());
  for (const char* lean : {"k2tog", "ssk"}) {
    const std::string side = m->faces[decs[0]].code.substr(9);
    auto e = edits::set_type(*m, lib(), decs, std::string(lean) + "-" + side);
    ASSERT_TRUE(e) << e.error().to_string();
    const std::string text = write_smobj(*e, lib());
    const std::string smobj_name = std::string(lean) == "k2tog" ? "decrease-right" : "decrease-left";
    EXPECT_NE(text.find("\nL " + smobj_name + (side == "r" ? "+" : "-") + " "), std::string::npos) << lean;
    auto r = read_smobj(text, lib());
    ASSERT_TRUE(r) << r.error().to_string();
    expect_same(*e, *r);
  }
  // Increases: smobj's make-left/make-right (which loop is new) both ways.
  std::vector<FaceId> incs;
  for (FaceId f = 0; f < m->faces.size(); ++f)
    if (m->faces[f].code.rfind("increase-", 0) == 0) incs.push_back(f);
  ASSERT_FALSE(incs.empty());
  const bool right = m->faces[incs[0]].code == "increase-r";
  auto leaned = edits::set_type(*m, lib(), decs, "k2tog-" + m->faces[decs[0]].code.substr(9));
  ASSERT_TRUE(leaned) << leaned.error().to_string();
  auto other = edits::set_type(*leaned, lib(), incs, right ? "increase-left-r" : "increase-right-l");
  ASSERT_TRUE(other) << other.error().to_string();
  const std::string itext = write_smobj(*other, lib());
  EXPECT_NE(itext.find(right ? "\nL make-left-tuck-twist+ " : "\nL make-right-tuck-twist- "), std::string::npos);
  auto iback = read_smobj(itext, lib());
  ASSERT_TRUE(iback) << iback.error().to_string();
  expect_same(*other, *iback);
  const std::string plain = write_smobj(*m, lib());
  EXPECT_NE(plain.find("\nL decrease-left"), std::string::npos);
  auto back = read_smobj(plain, lib());
  ASSERT_TRUE(back);
  EXPECT_EQ(back->faces[decs[0]].code.substr(0, 4), "ssk-");
}

TEST(Smobj, ReadsFilesWithoutKnitdComments) {
  const StitchMesh m = varied_mesh();
  std::string text = write_smobj(m, lib());
  std::string plain;
  for (std::size_t p = 0; p < text.size();) {
    std::size_t e = text.find('\n', p);
    const std::string line = text.substr(p, e - p);
    if (line.rfind("#knitd", 0) != 0) plain += line + "\n";
    p = e + 1;
  }
  auto r = read_smobj(plain, lib());
  ASSERT_TRUE(r) << r.error().to_string();
  EXPECT_EQ(r->connections, m.connections);
  ASSERT_EQ(r->faces.size(), m.faces.size());
  for (std::size_t f = 0; f < m.faces.size(); ++f) {
    EXPECT_EQ(r->faces[f].code, m.faces[f].code);
    EXPECT_EQ(r->faces[f].yarn == 0, m.faces[f].yarn == 0) << f;  // yarns renumbered along the yarn, cables none
  }
  EXPECT_TRUE(check(*r, lib()).empty());
  EXPECT_TRUE(topological_order(*r));
}

TEST(Smobj, ReadsSmobjNamesAndReversedConnections) {
  // Two knit+ faces side by side between an in+ and out+ triangle, connections
  // written in-edge first as smobj's own tools may.
  const std::string text =
      "L in+ x +yX x\nL knit+ -lX +yX +lX -yX\nL out+ x x -yX\n"
      "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\nv -1 0.5 0\nv 3 0.5 0\n"
      "f 7 1 4\nT 1\nN 0\nf 1 2 3 4\nT 2\nN 0\nf 2 5 6 3\nT 2\nN 0\nf 5 8 6\nT 3\nN 0\n"
      "e 2/-4 1/2\ne 2/2 3/-4\ne 3/2 4/-3\n";
  auto r = read_smobj(text, lib());
  ASSERT_TRUE(r) << r.error().to_string();
  ASSERT_EQ(r->faces.size(), 4u);
  EXPECT_EQ(r->faces[0].code, "yarn-in-r");
  EXPECT_EQ(r->faces[1].code, "knit-r");
  EXPECT_EQ(r->faces[3].code, "yarn-out-r");
  EXPECT_EQ(r->connections[0], (Connection{0, 1, 1, 3}));
  for (const auto& f : r->faces) EXPECT_EQ(f.yarn, 1u);
  EXPECT_TRUE(check(*r, lib()).empty());
}

TEST(Smobj, ErrorsNameTheLine) {
  auto line_of = [&](const std::string& text) {
    auto r = read_smobj(text, lib(), "x.smobj");
    EXPECT_FALSE(r);
    return r ? -1 : r.error().where.line;
  };
  EXPECT_EQ(line_of("L knit+ -lX +yX +lX -yX\nL twisted-thing -lX +lX x\n"), 2);  // unknown face type
  EXPECT_EQ(line_of("L knit+ -lX -yX +lX +yX\n"), 1);                                // labels disagree
  EXPECT_EQ(line_of("v 0 0 0\nv 1 0 zero\n"), 2);
  EXPECT_EQ(line_of("v 0 0 0\nf 1 2 3\n"), 2);
  EXPECT_EQ(line_of("L knit+ -lX +yX +lX -yX\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\nT 1\nf 1 2 3 4\nT 1\ne 1/1 2/-1\n"),
            10);  // two in edges
  EXPECT_EQ(line_of("L knit+ -lX +yX +lX -yX\nv 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\nT 1\n"), 6);  // 3 vertices for 4 edges
  EXPECT_EQ(line_of("bogus 1 2\n"), 1);
}

TEST(Smobj, FaceLibraryForTheExportedFaces) {
  const StitchMesh m = varied_mesh();
  const std::string sf = write_sf_for(m, lib());
  EXPECT_NE(sf.find("face knit+\n\tedge (0,0) -lX\n\tedge (1,0) +yX\n\tedge (1,1) +lX\n\tedge (0,1) -yX\n\tyarn ["), std::string::npos) << sf;
  EXPECT_NE(sf.find("face cable1x1-lr\n"), std::string::npos);
  EXPECT_NE(sf.find("face in+\n"), std::string::npos);
  EXPECT_EQ(sf.find("face knit-\n"), std::string::npos);  // only the faces the mesh uses
  // Every L line of the .smobj has a face of that name in the .sf with the same labels.
  const std::string text = write_smobj(m, lib());
  for (std::size_t p = text.find("\nL "); p != std::string::npos; p = text.find("\nL ", p + 1)) {
    std::istringstream l(text.substr(p + 3, text.find('\n', p + 1) - p - 3));
    std::string name, lab;
    l >> name;
    const auto at = sf.find("face " + name + "\n");
    ASSERT_NE(at, std::string::npos) << name;
    std::size_t q = at + 6 + name.size();
    while (l >> lab) {
      const auto e = sf.find("\tedge (", q);
      const auto eol = sf.find('\n', e);
      ASSERT_NE(e, std::string::npos);
      EXPECT_EQ(sf.substr(sf.rfind(' ', eol) + 1, eol - sf.rfind(' ', eol) - 1), lab) << name;
      q = eol;
    }
  }
  // Yarn ends lie on edges: [e:t,z] with t in [0, 1].
  for (std::size_t p = sf.find("yarn ["); p != std::string::npos; p = sf.find("yarn [", p + 1)) {
    const auto colon = sf.find(':', p), comma = sf.find(',', p);
    const double t = std::stod(sf.substr(colon + 1, comma - colon - 1));
    EXPECT_GE(t, 0);
    EXPECT_LE(t, 1);
  }
}

// Damaged files give errors or meshes check() can judge, never a crash.
TEST(Smobj, DamagedFilesDoNotCrash) {
  const std::string text = write_smobj(tube_mesh(4, 2), lib());
  std::uint64_t seed = 12345;
  auto rnd = [&](std::uint64_t n) {
    seed = seed * 6364136223846793005ull + 1442695040888963407ull;
    return (seed >> 33) % n;
  };
  const std::string junk = "0123456789-/ \n#xLvfTeN+lyX.";
  int read = 0;
  for (int i = 0; i < 400; ++i) {
    std::string t = text;
    for (int k = 0, n = 1 + static_cast<int>(rnd(6)); k < n; ++k) {
      const std::size_t at = rnd(t.size());
      switch (rnd(3)) {
        case 0: t[at] = junk[rnd(junk.size())]; break;
        case 1: t.erase(at, 1 + rnd(8)); break;
        default: t.insert(at, 1, junk[rnd(junk.size())]);
      }
    }
    auto r = read_smobj(t, lib());
    if (r) {
      ++read;
      (void)check(*r, lib());
      (void)topological_order(*r);
    }
  }
  SUCCEED() << read << " of 400 damaged files still read";
}

TEST(Smobj, JsonRoundTripOfAnEditedMesh) {
  const StitchMesh m = varied_mesh();
  auto r = read_json(write_json(m));
  ASSERT_TRUE(r) << r.error().to_string();
  expect_same(m, *r, false);
}

}  // namespace
}  // namespace knitd::stitchmesh
