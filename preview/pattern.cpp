// The stitch pattern on the mesh: three orthographic views, faces coloured by
// knitting time (see preview.hpp).
#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <numeric>
#include <string>
#include <vector>

#include "preview/canvas.hpp"
#include "preview/preview.hpp"

namespace knitd::preview {

namespace {

using stitchmesh::FaceId;
using V3 = std::array<double, 3>;

const Rgb kBackground{1, 1, 1};
const Rgb kInk = hex_rgb(0x222222);
const Rgb kIncrease = hex_rgb(0xe41a1c);
const Rgb kDecrease = hex_rgb(0xff00cc);
const Rgb kTurn = hex_rgb(0x00d5ff);
const Rgb kShortRow = hex_rgb(0xff8c00);

struct FaceInfo {
  double time = 0;  // 0 first .. 1 last
  std::size_t rank = 0;
  bool purl = false, increase = false, decrease = false, turn = false;
  bool short_row = false;  // knit against its yarn's course direction: a short row's way back
};

// Knitting order: each yarn (by id) walked along its yarn connections from the
// face that has no yarn predecessor; faces never reached follow in mesh order.
std::vector<std::size_t> knitting_rank(const stitchmesh::StitchMesh& mesh, const stitchmesh::FaceLibrary& lib) {
  const std::size_t n = mesh.faces.size();
  std::vector<std::int64_t> next(n, -1);
  std::vector<bool> has_prev(n, false);
  for (const auto& c : mesh.connections) {
    if (c.from >= n || c.to >= n) continue;
    const auto* code = lib.find_code(mesh.faces[c.from].code);
    if (!code || c.from_edge >= code->edges.size()) continue;
    if (code->edges[c.from_edge].type != stitchmesh::EdgeType::Yarn) continue;
    if (next[c.from] < 0) next[c.from] = c.to;
    has_prev[c.to] = true;
  }
  std::vector<FaceId> heads;
  for (FaceId f = 0; f < n; ++f)
    if (mesh.faces[f].yarn != 0 && !has_prev[f]) heads.push_back(f);
  std::stable_sort(heads.begin(), heads.end(),
                   [&](FaceId a, FaceId b) { return mesh.faces[a].yarn < mesh.faces[b].yarn; });
  std::vector<std::size_t> rank(n, SIZE_MAX);
  std::size_t r = 0;
  for (FaceId h : heads) {
    for (std::int64_t f = h; f >= 0 && rank[f] == SIZE_MAX; f = next[f]) rank[f] = r++;
  }
  for (std::size_t f = 0; f < n; ++f)
    if (rank[f] == SIZE_MAX) rank[f] = r++;
  return rank;
}

struct View {
  const char* name;
  const char* axes;
  // screen x, screen y (up), depth (toward the viewer) of a point
  V3 (*project)(const V3&);
};

const std::array<View, 3> kViews = {{
    {"front", "looking down -z", [](const V3& p) { return V3{p[0], p[1], p[2]}; }},
    {"side", "looking down -x", [](const V3& p) { return V3{-p[2], p[1], p[0]}; }},
    {"top", "looking down -y", [](const V3& p) { return V3{p[0], -p[2], p[1]}; }},
}};

V3 newell_normal(const std::vector<V3>& v) {
  V3 n{0, 0, 0};
  for (std::size_t i = 0; i < v.size(); ++i) {
    const V3& a = v[i];
    const V3& b = v[(i + 1) % v.size()];
    n[0] += (a[1] - b[1]) * (a[2] + b[2]);
    n[1] += (a[2] - b[2]) * (a[0] + b[0]);
    n[2] += (a[0] - b[0]) * (a[1] + b[1]);
  }
  return n;
}

std::string face_kind(const FaceInfo& fi, const std::string& code) {
  std::string k = "face";
  if (fi.purl) k += " purl";
  if (fi.increase) k += " increase";
  if (fi.decrease) k += " decrease";
  if (fi.turn) k += " turn";
  if (fi.short_row) k += " short-row";
  if (!fi.purl && !fi.increase && !fi.decrease && !fi.turn) {
    // the code key without its direction suffix: knit, tuck, miss, cast-on, yarn-in, ...
    auto dash = code.rfind('-');
    std::string base = dash == std::string::npos ? code : code.substr(0, dash);
    std::string clean;
    for (char c : base) clean += (std::isalnum(static_cast<unsigned char>(c)) || c == '-') ? c : '_';
    k += " " + (clean.empty() ? std::string("other") : clean);
  }
  return k;
}

void draw(Canvas& cv, const stitchmesh::StitchMesh& mesh, const std::vector<FaceInfo>& info,
          const stitchmesh::MeshStats& st, const PatternOptions& opt) {
  const double panel = opt.panel_px, margin = opt.margin_px;
  // One scale for all views: the largest extent fits a panel.
  V3 lo{INFINITY, INFINITY, INFINITY}, hi{-INFINITY, -INFINITY, -INFINITY};
  for (const auto& f : mesh.faces)
    for (const auto& v : f.vertices)
      for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], v[k]), hi[k] = std::max(hi[k], v[k]);
  const double extent = std::max({hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], 1e-9});
  const double s = (panel - 2 * margin) / extent;
  const V3 mid{(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2};

  std::vector<std::vector<V3>> verts(mesh.faces.size());
  std::vector<V3> normals(mesh.faces.size());
  for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
    verts[f].assign(mesh.faces[f].vertices.begin(), mesh.faces[f].vertices.end());
    normals[f] = newell_normal(verts[f]);
  }

  for (std::size_t vi = 0; vi < kViews.size(); ++vi) {
    const View& view = kViews[vi];
    const double ox = vi * panel;
    const V3 c = view.project(mid);
    cv.rect(ox + 0.5, 0.5, panel - 1, panel - 1, Style{std::nullopt, 1, hex_rgb(0xcccccc), 1});
    cv.text(ox + 10, 18, 14, view.name, kInk, Anchor::Start, true);
    cv.text(ox + 16 + 9.5 * std::string(view.name).size(), 18, 11, std::string("(") + view.axes + ")",
            hex_rgb(0x666666));

    // Painter's algorithm: far faces first (smaller depth), ties by face index.
    std::vector<double> depth(mesh.faces.size(), 0);
    for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
      double d = 0;
      for (const auto& v : verts[f]) d += view.project(v)[2];
      depth[f] = d / static_cast<double>(verts[f].size());
    }
    std::vector<FaceId> order(mesh.faces.size());
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](FaceId a, FaceId b) { return depth[a] < depth[b]; });

    // The direction toward the viewer, in model coordinates.
    V3 toward{0, 0, 0};
    toward[vi == 0 ? 2 : vi == 1 ? 0 : 1] = 1;

    std::vector<Pt> pts;
    for (FaceId f : order) {
      const auto& fi = info[f];
      pts.clear();
      for (const auto& v : verts[f]) {
        V3 p = view.project(v);
        pts.push_back({ox + panel / 2 + (p[0] - c[0]) * s, panel / 2 - (p[1] - c[1]) * s});
      }
      const V3& nrm = normals[f];
      const bool back = nrm[0] * toward[0] + nrm[1] * toward[1] + nrm[2] * toward[2] < 0;
      Rgb fill = viridis(fi.time);
      if (fi.purl) fill = scale(fill, 0.6);
      Rgb stroke = scale(fill, 0.65);
      double width = 0.4;
      if (fi.increase) stroke = kIncrease, width = 1.6;
      if (fi.decrease) stroke = kDecrease, width = 1.6;
      if (fi.turn) stroke = kTurn, width = 1.6;
      else if (fi.short_row && !fi.increase && !fi.decrease) stroke = kShortRow, width = 1.0;
      if (back) {
        fill = mix(fill, kBackground, opt.back_fade);
        stroke = mix(stroke, kBackground, opt.back_fade);
      }
      Style style{fill, 1, stroke, width};
      style.hatch = fi.purl && !back;
      cv.polygon(pts, style);
      if (cv.collecting()) {
        double x0 = INFINITY, y0 = INFINITY, x1 = -INFINITY, y1 = -INFINITY;
        for (const Pt& p : pts) x0 = std::min(x0, p.x), y0 = std::min(y0, p.y), x1 = std::max(x1, p.x), y1 = std::max(y1, p.y);
        std::string kind = face_kind(fi, mesh.faces[f].code);
        if (back) kind += " back";
        cv.mark(std::move(kind),
                "face " + std::to_string(f) + " " + mesh.faces[f].code + ", yarn " +
                    std::to_string(mesh.faces[f].yarn) + ", knitting order " + std::to_string(fi.rank + 1) + " of " +
                    std::to_string(mesh.faces.size()),
                x0, y0, x1, y1);
      }
      if (fi.increase || fi.decrease || fi.turn) {
        // The marker again, inset toward the centroid, so the neighbours
        // painted after this face cannot cover it.
        Pt cen{0, 0};
        for (const Pt& p : pts) cen.x += p.x / pts.size(), cen.y += p.y / pts.size();
        for (Pt& p : pts) p = {cen.x + (p.x - cen.x) * 0.7, cen.y + (p.y - cen.y) * 0.7};
        cv.polygon(pts, Style{std::nullopt, 1, stroke, 1.2});
      }
    }
  }

  // Legend strip.
  const double y0 = panel + 10;
  cv.text(12, y0 + 12, 12, "knitting time (order along the yarn)", kInk, Anchor::Start, true);
  cv.viridis_bar(12, y0 + 20, 260, 16);
  cv.text(12, y0 + 50, 11, "first", kInk);
  cv.text(272, y0 + 50, 11, "last", kInk, Anchor::End);

  double x = 310;
  auto swatch = [&](const Style& sw, const std::string& label) {
    cv.rect(x, y0 + 20, 22, 16, sw);
    cv.text(x + 28, y0 + 32, 11, label, kInk);
    x += 34 + 7.0 * static_cast<double>(label.size());
  };
  const Rgb mid_c = viridis(0.5);
  swatch(Style{mid_c, 1, kIncrease, 1.6}, "increase (" + std::to_string(st.increases) + ")");
  swatch(Style{mid_c, 1, kDecrease, 1.6}, "decrease (" + std::to_string(st.decreases) + ")");
  swatch(Style{mid_c, 1, kTurn, 1.6}, "short-row turn (" + std::to_string(st.turns) + ")");
  swatch(Style{mid_c, 1, kShortRow, 1.0},
         "short row (" + std::to_string(std::count_if(info.begin(), info.end(), [](const FaceInfo& i) { return i.short_row; })) +
             ")");
  Style purl{scale(mid_c, 0.6), 1, scale(mid_c, 0.4), 0.4};
  purl.hatch = true;
  swatch(purl, "purl (" + std::to_string(st.purl) + ")");
  swatch(Style{mix(mid_c, kBackground, opt.back_fade), 1, std::nullopt, 1}, "seen from behind");
  cv.text(310, y0 + 62, 11,
          std::to_string(st.faces) + " faces, " + std::to_string(st.knit) + " knit, " + std::to_string(st.yarns) +
              (st.yarns == 1 ? " yarn" : " yarns") + ", " + std::to_string(st.tucks) + " tuck, " +
              std::to_string(st.misses) + " miss, " + std::to_string(st.cables) + " cable; extent " +
              fmt_num(hi[0] - lo[0], 1) + " x " + fmt_num(hi[1] - lo[1], 1) + " x " + fmt_num(hi[2] - lo[2], 1) +
              " mm",
          hex_rgb(0x444444));
}

}  // namespace

