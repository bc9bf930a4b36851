// core/remesh: from a mesh to a knit graph (thesis 6.1.1).
//
// remesh_by_distance is the first remesher: rows are level sets of the
// geodesic distance from where knitting starts, one every 2 l_c. Each active
// row goes on to the loop(s) of the next level its nodes reach:
//   - one row to one loop: nodes are re-sampled every l_r, starting from the
//     projections of the row before, and linked by link_cycles (1-1, 1-2, 2-1);
//   - a split (one row to several loops), a merge (several rows to one loop)
//     or a branch of the surface closing: nodes carry over 1-1 (Property
//     6.5) to where they project;
//   - a row that meets a boundary ends on that boundary loop.
// This is the thesis' remeshing with the time function set to that distance
// ("if a pattern without short-rows is desired, set the time function to the
// geodesic distance from the starting boundaries"). Not done yet: short rows
// from the time function (accept/discard with the 2 l_r minimum), explicit
// layout balancing at splits and merges, and end boundaries the rows meet at
// an angle (an Unsupported error names the face).
#pragma once

#include <vector>

#include "core/common/expected.hpp"
#include "core/common/progress.hpp"
#include "core/field/field.hpp"
#include "core/knitgraph/knitgraph.hpp"
#include "core/mesh/mesh.hpp"

namespace knitd::remesh {

struct StitchSize {
  double width_mm = 3.66;   // l_r, autoknit's default
  double height_mm = 1.73;  // l_c
};

struct RemeshStats {
  int rows = 0;
  int carried_rows = 0;   // rows made by 1-1 carry-over (splits, merges, closing or pinched loops)
  int short_rows = 0;     // short rows filling the wedge where an end boundary is at an angle
  double start_level_mm = 0;  // first row's distance from the start
  double end_level_mm = 0;    // last row's
  double max_distance_mm = 0; // farthest point of the mesh from the start
  std::string start;          // "boundary loop" or "time minimum"
  std::string balance;        // how rows were evened out: "settled", "local" (a retry) or "off"
};

// Knit graph of `mesh` (millimetres) starting at the lowest-time boundary
// loop, or for a closed mesh at the vertex of lowest time. `solver` must be
// built on the same mesh. Errors: Unsupported when a row would split, merge or
// run into the boundary before the end; Cancelled when `progress` says stop.
Expected<knitgraph::KnitGraph> remesh_by_distance(const mesh::TriMesh& mesh, const std::vector<double>& time,
                                                  field::FieldSolver& solver, const StitchSize& stitch,
                                                  const Progress& progress = {}, RemeshStats* stats = nullptr);

}  // namespace knitd::remesh
