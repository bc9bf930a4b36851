// knitd_preview: pattern views (SVG, PNG), needle-bed timeline (SVG), yarn glTF.
#include <cairo.h>
#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <regex>
#include <set>
#include <string>
#include <vector>

#include "core/asm/face_library.hpp"
#include "core/asm/stitch_mesh.hpp"
#include "core/asm/yarn_geometry.hpp"
#include "core/knitout/machine_profile.hpp"
#include "core/knitout/parser.hpp"
#include "core/knitout/simulator.hpp"
#include "preview/preview.hpp"

namespace knitd::preview {
namespace {

using stitchmesh::Face;
using stitchmesh::StitchMesh;

// A tube of `cols` x `rows` quads round the y axis (radius 20 mm), outward
// counter-clockwise, with a few special faces, chained along one yarn.
StitchMesh small_tube(int cols = 12, int rows = 4) {
  StitchMesh m;
  const double r = 20, h = 4;
  auto at = [&](int c, int row) {
    const double a = 2 * M_PI * c / cols;
    return std::array<double, 3>{r * std::cos(a), row * h, -r * std::sin(a)};
  };
  for (int row = 0; row < rows; ++row)
    for (int c = 0; c < cols; ++c) {
      Face f;
      f.yarn = 1;
      f.code = "knit-r";
      const int k = row * cols + c;
      if (k == 5) f.code = "purl-r";
      if (k == 14) f.code = "increase-r";
      if (k == 27) f.code = "decrease-r";
      if (k == 40) f.code = "turn-r";
      f.geometry = f.code;
      f.vertices = {at(c, row), at(c + 1, row), at(c + 1, row + 1), at(c, row + 1)};
      if (f.code == "increase-r" || f.code == "decrease-r" || f.code == "turn-r") {
        auto a = at(c, row + 1), b = at(c + 1, row + 1);
        f.vertices.insert(f.vertices.begin() + 3, {(a[0] + b[0]) / 2, a[1] + 0.5, (a[2] + b[2]) / 2});
      }
      m.faces.push_back(f);
    }
  return m;
}

// Decodes a PNG with Cairo's reader.
struct Png {
  int w = 0, h = 0, stride = 0;
  std::vector<unsigned char> data;
  std::uint32_t at(int x, int y) const {
    std::uint32_t v;
    std::memcpy(&v, data.data() + y * stride + 4 * x, 4);
    return v & 0xffffff;
  }
};
Png decode_png(const std::string& bytes) {
  struct Reader {
    const std::string* s;
    std::size_t pos = 0;
  } rd{&bytes};
  auto read = [](void* closure, unsigned char* out, unsigned int len) -> cairo_status_t {
    auto* r = static_cast<Reader*>(closure);
    if (r->pos + len > r->s->size()) return CAIRO_STATUS_READ_ERROR;
    std::memcpy(out, r->s->data() + r->pos, len);
    r->pos += len;
    return CAIRO_STATUS_SUCCESS;
  };
  cairo_surface_t* s = cairo_image_surface_create_from_png_stream(read, &rd);
  Png p;
  if (cairo_surface_status(s) == CAIRO_STATUS_SUCCESS) {
    cairo_surface_flush(s);
    p.w = cairo_image_surface_get_width(s);
    p.h = cairo_image_surface_get_height(s);
    p.stride = cairo_image_surface_get_stride(s);
    const unsigned char* d = cairo_image_surface_get_data(s);
    p.data.assign(d, d + static_cast<std::size_t>(p.stride) * p.h);
  }
  cairo_surface_destroy(s);
  return p;
}

// A small well-formedness check: tags balance, attributes are quoted, text
// has no bare '<' or '&' outside entities. Returns "" or what is wrong.
std::string xml_problem(const std::string& x) {
  std::vector<std::string> stack;
  std::size_t i = 0;
  while (i < x.size()) {
    if (x[i] == '&') {
      auto semi = x.find(';', i);
      if (semi == std::string::npos || semi - i > 8) return "bare & at " + std::to_string(i);
      i = semi + 1;
      continue;
    }
    if (x[i] != '<') {
      ++i;
      continue;
    }
    if (x.compare(i, 2, "<?") == 0) {
      i = x.find("?>", i);
      if (i == std::string::npos) return "unterminated <?";
      i += 2;
      continue;
    }
    if (x.compare(i, 4, "<!--") == 0) {
      i = x.find("-->", i);
      if (i == std::string::npos) return "unterminated comment";
      i += 3;
      continue;
    }
    // Find the tag's end, skipping quoted attribute values.
    std::size_t j = i + 1;
    char quote = 0;
    for (; j < x.size(); ++j) {
      if (quote) {
        if (x[j] == quote) quote = 0;
        else if (x[j] == '<') return "'<' in an attribute at " + std::to_string(j);
      } else if (x[j] == '"' || x[j] == '\'') {
        quote = x[j];
      } else if (x[j] == '>') {
        break;
      } else if (x[j] == '<') {
        return "'<' inside a tag at " + std::to_string(j);
      }
    }
    if (j >= x.size()) return "unterminated tag at " + std::to_string(i);
    std::string tag = x.substr(i + 1, j - i - 1);
    const bool closing = !tag.empty() && tag[0] == '/';
    const bool self = !tag.empty() && tag.back() == '/';
    std::string name = tag.substr(closing ? 1 : 0);
    name = name.substr(0, name.find_first_of(" \t\n/"));
    if (name.empty()) return "empty tag name at " + std::to_string(i);
    if (closing) {
      if (stack.empty() || stack.back() != name)
        return "</" + name + "> does not close <" + (stack.empty() ? "" : stack.back()) + ">";
      stack.pop_back();
    } else if (!self) {
      stack.push_back(name);
    }
    i = j + 1;
  }
  if (!stack.empty()) return "<" + stack.back() + "> never closed";
  return "";
}

std::size_t count(const std::string& hay, const std::string& needle) {
  std::size_t n = 0;
  for (auto p = hay.find(needle); p != std::string::npos; p = hay.find(needle, p + needle.size())) ++n;
  return n;
}

std::string attr(const std::string& svg, const std::string& name) {
  std::smatch m;
  if (std::regex_search(svg, m, std::regex(name + "=\"([^\"]*)\""))) return m[1];
  return "";
}

TEST(PreviewPattern, PngHasTheSizeAndEveryPanelIsDrawn) {
  const auto& lib = stitchmesh::builtin_library();
  PatternOptions opt;
  opt.panel_px = 200;
  opt.legend_px = 80;
  auto r = render_pattern(small_tube(), lib, opt);
  ASSERT_TRUE(r) << r.error().to_string();
  ASSERT_GT(r->png.size(), 8u);
  EXPECT_EQ(r->png.compare(0, 8, "\x89PNG\r\n\x1a\n"), 0);
  Png p = decode_png(r->png);
  ASSERT_EQ(p.w, 600);
  ASSERT_EQ(p.h, 280);
  for (int panel = 0; panel < 3; ++panel) {
    int drawn = 0;
    for (int y = opt.margin_px; y < opt.panel_px - opt.margin_px; ++y)
      for (int x = panel * 200 + opt.margin_px; x < panel * 200 + 200 - opt.margin_px; ++x)
        drawn += p.at(x, y) != 0xffffff;
    EXPECT_GT(drawn, 200) << "panel " << panel;
  }
}

TEST(PreviewPattern, SvgIsWellFormedWithOnePolygonPerFacePerView) {
  const auto& lib = stitchmesh::builtin_library();
  const auto mesh = small_tube();
  auto r = render_pattern(mesh, lib);
  ASSERT_TRUE(r) << r.error().to_string();
  EXPECT_EQ(xml_problem(r->svg), "");
  EXPECT_EQ(count(r->svg, "<polygon class=\"face"), 3 * mesh.faces.size());
  // Each face index appears once per view.
  EXPECT_EQ(count(r->svg, "data-face=\"17\""), 3u);
  EXPECT_GE(count(r->svg, "class=\"face increase"), 3u);
  EXPECT_GE(count(r->svg, "class=\"face decrease"), 3u);
  EXPECT_GE(count(r->svg, "class=\"face turn"), 3u);
  EXPECT_GE(count(r->svg, "class=\"face purl"), 3u);
  EXPECT_NE(r->svg.find("knitting time"), std::string::npos);  // the legend
  EXPECT_EQ(attr(r->svg, "width"), "1800");
}

TEST(PreviewPattern, KnittingTimeFollowsTheYarnConnections) {
  // Three faces chained 2 -> 0 -> 1 by yarn edges: face 2 is first.
  const auto& lib = stitchmesh::builtin_library();
  StitchMesh m;
  for (int i = 0; i < 3; ++i) {
    Face f;
    f.code = f.geometry = "knit-r";
    f.yarn = 1;
    f.vertices = {{double(i), 0, 0}, {i + 1.0, 0, 0}, {i + 1.0, 1, 0}, {double(i), 1, 0}};
    m.faces.push_back(f);
  }
  const auto* knit = lib.find_code("knit-r");
  std::uint32_t yin = 0, yout = 0;
  for (std::uint32_t e = 0; e < knit->edges.size(); ++e) {
    if (knit->edges[e].type != stitchmesh::EdgeType::Yarn) continue;
    (knit->edges[e].dir == stitchmesh::EdgeDir::In ? yin : yout) = e;
  }
  m.connections = {{2, yout, 0, yin}, {0, yout, 1, yin}};
  auto r = render_pattern(m, lib);
  ASSERT_TRUE(r) << r.error().to_string();
  EXPECT_NE(r->svg.find("face 2 knit-r, yarn 1, knitting order 1 of 3"), std::string::npos);
  EXPECT_NE(r->svg.find("face 0 knit-r, yarn 1, knitting order 2 of 3"), std::string::npos);
  EXPECT_NE(r->svg.find("face 1 knit-r, yarn 1, knitting order 3 of 3"), std::string::npos);
}

TEST(PreviewPattern, SameInputSameBytes) {
  const auto& lib = stitchmesh::builtin_library();
  auto a = render_pattern(small_tube(), lib), b = render_pattern(small_tube(), lib);
  ASSERT_TRUE(a && b);
  EXPECT_EQ(a->svg, b->svg);
  EXPECT_EQ(a->png, b->png);
}

TEST(PreviewPattern, BadMeshesGiveErrors) {
  const auto& lib = stitchmesh::builtin_library();
  auto empty = render_pattern(StitchMesh{}, lib);
  ASSERT_FALSE(empty);
  EXPECT_NE(empty.error().message.find("no faces"), std::string::npos);

  auto nan = small_tube();
  nan.faces[7].vertices[2][1] = std::numeric_limits<double>::quiet_NaN();
  auto r = render_pattern(nan, lib);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().where.face, 7);
  EXPECT_EQ(r.error().where.vertex, 2);
  EXPECT_NE(r.error().message.find("face 7"), std::string::npos);

