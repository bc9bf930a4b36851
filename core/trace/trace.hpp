// Tracing a knit graph into yarns (thesis 6.1.2).
//
// Every node is knit twice: its first stitch pulls through the loops of the
// nodes below it (none: a start 's'; two: a decrease 'd'), its second through
// its first; the second stitch's loop is pulled through by the first stitches
// of the nodes above (none: an end 'e'; two: an increase 'i'). A yarn knits a
// row around twice, in row order ('a': along the row edges), then moves on to
// a row above that is ready (all rows below it done), starting one node on
// from the node above where it left off (rule 6.2; the yarn steps up
// diagonally, as in autoknit). When it cannot go on (rule 6.6) it ends; a new yarn
// starts on a ready row (rule 6.1). At a split one branch continues the yarn
// and the others get new yarns; at a merge the most recently finished yarn
// goes on. So at most n + (k-1) m yarns trace a graph with n starting rows and
// m k-way splits, and no yarn has fewer than six stitches.
//
// Short rows (chains) are traced by rules 6.4 and 6.5: entered at their last
// node, knit against the row order, a tuck on the loop beside the first
// node's parent and a miss over it to turn ('t' then a reversed 'm' on that
// column), then knit again in row order, leaving where they were entered.
#pragma once

#include "core/common/expected.hpp"
#include "core/knitgraph/knitgraph.hpp"
#include "core/trace/traced_yarn.hpp"

namespace knitd::trace {

struct TraceStats {
  int yarns = 0;
  int starting_rows = 0;  // rows with no rows below them
  int splits = 0;         // rows whose nodes lead to more than one row
  int short_rows = 0;     // chains traced forth and back with a tuck and turn
};

// How the yarn steps up to the next row (rule 6.2).
enum class StepUp {
  // One node on from the node above, except into or out of a short row and
  // while another branch's loops wait (then straight above): what compile
  // schedules best.
  Auto,
  // Always one node on, as autoknit's tracer does: autoknit's scheduler can
  // read the .st (it cannot read a straight step up), for comparing the two
  // schedulers on one trace. compile may refuse such a trace where short
  // rows end or branches wait.
  Diagonal,
};

struct TraceOptions {
  StepUp step_up = StepUp::Auto;
};

// Precondition: the graph passes knitgraph::check_structure and the degree
// limits of Property 6.3.
Expected<TracedYarn> trace(const knitgraph::KnitGraph& graph, TraceStats* stats = nullptr,
                           const TraceOptions& options = {});

}  // namespace knitd::trace
