#include "core/knitgraph/knitgraph.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <nlohmann/json.hpp>
#include <numeric>
#include <set>
#include <unordered_set>

namespace knitd::knitgraph {

namespace {

std::uint64_t key(int a, int b) {
  return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(a)) << 32) | static_cast<std::uint32_t>(b);
}

// Adjacency of a graph whose indices are known to be valid.
struct Adjacency {
  std::vector<std::vector<int>> row_out, row_in, col_out, col_in;
  std::unordered_set<std::uint64_t> row_set;
  explicit Adjacency(const KnitGraph& g)
      : row_out(g.nodes.size()), row_in(g.nodes.size()), col_out(g.nodes.size()), col_in(g.nodes.size()) {
    for (const Edge& e : g.rows) {
      row_out[e.from].push_back(e.to);
      row_in[e.to].push_back(e.from);
      row_set.insert(key(e.from, e.to));
    }
    for (const Edge& e : g.columns) {
      col_out[e.from].push_back(e.to);
      col_in[e.to].push_back(e.from);
    }
  }
  bool is_row(int a, int b) const { return row_set.count(key(a, b)) != 0; }
};

// Row components: nodes joined by row edges in either direction.
std::vector<int> row_components(const KnitGraph& g, int& count) {
  std::vector<int> parent(g.nodes.size());
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (const Edge& e : g.rows) parent[find(e.from)] = find(e.to);
  std::vector<int> comp(g.nodes.size(), -1);
  std::map<int, int> ids;
  for (std::size_t i = 0; i < g.nodes.size(); ++i) {
    int r = find(static_cast<int>(i));
    auto [it, inserted] = ids.emplace(r, static_cast<int>(ids.size()));
    comp[i] = it->second;
  }
  count = static_cast<int>(ids.size());
  return comp;
}

bool valid(const KnitGraph& g) { return check_structure(g).empty(); }

Violation structure_only() {
  return {"structure", {}, "graph structure is invalid; run check_structure for details"};
}

}  // namespace

std::vector<Violation> check_structure(const KnitGraph& g) {
  std::vector<Violation> out;
  const int n = static_cast<int>(g.nodes.size());
  auto check_edges = [&](const std::vector<Edge>& es, const char* what) {
    std::unordered_set<std::uint64_t> seen;
    for (std::size_t i = 0; i < es.size(); ++i) {
      const Edge& e = es[i];
      if (e.from < 0 || e.from >= n || e.to < 0 || e.to >= n) {
        out.push_back({"structure", {}, std::string(what) + " edge " + std::to_string(i) + " refers to a node that does not exist"});
        continue;
      }
      if (e.from == e.to) out.push_back({"structure", {e.from}, std::string(what) + " edge " + std::to_string(i) + " is a loop"});
      if (!seen.insert(key(e.from, e.to)).second)
        out.push_back({"structure", {e.from, e.to}, std::string(what) + " edge " + std::to_string(i) + " is repeated"});
    }
  };
  check_edges(g.rows, "row");
  check_edges(g.columns, "column");
  for (int i = 0; i < n; ++i)
    for (double c : g.nodes[i].position)
      if (!std::isfinite(c)) {
        out.push_back({"structure", {i}, "node " + std::to_string(i) + " has a non-finite position"});
        break;
      }
  return out;
}

// 6.1: (a,b) in R, (a,c) in C, (b,d) in C  =>  (d,c) not in R.
std::vector<Violation> check_consistently_oriented(const KnitGraph& g) {
  if (!valid(g)) return {structure_only()};
  Adjacency adj(g);
  std::vector<Violation> out;
  for (const Edge& r : g.rows)
    for (int c : adj.col_out[r.from])
      for (int d : adj.col_out[r.to])
        if (adj.is_row(d, c))
          out.push_back({"6.1", {r.from, r.to, c, d},
                         "rows run in opposite directions: row " + std::to_string(r.from) + "->" + std::to_string(r.to) +
                             " leads by columns to row " + std::to_string(d) + "->" + std::to_string(c)});
  return out;
}