  auto two = small_tube();
  two.faces[3].vertices.resize(2);
  auto t = render_pattern(two, lib);
  ASSERT_FALSE(t);
  EXPECT_EQ(t.error().where.face, 3);

  PatternOptions bad;
  bad.panel_px = 10;
  EXPECT_FALSE(render_pattern(small_tube(), lib, bad));
}

// A small program: a knit pass each way, transfers at two rackings, drops.
constexpr const char* kProgram = R"(;!knitout-2
;;Carriers: 1 2 3
in 3
knit + f1 3
knit + f2 3
knit + f3 3
knit + f4 3
knit - f4 3
knit - f3 3
knit - f2 3
knit - f1 3
xfer f2 b2
xfer f3 b3
rack 1
xfer b2 f3
rack 0
tuck + f1 3
knit + f3 3
miss + f4 3
out 3
drop f1
drop f3
drop f4
drop b3
)";

TEST(PreviewTimeline, OneMarkPerOperationAndTheSimulatorsNumbers) {
  auto parsed = knitout::parse_program(kProgram, "small.k");
  ASSERT_TRUE(parsed) << parsed.error().to_string();
  auto prof = knitout::builtin_profile("ideal");
  ASSERT_TRUE(prof);
  const auto sim = knitout::simulate(*parsed, *prof);
  ASSERT_TRUE(sim.ok()) << (sim.diagnostics.empty() ? "" : sim.diagnostics[0].message);
  auto svg = render_timeline_svg(*parsed, *prof);
  ASSERT_TRUE(svg) << svg.error().to_string();
  EXPECT_EQ(xml_problem(*svg), "");
  EXPECT_EQ(sim.stats.operations, 22u);
  EXPECT_EQ(count(*svg, "class=\"op "), sim.stats.operations);
  EXPECT_EQ(count(*svg, "class=\"op op-knit\""), 9u);
  EXPECT_EQ(count(*svg, "class=\"op op-xfer\""), 3u);
  EXPECT_EQ(count(*svg, "class=\"op op-rack\""), 2u);
  EXPECT_EQ(count(*svg, "class=\"op op-drop\""), 4u);
  EXPECT_EQ(count(*svg, "class=\"op op-in\""), 1u);
  EXPECT_EQ(attr(*svg, "data-passes"), std::to_string(sim.stats.passes));
  EXPECT_EQ(attr(*svg, "data-transfers"), std::to_string(sim.stats.transfers));
  EXPECT_EQ(attr(*svg, "data-racks"), std::to_string(sim.stats.racks));
  EXPECT_EQ(attr(*svg, "data-operations"), std::to_string(sim.stats.operations));
  // The rows follow the simulator's pass model: one row per pass.
  EXPECT_EQ(attr(*svg, "data-pass-rows"), std::to_string(sim.stats.passes));
  // And the summary strip says so in words.
  const std::string summary = std::to_string(sim.stats.passes) + " passes (" + std::to_string(sim.stats.knit_passes) +
                              " knit, " + std::to_string(sim.stats.transfer_passes) + " transfer, " +
                              std::to_string(sim.stats.drop_passes) + " drop)";
  EXPECT_NE(svg->find(summary), std::string::npos) << summary;
  EXPECT_NE(svg->find(std::to_string(sim.stats.transfers) + " transfers"), std::string::npos);
  EXPECT_NE(svg->find(std::to_string(sim.stats.racks) + " racks"), std::string::npos);
}

