#include "core/field/field.hpp"

#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <Spectra/MatOp/SparseSymMatProd.h>
#include <Spectra/SymGEigsShiftSolver.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>

namespace knitd::field {

namespace {
using SpMat = Eigen::SparseMatrix<double>;
using Vec = Eigen::VectorXd;
using Triplet = Eigen::Triplet<double>;
using Ldlt = Eigen::SimplicialLDLT<SpMat>;

// L's inverse on the functions of zero mean, for Spectra's shift-and-invert
// mode at sigma = 0: y = L^+ b through the factor of L with vertex 0 pinned
// (the one the heat method's Poisson step uses), b first made compatible
// (summing to zero), y then made M-orthogonal to the constants. On the
// M-complement of the constants, where the Krylov vectors stay, L^+ M is
// self-adjoint in the M inner product with eigenvalues 1 / lambda; its
// largest is the Fiedler value's.
class PinnedLaplacianInverse {
 public:
  using Scalar = double;
  PinnedLaplacianInverse(const Ldlt& pinned, const std::vector<double>& area, double total_area)
      : pinned_(pinned), area_(area), total_area_(total_area) {}
  Eigen::Index rows() const { return static_cast<Eigen::Index>(area_.size()); }
  Eigen::Index cols() const { return rows(); }
  void set_shift(double) {}  // always 0: L itself
  void perform_op(const double* x_in, double* y_out) const {
    const Eigen::Index n = rows();
    Eigen::Map<const Vec> b(x_in, n);
    Eigen::Map<Vec> y(y_out, n);
    const double mean = b.sum() / static_cast<double>(n);
    const Vec rhs = b.tail(n - 1).array() - mean;
    y[0] = 0;
    y.tail(n - 1) = pinned_.solve(rhs);
    double m = 0;
    for (Eigen::Index i = 0; i < n; ++i) m += area_[static_cast<std::size_t>(i)] * y[i];
    y.array() -= m / total_area_;
  }

 private:
  const Ldlt& pinned_;
  const std::vector<double>& area_;
  double total_area_;
};

double cot(const OpenMesh::Vec3d& a, const OpenMesh::Vec3d& b) {
  double s = (a % b).norm();
  return s > 1e-300 ? (a | b) / s : 0.0;
}
}  // namespace

struct FieldSolver::Impl {
  std::size_t n = 0;
  std::vector<std::array<int, 3>> faces;
  // The cotangent of each face's angle at each corner, kept from building L:
  // every geodesic query needs them again for the divergence, and working
  // them out there was a tenth of the incremental remesh's time.
  std::vector<std::array<double, 3>> corner_cot;
  std::vector<OpenMesh::Vec3d> points;
  SpMat L;                 // cotan Laplacian, positive semidefinite
  std::vector<double> area;  // lumped mass
  double h = 0;            // mean edge length
  // The heat method's two factors, made on first use (not at
  // construction); the Fiedler vector uses the Poisson one too, so a
  // closed mesh below kKeepBothFactorsBelow factors L once. A large mesh
  // keeps only the Poisson factor between queries and makes the heat
  // factor again for each one: the two together are most of the memory at
  // 25,000 stitches, and the heat factor (M + t L, well conditioned, little
  // fill) is the cheaper one to redo.
  static constexpr std::size_t kKeepBothFactorsBelow = 100'000;  // vertices
  std::unique_ptr<Ldlt> heat;     // M + t L
  std::unique_ptr<Ldlt> poisson;  // L with vertex 0 pinned (rows/cols 1..n-1)

