// Small knit graphs shared by the tests.
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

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

// A tube that widens by one stitch and narrows again: rows of 4, 5 and 4
// nodes (node 0 of the first row feeds two, nodes 1 and 2 of the middle row
// feed one); with `plain_ends`, a plain row of 4 below and above as well.
inline knitgraph::KnitGraph shaped_tube(bool plain_ends = false) {
  knitgraph::KnitGraph g;
  auto ring = [&](int n, double z) {
    int base = static_cast<int>(g.nodes.size());
    for (int i = 0; i < n; ++i)
      g.nodes.push_back({{10 * std::cos(2 * M_PI * i / n), 10 * std::sin(2 * M_PI * i / n), z}, -1, {}, z});
    for (int i = 0; i < n; ++i) g.rows.push_back({base + i, base + (i + 1) % n});
    return base;
  };
  const int z = plain_ends ? ring(4, -3.5) : -1;
  const int a = ring(4, 0), b = ring(5, 3.5), c = ring(4, 7);
  const int d = plain_ends ? ring(4, 10.5) : -1;
  if (plain_ends)
    for (int i = 0; i < 4; ++i) g.columns.push_back({z + i, a + i});
  for (const auto& e : std::vector<knitgraph::Edge>{{a + 0, b + 0}, {a + 0, b + 1}, {a + 1, b + 2}, {a + 2, b + 3}, {a + 3, b + 4},
                                                    {b + 0, c + 0}, {b + 1, c + 1}, {b + 2, c + 1}, {b + 3, c + 2}, {b + 4, c + 3}})
    g.columns.push_back(e);
  if (plain_ends)
    for (int i = 0; i < 4; ++i) g.columns.push_back({c + i, d + i});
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

// A tube of 12 nodes round whose three rows narrow to 9: the columns of row
// 2's nodes 4-6 end there (the top of a bump, a bind-off row inside the
// fabric), and rows 3-5 go round the other nine.
inline knitgraph::KnitGraph tube_with_ended_columns() {
  knitgraph::KnitGraph g = tube(12, 3);
  const std::vector<int> goes_on = {0, 1, 2, 3, 7, 8, 9, 10, 11};
  std::vector<int> below = goes_on;
  for (int r = 3; r < 6; ++r) {
    const int base = static_cast<int>(g.nodes.size());
    for (std::size_t i = 0; i < goes_on.size(); ++i) {
      auto p = g.nodes[goes_on[i]].position;
      p[2] = 2 * 1.73 * r;
      g.nodes.push_back({p, -1, {}, static_cast<double>(r)});
      g.columns.push_back({below[i] + (r == 3 ? 24 : 0), base + static_cast<int>(i)});
    }
    for (std::size_t i = 0; i < goes_on.size(); ++i)
      g.rows.push_back({base + static_cast<int>(i), base + static_cast<int>((i + 1) % goes_on.size())});
    for (std::size_t i = 0; i < goes_on.size(); ++i) below[i] = base + static_cast<int>(i);
  }
  return g;
}

}  // namespace knitd::test