TEST(PreviewTimeline, InterleavedLayoutAlsoDrawsEveryOperation) {
  auto parsed = knitout::parse_program(kProgram, "small.k");
  ASSERT_TRUE(parsed);
  TimelineOptions opt;
  opt.layout = BedLayout::Interleaved;
  auto svg = render_timeline_svg(*parsed, *knitout::builtin_profile("ideal"), opt);
  ASSERT_TRUE(svg) << svg.error().to_string();
  EXPECT_EQ(xml_problem(*svg), "");
  EXPECT_EQ(count(*svg, "class=\"op "), 22u);
}

TEST(PreviewTimeline, ProgramsWithErrorsAreRefusedWithTheLine) {
  auto parsed = knitout::parse_program(";!knitout-2\n;;Carriers: 1 2 3\nknit + f1 3\n", "bad.k");
  ASSERT_TRUE(parsed);
  auto prof = knitout::builtin_profile("ideal");
  auto r = render_timeline_svg(*parsed, *prof);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().where.line, 3);
  EXPECT_NE(r.error().message.find("error"), std::string::npos);
  TimelineOptions opt;
  opt.allow_errors = true;
  auto drawn = render_timeline_svg(*parsed, *prof, opt);
  ASSERT_TRUE(drawn) << drawn.error().to_string();
  EXPECT_NE(drawn->find("ERRORS"), std::string::npos);

  auto empty = knitout::parse_program(";!knitout-2\n;;Carriers: 1 2 3\n; nothing\n", "empty.k");
  ASSERT_TRUE(empty);
  EXPECT_FALSE(render_timeline_svg(*empty, *prof));
}

