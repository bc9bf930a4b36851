// Internal to knitd_preview: a small 2D drawing interface with two back ends,
// SVG text (semantic elements: classes, titles, data attributes, so a web page
// can style and inspect them) and a Cairo image surface encoded as PNG. The
// pattern views are drawn once through this interface into both. Cairo's
// headers stay in canvas.cpp.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "core/common/expected.hpp"

namespace knitd::preview {

struct Rgb {
  double r = 0, g = 0, b = 0;  // 0..1
};
Rgb mix(Rgb a, Rgb b, double t);   // a*(1-t) + b*t
Rgb scale(Rgb a, double f);        // a*f, clamped
Rgb hex_rgb(std::uint32_t rrggbb);
std::string to_hex(Rgb c);         // "#rrggbb"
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

class Canvas {
 public:
  virtual ~Canvas() = default;
  // A closed polygon. `cls`, `title` and `attrs` (raw attribute text) only
  // matter to SVG.
  virtual void polygon(std::span<const Pt> pts, const Style& s, std::string_view cls = {},
                       std::string_view title = {}, std::string_view attrs = {}) = 0;
  virtual void rect(double x, double y, double w, double h, const Style& s, std::string_view cls = {},
                    std::string_view title = {}) = 0;
  virtual void line(Pt a, Pt b, Rgb c, double width, double opacity = 1, std::string_view cls = {}) = 0;
  virtual void text(double x, double y, double size, std::string_view s, Rgb c, Anchor a = Anchor::Start,
                    bool bold = false) = 0;
  // A horizontal colour bar from viridis(0) at the left to viridis(1) at the right.
  virtual void viridis_bar(double x, double y, double w, double h) = 0;
};

// SVG text of a w x h picture; `root_attrs` is added to the <svg> element.
class SvgCanvas final : public Canvas {
 public:
  SvgCanvas(double w, double h, std::string_view root_attrs = {});
  void polygon(std::span<const Pt> pts, const Style& s, std::string_view cls = {}, std::string_view title = {},
               std::string_view attrs = {}) override;
  void rect(double x, double y, double w, double h, const Style& s, std::string_view cls = {},
            std::string_view title = {}) override;
  void line(Pt a, Pt b, Rgb c, double width, double opacity = 1, std::string_view cls = {}) override;
  void text(double x, double y, double size, std::string_view s, Rgb c, Anchor a = Anchor::Start,
            bool bold = false) override;
  void viridis_bar(double x, double y, double w, double h) override;
  // Appends raw markup (the caller escapes it).
  void raw(std::string_view markup) { out_ += markup; }
  std::string finish();  // closes the document; the canvas is spent

 private:
  void style_attrs(const Style& s);
  std::string out_;
};

// A w x h raster (RGB, white background) drawn with Cairo; finish() encodes it as PNG.
class PngCanvas final : public Canvas {
 public:
  PngCanvas(int w, int h);
  ~PngCanvas() override;
  PngCanvas(const PngCanvas&) = delete;
  PngCanvas& operator=(const PngCanvas&) = delete;
  void polygon(std::span<const Pt> pts, const Style& s, std::string_view cls = {}, std::string_view title = {},
               std::string_view attrs = {}) override;
  void rect(double x, double y, double w, double h, const Style& s, std::string_view cls = {},
            std::string_view title = {}) override;
  void line(Pt a, Pt b, Rgb c, double width, double opacity = 1, std::string_view cls = {}) override;
  void text(double x, double y, double size, std::string_view s, Rgb c, Anchor a = Anchor::Start,
            bool bold = false) override;
  void viridis_bar(double x, double y, double w, double h) override;
  Expected<std::string> finish();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Text helpers for SVG.
std::string xml_escape(std::string_view s);
std::string fmt_num(double v, int decimals = 2);  // fixed, trailing zeros trimmed, "-0" as "0"

}  // namespace knitd::preview