// 6.2: contract row components; column edges must form a DAG between them and
// never join a component to itself.
std::vector<Violation> check_helix_free(const KnitGraph& g) {
  if (!valid(g)) return {structure_only()};
  int k = 0;
  std::vector<int> comp = row_components(g, k);
  std::vector<Violation> out;
  std::vector<std::vector<int>> succ(k);
  for (const Edge& e : g.columns) {
    int a = comp[e.from], b = comp[e.to];
    if (a == b) {
      out.push_back({"6.2", {e.from, e.to},
                     "column edge " + std::to_string(e.from) + "->" + std::to_string(e.to) +
                         " joins a row to itself (a helix)"});
      continue;
    }
    succ[a].push_back(b);
  }
  // Kahn's algorithm: components left over lie on cycles.
  std::vector<int> indeg(k, 0);
  for (int a = 0; a < k; ++a)
    for (int b : succ[a]) ++indeg[b];
  std::vector<int> queue;
  for (int a = 0; a < k; ++a)
    if (indeg[a] == 0) queue.push_back(a);
  std::size_t done = 0;
  while (done < queue.size()) {
    int a = queue[done++];
    for (int b : succ[a])
      if (--indeg[b] == 0) queue.push_back(b);
  }
  if (static_cast<int>(done) < k) {
    std::vector<int> nodes;
    for (std::size_t i = 0; i < g.nodes.size(); ++i)
      if (indeg[comp[i]] > 0) nodes.push_back(static_cast<int>(i));
    out.push_back({"6.2", nodes,
                   "column edges form a cycle between rows (" + std::to_string(nodes.size()) + " nodes involved)"});
  }
  return out;
}

// 6.3: at most one row edge in and out, two column edges in and out.
std::vector<Violation> check_node_degree(const KnitGraph& g) {
  if (!valid(g)) return {structure_only()};
  Adjacency adj(g);
  std::vector<Violation> out;
  for (std::size_t i = 0; i < g.nodes.size(); ++i) {
    auto n = static_cast<int>(i);
    auto r_in = adj.row_in[i].size(), r_out = adj.row_out[i].size();
    auto c_in = adj.col_in[i].size(), c_out = adj.col_out[i].size();
    if (r_in > 1 || r_out > 1 || c_in > 2 || c_out > 2)
      out.push_back({"6.3", {n},
                     "node " + std::to_string(n) + " has " + std::to_string(r_in) + "/" + std::to_string(r_out) +
                         " row edges in/out and " + std::to_string(c_in) + "/" + std::to_string(c_out) +
                         " column edges in/out (limits 1/1 and 2/2)"});
  }
  return out;
}

// 6.4: the ends of short rows have exactly one column edge in and one out.
std::vector<Violation> check_simple_short_rows(const KnitGraph& g) {
  if (!valid(g)) return {structure_only()};
  Adjacency adj(g);
  std::vector<Violation> out;
  for (std::size_t i = 0; i < g.nodes.size(); ++i) {
    bool end = adj.row_in[i].empty() || adj.row_out[i].empty();
    if (!end) continue;
    if (adj.col_in[i].size() != 1 || adj.col_out[i].size() != 1)
      out.push_back({"6.4", {static_cast<int>(i)},
                     "short-row end " + std::to_string(i) + " has " + std::to_string(adj.col_in[i].size()) +
                         " column edges in and " + std::to_string(adj.col_out[i].size()) + " out (needs 1 and 1)"});
  }
  return out;
}

// 6.5: where a cycle's column edges lead to (or come from) several cycles
// (a split or a merge: a change of topology), those rows are whole cycles
// and those column edges are 1-1. Short rows (chains) between cycles change
// no topology and are 6.4's business: a cycle that goes on into a cycle and
// the short rows on it is no split.
std::vector<Violation> check_simple_splits_merges(const KnitGraph& g) {
  if (!valid(g)) return {structure_only()};
  Adjacency adj(g);
  int k = 0;
  std::vector<int> comp = row_components(g, k);
  auto in_cycle = [&](int n) { return adj.row_in[n].size() == 1 && adj.row_out[n].size() == 1; };
  std::vector<bool> cycle(k, true);
  for (std::size_t n = 0; n < g.nodes.size(); ++n)
    if (!in_cycle(static_cast<int>(n))) cycle[comp[n]] = false;
  std::vector<std::set<int>> next(k), prev(k);
  for (const Edge& e : g.columns) {
    if (cycle[comp[e.to]]) next[comp[e.from]].insert(comp[e.to]);
    if (cycle[comp[e.from]]) prev[comp[e.to]].insert(comp[e.from]);
  }
  std::vector<Violation> out;
  for (const Edge& e : g.columns) {
    bool split = next[comp[e.from]].size() > 1;
    bool merge = prev[comp[e.to]].size() > 1;
    if (!split && !merge) continue;
    int m = e.from, n = e.to;
    if (adj.col_out[m].size() != 1 || adj.col_in[n].size() != 1 || !in_cycle(m) || !in_cycle(n))
      out.push_back({"6.5", {m, n},
                     std::string(split ? "split" : "merge") + " at column edge " + std::to_string(m) + "->" +
                         std::to_string(n) + ": needs whole-cycle rows linked 1-1"});
  }
  return out;
}