std::vector<stitchmesh::YarnPolyline> two_yarns() {
  std::vector<stitchmesh::YarnPolyline> v;
  for (std::uint32_t y : {2u, 1u}) {
    for (int f = 0; f < 3; ++f) {
      stitchmesh::YarnPolyline pl;
      pl.yarn = y;
      pl.face = f;
      for (int i = 0; i < 5; ++i) pl.points.push_back({f * 4.0 + i, y * 3.0 + std::sin(i), 0.2 * i});
      v.push_back(pl);
    }
  }
  return v;
}

void check_glb(const std::string& glb, std::size_t yarns, int mode) {
  ASSERT_GE(glb.size(), 12u);
  EXPECT_EQ(glb.compare(0, 4, "glTF"), 0);
  std::uint32_t version, length;
  std::memcpy(&version, glb.data() + 4, 4);
  std::memcpy(&length, glb.data() + 8, 4);
  EXPECT_EQ(version, 2u);
  EXPECT_EQ(length, glb.size());
  tinygltf::TinyGLTF loader;
  tinygltf::Model model;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadBinaryFromMemory(&model, &err, &warn, reinterpret_cast<const unsigned char*>(glb.data()),
                                          static_cast<unsigned int>(glb.size())))
      << err;
  ASSERT_EQ(model.meshes.size(), yarns);
  ASSERT_EQ(model.materials.size(), yarns);
  std::set<std::vector<double>> colours;
  for (const auto& mesh : model.meshes) {
    ASSERT_EQ(mesh.primitives.size(), 1u);
    EXPECT_EQ(mesh.primitives[0].mode, mode);
    const auto& acc = model.accessors[mesh.primitives[0].attributes.at("POSITION")];
    EXPECT_GT(acc.count, 0u);
    colours.insert(model.materials[mesh.primitives[0].material].pbrMetallicRoughness.baseColorFactor);
  }
  EXPECT_EQ(colours.size(), yarns);  // one colour per yarn
  EXPECT_EQ(model.meshes[0].name, "yarn1");
}

