#include "core/remesh/trim.hpp"

#include "core/remesh/point_grid.hpp"

namespace knitd::remesh {

void trim_knit_part(const mesh::TriMesh& m, const std::vector<double>& from_rows, double level,
                    const std::vector<OpenMesh::Vec3d>& added, double node_spacing, std::vector<char>& knit) {
  if (added.empty()) return;
  PointGrid near_added(level > 0 ? level : 1.0);
  for (const auto& p : added) near_added.add(p);
  for (std::size_t v = 0; v < knit.size(); ++v) {
    if (knit[v] || !(from_rows[v] < level)) continue;
    const auto x = m.point(m.vertex_handle(static_cast<int>(v)));
    const int i = near_added.nearest(x, {1, 2});
    if (i >= 0 && from_rows[v] + (added[i] - x).norm() <= level + 0.5 * node_spacing) knit[v] = 1;
  }
}

void trim_cut_off_parts(const mesh::TriMesh& m, const FaceCorners& corners, const std::vector<int>& row_faces,
                        std::vector<char>& knit) {
  const std::size_t n = knit.size();
  std::vector<char> reached(n, 0);
  std::vector<int> stack;
  for (int f : row_faces)
    for (int v : corners[f])
      if (!knit[v] && !reached[v]) reached[v] = 1, stack.push_back(v);
  while (!stack.empty()) {
    const int v = stack.back();
    stack.pop_back();
    for (auto wh : m.vv_range(m.vertex_handle(v)))
      if (!knit[wh.idx()] && !reached[wh.idx()]) reached[wh.idx()] = 1, stack.push_back(wh.idx());
  }
  for (std::size_t v = 0; v < n; ++v)
    if (!reached[v]) knit[v] = 1;
}

std::vector<double> trimmed_distance(const std::vector<double>& dist, const std::vector<char>& knit, double below) {
  std::vector<double> out = dist;
  for (std::size_t v = 0; v < out.size() && v < knit.size(); ++v)
    if (knit[v]) out[v] = below;
  return out;
}

}  // namespace knitd::remesh