Expected<PatternViews> render_pattern(const stitchmesh::StitchMesh& mesh, const stitchmesh::FaceLibrary& lib,
                                      const PatternOptions& opt) {
  if (mesh.faces.empty()) return make_error(ErrorCode::InvalidArgument, "the stitch mesh has no faces");
  if (opt.panel_px < 64 || opt.panel_px > 8192 || opt.legend_px < 0 || opt.legend_px > 4096 || opt.margin_px < 0 ||
      2 * opt.margin_px >= opt.panel_px)
    return make_error(ErrorCode::InvalidArgument, "pattern preview: panel_px must be 64..8192, legend_px 0..4096, "
                                                  "margin_px under half the panel");
  for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
    const auto& face = mesh.faces[f];
    Where w;
    w.face = static_cast<std::int64_t>(f);
    if (face.vertices.size() < 3)
      return make_error(ErrorCode::InvalidArgument,
                        "face " + std::to_string(f) + " has " + std::to_string(face.vertices.size()) +
                            " vertices; a face to draw needs at least three",
                        w);
    for (std::size_t v = 0; v < face.vertices.size(); ++v)
      for (double c : face.vertices[v])
        if (!std::isfinite(c)) {
          w.vertex = static_cast<std::int64_t>(v);
          return make_error(ErrorCode::InvalidArgument,
                            "face " + std::to_string(f) + " vertex " + std::to_string(v) +
                                " has a non-finite coordinate (no position to draw)",
                            w);
        }
  }

  const auto rank = knitting_rank(mesh, lib);
  std::vector<FaceInfo> info(mesh.faces.size());
  const double denom = mesh.faces.size() > 1 ? static_cast<double>(mesh.faces.size() - 1) : 1.0;
  for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
    auto& fi = info[f];
    fi.rank = rank[f];
    fi.time = static_cast<double>(rank[f]) / denom;
    const auto& code = mesh.faces[f].code;
    const auto* c = lib.find_code(code);
    const std::string fam = c ? c->family : "";
    fi.purl = code.rfind("purl", 0) == 0;
    fi.increase = fam == "increase";
    fi.decrease = fam == "decrease";
    fi.turn = fam == "turn";
  }
  // Short rows: on a yarn that mostly runs one way round (a tube's
  // courses), the faces knit the other way are the short rows' way back.
  // A yarn that runs both ways about equally (a flat sheet) has none.
  std::map<std::uint32_t, std::array<std::size_t, 2>> ways;  // yarn -> (right, left) stitch faces
  for (const auto& face : mesh.faces)
    if (const auto* c = lib.find_code(face.code); c && face.yarn != 0 && c->yarn != stitchmesh::YarnDir::None)
      ++ways[face.yarn][c->yarn == stitchmesh::YarnDir::Left ? 1 : 0];
  for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
    const auto* c = lib.find_code(mesh.faces[f].code);
    auto it = ways.find(mesh.faces[f].yarn);
    if (!c || it == ways.end() || c->yarn == stitchmesh::YarnDir::None || info[f].turn || c->family == "yarn-in" ||
        c->family == "yarn-out")
      continue;
    const auto [right, left] = it->second;
    const std::size_t minority = std::min(right, left), total = right + left;
    const bool against = (c->yarn == stitchmesh::YarnDir::Left) == (left < right);
    info[f].short_row = against && minority * 10 < total * 3;
  }
  const auto st = stitchmesh::stats(mesh, lib);

  const int w = 3 * opt.panel_px, h = opt.panel_px + opt.legend_px;
  PatternViews out;
  for (SurfaceKind kind : {SurfaceKind::Svg, SurfaceKind::Png}) {
    Canvas cv(kind, w, h);
    if (kind == SurfaceKind::Svg) cv.collect_marks(&out.marks);
    draw(cv, mesh, info, st, opt);
    auto bytes = cv.finish();
    if (!bytes) return bytes.error();
    (kind == SurfaceKind::Svg ? out.svg : out.png) = std::move(*bytes);
  }
  return out;
}

}  // namespace knitd::preview