TEST(PreviewGlb, LinesHaveTheBinaryHeaderAndOneMeshPerYarn) {
  auto glb = yarn_glb(two_yarns());
  ASSERT_TRUE(glb) << glb.error().to_string();
  check_glb(*glb, 2, TINYGLTF_MODE_LINE);
}

TEST(PreviewGlb, TubesToo) {
  GlbOptions opt;
  opt.style = YarnStyle::Tubes;
  auto glb = yarn_glb(two_yarns(), opt);
  ASSERT_TRUE(glb) << glb.error().to_string();
  check_glb(*glb, 2, TINYGLTF_MODE_TRIANGLES);
}

TEST(PreviewGlb, FromTheStitchMeshGeometry) {
  const auto& lib = stitchmesh::builtin_library();
  auto lines = stitchmesh::yarn_polylines(small_tube(), lib);
  ASSERT_TRUE(lines) << lines.error().to_string();
  auto glb = yarn_glb(*lines);
  ASSERT_TRUE(glb) << glb.error().to_string();
  check_glb(*glb, 1, TINYGLTF_MODE_LINE);
}

TEST(PreviewGlb, BadInputsGiveErrors) {
  EXPECT_FALSE(yarn_glb({}));
  auto v = two_yarns();
  v[4].points[1][0] = std::numeric_limits<double>::infinity();
  auto r = yarn_glb(v);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().where.face, v[4].face);
  GlbOptions opt;
  opt.style = YarnStyle::Tubes;
  opt.tube_radius_mm = -1;
  EXPECT_FALSE(yarn_glb(two_yarns(), opt));
}

}  // namespace
}  // namespace knitd::preview
