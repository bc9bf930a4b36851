// The public smobj editor's text format (.smobj, github.com/textiles-lab/smobj),
// written and read; the mapping is documented in core/asm/README.md.
//
//   L <name> <edge labels>   face types: a name and one label per edge,
//                            counter-clockwise: "-l"/"+l" loop in/out,
//                            "-y"/"+y" yarn in/out, "x" no resource
//   v <x> <y> <z>            vertices
//   f <v1> <v2> ...          faces, 1-based vertex indices
//   T <t>                    the face's type, 1-based into the L lines
//   N <n>                    source line (knitd writes 0)
//   e <fa>/<ea> <fb>/-<eb>   a connection, 1-based face/edge; knitd writes
//                            the out edge first and the in edge negated
//
// knitd's faces are written under the smobj illustration library's names
// where the edges agree (knit-r is "knit+", yarn-in-l is "in-", ...), else
// under knitd's own keys, with smobj's "X" edge-label suffix. Per face a
// comment "#knitd yarn <y> layer <l> geometry <key> stitches <s...>" keeps
// what smobj has no place for; smobj's loader skips comments.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "core/asm/face_library.hpp"
#include "core/asm/stitch_mesh.hpp"
#include "core/common/expected.hpp"

namespace knitd::stitchmesh {

std::string write_smobj(const StitchMesh& mesh, const FaceLibrary& lib);

// Reads a .smobj file whose face types the library knows (by knitd key or by
// the smobj names above); an unknown face type, edge labels that disagree
// with the library's face, a bad index or a connection between two in (or
// two out) edges is an error naming the line. Without "#knitd" comments,
// yarn ids are numbered 1.. along the yarns from each yarn-in face, layer 0.
// Hint, order, unit and checkpoint lines (h, o, t, I, U, c, vt, tex, l,
// xfer) are skipped.
Expected<StitchMesh> read_smobj(std::string_view text, const FaceLibrary& lib, std::string_view source = {});

// The geometry faces of the code faces `keys` (all used ones when written
// for a mesh: see write_sf_for) in smobj's face-library format (.sf), under
// the names and edge labels write_smobj uses, so smobj's tools can draw
// every face of an exported pattern: "face NAME", one "edge (u,v) LABEL" per
// edge, one "yarn [e:t,depth] (u,v,depth)... [e:t,depth]" per spline (ends
// on edge e at t along it; depth in yarn thicknesses as in knitd's library).
std::string write_sf(const FaceLibrary& lib, const std::vector<std::string>& keys);
std::string write_sf_for(const StitchMesh& mesh, const FaceLibrary& lib);

// The smobj name knitd writes for a code face key, and back (empty: none).
std::string smobj_name(std::string_view knitd_key);
std::string knitd_key_for_smobj(std::string_view smobj_name);

}  // namespace knitd::stitchmesh
