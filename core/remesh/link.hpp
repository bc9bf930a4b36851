// Linking two rows of knit-graph nodes with column edges (thesis 6.1.1):
// an optimal matching in the manner of dynamic time warping (Berndt and
// Clifford 1994) whose steps are 1-1 links, 1-2 links (an increase: one node
// feeds two) and 2-1 links (a decrease: two nodes feed one), minimising the
// sum of squared link lengths. Each node ends with one or two links, so the
// result meets the degree limits of Property 6.3.
#pragma once

#include <functional>
#include <vector>

#include <OpenMesh/Core/Geometry/VectorT.hh>

namespace knitd::remesh {

// Per-node flags for the linkers (bits of one char per node of `active`).
// kOneLink: the node gets one link only (the ends of a short row may not
// feed an increase, Property 6.4; nor may a loop a turn tucks on, whose
// column the tracer needs single). kTucked: a short row's turn tucks on the
// node's loop (the tracer's rule 6.4), so its needle holds two loops; two
// such nodes may not feed one decrease, which would stack four loops on a
// needle (more than the Kniterate holds). kTucked implies kOneLink.
inline constexpr char kOneLink = 1;
inline constexpr char kTucked = 2 | kOneLink;

struct Link {
  int from = 0;  // index in the earlier row
  int to = 0;    // index in the later row
};

// Links two cycles of nodes (both in row order, same orientation). Needs
// both non-empty and neither more than twice the other in size; returns an
// empty list otherwise. Tries rotations of `next` near the node closest to
// active[0] and keeps the cheapest. `flags` (if given, one per node of
// `active`: kOneLink, kTucked) limit each node's links.
std::vector<Link> link_cycles(const std::vector<OpenMesh::Vec3d>& active, const std::vector<OpenMesh::Vec3d>& next,
                              const std::vector<char>& flags = {});

// link_cycles onto a cycle of `count` nodes (`next(c)`: the positions of a
// cycle of c nodes), or where `flags` leave that no links (a row that must
// decrease beside nodes that may not share a decrease), onto cycles of one,
// two, ... up to `max_extra` more nodes, calling `next` in that order and
// stopping at the first that links. Returns the node count linked to with
// its links; links empty when none of those links.
struct CountedLinks {
  int count = 0;
  std::vector<Link> links;
};
CountedLinks link_cycles_with_room(const std::vector<OpenMesh::Vec3d>& active,
                                   const std::function<std::vector<OpenMesh::Vec3d>(int)>& next, int count,
                                   int max_extra, const std::vector<char>& flags);

// Links two chains (an arc of an active row and the short row above it),
// both in row order: the first nodes to each other and the last to each
// other 1-1 (Property 6.4: a short row's ends have one column in), the rest
// as link_cycles does. Needs at least two nodes in each; empty when the
// nodes between the ends cannot be linked within the 1-2 / 2-1 limits.
std::vector<Link> link_chains(const std::vector<OpenMesh::Vec3d>& active, const std::vector<OpenMesh::Vec3d>& next,
                              const std::vector<char>& flags = {});

}  // namespace knitd::remesh
