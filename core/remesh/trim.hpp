// Trimming the knit part off the mesh for slicing (thesis 6.1.1): after each
// level of the incremental walk the part between the last rows and the new
// ones is cut off, so that the next level's curves lie in what is left to
// knit and none runs back over what is knit. The cut is kept as a flag per
// mesh vertex; the distance the walk slices is read with knit vertices set
// below every level (trimmed_distance), so no curve crosses into them.
// The thesis splits the mesh along the graph's embedded edges instead; the
// heat method's distance here is still taken over the whole mesh, from heat
// on the rows and back along their columns (the cut's edge).
#pragma once

#include <vector>

#include "core/mesh/mesh.hpp"
#include "core/remesh/level_set.hpp"

namespace knitd::remesh {

// Marks in `knit` (one flag per vertex of `mesh`, kept from level to level)
// what a level at distance `level` from the last rows added: each vertex
// whose distance from those rows (`from_rows`) is below the level and which
// lies between them and the nodes the level added (`added`): its distance
// from the rows plus the way on to the nearest added node is at most the
// level and half of `node_spacing` (the nodes' spacing along a row). Where
// the level waited (a short row's step) the nodes that stayed keep what
// lies ahead of them. Precondition: `from_rows` and `knit` have a value per
// vertex.
void trim_knit_part(const mesh::TriMesh& mesh, const std::vector<double>& from_rows, double level,
                    const std::vector<OpenMesh::Vec3d>& added, double node_spacing, std::vector<char>& knit);

// Marks as knit each vertex not knit that no path of unknit vertices joins
// to a corner of a face the active rows lie in (`row_faces`): what a row
// that ended (at a boundary, or a branch's tip left out) enclosed. With no
// rows left, everything. Worth asking only when a row has ended: a level
// that only moves rows on encloses nothing. Precondition: `corners` is
// face_corners(mesh).
void trim_cut_off_parts(const mesh::TriMesh& mesh, const FaceCorners& corners, const std::vector<int>& row_faces,
                        std::vector<char>& knit);

// `dist` with each knit vertex's value set to `below` (less than any level
// the walk takes), for slicing.
std::vector<double> trimmed_distance(const std::vector<double>& dist, const std::vector<char>& knit, double below);

}  // namespace knitd::remesh
