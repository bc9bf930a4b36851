// core/knitgraph: the knit graph of thesis 6.1.1 and checks of its properties.
//
// A KnitGraph has nodes (each stands for two stacked stitches) with a place on
// the mesh and in 3D, directed row (yarn-wise) edges and directed column
// (loop-wise) edges. check_properties() tests thesis Properties 6.1-6.8 and
// names the nodes that break each one.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "core/common/expected.hpp"

namespace knitd::knitgraph {

struct Node {
  std::array<double, 3> position{};  // millimetres
  int face = -1;                     // mesh face holding the node, -1 if unknown
  std::array<double, 3> bary{};      // barycentric coordinates in that face
  double time = 0;                   // the time function at the node
};

struct Edge {
  int from = 0;
  int to = 0;
  friend bool operator==(const Edge&, const Edge&) = default;
};

struct KnitGraph {
  std::vector<Node> nodes;
  std::vector<Edge> rows;     // directed yarn-wise edges
  std::vector<Edge> columns;  // directed loop-wise edges, earlier row to later row
  double stitch_width_mm = 0;   // l_r
  double stitch_height_mm = 0;  // l_c (column edges target 2 l_c)
};

struct Violation {
  std::string property;    // "6.1" .. "6.8", or "structure"
  std::vector<int> nodes;  // the nodes that break it
  std::string message;
};

struct CheckOptions {
  // Property 6.7: a row edge's two ends may differ in time by at most this
  // fraction of the median time step along column edges.
  double row_time_tolerance = 0.5;
  // Property 6.8: an edge is "close" to its target length within this fraction.
  double length_tolerance = 0.10;
  // Property 6.8 holds when at least this fraction of row edges and of column
  // edges are close. 0 disables the 6.8 check (statistics are still given).
  double min_close_fraction = 0.0;
  std::size_t max_violations_per_property = 50;
};

// Each check returns the violations it finds (empty = the property holds).
std::vector<Violation> check_structure(const KnitGraph& g);  // indices valid, no self loops or duplicates
std::vector<Violation> check_consistently_oriented(const KnitGraph& g);  // 6.1
std::vector<Violation> check_helix_free(const KnitGraph& g);             // 6.2
std::vector<Violation> check_node_degree(const KnitGraph& g);            // 6.3
std::vector<Violation> check_simple_short_rows(const KnitGraph& g);      // 6.4
std::vector<Violation> check_simple_splits_merges(const KnitGraph& g);   // 6.5
std::vector<Violation> check_feasible_splits_merges(const KnitGraph& g); // 6.6
std::vector<Violation> check_time_aligned(const KnitGraph& g, double row_time_tolerance);  // 6.7

struct LengthStats {
  std::size_t count = 0;
  double target = 0;
  double mean_relative_error = 0;   // mean |len - target| / target
  double max_relative_error = 0;
  double within_tolerance = 0;      // fraction of edges within CheckOptions::length_tolerance
};
struct EdgeLengthStats {
  LengthStats rows;     // target l_r
  LengthStats columns;  // target 2 l_c
};
// Lengths are straight-line distances between node positions: edges are
// about a stitch long, where surface and chord distance differ by far less
// than the 10% the quality goal allows.
EdgeLengthStats edge_length_stats(const KnitGraph& g, double tolerance = 0.10);

// The straight distance between an edge's two nodes, in millimetres. The
// edge must name nodes of `g`.
double edge_length(const KnitGraph& g, const Edge& e);

std::vector<Violation> check_low_stretch(const KnitGraph& g, double tolerance, double min_close_fraction);  // 6.8

// All of the above, structure first (the others assume valid indices).
std::vector<Violation> check_properties(const KnitGraph& g, const CheckOptions& options = {});

// The documented JSON format (docs in core/knitgraph/README.md).
std::string to_json(const KnitGraph& g);
Expected<KnitGraph> from_json(std::string_view text, std::string_view source = {});

}  // namespace knitd::knitgraph