  std::optional<Error> factor_heat() {
    if (heat) return std::nullopt;
    const double t = h * h;
    SpMat A = t * L;
    for (std::size_t i = 0; i < n; ++i) A.coeffRef(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(i)) += area[i];
    auto f = std::make_unique<Ldlt>(A);
    if (f->info() != Eigen::Success)
      return make_error(ErrorCode::InvalidArgument, "field: the heat-flow matrix does not factor (degenerate mesh?)");
    heat = std::move(f);
    return std::nullopt;
  }
  std::optional<Error> factor_poisson() {
    if (poisson) return std::nullopt;
    SpMat P = L.bottomRightCorner(static_cast<Eigen::Index>(n - 1), static_cast<Eigen::Index>(n - 1));
    auto f = std::make_unique<Ldlt>(P);
    if (f->info() != Eigen::Success)
      return make_error(ErrorCode::InvalidArgument,
                        "field: the Laplacian does not factor (is the mesh connected and non-degenerate?)");
    poisson = std::move(f);
    return std::nullopt;
  }
  // Harmonic interpolation, cached for the last constraint set.
  std::vector<int> harmonic_key;
  std::vector<int> free_index;  // vertex -> row in L_ff, -1 if constrained
  Ldlt harmonic_solver;
  bool harmonic_ready = false;
};

FieldSolver::FieldSolver(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
FieldSolver::FieldSolver(FieldSolver&&) noexcept = default;
FieldSolver& FieldSolver::operator=(FieldSolver&&) noexcept = default;
FieldSolver::~FieldSolver() = default;

std::size_t FieldSolver::vertex_count() const { return impl_->n; }
double FieldSolver::mean_edge_length() const { return impl_->h; }
const std::vector<double>& FieldSolver::vertex_areas() const { return impl_->area; }

Expected<FieldSolver> FieldSolver::create(const mesh::TriMesh& m) {
  auto impl = std::make_unique<Impl>();
  Impl& s = *impl;
  s.n = m.n_vertices();
  if (s.n < 3 || m.n_faces() == 0)
    return make_error(ErrorCode::InvalidArgument, "field: the mesh needs at least one triangle");
  s.points.reserve(s.n);
  for (auto v : m.vertices()) s.points.push_back(m.point(v));
  s.area.assign(s.n, 0.0);
  std::vector<Triplet> trip;
  trip.reserve(m.n_faces() * 12);
  s.faces.reserve(m.n_faces());
  s.corner_cot.reserve(m.n_faces());
  for (auto f : m.faces()) {
    std::array<int, 3> v{};
    int k = 0;
    for (auto fv : m.fv_range(f)) v[k++] = fv.idx();
    s.faces.push_back(v);
    const auto &a = s.points[v[0]], &b = s.points[v[1]], &c = s.points[v[2]];
    double A = 0.5 * ((b - a) % (c - a)).norm();
    for (int i = 0; i < 3; ++i) s.area[v[i]] += A / 3.0;
    // Each corner's cotangent weights the opposite edge.
    auto& cots = s.corner_cot.emplace_back();
    for (int i = 0; i < 3; ++i) {
      int p = v[i], q = v[(i + 1) % 3], r = v[(i + 2) % 3];
      cots[i] = cot(s.points[q] - s.points[p], s.points[r] - s.points[p]);
      double w = 0.5 * cots[i];
      trip.emplace_back(q, r, -w);
      trip.emplace_back(r, q, -w);
      trip.emplace_back(q, q, w);
      trip.emplace_back(r, r, w);
    }
  }
  for (std::size_t i = 0; i < s.n; ++i)
    if (!(s.area[i] > 0))
      return make_error(ErrorCode::InvalidArgument, "field: vertex has zero area (not part of any face)",
                        Where{{}, 0, 0, -1, static_cast<std::int64_t>(i)});
  s.L.resize(static_cast<Eigen::Index>(s.n), static_cast<Eigen::Index>(s.n));
  s.L.setFromTriplets(trip.begin(), trip.end());
  double sum = 0;
  std::size_t ne = 0;
  for (auto e : m.edges()) {
    sum += std::sqrt(m.calc_edge_sqr_length(e));
    ++ne;
  }
  s.h = ne ? sum / ne : 0;

  return FieldSolver(std::move(impl));
}

Expected<std::vector<double>> FieldSolver::harmonic(std::span<const VertexValue> constraints) {
  Impl& s = *impl_;
  if (constraints.empty()) return make_error(ErrorCode::InvalidArgument, "harmonic: no constraints");
  std::map<int, double> fixed;
  for (const auto& c : constraints) {
    if (c.vertex < 0 || static_cast<std::size_t>(c.vertex) >= s.n)
      return make_error(ErrorCode::InvalidArgument, "harmonic: constraint on a vertex that does not exist",
                        Where{{}, 0, 0, -1, c.vertex});
    if (!std::isfinite(c.value))
      return make_error(ErrorCode::InvalidArgument, "harmonic: constraint value is not finite",
                        Where{{}, 0, 0, -1, c.vertex});
    auto [it, inserted] = fixed.emplace(c.vertex, c.value);
    if (!inserted && it->second != c.value)
      return make_error(ErrorCode::InvalidArgument,
                        "harmonic: vertex constrained to two values (" + std::to_string(it->second) + " and " +
                            std::to_string(c.value) + ")",
                        Where{{}, 0, 0, -1, c.vertex});
  }
  std::vector<int> key;
  for (const auto& kv : fixed) key.push_back(kv.first);
  std::vector<double> u(s.n, 0.0);
  for (const auto& [v, val] : fixed) u[v] = val;
  if (key.size() == s.n) return u;

  if (!s.harmonic_ready || key != s.harmonic_key) {
    s.free_index.assign(s.n, -1);
    int nf = 0;
    for (std::size_t i = 0; i < s.n; ++i)
      if (!fixed.count(static_cast<int>(i))) s.free_index[i] = nf++;
    std::vector<Triplet> trip;
    for (int k = 0; k < s.L.outerSize(); ++k)
      for (SpMat::InnerIterator it(s.L, k); it; ++it) {
        int r = s.free_index[it.row()], c = s.free_index[it.col()];
        if (r >= 0 && c >= 0) trip.emplace_back(r, c, it.value());
      }
    SpMat Lff(nf, nf);
    Lff.setFromTriplets(trip.begin(), trip.end());
    s.harmonic_solver.compute(Lff);
    if (s.harmonic_solver.info() != Eigen::Success)
      return make_error(ErrorCode::InvalidArgument,
                        "harmonic: the system does not factor (is every part of the mesh constrained?)");
    s.harmonic_key = key;
    s.harmonic_ready = true;
  }
  const int nf = static_cast<int>(s.n - key.size());
  Vec rhs = Vec::Zero(nf);
  for (int k = 0; k < s.L.outerSize(); ++k)
    for (SpMat::InnerIterator it(s.L, k); it; ++it) {
      int r = s.free_index[it.row()];
      if (r >= 0 && s.free_index[it.col()] < 0) rhs[r] -= it.value() * u[it.col()];
    }
  Vec x = s.harmonic_solver.solve(rhs);
  for (std::size_t i = 0; i < s.n; ++i)
    if (s.free_index[i] >= 0) u[i] = x[s.free_index[i]];
  return u;
}

Expected<std::vector<double>> FieldSolver::geodesic_distance(std::span<const int> sources) const {
  // Unit heat at each source vertex; a vertex given twice counts once.
  std::vector<WeightedSource> w;
  std::set<int> seen;
  for (int v : sources)
    if (seen.insert(v).second) w.push_back({v, 1.0});
  return geodesic_distance(std::span<const WeightedSource>(w));
}

Expected<std::vector<double>> FieldSolver::geodesic_distance(std::span<const WeightedSource> sources) const {
  Impl& s = *impl_;
  if (sources.empty()) return make_error(ErrorCode::InvalidArgument, "geodesic distance: no source vertices");
  if (auto e = s.factor_heat()) return *e;
  Vec delta = Vec::Zero(static_cast<Eigen::Index>(s.n));
  for (const auto& [v, w] : sources) {
    if (v < 0 || static_cast<std::size_t>(v) >= s.n)
      return make_error(ErrorCode::InvalidArgument, "geodesic distance: source vertex does not exist",
                        Where{{}, 0, 0, -1, v});
    if (!(w > 0) || !std::isfinite(w))
      return make_error(ErrorCode::InvalidArgument, "geodesic distance: a source weight is not positive and finite",
                        Where{{}, 0, 0, -1, v});
    delta[v] += w;
  }
  // 1. Heat flow for a short time.
  Vec u = s.heat->solve(delta);
  if (s.n >= Impl::kKeepBothFactorsBelow) s.heat.reset();
  if (auto e = s.factor_poisson()) return *e;
  // 2. Normalised negative gradient per face; 3. its integrated divergence.
  Vec div = Vec::Zero(static_cast<Eigen::Index>(s.n));
  for (std::size_t fi = 0; fi < s.faces.size(); ++fi) {
    const auto& f = s.faces[fi];
    const OpenMesh::Vec3d& p0 = s.points[f[0]];
    const OpenMesh::Vec3d& p1 = s.points[f[1]];
    const OpenMesh::Vec3d& p2 = s.points[f[2]];
    OpenMesh::Vec3d nrm = (p1 - p0) % (p2 - p0);
    double dbl_area = nrm.norm();
    if (dbl_area <= 0) continue;
    nrm /= dbl_area;
    // grad u = 1/(2A) sum_i u_i (N x e_i), e_i the edge opposite corner i, counter-clockwise.
    OpenMesh::Vec3d g = (nrm % (p2 - p1)) * u[f[0]] + (nrm % (p0 - p2)) * u[f[1]] + (nrm % (p1 - p0)) * u[f[2]];
    double gn = g.norm();
    if (gn <= 0) continue;
    OpenMesh::Vec3d X = -g / gn;
    for (int i = 0; i < 3; ++i) {
      const OpenMesh::Vec3d& pi = s.points[f[i]];
      const OpenMesh::Vec3d& pj = s.points[f[(i + 1) % 3]];
      const OpenMesh::Vec3d& pk = s.points[f[(i + 2) % 3]];
      OpenMesh::Vec3d e1 = pj - pi, e2 = pk - pi;
      double cot_k = s.corner_cot[fi][(i + 2) % 3];  // angle opposite e1
      double cot_j = s.corner_cot[fi][(i + 1) % 3];  // angle opposite e2
      div[f[i]] += 0.5 * (cot_k * (e1 | X) + cot_j * (e2 | X));
    }
  }
  // 4. Poisson: L phi = -div (L is positive semidefinite), vertex 0 pinned.
  Vec rhs = -div.tail(static_cast<Eigen::Index>(s.n - 1));
  Vec x = s.poisson->solve(rhs);
  std::vector<double> phi(s.n);
  phi[0] = 0;
  for (std::size_t i = 1; i < s.n; ++i) phi[i] = x[static_cast<Eigen::Index>(i - 1)];
  double base = std::numeric_limits<double>::infinity();
  for (const auto& src : sources) base = std::min(base, phi[src.vertex]);
  for (double& d : phi) d -= base;
  return phi;
}

Expected<std::vector<double>> FieldSolver::fiedler() const {
  Impl& s = *impl_;  // the Poisson factor is made on first use
  if (s.n < 3) return make_error(ErrorCode::InvalidArgument, "fiedler: too few vertices");
  SpMat M(static_cast<Eigen::Index>(s.n), static_cast<Eigen::Index>(s.n));
  std::vector<Triplet> trip;
  trip.reserve(s.n);
  for (std::size_t i = 0; i < s.n; ++i) trip.emplace_back(i, i, s.area[i]);
  M.setFromTriplets(trip.begin(), trip.end());
  double total_area = 0;
  for (double a : s.area) total_area += a;
  // Shift-and-invert at 0 through the Poisson factor (made here, kept for
  // the geodesic distances): one factorization of L serves both.
  if (auto e = s.factor_poisson()) return *e;
  using BOpType = Spectra::SparseSymMatProd<double>;
  PinnedLaplacianInverse op(*s.poisson, s.area, total_area);
  BOpType bop(M);
  const Eigen::Index ncv = std::min<Eigen::Index>(static_cast<Eigen::Index>(s.n) - 1, 12);
  Spectra::SymGEigsShiftSolver<PinnedLaplacianInverse, BOpType, Spectra::GEigsMode::ShiftInvert> solver(op, bop, 1, ncv,
                                                                                                       0.0);
  try {
    // A start off the constants (the operator's one direction outside the
    // subspace it is self-adjoint on): a fixed mix of the coordinates and
    // a hash, M-orthogonal to the constants.
    Vec start(static_cast<Eigen::Index>(s.n));
    for (std::size_t i = 0; i < s.n; ++i) {
      const std::uint64_t hsh = (static_cast<std::uint64_t>(i) + 1) * 0x9e3779b97f4a7c15ull;
      start[static_cast<Eigen::Index>(i)] = s.points[i][0] + 0.7 * s.points[i][1] + 0.3 * s.points[i][2] +
                                            1e-3 * s.h * static_cast<double>(hsh >> 40) / static_cast<double>(1ull << 24);
    }
    double m = 0;
    for (std::size_t i = 0; i < s.n; ++i) m += s.area[i] * start[static_cast<Eigen::Index>(i)];
    start.array() -= m / total_area;
    solver.init(start.data());
    solver.compute(Spectra::SortRule::LargestMagn, 2000, 1e-10);
  } catch (const std::exception& e) {
    return make_error(ErrorCode::Internal, std::string("fiedler: ") + e.what());
  }
  if (solver.info() != Spectra::CompInfo::Successful)
    return make_error(ErrorCode::Internal, "fiedler: the eigensolver did not converge");
  Vec x = solver.eigenvectors().col(0);
  // A large mesh lets the factor go again: its first distance query makes
  // the heat factor, and holding both would be the peak of the whole run.
  if (s.n >= Impl::kKeepBothFactorsBelow) s.poisson.reset();
  // Remove any constant part, M-normalise, fix the sign.
  double mean = 0;
  for (std::size_t i = 0; i < s.n; ++i) mean += s.area[i] * x[i];
  mean /= total_area;
  double norm2 = 0;
  for (std::size_t i = 0; i < s.n; ++i) {
    x[i] -= mean;
    norm2 += s.area[i] * x[i] * x[i];
  }
  double norm = std::sqrt(norm2);
  if (!(norm > 0)) return make_error(ErrorCode::Internal, "fiedler: eigenvector vanished");
  Eigen::Index imax = 0;
  for (Eigen::Index i = 1; i < x.size(); ++i)
    if (std::fabs(x[i]) > std::fabs(x[imax])) imax = i;
  double sign = x[imax] < 0 ? -1.0 : 1.0;
  std::vector<double> out(s.n);
  for (std::size_t i = 0; i < s.n; ++i) out[i] = sign * x[i] / norm;
  return out;
}

std::vector<std::vector<int>> boundary_loops(const mesh::TriMesh& m) {
  std::vector<std::vector<int>> loops;
  std::vector<bool> seen(m.n_halfedges(), false);
  for (auto h : m.halfedges()) {
    if (!m.is_boundary(h) || seen[h.idx()]) continue;
    std::vector<int> loop;
    auto c = h;
    do {
      seen[c.idx()] = true;
      loop.push_back(m.from_vertex_handle(c).idx());
      c = m.next_halfedge_handle(c);
    } while (c != h && !seen[c.idx()]);
    loops.push_back(std::move(loop));
  }
  return loops;
}

int nearest_vertex(const mesh::TriMesh& m, const std::array<double, 3>& p) {
  int best = -1;
  double bd = std::numeric_limits<double>::infinity();
  OpenMesh::Vec3d q(p[0], p[1], p[2]);
  for (auto v : m.vertices()) {
    double d = (m.point(v) - q).sqrnorm();
    if (d < bd) {
      bd = d;
      best = v.idx();
    }
  }
  return best;
}

}  // namespace knitd::field
