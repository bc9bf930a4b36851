#include "core/mesh/mesh.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "core/io/files.hpp"

namespace knitd::mesh {
namespace {

std::span<const std::byte> bytes(const std::string& s) {
  return {reinterpret_cast<const std::byte*>(s.data()), s.size()};
}

Expected<Mesh> load_obj(const std::string& text, MeshOptions opt = {}) {
  return load_mesh(bytes(text), MeshFormat::Obj, opt, "test.obj");
}

// A closed tetrahedron, consistently oriented (outward normals).
const char* kTetra =
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
    "f 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n";

TEST(MeshLoad, LoadsAClosedTetrahedron) {
  auto m = load_obj(kTetra);
  ASSERT_TRUE(m) << m.error().to_string();
  EXPECT_EQ(m->tri.n_vertices(), 4u);
  EXPECT_EQ(m->tri.n_faces(), 4u);
  EXPECT_EQ(m->boundary_loops, 0u);
  EXPECT_TRUE(m->repairs.empty());
}

TEST(MeshLoad, TriangulatesPolygons) {
  auto m = load_obj("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n");
  ASSERT_TRUE(m) << m.error().to_string();
  EXPECT_EQ(m->tri.n_faces(), 2u);
  EXPECT_EQ(m->boundary_loops, 1u);
}

TEST(MeshLoad, EmptyMeshIsAnError) {
  auto m = load_obj("# nothing here\n");
  ASSERT_FALSE(m);
  EXPECT_NE(m.error().message.find("empty mesh"), std::string::npos);
}

TEST(MeshLoad, NanCoordinateNamesTheVertex) {
  auto m = load_obj("v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n");
  ASSERT_FALSE(m);
  EXPECT_EQ(m.error().where.vertex, 2);
  EXPECT_NE(m.error().message.find("NaN"), std::string::npos);
}

TEST(MeshLoad, InfiniteCoordinateNamesTheVertex) {
  auto m = load_obj("v 0 0 0\nv 1 0 inf\nv 0 1 0\nf 1 2 3\n");
  ASSERT_FALSE(m);
  EXPECT_EQ(m.error().where.vertex, 1);
}

TEST(MeshLoad, RepeatedVertexInFaceIsDegenerate) {
  auto m = load_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 2\n");
  // OpenMesh's OBJ reader may drop such a face itself; if it reaches us, we name it.
  if (!m) {
    EXPECT_NE(m.error().message.find("degenerate face"), std::string::npos) << m.error().to_string();
    EXPECT_EQ(m.error().where.face, 1);
  } else {
    EXPECT_EQ(m->tri.n_faces(), 1u);
  }
}

TEST(MeshLoad, TooManyFaces) {
  MeshOptions opt;
  opt.max_faces = 3;
  auto m = load_obj(kTetra, opt);
  ASSERT_FALSE(m);
  EXPECT_NE(m.error().message.find("more than the limit"), std::string::npos);
}

TEST(MeshLoad, NonManifoldEdgeNamesTheFaces) {
  // Three triangles on the edge 1-2.
  auto m = load_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nf 1 2 3\nf 2 1 4\nf 1 2 5\n");
  ASSERT_FALSE(m);
  EXPECT_NE(m.error().message.find("non-manifold edge"), std::string::npos) << m.error().to_string();
  EXPECT_NE(m.error().message.find("shared by 3 faces (0, 1, 2)"), std::string::npos) << m.error().to_string();
  EXPECT_GE(m.error().where.face, 0);
  // A pentagon's two triangles on the edge (its fan's diagonal 1-3) are one
  // face of the file, named once.
  auto q = load_obj(
      "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0.5 1.5 0\nv 0 1 0\nv 0 0 1\nv 1 1 1\nf 1 2 3 4 5\nf 1 3 6\nf 3 1 7\n");
  ASSERT_FALSE(q);
  EXPECT_NE(q.error().message.find("shared by 4 triangles of faces 0, 1, 2"), std::string::npos) << q.error().to_string();
}

TEST(MeshLoad, NonManifoldVertex) {
  // One connected surface whose two fans around vertex 1 meet only there
  // (they are joined elsewhere through vertex 8).
  auto m = load_obj(
      "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv -1 1 0\nv -1 0 0\nv -1 -1 0\nv 0 3 0\n"
      "f 1 2 3\nf 1 3 4\nf 1 5 6\nf 1 6 7\nf 4 3 8\nf 5 4 8\nf 6 5 8\n");
  ASSERT_FALSE(m);
  EXPECT_NE(m.error().message.find("non-manifold vertex"), std::string::npos) << m.error().to_string();
  EXPECT_EQ(m.error().where.vertex, 0);
}

TEST(MeshLoad, InconsistentOrientation) {
  auto m = load_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 3 4\n");
  ASSERT_FALSE(m);
  EXPECT_NE(m.error().message.find("inconsistent orientation"), std::string::npos) << m.error().to_string();
  EXPECT_EQ(m.error().where.face, 1);
}

TEST(MeshLoad, PartsTouchingAtAVertexAreSeveralComponents) {
  // Two triangles touching at vertex 1 only: two parts, reported as such.
  auto m = load_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nv -1 0 0\nv 0 -1 0\nf 1 2 3\nf 1 4 5\n");
  ASSERT_FALSE(m);
  EXPECT_NE(m.error().message.find("2 connected components"), std::string::npos) << m.error().to_string();
}

TEST(MeshLoad, SeveralComponents) {
  auto m = load_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 5 0 0\nv 6 0 0\nv 5 1 0\nf 1 2 3\nf 4 5 6\n");
  ASSERT_FALSE(m);
  EXPECT_NE(m.error().message.find("2 connected components"), std::string::npos) << m.error().to_string();
}

TEST(MeshLoad, FaceIndexOutOfRange) {
  auto m = load_mesh(bytes("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n"), MeshFormat::Off, {}, "t.off");
  ASSERT_FALSE(m);
}

TEST(MeshRepair, WeldsDuplicatesDropsZeroAreaAndUnreferenced) {
  // Two triangles of a square whose shared corner is written twice, a
  // zero-area sliver, and a vertex no face uses.
  auto m = load_obj(
      "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 0 0\nv 0 1 0\nv 9 9 9\nv 0.5 0 0\n"
      "f 1 2 3\nf 4 3 5\nf 1 7 2\n");
  ASSERT_TRUE(m) << m.error().to_string();
  EXPECT_EQ(m->tri.n_faces(), 2u);
  EXPECT_EQ(m->tri.n_vertices(), 4u);
  std::map<std::string, std::size_t> r;
  for (const auto& x : m->repairs) r[x.what] = x.count;
  EXPECT_EQ(r["welded duplicate vertices"], 1u);
  EXPECT_EQ(r["dropped zero-area faces"], 1u);
  EXPECT_EQ(r["dropped unreferenced vertices"], 2u);  // 9,9,9 and the sliver's 0.5,0,0
}

TEST(MeshUnits, ScaleAndSize) {
  MeshOptions s;
  s.scale_mm_per_unit = 10;
  auto a = load_obj(kTetra, s);
  ASSERT_TRUE(a);
  EXPECT_NEAR(bounding_box_size(a->tri)[0], 10.0, 1e-12);
  MeshOptions z;
  z.size_mm = 150;
  auto b = load_obj(kTetra, z);
  ASSERT_TRUE(b);
  auto ext = bounding_box_size(b->tri);
  EXPECT_NEAR(std::max({ext[0], ext[1], ext[2]}), 150.0, 1e-9);
  MeshOptions both = s;
  both.size_mm = 150;
  EXPECT_FALSE(load_obj(kTetra, both));
  MeshOptions neg;
  neg.scale_mm_per_unit = -1;
  EXPECT_FALSE(load_obj(kTetra, neg));
}

TEST(MeshFormats, OffPlyStlAsciiAndBinary) {
  auto off = load_mesh(bytes("OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 1 2 3\n3 2 0 3\n"),
                       MeshFormat::Off, {}, "t.off");
  ASSERT_TRUE(off) << off.error().to_string();
  EXPECT_EQ(off->tri.n_faces(), 4u);

  auto ply = load_mesh(bytes("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
                             "property float z\nelement face 4\nproperty list uchar int vertex_indices\nend_header\n"
                             "0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 1 2 3\n3 2 0 3\n"),
                       MeshFormat::Ply, {}, "t.ply");
  ASSERT_TRUE(ply) << ply.error().to_string();
  EXPECT_EQ(ply->tri.n_faces(), 4u);

  const float P[4][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  const int F[4][3] = {{0, 2, 1}, {0, 1, 3}, {1, 2, 3}, {2, 0, 3}};
  std::ostringstream ascii;
  ascii << "solid t\n";
  for (auto& f : F) {
    ascii << "facet normal 0 0 0\nouter loop\n";
    for (int k : f) ascii << "vertex " << P[k][0] << " " << P[k][1] << " " << P[k][2] << "\n";
    ascii << "endloop\nendfacet\n";
  }
  ascii << "endsolid t\n";
  auto stl = load_mesh(bytes(ascii.str()), MeshFormat::Stl, {}, "t.stl");
  ASSERT_TRUE(stl) << stl.error().to_string();
  EXPECT_EQ(stl->tri.n_faces(), 4u);
  EXPECT_EQ(stl->tri.n_vertices(), 4u);

  std::string bin(80, '\0');
  std::uint32_t n = 4;
  bin.append(reinterpret_cast<const char*>(&n), 4);
  for (auto& f : F) {
    float rec[12] = {0};
    for (int k = 0; k < 3; ++k)
      for (int c = 0; c < 3; ++c) rec[3 + 3 * k + c] = P[f[k]][c];
    bin.append(reinterpret_cast<const char*>(rec), sizeof rec);
    bin.append(2, '\0');
  }
  auto stlb = load_mesh(bytes(bin), MeshFormat::Stl, {}, "t.stl");
  ASSERT_TRUE(stlb) << stlb.error().to_string();
  EXPECT_EQ(stlb->tri.n_faces(), 4u);
}

TEST(MeshFormats, FromName) {
  EXPECT_EQ(format_from_name("a/b/Bunny.OFF"), MeshFormat::Off);
  EXPECT_EQ(format_from_name("x.stl"), MeshFormat::Stl);
  EXPECT_FALSE(format_from_name("x.fbx"));
  EXPECT_FALSE(format_from_name("noext"));
}

// A cube whose top is two quads round a vertex of valence two (8, which
// touches only 5 and 7): cut along the fan's diagonal both would share 5-7,
// an edge of four triangles. The second takes its other diagonal: a closed
// manifold, each quad two triangles.
TEST(MeshLoad, QuadsRoundAValenceTwoVertexTakeTheOtherDiagonal) {
  const char* obj =
      "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\nv 0.4 0.6 1\n"
      "f 1 4 3 2\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n"
      "f 5 6 7 9\nf 5 9 7 8\n";
  auto m = load_obj(obj);
  ASSERT_TRUE(m) << m.error().to_string();
  EXPECT_EQ(m->tri.n_faces(), 14u);
  EXPECT_EQ(m->boundary_loops, 0u);
  for (auto h : m->tri.halfedges()) EXPECT_FALSE(m->tri.is_boundary(h));
}

TEST(MeshRefine, NoEdgeLongerThanTheLimit) {
  MeshOptions opt;
  opt.scale_mm_per_unit = 20;
  auto m = load_obj(kTetra, opt);
  ASSERT_TRUE(m);
  const double limit = max_edge_length(3.66, 1.73);
  EXPECT_NEAR(limit, 1.73, 1e-12);
  auto splits = refine(*m, limit);
  ASSERT_TRUE(splits);
  EXPECT_GT(*splits, 0u);
  for (auto e : m->tri.edges()) EXPECT_LE(std::sqrt(m->tri.calc_edge_sqr_length(e)), limit + 1e-9);
  // Still a closed manifold.
  for (auto h : m->tri.halfedges()) EXPECT_FALSE(m->tri.is_boundary(h));
  // A limit that would need too many faces is refused up front.
  auto huge = refine(*m, 1e-4, 100000);
  ASSERT_FALSE(huge);
  EXPECT_NE(huge.error().message.find("scaled"), std::string::npos);
  EXPECT_FALSE(refine(*m, 0.0));
}

// Each refined face knows the file's face it lies in: a quad (faces 0-1 of
// the file, the second triangulated into two) and a triangle, refined, give
// faces whose corners all lie on their source face.
TEST(MeshRefine, FacesKeepTheFileFaceTheyLieIn) {
  const char* obj =
      "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\n"
      "f 1 4 3 2\nf 1 2 5\nf 2 3 5\nf 3 4 5\nf 4 1 5\n";
  MeshOptions opt;
  opt.scale_mm_per_unit = 20;
  auto m = load_obj(obj, opt);
  ASSERT_TRUE(m) << m.error().to_string();
  ASSERT_EQ(m->source_face.size(), m->tri.n_faces());
  EXPECT_EQ(m->source_face[0], 0);
  EXPECT_EQ(m->source_face[1], 0);  // the quad's second triangle
  EXPECT_EQ(m->source_face[2], 1);
  // The file's faces, in millimetres.
  const std::vector<std::vector<OpenMesh::Vec3d>> file = {
      {{0, 0, 0}, {0, 20, 0}, {20, 20, 0}, {20, 0, 0}}, {{0, 0, 0}, {20, 0, 0}, {0, 0, 20}},
      {{20, 0, 0}, {20, 20, 0}, {0, 0, 20}},            {{20, 20, 0}, {0, 20, 0}, {0, 0, 20}},
      {{0, 20, 0}, {0, 0, 0}, {0, 0, 20}}};
  ASSERT_TRUE(refine(*m, 4.0));
  ASSERT_EQ(m->source_face.size(), m->tri.n_faces());
  std::set<std::int64_t> seen;
  for (auto f : m->tri.faces()) {
    const auto src = m->source_face[f.idx()];
    ASSERT_GE(src, 0);
    ASSERT_LT(src, 5);
    seen.insert(src);
    const auto& poly = file[src];
    const auto n = ((poly[1] - poly[0]) % (poly[2] - poly[0])).normalized();
    for (auto v : m->tri.fv_range(f)) {
      const auto p = m->tri.point(v);
      EXPECT_NEAR((p - poly[0]) | n, 0.0, 1e-9) << "face " << f.idx() << " off the plane of file face " << src;
      // Inside the (convex) polygon: on the inner side of each of its edges.
      for (std::size_t i = 0; i < poly.size(); ++i) {
        const auto& a = poly[i];
        const auto& b = poly[(i + 1) % poly.size()];
        EXPECT_GE((((b - a) % (p - a)) | n), -1e-9) << "face " << f.idx() << " outside file face " << src;
      }
    }
  }
  EXPECT_EQ(seen.size(), 5u);
  // A later stage's error naming a refined face names the file's face.
  const std::int64_t last = static_cast<std::int64_t>(m->tri.n_faces()) - 1;
  ASSERT_GE(last, 5);
  const Error e = in_input_faces(*m, make_error(ErrorCode::Unsupported, "x", Where{"", 0, 0, last, -1}), "pyramid.obj");
  EXPECT_EQ(e.where.face, m->source_face[last]);
  EXPECT_EQ(e.where.file, "pyramid.obj");
  EXPECT_EQ(e.to_string(), "pyramid.obj: face " + std::to_string(m->source_face[last]) + ": x");
}

// Every shared mesh loads except teapot.obj, which gets a clear error.
TEST(SharedMeshes, LoadOrFailClearly) {
  const std::filesystem::path dir = KNITD_MESHES_DIR;
  ASSERT_TRUE(std::filesystem::exists(dir)) << dir;
  int loaded = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    auto fmt = format_from_name(e.path().string());
    if (!fmt) continue;
    auto text = io::read_file(e.path().string());
    ASSERT_TRUE(text);
    MeshOptions opt;
    opt.size_mm = 150;
    auto m = load_mesh(bytes(*text), *fmt, opt, e.path().filename().string());
    if (e.path().filename() == "teapot.obj") {
      ASSERT_FALSE(m);
      EXPECT_FALSE(m.error().message.empty());
      continue;
    }
    ASSERT_TRUE(m) << m.error().to_string();
    ++loaded;
  }
  EXPECT_EQ(loaded, 13);
}

}  // namespace
}  // namespace knitd::mesh