namespace {

// Nodes of a cycle component in row order, or empty if it is not a cycle.
std::vector<int> cycle_order(const Adjacency& adj, int start) {
  std::vector<int> order;
  int n = start;
  do {
    order.push_back(n);
    if (adj.row_out[n].size() != 1) return {};
    n = adj.row_out[n][0];
    if (order.size() > adj.row_out.size()) return {};
  } while (n != start);
  return order;
}

// Whether the nodes of `cycle` can be laid out as a tube (front needles then
// back needles, rotated anywhere, front and back counts within one, back row
// offset by at most one needle) so that every row edge among `others` joins
// needles at most one apart. `slot_of` maps a node of `others` to the nodes
// of `cycle` it shares column edges with: two where it decreases (or
// increases) onto them, whose stitch is made where both loops are, on
// either's needle, so an edge is near enough where any choice of its ends
// is (two decreases side by side join stitches two needles apart, as any
// row that shapes does).
bool tube_layout_exists(const std::vector<int>& cycle, const std::vector<Edge>& others,
                        const std::map<int, std::vector<int>>& slot_of) {
  const int p = static_cast<int>(cycle.size());
  std::map<int, int> index;  // node -> position in cycle
  for (int i = 0; i < p; ++i) index[cycle[i]] = i;
  // Per row edge among others, the cycle positions its ends may stand for.
  std::vector<std::pair<std::vector<int>, std::vector<int>>> pairs;
  for (const Edge& e : others) {
    auto a = slot_of.find(e.from), b = slot_of.find(e.to);
    if (a == slot_of.end() || b == slot_of.end()) continue;
    std::vector<int> pa, pb;
    for (int n : a->second) pa.push_back(index[n]);
    for (int n : b->second) pb.push_back(index[n]);
    pairs.emplace_back(std::move(pa), std::move(pb));
  }
  std::vector<int> needle(p);
  for (int f : {p / 2, (p + 1) / 2}) {
    const int back = p - f;
    for (int off = -1; off <= 1; ++off)
      for (int r = 0; r < p; ++r) {
        for (int k = 0; k < p; ++k) {
          int pos = (k - r + p) % p;  // position along the layout
          needle[k] = pos < f ? pos : (back - 1 - (pos - f)) + off;
        }
        bool ok = true;
        for (const auto& [pa, pb] : pairs) {
          bool near = false;
          for (int a : pa)
            for (int b : pb) near = near || std::abs(needle[a] - needle[b]) <= 1;
          if (!near) {
            ok = false;
            break;
          }
        }
        if (ok) return true;
      }
  }
  return false;
}

}  // namespace

// 6.6: at a split or merge, the single cycle on one side can be laid out on
// the two beds so that the rows on the other side are not stretched.
std::vector<Violation> check_feasible_splits_merges(const KnitGraph& g) {
  if (!valid(g)) return {structure_only()};
  Adjacency adj(g);
  int k = 0;
  std::vector<int> comp = row_components(g, k);
  std::vector<std::set<int>> next(k), prev(k);
  std::vector<int> any_node(k, -1);
  for (std::size_t i = 0; i < g.nodes.size(); ++i)
    if (any_node[comp[i]] < 0) any_node[comp[i]] = static_cast<int>(i);
  for (const Edge& e : g.columns) {
    next[comp[e.from]].insert(comp[e.to]);
    prev[comp[e.to]].insert(comp[e.from]);
  }
  std::vector<Violation> out;
  auto check = [&](int c, const std::set<int>& others, bool split) {
    std::vector<int> cycle = cycle_order(adj, any_node[c]);
    if (cycle.empty()) return;  // 6.5 reports non-cycles
    std::map<int, std::vector<int>> slot_of;
    for (int n : cycle)
      for (int m : split ? adj.col_out[n] : adj.col_in[n]) slot_of[m].push_back(n);
    std::vector<Edge> other_rows;
    for (const Edge& e : g.rows)
      if (others.count(comp[e.from])) other_rows.push_back(e);
    if (!tube_layout_exists(cycle, other_rows, slot_of))
      out.push_back({"6.6", cycle,
                     std::string(split ? "split" : "merge") + " of a " + std::to_string(cycle.size()) +
                         "-node cycle into " + std::to_string(others.size()) +
                         " rows has no layout on two beds without stretching a row"});
  };
  for (int c = 0; c < k; ++c) {
    if (next[c].size() > 1) check(c, next[c], true);
    if (prev[c].size() > 1) check(c, prev[c], false);
  }
  return out;
}

