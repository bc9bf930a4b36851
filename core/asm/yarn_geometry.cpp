#include "core/asm/yarn_geometry.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include <Eigen/Dense>

namespace knitd::stitchmesh {

namespace {

using Vec3 = std::array<double, 3>;

Vec3 catmull_rom(const Vec3& p0, const Vec3& p1, const Vec3& p2, const Vec3& p3, double t) {
  const double t2 = t * t, t3 = t2 * t;
  Vec3 r{};
  for (int k = 0; k < 3; ++k)
    r[k] = 0.5 * (2 * p1[k] + (-p0[k] + p2[k]) * t + (2 * p0[k] - 5 * p1[k] + 4 * p2[k] - p3[k]) * t2 +
                  (-p0[k] + 3 * p1[k] - 3 * p2[k] + p3[k]) * t3);
  return r;
}

}  // namespace

Expected<std::vector<YarnPolyline>> yarn_polylines(const StitchMesh& mesh, const FaceLibrary& lib,
                                                   const YarnGeometryOptions& options) {
  std::vector<YarnPolyline> out;
  const int samples = std::clamp(options.samples_per_segment, 1, 64);
  for (std::size_t fi = 0; fi < mesh.faces.size(); ++fi) {
    const Face& f = mesh.faces[fi];
    const GeometryFace* g = lib.find_geometry(f.geometry);
    Where w;
    w.face = static_cast<std::int64_t>(fi);
    if (!g) return make_error(ErrorCode::InvalidArgument, "unknown geometry face '" + f.geometry + "'", w);
    if (g->yarns.empty()) continue;
    if (g->edges.size() != f.vertices.size() || f.vertices.size() < 3)
      return make_error(ErrorCode::InvalidArgument,
                        std::to_string(f.vertices.size()) + " vertices for geometry face '" +
                            g->key + "' with " + std::to_string(g->edges.size()) + " edges", w);
    // Least-squares affine map [u v 1] -> xyz.
    const auto m = static_cast<Eigen::Index>(f.vertices.size());
    Eigen::MatrixXd a(m, 3), b(m, 3);
    for (Eigen::Index i = 0; i < m; ++i) {
      const auto& v = f.vertices[static_cast<std::size_t>(i)];
      if (!std::isfinite(v[0]) || !std::isfinite(v[1]) || !std::isfinite(v[2]))
        return make_error(ErrorCode::InvalidArgument, "vertex " + std::to_string(i) + " has no position", w);
      a(i, 0) = g->edges[static_cast<std::size_t>(i)].at[0];
      a(i, 1) = g->edges[static_cast<std::size_t>(i)].at[1];
      a(i, 2) = 1.0;
      b.row(i) << v[0], v[1], v[2];
    }
    const Eigen::MatrixXd x = a.colPivHouseholderQr().solve(b);  // 3x3: rows u, v, 1
    const Eigen::Vector3d du = x.row(0).transpose(), dv = x.row(1).transpose(), o = x.row(2).transpose();
    Eigen::Vector3d normal = du.cross(dv);
    const double nn = normal.norm();
    normal = nn > 1e-12 ? Eigen::Vector3d(normal / nn) : Eigen::Vector3d::Zero();
    for (const auto& spline : g->yarns) {
      std::vector<Vec3> ctrl;
      for (const auto& c : spline) {
        const Eigen::Vector3d p = o + c[0] * du + c[1] * dv + c[2] * options.thickness_mm * normal;
        ctrl.push_back({p.x(), p.y(), p.z()});
      }
      YarnPolyline pl;
      pl.yarn = f.yarn;
      pl.face = static_cast<FaceId>(fi);
      const std::size_t k = ctrl.size();
      for (std::size_t i = 0; i + 1 < k; ++i) {
        const Vec3& p0 = ctrl[i ? i - 1 : 0];
        const Vec3& p3 = ctrl[std::min(i + 2, k - 1)];
        for (int s = 0; s < samples; ++s) pl.points.push_back(catmull_rom(p0, ctrl[i], ctrl[i + 1], p3, double(s) / samples));
      }
      pl.points.push_back(ctrl.back());
      out.push_back(std::move(pl));
    }
  }
  return out;
}

std::string write_obj(const std::vector<YarnPolyline>& lines) {
  std::map<std::uint32_t, std::vector<const YarnPolyline*>> by_yarn;
  for (const auto& l : lines) by_yarn[l.yarn].push_back(&l);
  std::string s = "# knitd yarn geometry: one object per yarn, one line element per face spline\n";
  char buf[128];
  std::size_t base = 1;
  for (const auto& [yarn, ls] : by_yarn) {
    s += "o yarn" + std::to_string(yarn) + "\n";
    for (const auto* l : ls) {
      for (const auto& p : l->points) {
        std::snprintf(buf, sizeof buf, "v %.4f %.4f %.4f\n", p[0], p[1], p[2]);
        s += buf;
      }
      s += "l";
      for (std::size_t i = 0; i < l->points.size(); ++i) s += " " + std::to_string(base + i);
      s += "\n";
      base += l->points.size();
    }
  }
  return s;
}

}  // namespace knitd::stitchmesh
