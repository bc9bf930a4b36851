// The augmented stitch mesh (thesis 5.1): knitd's machine-independent
// pattern. ASM = (M, G, C, L): faces with a polygon, a code face, a geometry
// face and a layer, and connections between face edges; G and C are the
// FaceLibrary, L is `layers`.
//
// A connection joins an out edge of one face to an in edge of another with
// the same resource type, so connections induce a directed graph on faces;
// a valid ASM is acyclic (no loop consumed before it is made, no closed yarn).
// Faces need not share vertices across a connection (thesis 5.1).
//
// JSON format "knitd-asm" (documented in core/asm/README.md):
//   {"format":"knitd-asm","version":1,"layers":1,
//    "faces":[{"code":"knit-r","geometry":"knit-r","layer":0,"yarn":1,
//              "stitches":[12],"vertices":[[x,y,z],...]}, ...],
//    "connections":[[from_face, from_edge, to_face, to_edge], ...]}
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "core/asm/face_library.hpp"
#include "core/common/expected.hpp"
#include "core/trace/traced_yarn.hpp"

namespace knitd::stitchmesh {

using FaceId = std::uint32_t;

struct Face {
  std::vector<std::array<double, 3>> vertices;  // counter-clockwise from outside, millimetres
  std::string code;                             // code face key
  std::string geometry;                         // geometry face key
  int layer = 0;
  std::uint32_t yarn = 0;                       // yarn id (0: a face with no yarn, e.g. a cable)
  std::vector<std::int32_t> stitches;           // traced stitches it makes (a turn makes two), if any
};

// Out edge `from_edge` of face `from` feeds in edge `to_edge` of face `to`.
struct Connection {
  FaceId from = 0;
  std::uint32_t from_edge = 0;
  FaceId to = 0;
  std::uint32_t to_edge = 0;
  bool operator==(const Connection&) const = default;
};

struct StitchMesh {
  std::vector<Face> faces;
  std::vector<Connection> connections;
  int layers = 1;
};

// Thesis 6.1.4: every traced stitch becomes a face by its type (start: a
// cast-on face; knit and end: knit; increase and decrease: pentagons; a tuck
// followed by a reversed miss on its loop: one turn face; other tucks and
// misses: tuck and miss faces), each yarn gets a yarn-in triangle before its
// first stitch and a yarn-out triangle after its last, and faces connect
// yarn-wise along each yarn and loop-wise along the stitches' links. Face
// polygons are placed from the stitch positions. Direction 'a' is rightwards.
// Precondition: trace::check(traced) is empty. Errors name the stitch.
Expected<StitchMesh> from_traced(const trace::TracedYarn& traced, const FaceLibrary& lib);

// The loop edges of `face` with direction `dir` in the slot order of traced
// stitches (trace::Stitch::in / out): the order its yarn meets them.
std::vector<std::uint32_t> loop_edges_in_slot_order(const CodeFace& face, EdgeDir dir);

// Structural problems: unknown code or geometry keys, a code face and its
// geometry face that differ in edge count, vertex counts that differ from the
// edge count, connections between edges of different type or the wrong
// direction, an edge in two connections, layers out of range. Each error
// names the face (Where::face) and the edge.
std::vector<Error> check(const StitchMesh& mesh, const FaceLibrary& lib);

// The directed-acyclic check by topological sort (Kahn). Returns the faces in
// an order where every face comes after the faces it depends on; if there is
// a dependency cycle, an error naming the faces on one cycle, in order.
Expected<std::vector<FaceId>> topological_order(const StitchMesh& mesh);

// The faces on one dependency cycle, in order, or empty when the mesh is a DAG.
std::vector<FaceId> find_cycle(const StitchMesh& mesh);

std::string write_json(const StitchMesh& mesh);
// Parses the JSON format; it checks the document's shape, not the mesh
// (use check() with a library for that).
Expected<StitchMesh> read_json(std::string_view text, std::string_view source = {});

struct MeshStats {
  std::size_t faces = 0, connections = 0, yarns = 0;
  std::size_t knit = 0, purl = 0, increases = 0, decreases = 0, turns = 0, tucks = 0, misses = 0, cables = 0;
};
MeshStats stats(const StitchMesh& mesh, const FaceLibrary& lib);

}  // namespace knitd::stitchmesh
