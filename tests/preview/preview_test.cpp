// knitd_preview: pattern views (SVG, PNG), needle-bed timeline (SVG, PNG), yarn glTF.
#include <cairo.h>
#include <gtest/gtest.h>
#include <librsvg/rsvg.h>
#include <libxml/parser.h>
#include <libxml/tree.h>
#include <tiny_gltf.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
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

// The SVG parsed by libxml2: "" when well formed, else its first error; the
// number of elements named `name` (any namespace) in *n.
std::string xml_problem(const std::string& x, const char* name = nullptr, std::size_t* n = nullptr) {
  xmlDocPtr doc = xmlReadMemory(x.data(), static_cast<int>(x.size()), "preview.svg", nullptr,
                                XML_PARSE_NONET | XML_PARSE_NOERROR | XML_PARSE_NOWARNING | XML_PARSE_HUGE);
  if (!doc) {
    const xmlError* e = xmlGetLastError();
    return e && e->message ? std::string(e->message) : std::string("not XML");
  }
  std::string problem;
  xmlNodePtr root = xmlDocGetRootElement(doc);
  if (!root || xmlStrcmp(root->name, BAD_CAST "svg") != 0) problem = "the root element is not <svg>";
  if (n) {
    *n = 0;
    std::vector<xmlNodePtr> todo{root};
    while (!todo.empty()) {
      xmlNodePtr e = todo.back();
      todo.pop_back();
      for (; e; e = e->next) {
        if (e->type != XML_ELEMENT_NODE) continue;
        if (xmlStrcmp(e->name, BAD_CAST name) == 0) ++*n;
        if (e->children) todo.push_back(e->children);
      }
    }
  }
  xmlFreeDoc(doc);
  return problem;
}

// The SVG drawn by librsvg at its own size onto a white RGB image.
Png rasterize_svg(const std::string& svg) {
  Png p;
  GError* err = nullptr;
  RsvgHandle* h = rsvg_handle_new_from_data(reinterpret_cast<const guint8*>(svg.data()), svg.size(), &err);
  if (!h) {
    if (err) g_error_free(err);
    return p;
  }
  gdouble w = 0, hh = 0;
  if (!rsvg_handle_get_intrinsic_size_in_pixels(h, &w, &hh)) {
    g_object_unref(h);
    return p;
  }
  cairo_surface_t* s = cairo_image_surface_create(CAIRO_FORMAT_RGB24, static_cast<int>(std::ceil(w)),
                                                  static_cast<int>(std::ceil(hh)));
  cairo_t* cr = cairo_create(s);
  cairo_set_source_rgb(cr, 1, 1, 1);
  cairo_paint(cr);
  RsvgRectangle vp{0, 0, w, hh};
  if (rsvg_handle_render_document(h, cr, &vp, &err)) {
    cairo_surface_flush(s);
    p.w = cairo_image_surface_get_width(s);
    p.h = cairo_image_surface_get_height(s);
    p.stride = cairo_image_surface_get_stride(s);
    const unsigned char* d = cairo_image_surface_get_data(s);
    p.data.assign(d, d + static_cast<std::size_t>(p.stride) * p.h);
  }
  if (err) g_error_free(err);
  cairo_destroy(cr);
  cairo_surface_destroy(s);
  g_object_unref(h);
  return p;
}

// Colours equal within `tol` per channel (antialiasing, rounding).
bool near_colour(std::uint32_t a, std::uint32_t b, int tol = 3) {
  for (int sh : {0, 8, 16})
    if (std::abs(static_cast<int>((a >> sh) & 0xff) - static_cast<int>((b >> sh) & 0xff)) > tol) return false;
  return true;
}

