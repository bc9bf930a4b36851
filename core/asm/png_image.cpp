#include "core/asm/png_image.hpp"

#include <png.h>

#include <cstring>
#include <string>

namespace knitd::stitchmesh {

Expected<Image> decode_png(std::string_view bytes, std::string_view source) {
  auto bad = [&](const std::string& m) { return make_error(ErrorCode::InvalidArgument, "PNG: " + m, Where{std::string(source)}); };
  png_image img;
  std::memset(&img, 0, sizeof img);
  img.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_memory(&img, bytes.data(), bytes.size()))
    return bad(img.message[0] ? img.message : "cannot read the header");
  if (img.width == 0 || img.height == 0 || img.width > 65536 || img.height > 65536 ||
      static_cast<std::size_t>(img.width) * img.height > 64u * 1024 * 1024) {
    png_image_free(&img);
    return bad("image size out of range");
  }
  img.format = PNG_FORMAT_GRAY;  // alpha is composited on the background below
  png_color white{255, 255, 255};
  Image out;
  out.width = static_cast<int>(img.width);
  out.height = static_cast<int>(img.height);
  out.grey.resize(PNG_IMAGE_SIZE(img));
  if (!png_image_finish_read(&img, &white, out.grey.data(), 0, nullptr)) {
    std::string m = img.message[0] ? img.message : "cannot decode the pixels";
    png_image_free(&img);
    return bad(m);
  }
  out.grey.resize(static_cast<std::size_t>(out.width) * out.height);
  return out;
}

Expected<Image> decode_image(std::string_view bytes, std::string_view source) {
  static const char sig[8] = {'\x89', 'P', 'N', 'G', '\r', '\n', '\x1a', '\n'};
  if (bytes.size() >= 8 && std::memcmp(bytes.data(), sig, 8) == 0) return decode_png(bytes, source);
  if (bytes.size() >= 2 && bytes[0] == 'P' && (bytes[1] == '2' || bytes[1] == '5')) return decode_pgm(bytes, source);
  return make_error(ErrorCode::InvalidArgument, "not a PNG or PGM image", Where{std::string(source)});
}

}  // namespace knitd::stitchmesh
