// The face libraries of the augmented stitch mesh (thesis 5.1): code faces
// (edge resources and a knitout fragment in pre/main/post parts, thesis
// 7.3.1) and geometry faces (edge positions and yarn splines).
//
// Both are data: JSON files in data/faces/ (format in data/faces/README.md),
// compiled into the library and extendable from a directory at run time, so a
// new face needs no recompiling. A code face names its default geometry face;
// check_library() verifies each pair agrees on edges, which the thesis notes
// its own system lacked.
//
// Edges run counter-clockwise round the face seen from the outside of the
// fabric, loops entering at the bottom and leaving at the top. Every code
// face exists in two yarn directions: "-r" faces carry yarn rightwards (seen
// from outside), "-l" faces leftwards.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/common/expected.hpp"

namespace knitd::stitchmesh {

enum class EdgeDir : std::uint8_t { None, In, Out };      // a boundary edge has None
enum class EdgeType : std::uint8_t { None, Loop, Yarn };

const char* to_string(EdgeDir d);
const char* to_string(EdgeType t);

// A code-face edge: the resource it carries. `loc` is the local needle of a
// loop edge, in stitch steps to the right of the face's own needle (0); two
// loop edges with one loc are loops stacked on that needle.
struct CodeEdge {
  EdgeDir dir = EdgeDir::None;
  EdgeType type = EdgeType::None;
  int loc = 0;
};

// Yarn direction of a face relative to the fabric seen from outside.
enum class YarnDir : std::uint8_t { Right, Left, None };

// A code face. The fragment lines use placeholders the scheduler fills in:
//   D / ~D    the carriage direction of the face's yarn on its bed, and its reverse
//   n<k>      the needle k stitch steps to the right of the face's needle (n0, n1, n-1)
//   o<k>      the needle across from n<k> on the other bed
//   Y         the face's yarn carrier
// Operations: knit, tuck, miss, split, xfer, drop, in, out. Racking is not
// written: the expander racks for each xfer and returns to racking 0.
struct CodeFace {
  std::string key;
  std::string description;
  std::string geometry;          // default geometry face key
  std::string family;            // edge-compatible group for type edits ("quad", "increase", ...)
  YarnDir yarn = YarnDir::None;
  std::vector<CodeEdge> edges;   // counter-clockwise
  std::vector<std::string> pre, main, post;
  // A loop-in edge whose loop must lie on top where it is stacked with
  // another loop-in edge of the same loc (a leaning decrease: the loop on top
  // is the one moved onto its neighbour's needle); -1 for no order.
  int on_top = -1;
};

// A geometry-face edge: the 2D position of its source vertex in the face's
// template polygon, and its resource (which must match the code face's).
struct GeometryEdge {
  std::array<double, 2> at{};
  EdgeDir dir = EdgeDir::None;
  EdgeType type = EdgeType::None;
};

// A yarn spline: control points (u, v, depth) in the template polygon, the
// first and last on its edges; depth is along the outward normal, in units of
// the yarn's thickness.
using YarnSpline = std::vector<std::array<double, 3>>;

struct GeometryFace {
  std::string key;
  std::vector<GeometryEdge> edges;
  std::vector<YarnSpline> yarns;
};

struct FaceLibrary {
  std::map<std::string, CodeFace, std::less<>> code;
  std::map<std::string, GeometryFace, std::less<>> geometry;

  const CodeFace* find_code(std::string_view key) const;
  const GeometryFace* find_geometry(std::string_view key) const;
};

// Adds the faces of one JSON document (a face file: {"code": [...],
// "geometry": [...]}) to `lib`; a face with an existing key replaces it.
// Errors name the file and the face.
Expected<int> add_faces(FaceLibrary& lib, std::string_view json_text, std::string_view source);

// The faces compiled in from data/faces/*.json.
const FaceLibrary& builtin_library();

// Problems with the library as a whole: unknown geometry keys, a code face
// and its geometry face disagreeing on edge count, type or direction, bad
// fragment lines (unknown operation or placeholder), loops with no loc, yarn
// direction inconsistent with the yarn edges. Empty when all is well.
std::vector<Error> check_library(const FaceLibrary& lib);

// Counts of a face's edges by resource.
struct EdgeCounts {
  int loop_in = 0, loop_out = 0, yarn_in = 0, yarn_out = 0;
};
EdgeCounts count_edges(const CodeFace& face);

// Two code faces are edge-compatible (a type edit may swap them) when they
// have the same edges in the same order; loop locs may differ by one shift
// for all loop-in edges and one for all loop-out edges (the same loops, the
// face's own needle elsewhere among them: an increase's new loop on either side).
bool edge_compatible(const CodeFace& a, const CodeFace& b);

}  // namespace knitd::stitchmesh