// 6.7: time increases along column edges; row edges stay near one time.
std::vector<Violation> check_time_aligned(const KnitGraph& g, double tol) {
  if (!valid(g)) return {structure_only()};
  std::vector<Violation> out;
  std::vector<double> steps;
  for (const Edge& e : g.columns) {
    double dt = g.nodes[e.to].time - g.nodes[e.from].time;
    if (!(dt > 0))
      out.push_back({"6.7", {e.from, e.to},
                     "time does not increase along column edge " + std::to_string(e.from) + "->" + std::to_string(e.to)});
    else
      steps.push_back(dt);
  }
  if (steps.empty()) return out;
  std::nth_element(steps.begin(), steps.begin() + steps.size() / 2, steps.end());
  const double limit = tol * steps[steps.size() / 2];
  for (const Edge& e : g.rows) {
    double dt = std::fabs(g.nodes[e.to].time - g.nodes[e.from].time);
    if (dt > limit)
      out.push_back({"6.7", {e.from, e.to},
                     "row edge " + std::to_string(e.from) + "->" + std::to_string(e.to) + " spans a time difference of " +
                         std::to_string(dt) + " (limit " + std::to_string(limit) + ")"});
  }
  return out;
}

double edge_length(const KnitGraph& g, const Edge& e) {
  const auto& a = g.nodes[e.from].position;
  const auto& b = g.nodes[e.to].position;
  return std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]));
}

EdgeLengthStats edge_length_stats(const KnitGraph& g, double tol) {
  auto stats = [&](const std::vector<Edge>& es, double target) {
    LengthStats s;
    s.target = target;
    if (!(target > 0)) return s;
    std::size_t close = 0;
    double sum = 0;
    for (const Edge& e : es) {
      if (e.from < 0 || e.to < 0 || static_cast<std::size_t>(e.from) >= g.nodes.size() ||
          static_cast<std::size_t>(e.to) >= g.nodes.size())
        continue;
      double len = edge_length(g, e);
      double err = std::fabs(len - target) / target;
      sum += err;
      s.max_relative_error = std::max(s.max_relative_error, err);
      close += err <= tol;
      ++s.count;
    }
    if (s.count) {
      s.mean_relative_error = sum / s.count;
      s.within_tolerance = static_cast<double>(close) / s.count;
    }
    return s;
  };
  return {stats(g.rows, g.stitch_width_mm), stats(g.columns, 2.0 * g.stitch_height_mm)};
}

std::vector<Violation> check_low_stretch(const KnitGraph& g, double tol, double min_close) {
  std::vector<Violation> out;
  if (min_close <= 0) return out;
  EdgeLengthStats s = edge_length_stats(g, tol);
  auto pct = [](double f) { return std::to_string(static_cast<int>(std::round(f * 100))) + "%"; };
  if (s.rows.count && s.rows.within_tolerance < min_close)
    out.push_back({"6.8", {}, "only " + pct(s.rows.within_tolerance) + " of row edges are within " + pct(tol) +
                                  " of the stitch width (needs " + pct(min_close) + ")"});
  if (s.columns.count && s.columns.within_tolerance < min_close)
    out.push_back({"6.8", {}, "only " + pct(s.columns.within_tolerance) + " of column edges are within " + pct(tol) +
                                  " of twice the stitch height (needs " + pct(min_close) + ")"});
  return out;
}

std::vector<Violation> check_properties(const KnitGraph& g, const CheckOptions& opt) {
  std::vector<Violation> all = check_structure(g);
  if (!all.empty()) return all;
  auto add = [&](std::vector<Violation> v) {
    if (v.size() > opt.max_violations_per_property) {
      std::size_t more = v.size() - opt.max_violations_per_property;
      std::string prop = v.front().property;
      v.resize(opt.max_violations_per_property);
      v.push_back({prop, {}, std::to_string(more) + " more violations of property " + prop + " not listed"});
    }
    all.insert(all.end(), v.begin(), v.end());
  };
  add(check_consistently_oriented(g));
  add(check_helix_free(g));
  add(check_node_degree(g));
  add(check_simple_short_rows(g));
  add(check_simple_splits_merges(g));
  add(check_feasible_splits_merges(g));
  add(check_time_aligned(g, opt.row_time_tolerance));
  add(check_low_stretch(g, opt.length_tolerance, opt.min_close_fraction));
  return all;
}

