// Previews of a job: pictures of the stitch pattern on the mesh, the
// needle-bed timeline of a knitout program, and the yarn-level geometry in 3D.
//
// Every function takes data and returns bytes; none reads or writes files.
// Everything is rendered on the CPU (Cairo for SVG and PNG, tinygltf for
// glTF); no display or GPU is needed. Same input and options give
// byte-identical output. Bad input (an empty mesh, non-finite vertices, a
// program the simulator rejects) gives an Error naming the face or line.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/asm/face_library.hpp"
#include "core/asm/stitch_mesh.hpp"
#include "core/asm/yarn_geometry.hpp"
#include "core/common/expected.hpp"
#include "core/knitout/machine_profile.hpp"
#include "core/knitout/program.hpp"

namespace knitd::preview {

// A labelled region of a picture: what it shows ("face knit", "op op-xfer",
// "row transfer") with a hover text, and its bounding box in pixels.
struct DrawnMark {
  std::string kind;
  std::string title;
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;
};

// --- the stitch pattern on the mesh ------------------------------------------

struct PatternOptions {
  int panel_px = 600;    // each of the three views is panel_px x panel_px
  int legend_px = 96;    // height of the legend strip under the views
  int margin_px = 28;    // space round the drawing inside each panel (the title sits in it)
  double back_fade = 0.65;  // how far back faces are blended toward the background (0..1)
};

// The three views side by side, (3 * panel_px) x (panel_px + legend_px)
// pixels, as SVG and as PNG, both drawn by Cairo from the same code, and the
// marks: one per face per view, in drawing order, of kind "face <k>[ back]"
// (k: knit, purl, increase, decrease, turn, or the code's family such as tuck,
// miss, yarn-in; "back" when seen from behind) titled "face <index> <code>,
// yarn <y>, knitting order <i> of <n>".
struct PatternViews {
  std::string svg;
  std::string png;
  std::vector<DrawnMark> marks;
};

// Draws the stitch mesh from the front (looking down -z, y up), the side
// (looking down -x) and the top (looking down -y), orthographic, all at one
// scale, faces painted far to near and faces seen from behind faded toward
// the background. Fill colour is knitting time: a face's position along its
// yarn (yarns in id order, faces followed yarn edge to yarn edge; faces on no
// yarn last, in mesh order) over the face count, through the viridis
// colormap (dark violet first, yellow last). Increases are outlined in red,
// decreases in magenta, turn faces (short-row ends) in cyan, short rows (on a
// yarn that mostly runs one way round, the faces knit the other way: a short
// row's way back) in orange; purl faces are darker and hatched. A legend explains it and gives the face counts.
// Errors: an empty mesh; a face with fewer than three vertices or a
// non-finite coordinate (names the face and vertex).
Expected<PatternViews> render_pattern(const stitchmesh::StitchMesh& mesh, const stitchmesh::FaceLibrary& lib,
                                      const PatternOptions& options = {});

// --- the needle-bed timeline of a program -------------------------------------

enum class BedLayout : std::uint8_t {
  SideBySide,   // front bed needles on the left half, back bed on the right
  Interleaved,  // one column pair per needle: f<i> then b<i>
};

struct TimelineOptions {
  BedLayout layout = BedLayout::SideBySide;
  double needle_px = 8;     // width of one needle column
  double row_px = 8;        // height of one pass row (shrunk to fit max_height_px)
  double max_height_px = 20000;
  bool allow_errors = false;  // draw programs the simulator finds errors in
  bool png = false;           // also encode the picture as PNG
};

struct TimelineViews {
  std::string svg;
  std::string png;  // only with TimelineOptions::png
  double width = 0, height = 0;  // pixels
  // One mark per operation, of kind "op op-<name>" (knit, tuck, split, xfer,
  // drop, amiss, miss, rack, in, out, inhook, ..., x-other) titled
  // "line <n>: <the instruction>", and one per row of kind "row knit",
  // "row transfer", "row drop" or "row rack", in drawing order.
  std::vector<DrawnMark> marks;
  std::string summary;  // the summary strip's text
};

// The program as a picture of the instruction timeline (thesis Figure 7.3):
// time runs down, one row per carriage pass (the simulator's pass model,
// core/knitout/simulator.hpp) and one thin row per rack; needles run across,
// front and back bed. Each operation is drawn in its needle column in its
// kind's colour: knit (blue), tuck (orange), split (purple), xfer (green,
// with a line to its target needle), drop (red), amiss (dark red), miss
// (grey); rack as a dashed line across both beds labelled with the racking;
// carrier operations, stitch settings, pause and x-* as squares in a gutter on
// the left. A direction arrow per knitting pass, a legend, and a summary strip
// with the simulator's Statistics (passes by kind, transfers, racks, needles,
// lines, machine time, yarn length). SVG always, PNG on request.
// Errors: a program the simulator reports errors in (the first one, with its
// line), unless allow_errors; a program with no operations.
Expected<TimelineViews> render_timeline(const knitout::Program& program, const knitout::MachineProfile& profile,
                                        const TimelineOptions& options = {});

// --- yarn-level geometry --------------------------------------------------------

enum class YarnStyle : std::uint8_t {
  Lines,  // one LINES primitive per yarn (a segment per pair of polyline points)
  Tubes,  // one TRIANGLES primitive per yarn: tubes of tube_radius_mm with normals
};

struct GlbOptions {
  YarnStyle style = YarnStyle::Lines;
  double tube_radius_mm = 0.25;
  int tube_sides = 6;
};

// The yarn polylines as binary glTF 2.0 (.glb): one node and mesh per yarn
// (named "yarn<N>", in yarn id order) with one primitive, and one material per
// yarn with its own base colour from a qualitative palette. Positions are in
// millimetres as floats. Errors: no polyline with two or more points; a
// non-finite point (names the face).
Expected<std::string> yarn_glb(const std::vector<stitchmesh::YarnPolyline>& lines, const GlbOptions& options = {});

}  // namespace knitd::preview
