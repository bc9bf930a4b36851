#include "core/remesh/level_set.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <unordered_map>

namespace knitd::remesh {

double SurfaceCurve::length() const {
  double L = 0;
  for (std::size_t i = 0; i + 1 < points.size(); ++i) L += (points[i + 1].position - points[i].position).norm();
  if (closed && points.size() > 1) L += (points.front().position - points.back().position).norm();
  return L;
}

namespace {

using mesh::TriMesh;

// A triangle's corners in OpenMesh's circulator order, read from its halfedges.
std::array<int, 3> face_vertices(const TriMesh& m, int f) {
  auto h = m.halfedge_handle(TriMesh::FaceHandle(f));
  std::array<int, 3> v{};
  for (int k = 0; k < 3; ++k, h = m.next_halfedge_handle(h)) v[k] = m.to_vertex_handle(h).idx();
  return v;
}

// Barycentric coordinates, in face `f`, of the edge point (1-t) a + t b.
std::array<double, 3> edge_bary(const std::array<int, 3>& fv, int a, int b, double t) {
  std::array<double, 3> w{};
  for (int k = 0; k < 3; ++k) {
    if (fv[k] == a) w[k] += 1 - t;
    if (fv[k] == b) w[k] += t;
  }
  return w;
}

std::uint64_t edge_key(int a, int b) {
  if (a > b) std::swap(a, b);
  return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(a)) << 32) | static_cast<std::uint32_t>(b);
}

struct Segment {
  int face;
  SurfacePoint from, to;
  std::uint64_t in_edge, out_edge;
};

}  // namespace

namespace {

// The level's curves through the faces `faces` (ascending; any face the level
// crosses must be among them; null: every face), their corners from
// `corners` where given.
std::vector<SurfaceCurve> level_set_in(const TriMesh& m, const std::vector<double>& f, double level,
                                       const std::vector<int>* faces, const FaceCorners* corners = nullptr) {
  std::vector<Segment> segs;
  auto above = [&](int v) { return f[v] >= level; };
  auto crossing = [&](int face, const std::array<int, 3>& fv, int a, int b) {
    SurfacePoint p;
    double t = (level - f[a]) / (f[b] - f[a]);
    t = std::clamp(t, 0.0, 1.0);
    p.face = face;
    p.va = a;
    p.vb = b;
    p.t = t;
    p.bary = edge_bary(fv, a, b, t);
    p.position = m.point(TriMesh::VertexHandle(a)) * (1 - t) + m.point(TriMesh::VertexHandle(b)) * t;
    p.value = level;
    return p;
  };
  const int n_faces = faces ? static_cast<int>(faces->size()) : static_cast<int>(m.n_faces());
  for (int i = 0; i < n_faces; ++i) {
    const int face = faces ? (*faces)[i] : i;
    const auto fv = corners ? (*corners)[face] : face_vertices(m, face);
    int n_above = above(fv[0]) + above(fv[1]) + above(fv[2]);
    if (n_above == 0 || n_above == 3) continue;
    // The lone vertex: the one on the side with a single vertex.
    int lone = 0;
    for (int k = 0; k < 3; ++k)
      if ((n_above == 1) == above(fv[k])) lone = k;
    int L = fv[lone], next = fv[(lone + 1) % 3], prev = fv[(lone + 2) % 3];
    SurfacePoint p = crossing(face, fv, prev, L);  // on edge prev -> L
    SurfacePoint q = crossing(face, fv, L, next);  // on edge L -> next
    // Keep f > level on the left: from q to p when the lone vertex is above.
    if (above(L)) segs.push_back({face, q, p, edge_key(L, next), edge_key(prev, L)});
    else segs.push_back({face, p, q, edge_key(prev, L), edge_key(L, next)});
  }
  std::unordered_map<std::uint64_t, int> starting_at;  // entry edge -> segment
  starting_at.reserve(segs.size() * 2);
  std::unordered_map<std::uint64_t, int> ending_at;
  for (std::size_t i = 0; i < segs.size(); ++i) {
    starting_at[segs[i].in_edge] = static_cast<int>(i);
    ending_at[segs[i].out_edge] = static_cast<int>(i);
  }
  std::vector<bool> used(segs.size(), false);
  std::vector<SurfaceCurve> curves;
  auto walk = [&](int s0) {
    SurfaceCurve c;
    int s = s0;
    while (s >= 0 && !used[s]) {
      used[s] = true;
      c.points.push_back(segs[s].from);
      auto it = starting_at.find(segs[s].out_edge);
      int nxt = it == starting_at.end() ? -1 : it->second;
      if (nxt == s0) {
        c.closed = true;
        break;
      }
      if (nxt < 0 || used[nxt]) {
        c.points.push_back(segs[s].to);  // the chain ends on the boundary
        break;
      }
      s = nxt;
    }
    curves.push_back(std::move(c));
  };
  // Chains first, from segments nothing leads into; the rest are loops.
  for (std::size_t i = 0; i < segs.size(); ++i)
    if (!ending_at.count(segs[i].in_edge) && !used[i]) walk(static_cast<int>(i));
  for (std::size_t i = 0; i < segs.size(); ++i)
    if (!used[i]) walk(static_cast<int>(i));
  return curves;
}

}  // namespace