std::string to_json(const KnitGraph& g) {
  nlohmann::ordered_json j;
  j["format"] = "knitd-knitgraph";
  j["version"] = 1;
  j["stitch_width_mm"] = g.stitch_width_mm;
  j["stitch_height_mm"] = g.stitch_height_mm;
  auto nodes = nlohmann::ordered_json::array();
  for (const Node& n : g.nodes) {
    nlohmann::ordered_json o;
    o["position"] = n.position;
    if (n.face >= 0) {
      o["face"] = n.face;
      o["bary"] = n.bary;
    }
    o["time"] = n.time;
    nodes.push_back(o);
  }
  j["nodes"] = nodes;
  auto edges = [](const std::vector<Edge>& es) {
    auto a = nlohmann::ordered_json::array();
    for (const Edge& e : es) a.push_back({e.from, e.to});
    return a;
  };
  j["rows"] = edges(g.rows);
  j["columns"] = edges(g.columns);
  return j.dump();
}

Expected<KnitGraph> from_json(std::string_view text, std::string_view source) {
  auto fail = [&](const std::string& m) {
    return make_error(ErrorCode::InvalidArgument, "knit graph: " + m, Where{std::string(source)});
  };
  nlohmann::json j = nlohmann::json::parse(text.begin(), text.end(), nullptr, false);
  if (j.is_discarded() || !j.is_object()) return fail("not a JSON object");
  if (j.value("format", "") != "knitd-knitgraph") return fail("\"format\" must be \"knitd-knitgraph\"");
  if (!j.contains("version") || !j["version"].is_number_integer() || j["version"].get<int>() != 1)
    return fail("unsupported \"version\" (this build reads version 1)");
  KnitGraph g;
  auto num = [&](const char* k, double& out) -> bool {
    if (!j.contains(k)) return true;
    if (!j[k].is_number()) return false;
    out = j[k].get<double>();
    return true;
  };
  if (!num("stitch_width_mm", g.stitch_width_mm) || !num("stitch_height_mm", g.stitch_height_mm))
    return fail("stitch sizes must be numbers");
  if (!j.contains("nodes") || !j["nodes"].is_array()) return fail("\"nodes\" must be an array");
  for (std::size_t i = 0; i < j["nodes"].size(); ++i) {
    const auto& o = j["nodes"][i];
    std::string where = "nodes[" + std::to_string(i) + "]";
    if (!o.is_object()) return fail(where + " must be an object");
    Node n;
    auto vec3 = [&](const char* k, std::array<double, 3>& out) -> bool {
      const auto& a = o[k];
      if (!a.is_array() || a.size() != 3) return false;
      for (int c = 0; c < 3; ++c) {
        if (!a[c].is_number()) return false;
        out[c] = a[c].get<double>();
      }
      return true;
    };
    if (!o.contains("position") || !vec3("position", n.position)) return fail(where + ".position must be [x, y, z]");
    if (o.contains("face")) {
      if (!o["face"].is_number_integer()) return fail(where + ".face must be an integer");
      n.face = o["face"].get<int>();
      if (!o.contains("bary") || !vec3("bary", n.bary)) return fail(where + ".bary must be [a, b, c]");
    }
    if (o.contains("time")) {
      if (!o["time"].is_number()) return fail(where + ".time must be a number");
      n.time = o["time"].get<double>();
    }
    g.nodes.push_back(n);
  }
  auto edges = [&](const char* k, std::vector<Edge>& out) -> std::optional<Error> {
    if (!j.contains(k)) return std::nullopt;
    if (!j[k].is_array()) return fail(std::string("\"") + k + "\" must be an array");
    for (std::size_t i = 0; i < j[k].size(); ++i) {
      const auto& e = j[k][i];
      if (!e.is_array() || e.size() != 2 || !e[0].is_number_integer() || !e[1].is_number_integer())
        return fail(std::string(k) + "[" + std::to_string(i) + "] must be [from, to]");
      Edge ed{e[0].get<int>(), e[1].get<int>()};
      if (ed.from < 0 || ed.to < 0 || static_cast<std::size_t>(ed.from) >= g.nodes.size() ||
          static_cast<std::size_t>(ed.to) >= g.nodes.size())
        return fail(std::string(k) + "[" + std::to_string(i) + "] refers to a node that does not exist");
      out.push_back(ed);
    }
    return std::nullopt;
  };
  if (auto e = edges("rows", g.rows)) return *e;
  if (auto e = edges("columns", g.columns)) return *e;
  return g;
}

}  // namespace knitd::knitgraph
