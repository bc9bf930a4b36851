// Editing an augmented stitch mesh (thesis 5.2): pure functions from a mesh
// and the face library to an edited copy, each refusing an illegal edit.
//
// Legality (thesis 5.2.1): every edit is made on a copy; the copy must then
// pass stitchmesh::check() and topological_order() (the DAG check). An edit
// that would make a dependency cycle is refused with an error naming the
// faces on the cycle (Figure 5.10); the input mesh is never changed. Face
// numbers in errors are the input mesh's (new faces an edit adds are named
// "new"), so a caller can point at them.
//
// What each edit is, in knitd's face library (data/faces/basic.json):
//
//   set_type      Type operation (Fig. 5.7e): swap the code face of some faces
//                 for another of the same family with identical edges
//                 (knit-r <-> purl-r <-> tuck-r <-> miss-r, cable -lr <-> -rl).
//                 Connections are untouched; the geometry face becomes the new
//                 code face's default.
//   reverse_row   Yarn reversal (Fig. 5.7d): the run of faces along one yarn
//                 from its yarn-in triangle to its yarn-out triangle (the
//                 "row" between two yarn ends) changes direction: every -r
//                 face becomes its -l twin and back, the yarn-in triangle at
//                 one end becomes a yarn-out triangle and the yarn-out
//                 triangle a yarn-in one (yarn-in-r <-> yarn-out-l, yarn-in-l
//                 <-> yarn-out-r: the same edge index carries the yarn), and
//                 every yarn connection of the run is turned round. Loop
//                 connections stay. A face with no such twin (a turn, whose
//                 yarn edges sit on one side) is refused by name. Reversing a
//                 yarn that climbs (a tube's spiral, where a course uses the
//                 loops of an earlier part of the same yarn) makes a cycle and
//                 is refused; a yarn that is one closed course of a tube (cut
//                 out with cut_yarn) reverses that course's knitting direction.
//                 (schedule::compile does not schedule such a course yet: it
//                 refuses a course that takes the live loops against the
//                 tube's direction, naming the face.)
//   insert_cable  Cable insertion (Fig. 5.7c): 2 (cable1x1) or 4 (cable2x2)
//                 faces of one course, consecutive along their yarn, each with
//                 one loop-out edge; their loops go into the cable's loop-in
//                 edges (left to right, as seen from outside) and the faces
//                 that used those loops take them from the cable's loop-out
//                 edges at the same places. The cable face has no yarn (yarn
//                 id 0) and sits on the first face's layer.
//   remove_cable  The inverse: the producer below each place feeds the
//                 consumer above it again and the cable face is deleted.
//   glue_yarn     G0 (Fig. 5.12): join two yarn ends. In knitd's library a
//                 yarn edge is never free (each yarn ends in a yarn-out
//                 triangle and starts from a yarn-in triangle), so "two free
//                 yarn edges" are the edges facing those triangles: `from` is
//                 the last face of one yarn (or its yarn-out triangle), `to`
//                 the first face of another (or its yarn-in triangle); both
//                 triangles are deleted and from's yarn-out edge feeds to's
//                 yarn-in edge. The joined yarn keeps from's yarn id. This is
//                 also Y0 (Merge) for knitd's triangles. Gluing the end of a
//                 later yarn to the start of an earlier one is Figure 5.10's
//                 cycle and is refused.
//   glue_loop     G1 (Fig. 5.12): a free loop-out edge feeds a free loop-in
//                 edge. Refused if either edge is not a free loop edge of the
//                 right direction, or if the loop would run into an earlier
//                 part of the fabric (a cycle).
//   cut_yarn      The reverse of Y0 (thesis: "one row can be broken into two
//                 rows by their reverse operations"): the yarn connection
//                 leaving `face` is cut; a yarn-out triangle ends the yarn after
//                 `face` and a yarn-in triangle starts a new yarn at the next
//                 face. The new yarn's id is one more than the cut yarn's and
//                 later yarn ids move up by one (the scheduler knits yarns in
//                 id order).
//
// Yarn and shape operations the thesis names but whose figures (5.7a/b, 5.8,
// 5.11) are lost, as far as the text defines them:
//   Y0 Merge      "merging two yarn-start/end triangle faces over a loop edge"
//                 forms a regular quad. The thesis's triangles carry a loop
//                 edge and a stitch; knitd's yarn-in/yarn-out triangles carry
//                 only a yarn edge, so the merge is glue_yarn (G0) and its
//                 inverse cut_yarn.
//   Y1 Turn/Cut   merging the triangles into a short-row (turn) face "based
//                 on the types of the remaining four edges", and its inverse.
//                 knitd's turn faces are pentagons with a tuck (turn-r/-l),
//                 not a merge of two triangles, so read by what they do: Cut
//                 removes a turn, leaving a yarn end and a yarn start
//                 (cut_turn; the proof of Theorem 5.1 uses it so), Turn
//                 joins an end and a start running the other way through a
//                 new turn tucked where the tracer's short rows tuck
//                 (join_turn).
//   Y2 Contract/Extend  "removing or adding a pair of yarn-start/end
//                 triangles can be used to add or remove a row": with knitd's
//                 stitchless triangles, read as adding a row (a new yarn
//                 between a new pair) on top of free loops, and removing a
//                 whole yarn that nothing is knit on (extend_row,
//                 contract_row below). Fig. 5.8a's Y2 also "introduces a small
//                 piece of yarn" inside the fabric, which with Y3 zips stitches
//                 in: insert_yarn and extract_yarn.
//   Y3, Y4        moving yarn-start/end triangles along the loop-wise and the
//                 yarn-wise direction. Y4 where a yarn end meets a yarn start
//                 (a break in a yarn) is move_yarn_break: the break moves
//                 along the yarn. Y4 for a lone yarn end is move_yarn_end:
//                 moving it along the yarn zips stitches in or out over the
//                 free loops below (Fig. 5.8's "zipper"). That also does
//                 what Theorem 5.1's proof asks of Y3 "Collapse" (move a
//                 yarn start toward its end until the yarn is gone) and
//                 "Expand" (the reverse). Y3, the loop-wise move, is read
//                 from Fig. 5.8's caption (Y2 "introduces a small piece of
//                 yarn", Y3 zips it in): zip_yarn_end moves the end of a
//                 yarn lying between two rows, each step splicing a stitch
//                 into a column (the column, loop-wise, gains or loses a
//                 stitch); insert_yarn / extract_yarn are the Y2 that makes
//                 and removes such a yarn inside the fabric.
//   S1, S5        "Split": the proof of Theorem 5.1 moves decreases to the top
//                 boundary by repeated S5 and increases to the bottom by
//                 repeated S1, so S5 moves a decrease up and S1 an increase
//                 down, loop-wise; "Split" read as the pentagon splitting into
//                 two quads while its neighbour across the single loop edge
//                 becomes the pentagon: move_decrease_up, move_increase_down
//                 (below). Their inverses (merging two quads back into a
//                 pentagon inside the fabric) are not implemented; at the
//                 boundary introduce_pentagon does it.
//   S2, S6        moving pentagons yarn-wise, along the course ("move
//                 pentagons along the loop-wise and yarn-wise direction", S1,
//                 S2, S5, S6; S1/S5 are loop-wise, so S2 moves an increase and
//                 S6 a decrease along the yarn, Fig. 5.8h "aligning the shape
//                 pentagons"): slide_pentagon. The pentagon and the knit
//                 face beside it trade places; the loop between them changes
//                 hands, every other loop stays where it was.
//   S0, S3, S4, S7  adding or removing a pentagon "and a vertex" at the
//                 boundary. The proofs use S3 "Elim-bottom" (an increase at
//                 the bottom goes) and S4 "Elim-top" (a decrease at the top
//                 goes); Theorem 5.1's proof also writes "S4 (Intro-bottom)"
//                 and "S0 (Elim-top)", so the labels are not consistent in
//                 the text. knitd reads: S3 and S4 eliminate_pentagon (the
//                 boundary course gains a stitch: a cast-on at the bottom, a
//                 free loop at the top), S0 and S7 their inverses
//                 introduce_pentagon (two boundary stitches become one
//                 pentagon: an increase over one cast-on at the bottom, a
//                 decrease under one free loop at the top).
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "core/asm/face_library.hpp"
#include "core/asm/stitch_mesh.hpp"
#include "core/common/expected.hpp"

