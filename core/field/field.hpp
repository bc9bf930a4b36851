// core/field: scalar fields on a triangle mesh.
//
// FieldSolver builds the cotan Laplacian and lumped mass matrix of a mesh once
// and keeps the factorizations, so repeated queries (harmonic interpolation
// with the same constraints, geodesic distances from many source sets) cost a
// back-substitution each, in the manner of geometry-central's
// HeatMethodDistanceSolver. Eigen stays inside field.cpp.
#pragma once

#include <array>
#include <memory>
#include <span>
#include <utility>
#include <vector>

#include "core/common/expected.hpp"
#include "core/mesh/mesh.hpp"

namespace knitd::field {

// A source of heat: a vertex and its weight.
struct WeightedSource {
  int vertex = 0;
  double weight = 1.0;
};

// A value pinned at a mesh vertex.
struct VertexValue {
  int vertex = 0;
  double value = 0;
};

class FieldSolver {
 public:
  // Builds L and M. Factorizations are made on first use and kept. Errors:
  // fewer than three vertices, a vertex in no face. Not thread-safe.
  static Expected<FieldSolver> create(const mesh::TriMesh& mesh);

  FieldSolver(FieldSolver&&) noexcept;
  FieldSolver& operator=(FieldSolver&&) noexcept;
  ~FieldSolver();

  std::size_t vertex_count() const;
  double mean_edge_length() const;
  // Lumped (barycentric) vertex areas, the diagonal of M.
  const std::vector<double>& vertex_areas() const;

  // The harmonic function (L u = 0 away from the constraints) taking the given
  // values at the given vertices. The factorization for a constraint set is
  // kept, so asking again with the same vertices is a back-substitution.
  // Errors: no constraints, a vertex index out of range, a vertex given twice
  // with different values.
  Expected<std::vector<double>> harmonic(std::span<const VertexValue> constraints);

  // Geodesic distance from the source vertices by the heat method (Crane et
  // al. 2013), t = h^2 with h the mean edge length; 0 at the sources. The
  // first call factors M + tL and L; later calls are back-substitutions.
  // Errors: no sources, an index out of range, a matrix that does not factor.
  Expected<std::vector<double>> geodesic_distance(std::span<const int> sources) const;
  // The same from sources with weights (the initial heat at each vertex):
  // a curve between vertices as the barycentric shares of its points, so
  // its distance is not snapped to the nearest vertices. 0 at the lowest
  // source; a caller measuring from the curve itself shifts by the values
  // there. Errors as above, and a weight that is not positive and finite.
  Expected<std::vector<double>> geodesic_distance(std::span<const WeightedSource> sources) const;

  // The Fiedler vector: the eigenvector of L x = lambda M x with the smallest
  // non-zero eigenvalue, M-normalised, with a deterministic sign (its largest
  // entry in magnitude is positive). Made with the factor of L that the
  // geodesic distances use (factored here if not yet). Errors: the
  // Laplacian does not factor, the eigensolver did not converge.
  Expected<std::vector<double>> fiedler() const;

 private:
  struct Impl;
  explicit FieldSolver(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Vertices on each boundary loop of the mesh, each loop in order.
std::vector<std::vector<int>> boundary_loops(const mesh::TriMesh& mesh);

// The vertex nearest to a point (linear scan; for constraint placement).
int nearest_vertex(const mesh::TriMesh& mesh, const std::array<double, 3>& p);

}  // namespace knitd::field
