// compile(StitchMesh, MachineProfile): the augmented stitch mesh scheduled on
// a V-bed and written as knitout, with a proof that the program makes the
// pattern (thesis 7.2, 7.3).
//
// Scheduling, as it stands: each yarn knits a tube, course by course (a
// course is the run of faces, in yarn order, that goes once round the tube).
// A course's loops sit on a cycle of slots laid out half-gauge on the two
// beds: the front layer on even front needles, the back layer on odd back
// needles, so every loop has a free needle across from it for transfers
// (purl faces, the planner). Between courses the layout is chosen (bed split,
// rotation, horizontal offsets) to move loops least, and the transfer planner
// (transfer_plan.hpp) moves them: decreases stack two loops on one needle,
// increases open a gap for the new loop. Moves too big for the planner in one
// go are made in stages (layout_change.hpp), a long roll of the tube through
// whole tube layouts one slot apart. Within a course the faces' pre parts
// run first, then every main part in yarn order, then the post parts (thesis
// 7.3.1), so a course of purls takes three passes, not three per stitch.
// A yarn starts with a cast-on course (tucks on empty needles), brought in
// with the hook where the machine has one, and its live loops at the end are
// secured by a waste section in the waste carrier, a chain bind-off, or
// dropped, as asked.
//
// Columns that end inside the fabric (loops no face takes: a bind-off row,
// thesis 6.1.1) are bound off where they end, by the yarn of the course that
// passes them: a chain onto the course's stitch next to them, which holds the
// chain's last loop. A yarn that ends while other loops wait (a branch's tip)
// binds off its ended loops, the chain ending in a short tail.
//
// After a split (one arc of the cycle waits for another yarn), layouts that
// keep both branches round an edge of the tube, each on both beds, are tried
// first, so each branch is knit as a tube beside the other; where none can
// be reached, the nearest layouts are used as before.
//
// A course may take just an arc of the live cycle (the spiral's seam), skip
// the arcs of other branches (after a split each branch is knit by its own
// yarn, one after another; a merge's course takes both), or run leftwards
// (the way back of a short row, after a turn face).
//
// Courses are knit in an order that respects their loops: each after the
// courses whose loops it takes; among those ready, the one whose yarn has
// the fewest faces left, while a carrier is free for a yarn that starts
// (CompileOptions::shortest_yarn_first). So a small branch's yarn (a tail,
// an ear) runs as soon as its branch splits off, on a carrier of its own,
// while the rest waits, and few branches wait in the tube at once; so does a
// yarn lying between two rows of another (an inserted piece). A course's
// layout must keep slack for every yarn-wise pair of its loops, neighbours
// in it or not (PlanLimits::also_neighbours). Leaning decreases (CodeFace::on_top) have the
// loop their face names reach the shared needle last, so it lies on top.
//
// At a merge whose branches have rolled against each other since their
// split (the cycle holds each branch where the split left it, and that place
// follows the columns up the branch; where they drift, the merged row joins
// the branches elsewhere), each branch's tube is rolled first (thesis 4:
// cycles can be rotated before a merge), in its own needles: on each bed it
// keeps to its side of the other branch's loops, so the yarns never cross.
// It goes onto a balanced tube layout of its own, then round it, staged
// through whole layouts like a long roll.
//
// Cables (yarnless faces that only move loops) run their transfers on the
// loops where they lie, just before the course that takes them; that course
// takes the loops crossed, straight from the faces below.
//
// Not scheduled yet (Unsupported errors naming the face): courses whose loops
// interleave with the cycle's order beyond a twisted pair at a seam, several
// separate tubes on the needles at once, cables round the tube's edge (their
// loops on two beds) and yarnless faces that do more than move loops. Among
// the first: branches whose loops interleave on a bed (no roll keeps them
// apart). A split into three branches at once (bunny's ears) has no layout
// that keeps every branch round an edge; the transfer planner keeps slack
// only between neighbours round the cycle, so a yarn-wise pair made across a
// waiting branch (at a crotch) can be stretched by its plans, which the
// machine's slack check then refuses.
//
// Proof (every compile, before a program is returned): the program is
// simulated on the profile and must give zero errors, and its loop graph must
// match the stitch mesh: every loop-making face makes exactly its loops, in
// yarn order, in its yarn's carrier, each pulled through exactly the loops of
// the faces that feed its loop-in edges, and where the face names a loop on
// top, stacked with that loop above the other.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/asm/face_library.hpp"
#include "core/asm/stitch_mesh.hpp"
#include "core/common/expected.hpp"
#include "core/common/progress.hpp"
#include "core/knitout/machine_profile.hpp"
#include "core/knitout/program.hpp"
#include "core/knitout/simulator.hpp"

namespace knitd::schedule {

enum class SecureEnd : std::uint8_t {
  Waste,  // knit waste courses in the waste carrier through the last loops, then drop them
  Drop,   // drop the last loops (they will unravel unless secured by hand)
  // Chain bind-off where each yarn ends, in the yarn's carrier; the chain's
  // last loop gets a tail of bind_off_tail stitches, dropped, to tie off.
  BindOff,
};

struct CompileOptions {
  SecureEnd secure_end = SecureEnd::Waste;
  int waste_courses = 6;
  int bind_off_tail = 3;
  // Carriers for the yarns, in order; empty = the profile's carriers but the waste carrier.
  std::vector<std::string> yarn_carriers;
  // The waste carrier; empty = the profile's last carrier.
  std::string waste_carrier;
  int slack = 2;   // k of Property 4.1 for the planner (2 allows increases, thesis 4)
  // x-stitch-number for the knitting; < 0 = none written.
  int stitch_number = -1;
  // Plan the stack order leaning decreases ask for (CodeFace::on_top). Off,
  // the planner stacks as it likes and the proof refuses a wrong order: for
  // tests that the proof checks it.
  bool plan_stack_order = true;
  // Among the courses ready to knit, the one whose yarn has the fewest faces
  // left goes first (a small branch is finished while the rest waits, so few
  // branches wait at once); off, the earlier yarn goes first.
  bool shortest_yarn_first = true;
  // While a branch waits beside the one being knit, course layouts pay this
  // much per slot of the waiting branch's imbalance between the beds. Each
  // weight is tried in turn while the schedule reaches a dead end
  // (Unsupported): a branch held nearer balanced gives a merge's roll room
  // on both beds, but costs transfers where nothing needs it.
  std::vector<double> branch_balance = {10.0, 100.0};
};

struct CourseStats {
  int stitches = 0;
  int transfers = 0;
  int transfer_passes = 0;
};

struct CompileResult {
  std::string text;              // the knitout program
  knitout::Statistics stats;     // from the proving simulation
  std::vector<CourseStats> courses;
  int yarns = 0;
  int bound_off = 0;             // loops bound off (columns that end inside the fabric, and ends)
  int min_needle = 0, max_needle = 0;
  double branch_balance = 0;     // the CompileOptions::branch_balance weight it was made with
};

// Schedules `mesh` (whose faces come from `lib`) for `profile`. The mesh must
// pass stitchmesh::check and be acyclic. Errors name the face (Where::face)
// that could not be scheduled, or the simulator's first error and the face
// that made its line; cancellation through `progress` gives Cancelled.
Expected<CompileResult> compile(const stitchmesh::StitchMesh& mesh, const stitchmesh::FaceLibrary& lib,
                                const knitout::MachineProfile& profile, const CompileOptions& options = {},
                                const Progress& progress = {});

}  // namespace knitd::schedule
