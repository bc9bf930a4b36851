#include "preview/canvas.hpp"

#include <cairo-svg.h>
#include <cairo.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <map>

namespace knitd::preview {

Rgb mix(Rgb a, Rgb b, double t) {
  return {a.r + (b.r - a.r) * t, a.g + (b.g - a.g) * t, a.b + (b.b - a.b) * t};
}
Rgb scale(Rgb a, double f) {
  auto c = [](double v) { return std::clamp(v, 0.0, 1.0); };
  return {c(a.r * f), c(a.g * f), c(a.b * f)};
}
Rgb hex_rgb(std::uint32_t v) {
  return {((v >> 16) & 0xff) / 255.0, ((v >> 8) & 0xff) / 255.0, (v & 0xff) / 255.0};
}
namespace {
// viridis sampled at nine evenly spaced points (matplotlib's table); linear in between.
constexpr std::array<std::uint32_t, 9> kViridis = {0x440154, 0x472d7b, 0x3b528b, 0x2c728e, 0x21918c,
                                                   0x28ae80, 0x5ec962, 0xaddc30, 0xfde725};
}  // namespace

Rgb viridis(double t) {
  if (!std::isfinite(t)) t = 0;
  t = std::clamp(t, 0.0, 1.0) * (kViridis.size() - 1);
  std::size_t i = std::min<std::size_t>(static_cast<std::size_t>(t), kViridis.size() - 2);
  return mix(hex_rgb(kViridis[i]), hex_rgb(kViridis[i + 1]), t - static_cast<double>(i));
}

std::string fmt_num(double v, int decimals) {
  if (!std::isfinite(v)) v = 0;
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  std::string s = buf;
  if (s.find('.') != std::string::npos) {
    while (s.back() == '0') s.pop_back();
    if (s.back() == '.') s.pop_back();
  }
  if (s == "-0") s = "0";
  return s;
}

// ------------------------------------------------------------------- Cairo

namespace {

cairo_status_t append_bytes(void* closure, const unsigned char* data, unsigned int length) {
  static_cast<std::string*>(closure)->append(reinterpret_cast<const char*>(data), length);
  return CAIRO_STATUS_SUCCESS;
}

// Cairo names SVG groups and images after process-wide surface counters
// ("surface17"), so the second picture drawn in a process would differ from
// the first. Renumbering them in order of appearance makes the bytes depend
// on the picture alone.
void renumber_surface_ids(std::string& svg) {
  std::string out;
  out.reserve(svg.size());
  std::map<std::string, int> ids;
  std::size_t i = 0;
  while (i < svg.size()) {
    std::size_t plen = 0;
    if (i > 0 && (svg[i - 1] == '"' || svg[i - 1] == '#')) {
      if (svg.compare(i, 7, "surface") == 0) plen = 7;
      else if (svg.compare(i, 5, "image") == 0) plen = 5;
    }
    std::size_t j = i + plen;
    while (plen && j < svg.size() && svg[j] >= '0' && svg[j] <= '9') ++j;
    if (!plen || j == i + plen) {
      out += svg[i++];
      continue;
    }
    const std::string key = svg.substr(i, j - i);
    auto [it, fresh] = ids.try_emplace(key, static_cast<int>(ids.size()) + 1);
    out.append(svg, i, plen);
    out += std::to_string(it->second);
    i = j;
  }
  svg = std::move(out);
}

}  // namespace

struct Canvas::Impl {
  SurfaceKind kind = SurfaceKind::Png;
  cairo_surface_t* surface = nullptr;
  cairo_t* cr = nullptr;
  std::string svg;  // the SVG surface streams here
  ~Impl() {
    if (cr) cairo_destroy(cr);
    if (surface) cairo_surface_destroy(surface);
  }
  void set(Rgb c, double alpha) { cairo_set_source_rgba(cr, c.r, c.g, c.b, alpha); }
  void fill_stroke(const Style& s) {
    if (s.fill) {
      set(*s.fill, s.fill_opacity);
      cairo_fill_preserve(cr);
    }
    if (s.hatch) {
      double x1, y1, x2, y2;
      cairo_save(cr);
      cairo_clip_preserve(cr);
      cairo_path_extents(cr, &x1, &y1, &x2, &y2);
      cairo_new_path(cr);
      // Diagonal lines on a 4 px grid, one path for the whole region.
      double start = std::floor((x1 + y1) / 4) * 4, end = x2 + y2 + 4;
      for (double d = start; d <= end; d += 4) {
        cairo_move_to(cr, d - y1 + 1, y1 - 1);
        cairo_line_to(cr, d - y2 - 1, y2 + 1);
      }
      cairo_set_source_rgba(cr, 0, 0, 0, 0.5);
      cairo_set_line_width(cr, 0.8);
      cairo_stroke(cr);
      cairo_restore(cr);  // the polygon path is back
    }
    if (s.stroke) {
      set(*s.stroke, s.stroke_opacity);
      cairo_set_line_width(cr, s.stroke_width);
      cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
      cairo_stroke_preserve(cr);
    }
    cairo_new_path(cr);
  }
};

Canvas::Canvas(SurfaceKind kind, double w, double h) : impl_(std::make_unique<Impl>()) {
  impl_->kind = kind;
  if (kind == SurfaceKind::Svg) {
    impl_->surface = cairo_svg_surface_create_for_stream(append_bytes, &impl_->svg, w, h);
    // Pixels, not points: the picture is as many CSS pixels wide as it says.
    cairo_svg_surface_set_document_unit(impl_->surface, CAIRO_SVG_UNIT_PX);
  } else {
    impl_->surface = cairo_image_surface_create(CAIRO_FORMAT_RGB24, static_cast<int>(std::ceil(w)),
                                                static_cast<int>(std::ceil(h)));
  }
  impl_->cr = cairo_create(impl_->surface);
  cairo_set_source_rgb(impl_->cr, 1, 1, 1);
  cairo_paint(impl_->cr);
}

Canvas::~Canvas() = default;

void Canvas::polygon(std::span<const Pt> pts, const Style& s) {
  if (pts.empty()) return;
  cairo_t* cr = impl_->cr;
  cairo_move_to(cr, pts[0].x, pts[0].y);
  for (std::size_t i = 1; i < pts.size(); ++i) cairo_line_to(cr, pts[i].x, pts[i].y);
  cairo_close_path(cr);
  impl_->fill_stroke(s);
}

void Canvas::rect(double x, double y, double w, double h, const Style& s) {
  cairo_rectangle(impl_->cr, x, y, w, h);
  impl_->fill_stroke(s);
}

void Canvas::line(Pt a, Pt b, Rgb c, double width, double opacity, double dash) {
  cairo_t* cr = impl_->cr;
  cairo_move_to(cr, a.x, a.y);
  cairo_line_to(cr, b.x, b.y);
  impl_->set(c, opacity);
  cairo_set_line_width(cr, width);
  if (dash > 0) {
    const double d[2] = {dash, dash / 2};
    cairo_set_dash(cr, d, 2, 0);
  }
  cairo_stroke(cr);
  if (dash > 0) cairo_set_dash(cr, nullptr, 0, 0);
}

void Canvas::text(double x, double y, double size, std::string_view s, Rgb c, Anchor a, bool bold) {
  cairo_t* cr = impl_->cr;
  std::string str(s);
  cairo_select_font_face(cr, "DejaVu Sans", CAIRO_FONT_SLANT_NORMAL,
                         bold ? CAIRO_FONT_WEIGHT_BOLD : CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, size);
  double dx = 0;
  if (a != Anchor::Start) {
    cairo_text_extents_t ext;
    cairo_text_extents(cr, str.c_str(), &ext);
    dx = a == Anchor::Middle ? -ext.x_advance / 2 : -ext.x_advance;
  }
  impl_->set(c, 1);
  cairo_move_to(cr, x + dx, y);
  cairo_show_text(cr, str.c_str());
  cairo_new_path(cr);
}

void Canvas::viridis_bar(double x, double y, double w, double h) {
  cairo_t* cr = impl_->cr;
  cairo_pattern_t* g = cairo_pattern_create_linear(x, 0, x + w, 0);
  for (int i = 0; i <= 32; ++i) {
    Rgb c = viridis(i / 32.0);
    cairo_pattern_add_color_stop_rgb(g, i / 32.0, c.r, c.g, c.b);
  }
  cairo_rectangle(cr, x, y, w, h);
  cairo_set_source(cr, g);
  cairo_fill_preserve(cr);
  cairo_pattern_destroy(g);
  cairo_set_source_rgb(cr, 0.27, 0.27, 0.27);
  cairo_set_line_width(cr, 0.5);
  cairo_stroke(cr);
}

void Canvas::mark(std::string kind, std::string title, double x0, double y0, double x1, double y1) {
  if (!marks_) return;
  marks_->push_back({std::move(kind), std::move(title), std::min(x0, x1), std::min(y0, y1), std::max(x0, x1),
                     std::max(y0, y1)});
}

Expected<std::string> Canvas::finish() {
  if (cairo_status_t st = cairo_status(impl_->cr); st != CAIRO_STATUS_SUCCESS)
    return make_error(ErrorCode::Internal, std::string("cairo drawing failed: ") + cairo_status_to_string(st));
  cairo_destroy(impl_->cr);
  impl_->cr = nullptr;
  if (impl_->kind == SurfaceKind::Svg) {
    cairo_surface_finish(impl_->surface);  // writes the document
    if (cairo_status_t st = cairo_surface_status(impl_->surface); st != CAIRO_STATUS_SUCCESS)
      return make_error(ErrorCode::Internal, std::string("cairo SVG output failed: ") + cairo_status_to_string(st));
    std::string svg = std::move(impl_->svg);
    renumber_surface_ids(svg);
    return svg;
  }
  cairo_surface_flush(impl_->surface);
  std::string png;
  cairo_status_t st = cairo_surface_write_to_png_stream(impl_->surface, append_bytes, &png);
  if (st != CAIRO_STATUS_SUCCESS)
    return make_error(ErrorCode::Internal, std::string("cairo PNG encoding failed: ") + cairo_status_to_string(st));
  return png;
}

}  // namespace knitd::preview
