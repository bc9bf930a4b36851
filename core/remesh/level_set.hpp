// Level sets of a piecewise-linear function on a triangle mesh, and the
// resampling of curves on the surface: the slicing half of thesis 6.1.1.
#pragma once

#include <array>
#include <vector>

#include "core/mesh/mesh.hpp"

namespace knitd::remesh {

// A point on the surface: a face, barycentric coordinates in it (in the
// order of the face's vertices), and its position.
struct SurfacePoint {
  int face = -1;
  std::array<double, 3> bary{};
  OpenMesh::Vec3d position{0, 0, 0};
  double value = 0;  // the function interpolated there
  // The point as (1 - t) * va + t * vb on a mesh edge (va == vb: a vertex);
  // -1 when the point lies inside a face.
  int va = -1, vb = -1;
  double t = 0;
};

// A curve on the surface: points joined by straight segments inside faces.
struct SurfaceCurve {
  std::vector<SurfacePoint> points;
  bool closed = false;  // a loop; otherwise a chain whose ends lie on the mesh boundary
  double length() const;
};

// The curves where `f` (one value per vertex) equals `level`. Each curve is
// oriented with the region f > level on its left, seen from the side the
// face normals point to. Vertices exactly at the level count as above it, so
// curves never pass through vertices.
std::vector<SurfaceCurve> level_set(const mesh::TriMesh& mesh, const std::vector<double>& f, double level);

// Each face's three corners (vertex indices, in OpenMesh's circulator order),
// read once for many level sets of changing functions.
using FaceCorners = std::vector<std::array<int, 3>>;
FaceCorners face_corners(const mesh::TriMesh& mesh);

// The same curves as level_set(mesh, f, level), reading each face's corners
// from `corners` (face_corners(mesh)): the incremental remesh takes three
// level sets of a new distance every level, and a scan of the mesh's
// halfedges was a quarter of its time.
std::vector<SurfaceCurve> level_set(const mesh::TriMesh& mesh, const FaceCorners& corners, const std::vector<double>& f,
                                    double level);

// The faces of a mesh in the order of the least value of `f` on them, so
// that each level set of that one function is found from the faces near the
// level alone (a distance's level crosses a thin band of faces; level_set
// visits every face). Same curves as level_set(mesh, f, level). The mesh and
// `f` must outlive the index and stay unchanged.
class LevelSetIndex {
 public:
  LevelSetIndex(const mesh::TriMesh& mesh, const std::vector<double>& f);
  std::vector<SurfaceCurve> level_set(double level) const;

 private:
  const mesh::TriMesh& mesh_;
  const std::vector<double>& f_;
  std::vector<int> by_low_;      // faces by their least value
  std::vector<double> low_;      // that value, ascending
  std::vector<double> high_;     // each face's greatest value (by face index)
  double widest_ = 0;            // the largest high - low of a face
  bool usable_ = true;           // false where f has a NaN: every face is visited
};

// The mesh boundary loop through vertex list `loop` (as boundary_loops gives
// it) as a closed curve, oriented so the surface lies on its left (a loop
// where knitting starts, like a level set) or on its right (where it ends).
SurfaceCurve boundary_curve(const mesh::TriMesh& mesh, const std::vector<int>& loop, const std::vector<double>& f,
                            bool surface_on_left = true);

// `count` points spaced evenly by arc length along a curve; for a closed
// curve they start at its first point and do not repeat it.
std::vector<SurfacePoint> resample(const mesh::TriMesh& mesh, const SurfaceCurve& curve, int count);

// The points at the given arc-length parameters along a curve (taken modulo
// the length for a closed curve, clamped for a chain).
std::vector<SurfacePoint> points_at(const mesh::TriMesh& mesh, const SurfaceCurve& curve,
                                    const std::vector<double>& params);

// Arc-length parameters, in [0, L), of consecutive points of an arc (a stretch
// of a row) projected onto a closed curve of length L, made non-decreasing
// from the first. Where they step back once, that is the arc passing the
// curve's start: L is added from there on (each then at least the one
// before). Where they step back more often, as projections jitter near a
// pinch of the level, each step is taken the shorter way round the curve,
// and a point that steps back stays with the one before it. False (the arc
// lands out of order) where, so unwrapped, it would span the whole curve.
bool unwrap_along_loop(std::vector<double>& params, double L);

// The point of `curve` closest to p: its arc-length parameter and distance.
struct CurveProjection {
  double parameter = 0;
  double distance = 0;
};
CurveProjection project(const SurfaceCurve& curve, const OpenMesh::Vec3d& p);

// The same for many points onto one curve: the curve's arc lengths are
// measured once (project() measures them per call). Holds a reference to
// `curve`, which must outlive it and not change.
class CurveProjector {
 public:
  explicit CurveProjector(const SurfaceCurve& curve);
  CurveProjection operator()(const OpenMesh::Vec3d& p) const;

 private:
  const SurfaceCurve& curve_;
  std::vector<double> cum_;
};

}  // namespace knitd::remesh
