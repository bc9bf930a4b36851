#include "preview/canvas.hpp"

#include <cairo.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>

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
std::string to_hex(Rgb c) {
  auto b = [](double v) { return static_cast<int>(std::lround(std::clamp(v, 0.0, 1.0) * 255)); };
  char buf[8];
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x", b(c.r), b(c.g), b(c.b));
  return buf;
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

std::string xml_escape(std::string_view s) {
  std::string r;
  r.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '<': r += "&lt;"; break;
      case '>': r += "&gt;"; break;
      case '&': r += "&amp;"; break;
      case '"': r += "&quot;"; break;
      default:
        // Control characters other than tab/newline are not allowed in XML 1.0.
        if (static_cast<unsigned char>(c) < 0x20 && c != '\t' && c != '\n') r += ' ';
        else r += c;
    }
  }
  return r;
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

// ------------------------------------------------------------------------ SVG

SvgCanvas::SvgCanvas(double w, double h, std::string_view root_attrs) {
  out_.reserve(1 << 16);
  out_ += "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
  out_ += "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + fmt_num(w) + "\" height=\"" + fmt_num(h) +
          "\" viewBox=\"0 0 " + fmt_num(w) + " " + fmt_num(h) + "\"";
  if (!root_attrs.empty()) {
    out_ += ' ';
    out_ += root_attrs;
  }
  out_ += ">\n<defs>\n";
  out_ += "<pattern id=\"hatch\" patternUnits=\"userSpaceOnUse\" width=\"4\" height=\"4\">"
          "<path d=\"M-1,1 l2,-2 M0,4 l4,-4 M3,5 l2,-2\" stroke=\"#000000\" stroke-opacity=\"0.5\" "
          "stroke-width=\"0.8\"/></pattern>\n";
  out_ += "<linearGradient id=\"viridis\" x1=\"0\" x2=\"1\" y1=\"0\" y2=\"0\">";
  for (int i = 0; i <= 8; ++i)
    out_ += "<stop offset=\"" + fmt_num(i / 8.0, 3) + "\" stop-color=\"" + to_hex(viridis(i / 8.0)) + "\"/>";
  out_ += "</linearGradient>\n</defs>\n";
  out_ += "<rect x=\"0\" y=\"0\" width=\"" + fmt_num(w) + "\" height=\"" + fmt_num(h) + "\" fill=\"#ffffff\"/>\n";
}

void SvgCanvas::style_attrs(const Style& s) {
  out_ += " fill=\"";
  out_ += s.fill ? to_hex(*s.fill) : "none";
  out_ += '"';
  if (s.fill && s.fill_opacity < 1) out_ += " fill-opacity=\"" + fmt_num(s.fill_opacity, 3) + "\"";
  if (s.stroke) {
    out_ += " stroke=\"" + to_hex(*s.stroke) + "\" stroke-width=\"" + fmt_num(s.stroke_width) + "\"";
    if (s.stroke_opacity < 1) out_ += " stroke-opacity=\"" + fmt_num(s.stroke_opacity, 3) + "\"";
    out_ += " stroke-linejoin=\"round\"";
  }
}

void SvgCanvas::polygon(std::span<const Pt> pts, const Style& s, std::string_view cls, std::string_view title,
                        std::string_view attrs) {
  std::string p;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    if (i) p += ' ';
    p += fmt_num(pts[i].x, 1) + "," + fmt_num(pts[i].y, 1);
  }
  out_ += "<polygon";
  if (!cls.empty()) out_ += " class=\"" + std::string(cls) + "\"";
  if (!attrs.empty()) {
    out_ += ' ';
    out_ += attrs;
  }
  out_ += " points=\"" + p + "\"";
  style_attrs(s);
  if (title.empty()) {
    out_ += "/>\n";
  } else {
    out_ += "><title>" + xml_escape(title) + "</title></polygon>\n";
  }
  if (s.hatch) out_ += "<polygon class=\"hatch\" points=\"" + p + "\" fill=\"url(#hatch)\"/>\n";
}

void SvgCanvas::rect(double x, double y, double w, double h, const Style& s, std::string_view cls,
                     std::string_view title) {
  auto attrs = "x=\"" + fmt_num(x) + "\" y=\"" + fmt_num(y) + "\" width=\"" + fmt_num(w) + "\" height=\"" +
               fmt_num(h) + "\"";
  out_ += "<rect";
  if (!cls.empty()) out_ += " class=\"" + std::string(cls) + "\"";
  out_ += ' ' + attrs;
  style_attrs(s);
  if (title.empty()) {
    out_ += "/>\n";
  } else {
    out_ += "><title>" + xml_escape(title) + "</title></rect>\n";
  }
  if (s.hatch) out_ += "<rect class=\"hatch\" " + attrs + " fill=\"url(#hatch)\"/>\n";
}