std::vector<SurfaceCurve> level_set(const TriMesh& m, const std::vector<double>& f, double level) {
  return level_set_in(m, f, level, nullptr);
}

FaceCorners face_corners(const TriMesh& m) {
  FaceCorners c(m.n_faces());
  for (std::size_t i = 0; i < c.size(); ++i) c[i] = face_vertices(m, static_cast<int>(i));
  return c;
}

std::vector<SurfaceCurve> level_set(const TriMesh& m, const FaceCorners& corners, const std::vector<double>& f, double level) {
  return level_set_in(m, f, level, nullptr, &corners);
}

LevelSetIndex::LevelSetIndex(const TriMesh& m, const std::vector<double>& f) : mesh_(m), f_(f) {
  const int n = static_cast<int>(m.n_faces());
  std::vector<double> low(n);
  high_.resize(n);
  for (int i = 0; i < n; ++i) {
    const auto fv = face_vertices(m, i);
    const double a = f[fv[0]], b = f[fv[1]], c = f[fv[2]];
    if (std::isnan(a) || std::isnan(b) || std::isnan(c)) usable_ = false;
    low[i] = std::min({a, b, c});
    high_[i] = std::max({a, b, c});
    widest_ = std::max(widest_, high_[i] - low[i]);
  }
  by_low_.resize(n);
  std::iota(by_low_.begin(), by_low_.end(), 0);
  std::sort(by_low_.begin(), by_low_.end(), [&](int x, int y) { return low[x] < low[y]; });
  low_.resize(n);
  for (int i = 0; i < n; ++i) low_[i] = low[by_low_[i]];
}

std::vector<SurfaceCurve> LevelSetIndex::level_set(double level) const {
  if (!usable_) return level_set_in(mesh_, f_, level, nullptr);
  // A face crosses the level when some vertex is below it and some at or
  // above: low < level <= high, so low lies in [level - widest, level)
  // (twice that reach: rounding never leaves a face out).
  const auto first = std::lower_bound(low_.begin(), low_.end(), level - 2 * widest_);
  const auto last = std::lower_bound(low_.begin(), low_.end(), level);
  std::vector<int> faces;
  for (auto it = first; it != last; ++it) {
    const int face = by_low_[static_cast<std::size_t>(it - low_.begin())];
    if (high_[face] >= level) faces.push_back(face);
  }
  std::sort(faces.begin(), faces.end());  // in face order, as level_set visits them
  return level_set_in(mesh_, f_, level, &faces);
}

SurfaceCurve boundary_curve(const TriMesh& m, const std::vector<int>& loop, const std::vector<double>& f,
                            bool surface_on_left) {
  SurfaceCurve c;
  c.closed = true;
  // Boundary halfedges have the surface on their right.
  std::vector<int> order = surface_on_left ? std::vector<int>(loop.rbegin(), loop.rend()) : loop;
  for (std::size_t i = 0; i < order.size(); ++i) {
    int v = order[i], w = order[(i + 1) % order.size()];
    SurfacePoint p;
    auto vh = TriMesh::VertexHandle(v);
    p.va = p.vb = v;
    p.position = m.point(vh);
    p.value = f[v];
    // The face on the edge to the next point, so resampled points between
    // them can be placed in it.
    for (auto h : m.voh_range(vh)) {
      if (m.to_vertex_handle(h).idx() != w) continue;
      auto fh = m.face_handle(h).is_valid() ? m.face_handle(h) : m.face_handle(m.opposite_halfedge_handle(h));
      p.face = fh.idx();
    }
    if (p.face < 0)
      for (auto vf : m.vf_range(vh)) {
        p.face = vf.idx();
        break;
      }
    p.bary = edge_bary(face_vertices(m, p.face), v, v, 0);
    c.points.push_back(p);
  }
  return c;
}

namespace {
std::vector<double> cumulative(const SurfaceCurve& c) {
  const std::size_t n = c.points.size();
  const std::size_t segments = n == 0 ? 0 : (c.closed ? n : n - 1);
  std::vector<double> cum(segments + 1, 0.0);
  for (std::size_t i = 0; i < segments; ++i)
    cum[i + 1] = cum[i] + (c.points[(i + 1) % n].position - c.points[i].position).norm();
  return cum;
}
}  // namespace