std::size_t marks_of(const std::vector<DrawnMark>& marks, const std::string& prefix) {
  return static_cast<std::size_t>(std::count_if(marks.begin(), marks.end(), [&](const DrawnMark& m) {
    return m.kind.compare(0, prefix.size(), prefix) == 0;
  }));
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

TEST(PreviewPattern, SvgIsVectorOutputWithOneMarkPerFacePerView) {
  const auto& lib = stitchmesh::builtin_library();
  const auto mesh = small_tube();
  auto r = render_pattern(mesh, lib);
  ASSERT_TRUE(r) << r.error().to_string();
  std::size_t paths = 0;
  EXPECT_EQ(xml_problem(r->svg, "path", &paths), "");
  EXPECT_GE(paths, 3 * mesh.faces.size());  // every face is a vector path, not an embedded image
  EXPECT_EQ(r->svg.find("<image"), std::string::npos);
  EXPECT_EQ(marks_of(r->marks, "face"), 3 * mesh.faces.size());
  // Each face appears once per view.
  EXPECT_EQ(std::count_if(r->marks.begin(), r->marks.end(),
                          [](const DrawnMark& m) { return m.title.rfind("face 17 ", 0) == 0; }),
            3);
  EXPECT_EQ(marks_of(r->marks, "face increase"), 3u);
  EXPECT_EQ(marks_of(r->marks, "face decrease"), 3u);
  EXPECT_EQ(marks_of(r->marks, "face turn"), 3u);
  EXPECT_EQ(marks_of(r->marks, "face purl"), 3u);
  for (const auto& m : r->marks) {
    EXPECT_GE(m.x0, 0);
    EXPECT_LE(m.x1, 1800);
    EXPECT_LT(m.x0, m.x1);
  }
  EXPECT_EQ(attr(r->svg, "width"), "1800px");
  EXPECT_EQ(attr(r->svg, "height"), "696px");
}

TEST(PreviewPattern, SvgDrawnByAnotherRendererLooksLikeThePng) {
  const auto& lib = stitchmesh::builtin_library();
  auto r = render_pattern(small_tube(), lib);
  ASSERT_TRUE(r) << r.error().to_string();
  const Png png = decode_png(r->png);
  const Png svg = rasterize_svg(r->svg);
  ASSERT_EQ(svg.w, png.w);
  ASSERT_EQ(svg.h, png.h);
  // Pixel by pixel, allowing for different antialiasing at edges.
  std::size_t same = 0, inked = 0;
  for (int y = 0; y < png.h; ++y)
    for (int x = 0; x < png.w; ++x) {
      same += near_colour(png.at(x, y), svg.at(x, y), 24);
      inked += png.at(x, y) != 0xffffff;
    }
  EXPECT_GT(inked, 20000u);
  EXPECT_GT(static_cast<double>(same) / (png.w * png.h), 0.97);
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
  auto titled = [&](const std::string& t) {
    return std::count_if(r->marks.begin(), r->marks.end(), [&](const DrawnMark& k) { return k.title == t; });
  };
  EXPECT_EQ(titled("face 2 knit-r, yarn 1, knitting order 1 of 3"), 3);
  EXPECT_EQ(titled("face 0 knit-r, yarn 1, knitting order 2 of 3"), 3);
  EXPECT_EQ(titled("face 1 knit-r, yarn 1, knitting order 3 of 3"), 3);
}

TEST(PreviewPattern, ShortRowsAreMarkedWhereTheYarnRunsAgainstItsCourses) {
  const auto& lib = stitchmesh::builtin_library();
  auto m = small_tube();  // one yarn, every face rightwards
  m.faces[30].code = m.faces[30].geometry = "knit-l";
  m.faces[31].code = m.faces[31].geometry = "knit-l";
  auto r = render_pattern(m, lib);
  ASSERT_TRUE(r) << r.error().to_string();
  std::set<std::string> titled;
  for (const auto& mk : r->marks)
    if (mk.kind.find("short-row") != std::string::npos) titled.insert(mk.title.substr(0, mk.title.find(' ', 5)));
  EXPECT_EQ(titled, (std::set<std::string>{"face 30", "face 31"}));
  // A yarn that goes both ways about equally (a flat sheet) has no short rows.
  for (std::size_t f = 0; f < m.faces.size(); f += 2) m.faces[f].code = m.faces[f].geometry = "knit-l";
  auto sheet = render_pattern(m, lib);
  ASSERT_TRUE(sheet);
  EXPECT_EQ(marks_of(sheet->marks, "face short-row") + marks_of(sheet->marks, "face knit short-row"), 0u);
  for (const auto& mk : sheet->marks) EXPECT_EQ(mk.kind.find("short-row"), std::string::npos) << mk.kind;
}

TEST(PreviewPattern, SameInputSameBytes) {
  const auto& lib = stitchmesh::builtin_library();
  // Another picture in between moves Cairo's process-wide surface counters.
  auto a = render_pattern(small_tube(), lib);
  ASSERT_TRUE(render_pattern(small_tube(8, 3), lib));
  auto b = render_pattern(small_tube(), lib);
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
  auto tl = render_timeline(*parsed, *prof);
  ASSERT_TRUE(tl) << tl.error().to_string();
  std::size_t paths = 0;
  EXPECT_EQ(xml_problem(tl->svg, "path", &paths), "");
  EXPECT_GE(paths, sim.stats.operations);
  EXPECT_EQ(sim.stats.operations, 22u);
  EXPECT_EQ(marks_of(tl->marks, "op "), sim.stats.operations);
  EXPECT_EQ(marks_of(tl->marks, "op op-knit"), 9u);
  EXPECT_EQ(marks_of(tl->marks, "op op-xfer"), 3u);
  EXPECT_EQ(marks_of(tl->marks, "op op-rack"), 2u);
  EXPECT_EQ(marks_of(tl->marks, "op op-drop"), 4u);
  EXPECT_EQ(marks_of(tl->marks, "op op-in"), 1u);
  // The rows follow the simulator's pass model: one row per pass.
  EXPECT_EQ(marks_of(tl->marks, "row ") - marks_of(tl->marks, "row rack"), sim.stats.passes);
  EXPECT_EQ(marks_of(tl->marks, "row rack"), sim.stats.racks);
  EXPECT_EQ(marks_of(tl->marks, "row knit"), sim.stats.knit_passes);
  EXPECT_EQ(marks_of(tl->marks, "row transfer"), sim.stats.transfer_passes);
  // Titles name the instruction and its line.
  EXPECT_TRUE(std::any_of(tl->marks.begin(), tl->marks.end(),
                          [](const DrawnMark& m) { return m.title == "line 15: xfer b2 f3"; }));
  // And the summary strip says it in words.
  const std::string summary = std::to_string(sim.stats.passes) + " passes (" + std::to_string(sim.stats.knit_passes) +
                              " knit, " + std::to_string(sim.stats.transfer_passes) + " transfer, " +
                              std::to_string(sim.stats.drop_passes) + " drop)";
  EXPECT_NE(tl->summary.find(summary), std::string::npos) << tl->summary;
  EXPECT_NE(tl->summary.find(std::to_string(sim.stats.transfers) + " transfers"), std::string::npos);
  EXPECT_NE(tl->summary.find(std::to_string(sim.stats.racks) + " racks"), std::string::npos);
  EXPECT_TRUE(tl->png.empty());  // not asked for
}

TEST(PreviewTimeline, EachOperationIsPaintedInItsColourInTheSvgAndThePng) {
  auto parsed = knitout::parse_program(kProgram, "small.k");
  ASSERT_TRUE(parsed);
  TimelineOptions opt;
  opt.png = true;
  auto tl = render_timeline(*parsed, *knitout::builtin_profile("ideal"), opt);
  ASSERT_TRUE(tl) << tl.error().to_string();
  const Png png = decode_png(tl->png);
  const Png svg = rasterize_svg(tl->svg);
  ASSERT_EQ(png.w, static_cast<int>(std::ceil(tl->width)));
  ASSERT_EQ(svg.w, png.w);
  ASSERT_EQ(svg.h, png.h);
  const std::map<std::string, std::uint32_t> colour = {
      {"op op-knit", 0x2b6cb0}, {"op op-tuck", 0xf08c00}, {"op op-drop", 0xe03131}, {"op op-in", 0x0ca678}};
  std::size_t checked = 0;
  for (const auto& m : tl->marks) {
    auto it = colour.find(m.kind);
    if (it == colour.end()) continue;
    const int x = static_cast<int>((m.x0 + m.x1) / 2), y = static_cast<int>((m.y0 + m.y1) / 2);
    EXPECT_TRUE(near_colour(png.at(x, y), it->second)) << m.title << " png " << std::hex << png.at(x, y);
    EXPECT_TRUE(near_colour(svg.at(x, y), it->second)) << m.title << " svg " << std::hex << svg.at(x, y);
    ++checked;
  }
  EXPECT_EQ(checked, 9u + 1 + 4 + 1);
}

TEST(PreviewTimeline, InterleavedLayoutAlsoDrawsEveryOperation) {
  auto parsed = knitout::parse_program(kProgram, "small.k");
  ASSERT_TRUE(parsed);
  TimelineOptions opt;
  opt.layout = BedLayout::Interleaved;
  auto tl = render_timeline(*parsed, *knitout::builtin_profile("ideal"), opt);
  ASSERT_TRUE(tl) << tl.error().to_string();
  EXPECT_EQ(xml_problem(tl->svg), "");
  EXPECT_EQ(marks_of(tl->marks, "op "), 22u);
}

TEST(PreviewTimeline, ProgramsWithErrorsAreRefusedWithTheLine) {
  auto parsed = knitout::parse_program(";!knitout-2\n;;Carriers: 1 2 3\nknit + f1 3\n", "bad.k");
  ASSERT_TRUE(parsed);
  auto prof = knitout::builtin_profile("ideal");
  auto r = render_timeline(*parsed, *prof);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().where.line, 3);
  EXPECT_NE(r.error().message.find("error"), std::string::npos);
  TimelineOptions opt;
  opt.allow_errors = true;
  auto drawn = render_timeline(*parsed, *prof, opt);
  ASSERT_TRUE(drawn) << drawn.error().to_string();
  EXPECT_NE(drawn->summary.find("ERRORS"), std::string::npos);

  auto empty = knitout::parse_program(";!knitout-2\n;;Carriers: 1 2 3\n; nothing\n", "empty.k");
  ASSERT_TRUE(empty);
  EXPECT_FALSE(render_timeline(*empty, *prof));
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
