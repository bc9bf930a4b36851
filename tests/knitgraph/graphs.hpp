// Small knit graphs shared by the tests.
#pragma once

#include <algorithm>
#include <cmath>

#include "core/knitgraph/knitgraph.hpp"

namespace knitd::test {

// A tube of `rows` cycles of `around` nodes, nodes one stitch apart: row edges
// go around each cycle, column edges go up one row, time = row index.
inline knitgraph::KnitGraph tube(int around, int rows, double w = 3.66, double h = 1.73) {
  knitgraph::KnitGraph g;
  g.stitch_width_mm = w;
  g.stitch_height_mm = h;
  const double radius = w / (2 * std::sin(M_PI / around));
  for (int r = 0; r < rows; ++r)
    for (int i = 0; i < around; ++i) {
      double a = 2 * M_PI * i / around;
      g.nodes.push_back({{radius * std::cos(a), radius * std::sin(a), 2 * h * r}, -1, {}, static_cast<double>(r)});
    }
  auto id = [&](int r, int i) { return r * around + (i % around); };
  for (int r = 0; r < rows; ++r)
    for (int i = 0; i < around; ++i) {
      g.rows.push_back({id(r, i), id(r, i + 1)});
      if (r + 1 < rows) g.columns.push_back({id(r, i), id(r + 1, i)});
    }
  return g;
}

// A tube of three rows with a short row of three nodes between rows 1 and 2:
// row 2's nodes 13-15 sit on the short row instead of on row 1.
inline knitgraph::KnitGraph tube_with_short_row() {
  knitgraph::KnitGraph g = tube(6, 3);
  const int base = static_cast<int>(g.nodes.size());
  for (int i = 0; i < 3; ++i) {
    auto p = g.nodes[7 + i].position;
    p[2] += 1.73;
    g.nodes.push_back({p, -1, {}, 1.5});
  }
  g.rows.push_back({base, base + 1});
  g.rows.push_back({base + 1, base + 2});
  std::erase_if(g.columns, [](const knitgraph::Edge& e) { return e.from >= 7 && e.from <= 9 && e.to == e.from + 6; });
  for (int i = 0; i < 3; ++i) {
    g.columns.push_back({7 + i, base + i});
    g.columns.push_back({base + i, 13 + i});
  }
  return g;
}

}  // namespace knitd::test
