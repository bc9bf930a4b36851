// Textures from a binary image (thesis 8.2, the skyline example): the image
// is laid over the stitch mesh by its row/column parametrization and knit
// faces under dark pixels become purl faces (an edge-compatible type edit).
//
// Parametrization. Courses are runs of stitch faces (faces with loop edges)
// along a yarn that go once round: walking each yarn from its yarn-in face,
// a face starts a new course when one of the faces its loops come from is in
// the current course. A course's level is one more than the highest level of
// the courses its loops come from (0 for courses on cast-on loops), so the
// branches of a split share levels. For a face at position i (from 0, left to
// right seen from outside) of a course of n faces at level l of L levels:
//   u = frac((i + 0.5) / n + offset)   across the image, left to right
//   v = (l + 0.5) / L                  up the image, bottom (first course) to top
// The course's offset lines its faces up with the faces below them: the
// circular mean of (u of the face a loop comes from - (i + 0.5) / n) over its
// faces' loops (0 on the first courses). Without it a tube's spiral yarn,
// whose courses by the rule above start one wale further round each time,
// shears the image diagonally.
// pixel (floor(u * width), height - 1 - floor(v * height)).
//
// The PGM decoder (P2 and P5, 8- or 16-bit) is here; PNG is decoded by
// core/asm/png_image.hpp (library knitd_png, libpng) so knitd_core keeps to
// the standard library.
#pragma once

#include <cstdint>
#include <string_view>
#include <vector>

#include "core/asm/face_library.hpp"
#include "core/asm/stitch_mesh.hpp"
#include "core/common/expected.hpp"

namespace knitd::stitchmesh {

// A grey image, row-major from the top row; 0 black, 255 white.
struct Image {
  int width = 0, height = 0;
  std::vector<std::uint8_t> grey;
  std::uint8_t at(int x, int y) const { return grey[static_cast<std::size_t>(y) * width + x]; }
};

// A PGM file (P2 text or P5 binary; maxval up to 65535). Errors name what is wrong.
Expected<Image> decode_pgm(std::string_view bytes, std::string_view source = {});

// Per face: its course (-1 for faces in none: yarn-in/yarn-out triangles,
// cables), position in the course, the course's length and level, and u, v.
struct FaceUV {
  int course = -1, index = 0, length = 0, level = 0;
  double u = 0, v = 0;
};
struct Parametrization {
  std::vector<FaceUV> faces;
  int courses = 0, levels = 0;
};
Parametrization parametrize(const StitchMesh& mesh, const FaceLibrary& lib);

struct TextureOptions {
  bool invert = false;        // purl under light pixels instead
  int threshold = 128;        // a pixel is dark when below this (0..255)
  std::string from = "knit";  // faces whose code starts with "<from>-" ...
  std::string to = "purl";    // ... become "<to>-" with the same side suffix
};

// Turns the faces under dark pixels into purl (by edits::set_type, so the
// result passes the legality check). Returns the edited mesh; `changed`, if
// given, receives the faces that changed.
Expected<StitchMesh> apply_texture(const StitchMesh& mesh, const FaceLibrary& lib, const Image& image,
                                   const TextureOptions& options = {}, std::vector<FaceId>* changed = nullptr);

}  // namespace knitd::stitchmesh