namespace knitd::stitchmesh::edits {

Expected<StitchMesh> set_type(const StitchMesh& mesh, const FaceLibrary& lib, std::span<const FaceId> faces,
                              std::string_view code);

Expected<StitchMesh> reverse_row(const StitchMesh& mesh, const FaceLibrary& lib, FaceId face);

// `faces`: the 2 or 4 faces, in any order; `code` a cable face (family
// cable1x1 or cable2x2, e.g. "cable1x1-lr").
Expected<StitchMesh> insert_cable(const StitchMesh& mesh, const FaceLibrary& lib, std::span<const FaceId> faces,
                                  std::string_view code);
Expected<StitchMesh> remove_cable(const StitchMesh& mesh, const FaceLibrary& lib, FaceId cable);

Expected<StitchMesh> glue_yarn(const StitchMesh& mesh, const FaceLibrary& lib, FaceId from, FaceId to);
Expected<StitchMesh> glue_loop(const StitchMesh& mesh, const FaceLibrary& lib, FaceId from, std::uint32_t from_edge,
                               FaceId to, std::uint32_t to_edge);
Expected<StitchMesh> cut_yarn(const StitchMesh& mesh, const FaceLibrary& lib, FaceId face);

// Y4 for two yarns that meet (the end of one, after face `from` or its
// yarn-out triangle, and the start of another, at `to` or its yarn-in
// triangle, as cut_yarn leaves them): the break moves `by` faces along the
// yarn (forwards into the second yarn if positive, back into the first if
// negative): glue_yarn, then cut_yarn that many faces further. Face numbers
// change as those two edits change them (the triangles move to the end).
Expected<StitchMesh> move_yarn_break(const StitchMesh& mesh, const FaceLibrary& lib, FaceId from, FaceId to, int by);

// Y1 Cut ("Operation Y1 (Cut) can be used to remove any yarn-turn
// triangles"): the short-row turn `turn` goes; its yarn ends at the stitch
// before it (a yarn-out triangle) and a new yarn starts at the stitch after
// it (a yarn-in triangle; later yarn ids move up by one, as cut_yarn), and
// the loop it tucked on goes on to the face that used the turn's loop.
Expected<StitchMesh> cut_turn(const StitchMesh& mesh, const FaceLibrary& lib, FaceId turn);

// Y1 Turn, the inverse: the end of one yarn (`from`: its last stitch or
// yarn-out triangle) and the start of another running the other way (`to`:
// its first stitch or yarn-in triangle) join through a new turn face, which
// tucks on the next loop beyond the one the last stitch is knit through (as
// the tracer's rule 6.4 turns) and passes it on to the face that used it.
// The joined yarn keeps from's id (glue_yarn, Y0, then the turn between).
Expected<StitchMesh> join_turn(const StitchMesh& mesh, const FaceLibrary& lib, FaceId from, FaceId to);

// Y4 for a lone yarn end (thesis 5.2: "users can zipper in and out partial
// rows of yarn by moving yarn start or end faces"): the yarn-in or yarn-out
// triangle `face` moves `by` stitches along the yarn's direction. At a
// yarn's end, forwards (by > 0) knits new stitches on the next free loops
// of the course below (the loops after the one the last stitch is knit
// through, along the yarn that made them), backwards takes the last stitches
// out (their loops must be free; the loops they were knit through become
// free again); at a yarn's start the same, mirrored (backwards grows it).
// Refused where the next loop is in use or missing, or where a stitch to
// take out carries another face, naming it. New faces are added at the end.
Expected<StitchMesh> move_yarn_end(const StitchMesh& mesh, const FaceLibrary& lib, FaceId face, int by);

// Y3 (a yarn end moved loop-wise, Fig. 5.8b-d's "zipper" between two rows):
// the yarn-in or yarn-out triangle `face` of a yarn whose stitches lie
// between two rows moves `by` stitches along the yarn's direction. Growing
// knits a new stitch through the next loop of the course below (as
// move_yarn_end) and the face that used that loop is knit through the new
// stitch's loop instead: its column gains a stitch. Shrinking takes the end
// stitch out of its column (the loop it was knit through goes on to the face
// above). Refused where that loop is free (move_yarn_end zips over free
// loops) or missing, and at the yarn's last stitch (extract_yarn).
Expected<StitchMesh> zip_yarn_end(const StitchMesh& mesh, const FaceLibrary& lib, FaceId face, int by);

// Y2 Extend inside the fabric (Fig. 5.8a: a small piece of yarn introduced):
// a new yarn of one knit stitch, between a yarn-in and a yarn-out triangle,
// spliced into the column above `face` (a stitch whose one loop is in use):
// the new stitch is knit through face's loop and the face above is knit
// through the new stitch's. The new yarn runs the way `face`'s does; its id
// is the highest plus one. zip_yarn_end then widens it.
Expected<StitchMesh> insert_yarn(const StitchMesh& mesh, const FaceLibrary& lib, FaceId face);

// Y2 Contract inside the fabric, the inverse: the yarn through `face`, one
// plain stitch between two rows, goes; the loop it was knit through goes on
// to the face above. Refused naming the face for a longer yarn or a stitch
// not between two rows.
Expected<StitchMesh> extract_yarn(const StitchMesh& mesh, const FaceLibrary& lib, FaceId face);

// Y2 Extend (reconstructed from "adding a pair of yarn-start/end triangles
// can be used to add a row"): a new yarn knits one row on top of `faces`
// (any order; consecutive along one yarn, each with one free loop-out edge,
// all running the same way): a yarn-in triangle, one knit face above each
// face in the yarn's order, a yarn-out triangle. The new yarn's id is the
// highest plus one; the new faces are added at the end in yarn order.
Expected<StitchMesh> extend_row(const StitchMesh& mesh, const FaceLibrary& lib, std::span<const FaceId> faces);

// Y2 Contract: removes the yarn through `face` (its triangles and stitches)
// when none of its loops is used by another face (a row with nothing above
// it); the loops it used become free. Refused naming the face whose loop is
// in use.
Expected<StitchMesh> contract_row(const StitchMesh& mesh, const FaceLibrary& lib, FaceId face);

// S5 (decrease "Split", moving a decrease pentagon up loop-wise): the
// decrease splits into two knit quads (itself, taking the first of its two
// loops in slot order, and a new face after it along the yarn taking the
// second), and the knit face above it, which used its loop, becomes the
// decrease taking both quads' loops. The course gains a stitch; the loop
// counts above are unchanged. Refused at the top boundary (nothing above) or
// when the face above is not a knit face running the same way.
Expected<StitchMesh> move_decrease_up(const StitchMesh& mesh, const FaceLibrary& lib, FaceId decrease);

// S1 (increase "Split", moving an increase pentagon down loop-wise): the
// increase splits into two knit quads (itself, feeding the first of its two
// loops' consumers, and a new face after it along the yarn feeding the
// second), and the knit face below it becomes the increase feeding both.
// Refused at the bottom boundary (a cast-on below) or when the face below is
// not a knit face running the same way.
Expected<StitchMesh> move_increase_down(const StitchMesh& mesh, const FaceLibrary& lib, FaceId increase);

// S2 (an increase) and S6 (a decrease) moved one face along the course:
// `step` +1 toward the yarn's next face, -1 toward its previous one, which
// must be a knit face running the same way. The two faces trade places: the
// pentagon becomes a knit quad keeping its far loop, the neighbour becomes
// the pentagon taking the near loop and its own. Loop and face counts do not
// change. Refused at a yarn end or next to any other kind of face.
Expected<StitchMesh> slide_pentagon(const StitchMesh& mesh, const FaceLibrary& lib, FaceId pentagon, int step);

// S4 (a decrease at the top boundary: nothing uses its loop) and S3 (an
// increase at the bottom: its loop comes from a cast-on) eliminated: the
// pentagon becomes two knit quads in yarn order (itself and a new face after
// it along its yarn), the first taking its first loop, the second its second;
// at the bottom a new cast-on after the old one along the cast-on yarn feeds
// the second quad. The boundary course gains a stitch. Refused inside the
// fabric (move the pentagon out first with S5 / S1), naming the face that
// holds it there.
Expected<StitchMesh> eliminate_pentagon(const StitchMesh& mesh, const FaceLibrary& lib, FaceId pentagon);

// S7 ("decrease", two knit faces at the top boundary, `face` and the next
// along its yarn, both with free loops) and S0 ("increase", two knit faces
// on two consecutive cast-ons) introduced: the two faces become one pentagon
// (`face`; the next face is deleted, and at the bottom the second cast-on
// too), the inverse of eliminate_pentagon. Face numbers after the deleted
// faces move down.
Expected<StitchMesh> introduce_pentagon(const StitchMesh& mesh, const FaceLibrary& lib, FaceId face,
                                        std::string_view family);

// The legality check every edit ends with, for callers that build their own
// candidate: check() must be empty and topological_order() must succeed.
// `what` starts the error message (e.g. "glue-yarn"). `origin[i]` is the
// input face a candidate face came from (-1 for a new face); empty means the
// identity. A refusal names the shortest cycle through the first of the
// `focus` faces (the faces the edit touched) that is on one, else any cycle.
// Returns the candidate.
Expected<StitchMesh> legal(StitchMesh candidate, const FaceLibrary& lib, std::string_view what,
                           const std::vector<std::int64_t>& origin = {}, const std::vector<FaceId>& focus = {});

}  // namespace knitd::stitchmesh::edits
