// A grid of cubic cells over points in space, for nearest-point lookups
// (the remesher's: mesh vertices near a point, nodes near a vertex).
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <functional>
#include <initializer_list>
#include <limits>
#include <unordered_map>
#include <vector>

#include "core/mesh/mesh.hpp"

namespace knitd::remesh {

// Points in a grid of cubic cells, for nearest-point lookups; a point's
// index is the order it was added in.
class PointGrid {
 public:
  explicit PointGrid(double cell_size) : size_(cell_size) {}
  // The mesh's vertices, each at its vertex index.
  PointGrid(const mesh::TriMesh& m, double cell_size) : size_(cell_size) {
    for (auto vh : m.vertices()) add(m.point(vh));
  }
  void add(const OpenMesh::Vec3d& p) {
    cells_[cell(p)].push_back(static_cast<int>(points_.size()));
    points_.push_back(p);
  }
  // The point nearest q among those in the cells within `rings` cells of
  // q's, for each ring size in turn until one holds a point; -1 if none does.
  int nearest(const OpenMesh::Vec3d& q, std::initializer_list<long> rings = {1, 2, 4, 8, 16, 32}) const {
    int best = -1;
    double bd = std::numeric_limits<double>::infinity();
    const auto c = cell(q);
    for (long r : rings) {
      for (long x = c[0] - r; x <= c[0] + r; ++x)
        for (long y = c[1] - r; y <= c[1] + r; ++y)
          for (long z = c[2] - r; z <= c[2] + r; ++z) {
            auto it = cells_.find({x, y, z});
            if (it == cells_.end()) continue;
            for (int v : it->second)
              if (const double dd = (points_[v] - q).sqrnorm(); dd < bd) bd = dd, best = v;
          }
      if (best >= 0) break;
    }
    return best;
  }

 private:
  std::array<long, 3> cell(const OpenMesh::Vec3d& p) const {
    return {static_cast<long>(std::floor(p[0] / size_)), static_cast<long>(std::floor(p[1] / size_)),
            static_cast<long>(std::floor(p[2] / size_))};
  }
  // Hashed, not ordered: a lookup visits up to 5^3 cells, and the ordered
  // map's were a sixth of the incremental remesh's time.
  struct CellHash {
    std::size_t operator()(const std::array<long, 3>& c) const {
      std::size_t h = std::hash<long>{}(c[0]);
      for (int k = 1; k < 3; ++k) h = h * 1000003u ^ std::hash<long>{}(c[k]);
      return h;
    }
  };
  double size_;
  std::vector<OpenMesh::Vec3d> points_;
  std::unordered_map<std::array<long, 3>, std::vector<int>, CellHash> cells_;
};

}  // namespace knitd::remesh