std::vector<SurfacePoint> points_at(const TriMesh& m, const SurfaceCurve& c, const std::vector<double>& params) {
  std::vector<SurfacePoint> out;
  const std::size_t n = c.points.size();
  if (n == 0) return out;
  std::vector<double> cum = cumulative(c);
  const std::size_t segments = cum.size() - 1;
  const double L = cum.back();
  for (double s : params) {
    if (segments == 0 || L <= 0) {
      out.push_back(c.points.front());
      continue;
    }
    if (c.closed) {
      s = std::fmod(s, L);
      if (s < 0) s += L;
    } else {
      s = std::clamp(s, 0.0, L);
    }
    std::size_t seg = static_cast<std::size_t>(std::upper_bound(cum.begin(), cum.end(), s) - cum.begin());
    seg = seg == 0 ? 0 : std::min(seg - 1, segments - 1);
    const SurfacePoint& a = c.points[seg];
    const SurfacePoint& b = c.points[(seg + 1) % n];
    double len = cum[seg + 1] - cum[seg];
    double u = len > 0 ? std::clamp((s - cum[seg]) / len, 0.0, 1.0) : 0.0;
    SurfacePoint p = a;
    p.position = a.position * (1 - u) + b.position * u;
    p.value = a.value * (1 - u) + b.value * u;
    p.va = p.vb = -1;
    // The segment a-b runs inside a's face, so b is on one of its edges.
    if (a.face >= 0 && b.va >= 0) {
      auto fv = face_vertices(m, a.face);
      bool on_face = std::count(fv.begin(), fv.end(), b.va) && std::count(fv.begin(), fv.end(), b.vb);
      if (on_face) {
        auto bb = edge_bary(fv, b.va, b.vb, b.t);
        for (int q = 0; q < 3; ++q) p.bary[q] = a.bary[q] * (1 - u) + bb[q] * u;
      } else if (u >= 0.5) {
        p.face = b.face;
        p.bary = b.bary;
      }
    }
    out.push_back(p);
  }
  return out;
}

std::vector<SurfacePoint> resample(const TriMesh& m, const SurfaceCurve& c, int count) {
  if (count <= 0 || c.points.empty()) return {};
  const double L = c.length();
  std::vector<double> params;
  for (int k = 0; k < count; ++k)
    params.push_back(c.closed ? L * k / count : (count == 1 ? 0.0 : L * k / (count - 1)));
  return points_at(m, c, params);
}

CurveProjector::CurveProjector(const SurfaceCurve& curve) : curve_(curve) {
  if (curve.points.size() >= 2) cum_ = cumulative(curve);
}

CurveProjection CurveProjector::operator()(const OpenMesh::Vec3d& p) const {
  const SurfaceCurve& c = curve_;
  const std::size_t n = c.points.size();
  if (n == 0) return {0, std::numeric_limits<double>::infinity()};
  if (n == 1) return {0, (c.points[0].position - p).norm()};
  const std::vector<double>& cum = cum_;
  double best = std::numeric_limits<double>::infinity(), best_s = 0;
  for (std::size_t i = 0; i + 1 < cum.size(); ++i) {
    const auto& a = c.points[i].position;
    const auto& b = c.points[(i + 1) % n].position;
    OpenMesh::Vec3d ab = b - a;
    double l2 = ab.sqrnorm();
    double u = l2 > 0 ? std::clamp(((p - a) | ab) / l2, 0.0, 1.0) : 0.0;
    double d = (a + ab * u - p).sqrnorm();
    if (d < best) best = d, best_s = cum[i] + u * (cum[i + 1] - cum[i]);
  }
  return {best_s, std::sqrt(best)};
}

bool unwrap_along_loop(std::vector<double>& x, double L) {
  const std::size_t n = x.size();
  if (n == 0) return true;
  int back = 0;
  for (std::size_t q = 1; q < n; ++q) back += x[q] + 1e-9 < x[q - 1];
  if (back <= 1) {
    double lift = 0;
    for (std::size_t q = 1; q < n; ++q) {
      if (x[q] + lift + 1e-9 < x[q - 1] && lift == 0) lift = L;
      x[q] = std::max(x[q] + lift, x[q - 1]);
    }
    return true;
  }
  double raw_prev = x[0], along = x[0];
  for (std::size_t q = 1; q < n; ++q) {
    double step = x[q] - raw_prev;
    step -= L * std::round(step / L);  // the shorter way round
    raw_prev = x[q];
    along += step;
    x[q] = std::max(x[q - 1], along);
  }
  return x[n - 1] - x[0] < L;
}

CurveProjection project(const SurfaceCurve& c, const OpenMesh::Vec3d& p) { return CurveProjector(c)(p); }

}  // namespace knitd::remesh
