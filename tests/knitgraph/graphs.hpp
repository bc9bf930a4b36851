// Small knit graphs shared by the tests.
#pragma once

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

}  // namespace knitd::test
