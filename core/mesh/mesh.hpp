// core/mesh: loading, checking, repairing, scaling and refining triangle meshes.
//
// Files are read by OpenMesh's readers into a polygon soup first, so every
// check can name the face or vertex of the file that breaks it (OpenMesh's
// own mesh builder silently skips faces it cannot add). Only a soup that
// passes every check becomes a TriMesh.
#pragma once

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>

#include <cstddef>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "core/common/expected.hpp"

namespace knitd::mesh {

struct MeshTraits : OpenMesh::DefaultTraits {
  using Point = OpenMesh::Vec3d;
  using Normal = OpenMesh::Vec3d;
};
using TriMesh = OpenMesh::TriMesh_ArrayKernelT<MeshTraits>;

enum class MeshFormat { Obj, Off, Ply, Stl };

// The format named by a file name's extension (case-insensitive), if any.
std::optional<MeshFormat> format_from_name(std::string_view file_name);
std::string_view extension(MeshFormat f);  // "obj", "off", "ply", "stl"

struct MeshOptions {
  std::size_t max_faces = 2'000'000;  // after triangulation
  // Vertices closer than this are welded; relative to the bounding-box
  // diagonal. 0 welds exact duplicates only.
  double weld_tolerance = 1e-7;
  // Units: at most one of these. Neither = the mesh is already in millimetres.
  std::optional<double> scale_mm_per_unit;  // --scale
  std::optional<double> size_mm;            // --size: longest bounding-box side
};

// A repair that was made, and how often.
struct Repair {
  std::string what;  // "welded duplicate vertices", ...
  std::size_t count = 0;
};

struct Mesh {
  TriMesh tri;                  // in millimetres
  std::vector<Repair> repairs;  // what load_mesh changed
  double mm_per_unit = 1.0;     // the scale that was applied
  std::size_t boundary_loops = 0;
  // Per face of `tri`: the face of the input file it lies in (0-based, as
  // load_mesh's errors count them; refine keeps it for the faces it splits),
  // so later stages' errors can name a face the user can find.
  std::vector<std::int64_t> source_face;
};

// Reads a mesh from file bytes, checks it and repairs what is safe.
// Errors (Where::face / Where::vertex are the file's 0-based indices):
// empty mesh, NaN or infinite coordinates, a face index out of range, a face
// repeating a vertex, too many faces, non-manifold edges or vertices,
// inconsistent orientation, several connected components, bad units.
// Repairs (listed in Mesh::repairs): weld duplicate vertices, drop
// zero-area faces, drop unreferenced vertices.
Expected<Mesh> load_mesh(std::span<const std::byte> bytes, MeshFormat format, const MeshOptions& options,
                         std::string_view source_name = {});

// The longest edge allowed for a stitch size (autoknit's rule): half the
// smaller of the stitch width and twice the stitch height.
inline double max_edge_length(double stitch_width_mm, double stitch_height_mm) {
  double a = stitch_width_mm, b = 2.0 * stitch_height_mm;
  return 0.5 * (a < b ? a : b);
}

// Splits edges (longest first) until none is longer than max_edge_mm.
// Returns the number of splits. Errors: max_edge_mm not positive, or the
// refined mesh would exceed max_faces (the mesh is left partly refined).
Expected<std::size_t> refine(Mesh& mesh, double max_edge_mm, std::size_t max_faces = 2'000'000);

// `e` with Where::face, a face of `mesh.tri` (a later stage names it), made
// the input file's face it lies in (Mesh::source_face), and Where::file set
// to `source` where it names none.
Error in_input_faces(const Mesh& mesh, Error e, std::string_view source = {});

// Bounding-box side lengths.
OpenMesh::Vec3d bounding_box_size(const TriMesh& m);

}  // namespace knitd::mesh
