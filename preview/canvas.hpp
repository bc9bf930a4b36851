// Internal to knitd_preview: a small 2D drawing interface over Cairo, with an
// SVG surface or an image surface encoded as PNG. A picture is drawn once per
// surface through the same code. Alongside the pixels, a canvas can keep a
// list of marks: what each labelled region of the picture shows (a face, an
// operation), for tests and for pages that want hover text. Cairo's headers
// stay in canvas.cpp.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "core/common/expected.hpp"
#include "preview/preview.hpp"

namespace knitd::preview {

struct Rgb {
  double r = 0, g = 0, b = 0;  // 0..1
};
Rgb mix(Rgb a, Rgb b, double t);   // a*(1-t) + b*t
Rgb scale(Rgb a, double f);        // a*f, clamped
Rgb hex_rgb(std::uint32_t rrggbb);
// The viridis colormap (perceptually uniform, dark violet at 0 to yellow at 1).
Rgb viridis(double t);

struct Pt {
  double x = 0, y = 0;
};

struct Style {
  std::optional<Rgb> fill;
  double fill_opacity = 1;
  std::optional<Rgb> stroke;
  double stroke_width = 1;
  double stroke_opacity = 1;
  bool hatch = false;  // overlay diagonal hatching (drawn after the fill)
};

enum class Anchor : std::uint8_t { Start, Middle, End };
enum class SurfaceKind : std::uint8_t { Svg, Png };

// A w x h picture on a white background (PNG: w and h rounded up to pixels).
class Canvas {
 public:
  Canvas(SurfaceKind kind, double w, double h);
  ~Canvas();
  Canvas(const Canvas&) = delete;
  Canvas& operator=(const Canvas&) = delete;

  void polygon(std::span<const Pt> pts, const Style& s);
  void rect(double x, double y, double w, double h, const Style& s);
  // `dash` > 0 draws dashes of that length with gaps of half of it.
  void line(Pt a, Pt b, Rgb c, double width, double opacity = 1, double dash = 0);
  void text(double x, double y, double size, std::string_view s, Rgb c, Anchor a = Anchor::Start,
            bool bold = false);
  // A horizontal colour bar from viridis(0) at the left to viridis(1) at the right.
  void viridis_bar(double x, double y, double w, double h);

  // Marks are kept only after collect_marks(); drawing code builds their
  // titles only when collecting() says someone reads them.
  void collect_marks(std::vector<DrawnMark>* out) { marks_ = out; }
  bool collecting() const { return marks_ != nullptr; }
  void mark(std::string kind, std::string title, double x0, double y0, double x1, double y1);

  // Ends the drawing: the SVG document or the PNG file. The canvas is spent.
  Expected<std::string> finish();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::vector<DrawnMark>* marks_ = nullptr;
};

// Fixed-point text for labels: trailing zeros trimmed, "-0" as "0".
std::string fmt_num(double v, int decimals = 2);

}  // namespace knitd::preview
