// Yarn geometry (thesis 5.1, the geometry library): each face's yarn splines
// evaluated inside its 3D polygon, for previews and yarn-level simulation.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "core/asm/face_library.hpp"
#include "core/asm/stitch_mesh.hpp"
#include "core/common/expected.hpp"

namespace knitd::stitchmesh {

struct YarnPolyline {
  std::uint32_t yarn = 0;
  FaceId face = 0;
  std::vector<std::array<double, 3>> points;  // millimetres
};

struct YarnGeometryOptions {
  int samples_per_segment = 6;  // Catmull-Rom samples between control points
  double thickness_mm = 0.5;    // one unit of spline depth along the face normal
};

// One polyline per yarn spline per face, faces in mesh order. The template
// polygon is mapped onto the face's 3D polygon by the least-squares affine
// map of its vertices; depth goes along that map's normal. Errors name a face
// whose vertices are not finite or whose geometry face is unknown.
Expected<std::vector<YarnPolyline>> yarn_polylines(const StitchMesh& mesh, const FaceLibrary& lib,
                                                   const YarnGeometryOptions& options = {});

// Wavefront OBJ: an object per yarn ("o yarn<N>"), vertices and line elements.
std::string write_obj(const std::vector<YarnPolyline>& lines);

}  // namespace knitd::stitchmesh