void SvgCanvas::line(Pt a, Pt b, Rgb c, double width, double opacity, std::string_view cls) {
  out_ += "<line";
  if (!cls.empty()) out_ += " class=\"" + std::string(cls) + "\"";
  out_ += " x1=\"" + fmt_num(a.x) + "\" y1=\"" + fmt_num(a.y) + "\" x2=\"" + fmt_num(b.x) + "\" y2=\"" +
          fmt_num(b.y) + "\" stroke=\"" + to_hex(c) + "\" stroke-width=\"" + fmt_num(width) + "\"";
  if (opacity < 1) out_ += " stroke-opacity=\"" + fmt_num(opacity, 3) + "\"";
  out_ += "/>\n";
}

void SvgCanvas::text(double x, double y, double size, std::string_view s, Rgb c, Anchor a, bool bold) {
  out_ += "<text x=\"" + fmt_num(x) + "\" y=\"" + fmt_num(y) + "\" font-family=\"DejaVu Sans, sans-serif\" font-size=\"" +
          fmt_num(size) + "\" fill=\"" + to_hex(c) + "\"";
  if (a == Anchor::Middle) out_ += " text-anchor=\"middle\"";
  if (a == Anchor::End) out_ += " text-anchor=\"end\"";
  if (bold) out_ += " font-weight=\"bold\"";
  out_ += ">" + xml_escape(s) + "</text>\n";
}

void SvgCanvas::viridis_bar(double x, double y, double w, double h) {
  out_ += "<rect class=\"colorbar\" x=\"" + fmt_num(x) + "\" y=\"" + fmt_num(y) + "\" width=\"" + fmt_num(w) +
          "\" height=\"" + fmt_num(h) + "\" fill=\"url(#viridis)\" stroke=\"#444444\" stroke-width=\"0.5\"/>\n";
}

std::string SvgCanvas::finish() {
  out_ += "</svg>\n";
  return std::move(out_);
}

// ------------------------------------------------------------------------ PNG

struct PngCanvas::Impl {
  cairo_surface_t* surface = nullptr;
  cairo_t* cr = nullptr;
  int w = 0, h = 0;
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
      // Diagonal lines on a 4 px grid in device space, like the SVG pattern.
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

PngCanvas::PngCanvas(int w, int h) : impl_(std::make_unique<Impl>()) {
  impl_->w = w;
  impl_->h = h;
  impl_->surface = cairo_image_surface_create(CAIRO_FORMAT_RGB24, w, h);
  impl_->cr = cairo_create(impl_->surface);
  cairo_set_source_rgb(impl_->cr, 1, 1, 1);
  cairo_paint(impl_->cr);
}

PngCanvas::~PngCanvas() = default;

void PngCanvas::polygon(std::span<const Pt> pts, const Style& s, std::string_view, std::string_view,
                        std::string_view) {
  if (pts.empty()) return;
  cairo_t* cr = impl_->cr;
  cairo_move_to(cr, pts[0].x, pts[0].y);
  for (std::size_t i = 1; i < pts.size(); ++i) cairo_line_to(cr, pts[i].x, pts[i].y);
  cairo_close_path(cr);
  impl_->fill_stroke(s);
}

void PngCanvas::rect(double x, double y, double w, double h, const Style& s, std::string_view, std::string_view) {
  cairo_rectangle(impl_->cr, x, y, w, h);
  impl_->fill_stroke(s);
}

void PngCanvas::line(Pt a, Pt b, Rgb c, double width, double opacity, std::string_view) {
  cairo_t* cr = impl_->cr;
  cairo_move_to(cr, a.x, a.y);
  cairo_line_to(cr, b.x, b.y);
  impl_->set(c, opacity);
  cairo_set_line_width(cr, width);
  cairo_stroke(cr);
}

void PngCanvas::text(double x, double y, double size, std::string_view s, Rgb c, Anchor a, bool bold) {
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

void PngCanvas::viridis_bar(double x, double y, double w, double h) {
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

namespace {
cairo_status_t append_png(void* closure, const unsigned char* data, unsigned int length) {
  static_cast<std::string*>(closure)->append(reinterpret_cast<const char*>(data), length);
  return CAIRO_STATUS_SUCCESS;
}
}  // namespace

Expected<std::string> PngCanvas::finish() {
  cairo_surface_flush(impl_->surface);
  if (cairo_status_t st = cairo_status(impl_->cr); st != CAIRO_STATUS_SUCCESS)
    return make_error(ErrorCode::Internal, std::string("cairo drawing failed: ") + cairo_status_to_string(st));
  std::string png;
  cairo_status_t st = cairo_surface_write_to_png_stream(impl_->surface, append_png, &png);
  if (st != CAIRO_STATUS_SUCCESS)
    return make_error(ErrorCode::Internal, std::string("cairo PNG encoding failed: ") + cairo_status_to_string(st));
  return png;
}

}  // namespace knitd::preview
