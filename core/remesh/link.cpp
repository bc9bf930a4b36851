#include "core/remesh/link.hpp"

#include <algorithm>
#include <limits>

namespace knitd::remesh {

namespace {

// Optimal grouping of a[0..n) with b[o..o+m) (indices of b modulo m).
// Returns the cost and fills `links`.
double link_rotation(const std::vector<OpenMesh::Vec3d>& a, const std::vector<OpenMesh::Vec3d>& b, int o,
                     std::vector<Link>& links, const std::vector<char>& flags = {}) {
  const int n = static_cast<int>(a.size()), m = static_cast<int>(b.size());
  const double inf = std::numeric_limits<double>::infinity();
  auto d2 = [&](int i, int j) { return (a[i] - b[(j + o) % m]).sqrnorm(); };
  auto has = [&](int i, char f) { return i < static_cast<int>(flags.size()) && (flags[i] & f) == f; };
  // cost[i][j]: best cost having consumed i nodes of a and j of b.
  std::vector<double> cost(static_cast<std::size_t>(n + 1) * (m + 1), inf);
  std::vector<unsigned char> step(cost.size(), 0);
  auto at = [&](int i, int j) -> double& { return cost[static_cast<std::size_t>(i) * (m + 1) + j]; };
  auto st = [&](int i, int j) -> unsigned char& { return step[static_cast<std::size_t>(i) * (m + 1) + j]; };
  at(0, 0) = 0;
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j <= m; ++j) {
      double c = at(i, j);
      if (c == inf) continue;
      if (i + 1 <= n && j + 1 <= m) {
        double v = c + d2(i, j);
        if (v < at(i + 1, j + 1)) at(i + 1, j + 1) = v, st(i + 1, j + 1) = 1;
      }
      if (i + 1 <= n && j + 2 <= m && !has(i, kOneLink)) {  // 1-2: a_i feeds b_j and b_j+1
        double v = c + d2(i, j) + d2(i, j + 1);
        if (v < at(i + 1, j + 2)) at(i + 1, j + 2) = v, st(i + 1, j + 2) = 2;
      }
      if (i + 2 <= n && j + 1 <= m && !(has(i, kTucked) && has(i + 1, kTucked))) {  // 2-1: a_i and a_i+1 feed b_j
        double v = c + d2(i, j) + d2(i + 1, j);
        if (v < at(i + 2, j + 1)) at(i + 2, j + 1) = v, st(i + 2, j + 1) = 3;
      }
    }
  double total = at(n, m);
  if (total == inf) return inf;
  links.clear();
  int i = n, j = m;
  while (i > 0 || j > 0) {
    switch (st(i, j)) {
      case 1:
        links.push_back({i - 1, (j - 1 + o) % m});
        i -= 1, j -= 1;
        break;
      case 2:
        links.push_back({i - 1, (j - 1 + o) % m});
        links.push_back({i - 1, (j - 2 + o) % m});
        i -= 1, j -= 2;
        break;
      default:
        links.push_back({i - 1, (j - 1 + o) % m});
        links.push_back({i - 2, (j - 1 + o) % m});
        i -= 2, j -= 1;
        break;
    }
  }
  std::reverse(links.begin(), links.end());
  return total;
}

}  // namespace

std::vector<Link> link_cycles(const std::vector<OpenMesh::Vec3d>& a, const std::vector<OpenMesh::Vec3d>& b,
                              const std::vector<char>& flags) {
  const int n = static_cast<int>(a.size()), m = static_cast<int>(b.size());
  if (n == 0 || m == 0 || n > 2 * m || m > 2 * n) return {};
  int nearest = 0;
  for (int j = 1; j < m; ++j)
    if ((b[j] - a[0]).sqrnorm() < (b[nearest] - a[0]).sqrnorm()) nearest = j;
  double best = std::numeric_limits<double>::infinity();
  std::vector<Link> best_links, links;
  for (int d = -3; d <= 3; ++d) {
    int o = ((nearest + d) % m + m) % m;
    double c = link_rotation(a, b, o, links, flags);
    if (c < best) {
      best = c;
      best_links = links;
    }
  }
  return best_links;
}

std::vector<Link> link_chains(const std::vector<OpenMesh::Vec3d>& a, const std::vector<OpenMesh::Vec3d>& b,
                              const std::vector<char>& flags) {
  const int n = static_cast<int>(a.size()), m = static_cast<int>(b.size());
  if (n < 2 || m < 2) return {};
  // The ends link 1-1; the nodes between them as link_rotation links a cycle
  // cut open (no rotation, nothing wraps).
  std::vector<Link> links = {{0, 0}};
  if (n > 2 || m > 2) {
    const std::vector<OpenMesh::Vec3d> ia(a.begin() + 1, a.end() - 1), ib(b.begin() + 1, b.end() - 1);
    if (ia.empty() || ib.empty() || ia.size() > 2 * ib.size() || ib.size() > 2 * ia.size()) return {};
    std::vector<char> is;
    if (flags.size() == a.size()) is.assign(flags.begin() + 1, flags.end() - 1);
    std::vector<Link> inner;
    if (link_rotation(ia, ib, 0, inner, is) == std::numeric_limits<double>::infinity()) return {};
    for (const Link& l : inner) links.push_back({l.from + 1, l.to + 1});
  }
  links.push_back({n - 1, m - 1});
  return links;
}

CountedLinks link_cycles_with_room(const std::vector<OpenMesh::Vec3d>& active,
                                   const std::function<std::vector<OpenMesh::Vec3d>(int)>& next, int count,
                                   int max_extra, const std::vector<char>& flags) {
  for (int extra = 0; extra <= max_extra; ++extra)
    if (auto links = link_cycles(active, next(count + extra), flags); !links.empty()) return {count + extra, std::move(links)};
  return {count, {}};
}

}  // namespace knitd::remesh
