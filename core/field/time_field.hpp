// The knitting time function on a mesh (thesis 6.1): where knitting starts,
// where it ends, and the order in between.
//
// Constraints pin the time along chains of points on the surface and the rest
// is interpolated harmonically (Dirichlet constraints). With no constraints a
// sensible default is chosen: for a mesh with boundary loops, the lowest loop
// along an axis starts (time 0) and the others end (time 1), or, with a
// single loop, time grows with geodesic distance from it; for a closed mesh,
// the Fiedler vector or the height along an axis.
//
// Constraint JSON format (documented in core/field/README.md):
//   {"format": "knitd-time-constraints", "version": 1, "units": "mesh" | "mm",
//    "constraints": [{"value": 0.0, "radius": 0.0, "points": [[x,y,z], ...]}, ...]}
// autoknit's binary .cons file: u32 N, N x 3 float32 positions, u32 M, then M
// records {u32 count, float32 value, float32 radius}; the positions of
// constraint k are the next `count` positions (its chain). Little-endian.
#pragma once

#include <array>
#include <span>
#include <string_view>
#include <vector>

#include "core/common/expected.hpp"
#include "core/field/field.hpp"
#include "core/mesh/mesh.hpp"

namespace knitd::field {

struct TimeConstraint {
  std::vector<std::array<double, 3>> chain;  // points on (or near) the surface
  double value = 0;
  double radius = 0;  // vertices within this distance of the chain are pinned too
};

struct TimeConstraints {
  std::vector<TimeConstraint> constraints;
  bool in_mesh_units = true;  // false: already in millimetres
};

Expected<TimeConstraints> parse_time_constraints_json(std::string_view text, std::string_view source = {});
std::string to_json(const TimeConstraints& c);
Expected<TimeConstraints> parse_autoknit_cons(std::span<const std::byte> bytes, std::string_view source = {});
std::vector<std::byte> to_autoknit_cons(const TimeConstraints& c);

enum class ClosedMeshTime { Fiedler, AxisHeight };

struct TimeOptions {
  int axis = 1;  // 0 x, 1 y, 2 z: "up" for the boundary and height defaults
  ClosedMeshTime closed = ClosedMeshTime::Fiedler;
};

// How the time function was chosen, for reports.
struct TimeField {
  std::vector<double> values;  // per mesh vertex
  std::string method;          // "constraints", "boundary loops", "boundary distance", "fiedler", "axis height"
};

// Time per vertex of `mesh` (in millimetres; `mm_per_unit` converts
// constraints given in mesh units). Errors: a constraint chain that is empty
// or not finite, constraints that all share one value, an eigensolver failure.
Expected<TimeField> time_field(const mesh::TriMesh& mesh, double mm_per_unit, const TimeConstraints& constraints,
                               FieldSolver& solver, const TimeOptions& options = {});

}  // namespace knitd::field
