// core/remesh: from a mesh to a knit graph (thesis 6.1.1).
//
// remesh_by_distance is the first remesher: rows are level sets of the
// geodesic distance from where knitting starts, one every 2 l_c (nearer
// where rows shape, see shaping_row_spacing, and after a level whose
// columns the linking slanted: by their mean length over the levels'
// distance, so that columns keep 2 l_c on average). Each active
// row goes on to the loop(s) of the next level its nodes reach:
//   - one row to one loop: nodes are re-sampled every l_r, starting from the
//     projections of the row before, and linked by link_cycles (1-1, 1-2,
//     2-1); then, a few rounds, settled again with each node drawn to where
//     its links put its parents, and linked again;
//   - a split (one row to several loops), a merge (several rows to one loop)
//     or a branch of the surface closing: nodes carry over 1-1 (Property
//     6.5) to where they project; at a split, nodes that reach no loop
//     between nodes that go on to one loop go on to it too (ended, they
//     would leave a gap that loop's row closes over besides the other
//     branch, which no tube layout fits, Property 6.6);
//   - a row that meets a boundary ends on that boundary loop.
// This is the thesis' remeshing with the time function set to that distance
// ("if a pattern without short-rows is desired, set the time function to the
// geodesic distance from the starting boundaries"); the time function only
// chooses where knitting starts. A level where some row will shape (its
// next loop wants another count of nodes, or round a bend a decrease and an
// increase) is cut nearer, at shaping_row_spacing(), so its slanting
// columns are not all long. End boundaries the rows meet at an angle
// are filled with short rows: the last row's columns carried on toward the
// boundary, or where those spread apart (their short rows over 5% long on
// average), short rows cut from the levels on where they lie more than half
// a row from the boundary, each sampled every stitch width and linked to
// the one before as a short row is; their tops then feed the boundary row,
// one node each or two where a top may increase. Not done: explicit layout
// balancing at splits and merges. remesh_incremental (below) follows the
// time function.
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
  int paired_splits = 0;  // splits into three loops made as two, one level apart
  int tips_cut = 0;       // branch tips under three stitches round, left out (their columns end there)
  double start_level_mm = 0;  // first row's distance from the start
  double end_level_mm = 0;    // last row's
  double max_distance_mm = 0; // farthest point of the mesh from the start
  std::string start;          // "boundary loop" or "time minimum"
  std::string balance;        // how rows were evened out: "settled", "local" (a retry) or "off"
};

// The distance between two levels where some row shapes, by distance (else
// 2 l_c). A straight column spans the rows' distance; a shaping one (1-2 or
// 2-1) also runs half a stitch width across, so with rows 2 l_c apart it is
// about 13% long at autoknit's stitch size. Rows s * 2 l_c apart make the
// straight columns 1 - s short and the shaping ones sqrt(s^2 + d^2) - 1 long
// (d: half a stitch width over 2 l_c); s = 1 - d^2/4 makes the two errors
// equal, the least worst column: 0.93 at 3.66 x 1.73 mm, both about 7% off
// (clamped to 0.85..1).
double shaping_row_spacing(const StitchSize& stitch);

// Knit graph of `mesh` (millimetres) starting at the lowest-time boundary
// loop, or for a closed mesh at the vertex of lowest time. `solver` must be
// built on the same mesh. A branch's tip under three stitches round, which one
// or two nodes reach, is left out (its columns end there; stats->tips_cut).
// Errors: Unsupported when a row would split, merge or run into the boundary
// before the end; Cancelled when `progress` says stop.
Expected<knitgraph::KnitGraph> remesh_by_distance(const mesh::TriMesh& mesh, const std::vector<double>& time,
                                                  field::FieldSolver& solver, const StitchSize& stitch,
                                                  const Progress& progress = {}, RemeshStats* stats = nullptr);

// remesh_incremental is thesis 6.1.1's walk with the time function. Each
// level is the curve one row (2 l_c) over the surface from the active rows:
// the heat method from the rows (and back along their columns, so the heat
// lies on one side; the thesis trims the knit part of the mesh off
// instead), one back-substitution per level on the prefactored solver,
// taken on the side that runs on in time. Close to its source the heat
// method is a few percent off, unevenly, and rows measured afresh each level
// would drift (a tube's one side running ahead of the other), so each
// node's distance to the curve it reaches, averaged along its row, rescales
// the distance round it before the level is taken again. Of a next loop,
// the parts no later in time than the row's latest node are accepted and
// the rest discarded (parts under 2 l_r dropped; all accepted when nothing
// would be): accepted parts become short rows over the run of nodes below
// them, their ends linked 1-1 and the node their turn tucks beside kept to
// one column (Property 6.4, and the tracer's rule 6.4); the nodes under
// discarded parts wait. Splits, merges and boundaries are handled as
// remesh_by_distance does (all accepted there), and a row that splits or
// merges within the next two levels gets no short rows, so the row that
// does is whole (Property 6.5). Node times are the time function's values.
// Not yet: row edges across a short row's step span more time than 6.7's
// tolerance and splits are not balanced for 6.6 (eight of the shared
// meshes break one or both at 150 mm). One heat solve per level, and each level is cut three
// times (again after rescaling, and three rows on to look ahead): about
// three times slower than by distance.
Expected<knitgraph::KnitGraph> remesh_incremental(const mesh::TriMesh& mesh, const std::vector<double>& time,
                                                  field::FieldSolver& solver, const StitchSize& stitch,
                                                  const Progress& progress = {}, RemeshStats* stats = nullptr);

// A knit graph good enough to keep without trying another start: it breaks
// no property and at least this fraction of its rows, and of its columns,
// lie within 10% of their length (the quality goal; thesis Fig. 6.11 reports
// "the majority within 10%").
inline constexpr double kGoodWithinFraction = 0.9;

struct EndChoice {
  knitgraph::KnitGraph graph;
  std::vector<knitgraph::Violation> violations;  // check_properties(graph)
  RemeshStats stats;
  bool reversed = false;    // the graph kept started from the time function's highest end
  bool both_tried = false;  // the first graph fell short, so the other end was tried
};

// The knit graph, rows by distance, from the better end of a time function
// whose direction is a free choice: the Fiedler vector, whose sign any
// eigensolver picks arbitrarily (by distance the time function only chooses
// where knitting starts). Remeshes from the lowest time first and keeps that
// graph when it is good (kGoodWithinFraction); otherwise, or when that
// remesh fails, remeshes from the highest and keeps the better graph: fewer
// broken properties, then the higher of its row and column fractions'
// minimum (the first on a tie). Not for incremental rows, whose time
// function's direction is the knitting's: from the other end they knit
// another pattern, which the user did not ask for. Progress runs 0..1 for
// each remesh. Errors: the first remesh's when both fail; Cancelled at once.
Expected<EndChoice> remesh_from_better_end(const mesh::TriMesh& mesh, const std::vector<double>& time,
                                           field::FieldSolver& solver, const StitchSize& stitch,
                                           const Progress& progress = {});

}  // namespace knitd::remesh
