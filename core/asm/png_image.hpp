// Decoding texture images: PNG with libpng, PGM by core/asm/texture.hpp.
// A separate library (knitd_png) so knitd_core depends on the standard
// library only; link it where images are read (knitctl, the tests).
#pragma once

#include <string_view>

#include "core/asm/texture.hpp"
#include "core/common/expected.hpp"

namespace knitd::stitchmesh {

// A PNG of any colour type and bit depth, flattened to grey (alpha composited
// on white). Errors say what libpng reported.
Expected<Image> decode_png(std::string_view bytes, std::string_view source = {});

// PNG or PGM, by the file's signature.
Expected<Image> decode_image(std::string_view bytes, std::string_view source = {});

}  // namespace knitd::stitchmesh
