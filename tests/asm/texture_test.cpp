// Textures (thesis 8.2): the row/column parametrization of a traced tube,
// PGM and PNG decoding, and knit faces under dark pixels turned to purl.
#include "core/asm/texture.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <map>
#include <sstream>

#include "core/asm/png_image.hpp"
#include "core/knitout/machine_profile.hpp"
#include "core/schedule/compile.hpp"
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

Image left_half_black(int w, int h) {
  Image img;
  img.width = w;
  img.height = h;
  img.grey.assign(static_cast<std::size_t>(w) * h, 255);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w / 2; ++x) img.grey[static_cast<std::size_t>(y) * w + x] = 0;
  return img;
}

TEST(Texture, CoursesOfATubeAreItsLaps) {
  const StitchMesh m = tube_mesh(8, 5);
  const Parametrization p = parametrize(m, lib());
  int stitches = 0;
  for (std::size_t f = 0; f < m.faces.size(); ++f) {
    const FaceUV& uv = p.faces[f];
    if (m.faces[f].code.rfind("yarn-", 0) == 0) {
      EXPECT_EQ(uv.course, -1);
      continue;
    }
    ++stitches;
    EXPECT_EQ(uv.length, 8) << "face " << f;
    EXPECT_EQ(uv.level, uv.course);  // one course per level on a plain tube
    EXPECT_GT(uv.u, 0);
    EXPECT_LT(uv.u, 1);
    if (m.faces[f].code == "cast-on-r") {
      EXPECT_EQ(uv.course, 0);
    }
  }
  EXPECT_EQ(p.courses, stitches / 8);
  EXPECT_EQ(p.levels, p.courses);
}

// The left half of the image covers half of every course, and the purled
// faces stand in wales: the face under a purl face is purl too (or a cast-on).
TEST(Texture, LeftHalfBlackPurlsHalfOfEveryCourseInWales) {
  const StitchMesh m = tube_mesh(8, 5);
  const Parametrization p = parametrize(m, lib());
  std::vector<FaceId> changed;
  auto r = apply_texture(m, lib(), left_half_black(16, 10), {}, &changed);
  ASSERT_TRUE(r) << r.error().to_string();
  EXPECT_TRUE(check(*r, lib()).empty());
  EXPECT_TRUE(topological_order(*r));
  std::map<int, int> purls_in_course;
  for (std::size_t f = 0; f < m.faces.size(); ++f) {
    const bool was_knit = m.faces[f].code == "knit-r";
    EXPECT_EQ(r->faces[f].code, was_knit && p.faces[f].u < 0.5 ? "purl-r" : m.faces[f].code) << "face " << f;
    if (r->faces[f].code == "purl-r") ++purls_in_course[p.faces[f].course];
  }
  for (const auto& [course, n] : purls_in_course) EXPECT_EQ(n, 4) << "course " << course;
  EXPECT_EQ(purls_in_course.size(), static_cast<std::size_t>(p.courses - 1));  // all but the cast-on course
  EXPECT_EQ(changed.size(), static_cast<std::size_t>(p.courses - 1) * 4);
  for (const auto& c : r->connections) {
    const CodeFace* from = lib().find_code(r->faces[c.from].code);
    if (from->edges[c.from_edge].type != EdgeType::Loop || r->faces[c.to].code != "purl-r") continue;
    EXPECT_TRUE(r->faces[c.from].code == "purl-r" || r->faces[c.from].code == "cast-on-r")
        << "purl face " << c.to << " sits on " << r->faces[c.from].code << " face " << c.from;
  }
  // Inverted: the other half.
  TextureOptions inv;
  inv.invert = true;
  auto ri = apply_texture(m, lib(), left_half_black(16, 10), inv);
  ASSERT_TRUE(ri);
  for (std::size_t f = 0; f < m.faces.size(); ++f)
    if (m.faces[f].code == "knit-r") {
      EXPECT_EQ(ri->faces[f].code == "purl-r", p.faces[f].u >= 0.5);
    }
}

TEST(Texture, TopHalfBlackPurlsTheUpperCourses) {
  const StitchMesh m = tube_mesh(6, 6);
  const Parametrization p = parametrize(m, lib());
  Image img;
  img.width = 1;
  img.height = 2;
  img.grey = {0, 255};  // top row black
  auto r = apply_texture(m, lib(), img);
  ASSERT_TRUE(r);
  for (std::size_t f = 0; f < m.faces.size(); ++f)
    if (m.faces[f].code == "knit-r") {
      EXPECT_EQ(r->faces[f].code == "purl-r", p.faces[f].v > 0.5) << "face " << f;
    }
}

TEST(Texture, TexturedTubeCompiles) {
  const StitchMesh m = tube_mesh(12, 8);
  auto r = apply_texture(m, lib(), left_half_black(4, 4));
  ASSERT_TRUE(r);
  auto profile = knitout::builtin_profile("swg091n2");
  ASSERT_TRUE(profile);
  auto prog = schedule::compile(*r, lib(), *profile);
  ASSERT_TRUE(prog) << prog.error().to_string();
  EXPECT_NE(prog->text.find("xfer"), std::string::npos);  // purls move their loops to the back bed and back
}

TEST(Texture, DecodesPgm) {
  auto a = decode_pgm("P2\n# a comment\n3 2\n255\n0 128 255\n255 0 10\n");
  ASSERT_TRUE(a) << a.error().to_string();
  EXPECT_EQ(a->width, 3);
  EXPECT_EQ(a->height, 2);
  EXPECT_EQ(a->at(0, 0), 0);
  EXPECT_EQ(a->at(2, 0), 255);
  EXPECT_EQ(a->at(1, 1), 0);
  std::string p5 = "P5 2 2 15\n";
  p5 += std::string("\x00\x0f\x0f\x00", 4);
  auto b = decode_pgm(p5);
  ASSERT_TRUE(b) << b.error().to_string();
  EXPECT_EQ(b->at(0, 0), 0);
  EXPECT_EQ(b->at(1, 0), 255);
  auto img = decode_image(p5);
  ASSERT_TRUE(img);
  EXPECT_FALSE(decode_pgm("P5 2 2 255\n\x01"));  // short data
  EXPECT_FALSE(decode_pgm("P6 1 1 255\n"));
  EXPECT_FALSE(decode_pgm("P2 1 1 255\nx"));
  EXPECT_FALSE(decode_image("GIF89a"));
}

TEST(Texture, DecodesPng) {
  std::ifstream in(std::string(KNITD_TEST_DATA_DIR) + "/textures/left-half.png", std::ios::binary);
  ASSERT_TRUE(in) << "missing tests/data/textures/left-half.png";
  std::stringstream ss;
  ss << in.rdbuf();
  auto img = decode_image(ss.str(), "left-half.png");
  ASSERT_TRUE(img) << img.error().to_string();
  EXPECT_EQ(img->width, 8);
  EXPECT_EQ(img->height, 4);
  EXPECT_EQ(img->at(0, 0), 0);
  EXPECT_EQ(img->at(7, 3), 255);
  EXPECT_FALSE(decode_png(ss.str().substr(0, 20)));
}

}  // namespace
}  // namespace knitd::stitchmesh
