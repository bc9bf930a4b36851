#include "core/trace/trace.hpp"

#include <algorithm>
#include <limits>
#include <set>

namespace knitd::trace {

namespace {

Error unsupported(const std::string& msg, int node) {
  return make_error(ErrorCode::Unsupported, "trace: node " + std::to_string(node) + ": " + msg);
}

double dist2(const std::array<double, 3>& a, const std::array<double, 3>& b) {
  double x = a[0] - b[0], y = a[1] - b[1], z = a[2] - b[2];
  return x * x + y * y + z * z;
}

}  // namespace

Expected<TracedYarn> trace(const knitgraph::KnitGraph& g, TraceStats* stats, const TraceOptions& options) {
  if (auto v = knitgraph::check_structure(g); !v.empty())
    return make_error(ErrorCode::InvalidArgument, "trace: " + v.front().message);
  if (auto v = knitgraph::check_node_degree(g); !v.empty())
    return make_error(ErrorCode::InvalidArgument, "trace: " + v.front().message);
  const int n = static_cast<int>(g.nodes.size());
  std::vector<int> row_next(n, -1), row_prev_count(n, 0);
  std::vector<std::vector<int>> col_in(n), col_out(n);
  for (const auto& e : g.rows) {
    row_next[e.from] = e.to;
    ++row_prev_count[e.to];
  }
  for (const auto& e : g.columns) {
    col_out[e.from].push_back(e.to);
    col_in[e.to].push_back(e.from);
  }
  std::vector<int> row_prev(n, -1);
  for (const auto& e : g.rows) row_prev[e.to] = e.from;
  for (int v = 0; v < n; ++v)
    if (row_prev_count[v] > 1) return make_error(ErrorCode::InvalidArgument, "trace: node " + std::to_string(v) + " has two row predecessors");

  // Rows in row-edge order: chains (short rows) from their first node, then cycles.
  std::vector<int> row_of(n, -1), index_in_row(n, 0);
  std::vector<std::vector<int>> rows;
  std::vector<bool> chain;
  auto collect = [&](int v, bool is_chain) {
    std::vector<int> r;
    for (int u = v; u >= 0 && row_of[u] < 0; u = row_next[u]) {
      row_of[u] = static_cast<int>(rows.size());
      index_in_row[u] = static_cast<int>(r.size());
      r.push_back(u);
    }
    rows.push_back(std::move(r));
    chain.push_back(is_chain);
  };
  for (int v = 0; v < n; ++v)
    if (row_prev_count[v] == 0) collect(v, true);
  for (int v = 0; v < n; ++v)
    if (row_of[v] < 0) collect(v, false);
  const int nr = static_cast<int>(rows.size());
  std::vector<std::set<int>> below(nr), above(nr);
  for (const auto& e : g.columns) {
    below[row_of[e.to]].insert(row_of[e.from]);
    above[row_of[e.from]].insert(row_of[e.to]);
  }
  TraceStats st;
  for (int r = 0; r < nr; ++r) {
    st.starting_rows += below[r].empty();
    st.splits += above[r].size() > 1;
  }

  TracedYarn out;
  out.stitches.reserve(static_cast<std::size_t>(2 * n));
  std::vector<std::int32_t> first(n, kNone), second(n, kNone);
  std::vector<bool> done(nr, false);
  std::vector<int> rows_below_left(nr);
  for (int r = 0; r < nr; ++r) rows_below_left[r] = static_cast<int>(below[r].size());
  auto ready = [&](int r) { return !done[r] && rows_below_left[r] == 0; };

  // A node's first stitch pulls through the loops of the nodes below it (none:
  // a start; two: a decrease); its second through its first (the nodes above
  // pulling through it: none, an end; two, an increase).
  auto first_stitch = [&](int v, std::uint32_t yarn, StitchDir dir) {
    Stitch s;
    s.yarn = yarn;
    s.dir = dir;
    s.position = g.nodes[v].position;
    const auto id = static_cast<std::int32_t>(out.stitches.size());
    std::vector<std::int32_t> ins;
    for (int p : col_in[v]) ins.push_back(second[p]);
    std::sort(ins.begin(), ins.end());  // the loop the yarn made first comes first
    s.type = ins.empty() ? StitchType::Start : ins.size() == 2 ? StitchType::Decrease : StitchType::Knit;
    for (std::size_t q = 0; q < ins.size(); ++q) {
      s.in[q] = ins[q];
      Stitch& p = out.stitches[ins[q]];
      (p.out[0] == kNone ? p.out[0] : p.out[1]) = id;
    }
    first[v] = id;
    out.stitches.push_back(s);
  };
  auto second_stitch = [&](int v, std::uint32_t yarn, StitchDir dir) {
    Stitch s;
    s.yarn = yarn;
    s.dir = dir;
    s.position = g.nodes[v].position;
    const auto id = static_cast<std::int32_t>(out.stitches.size());
    s.type = col_out[v].empty() ? StitchType::End : col_out[v].size() == 2 ? StitchType::Increase : StitchType::Knit;
    s.in[0] = first[v];
    out.stitches[first[v]].out[0] = id;
    second[v] = id;
    out.stitches.push_back(s);
  };

  auto knit_row = [&](int r, int start, std::uint32_t yarn) {
    const auto& row = rows[r];
    const int len = static_cast<int>(row.size());
    for (int course = 0; course < 2; ++course)
      for (int k = 0; k < len; ++k) {
        const int v = row[(start + k) % len];
        if (course == 0) first_stitch(v, yarn, StitchDir::Anticlockwise);
        else second_stitch(v, yarn, StitchDir::Anticlockwise);
      }
    done[r] = true;
    for (int a : above[r]) --rows_below_left[a];
  };

  // A short row (a chain), rules 6.2, 6.4 and 6.5: the yarn enters at its
  // last node and knits it against the row order; at its first node it tucks
  // on the loop beside the first node's parent (rule 6.4), turns and knits
  // the row again in row order (each node's second stitch), leaving at the
  // node it came in at, in the direction the tube is knit (rule 6.5). The tuck
  // and the miss that turns over it sit on that neighbour's column.
  auto knit_short_row = [&](int r, std::uint32_t yarn) -> Expected<bool> {
    const auto& row = rows[r];
    const int len = static_cast<int>(row.size());
    auto push = [&](Stitch s) {
      out.stitches.push_back(s);
      return static_cast<std::int32_t>(out.stitches.size() - 1);
    };
    for (int k = len - 1; k >= 0; --k) first_stitch(row[k], yarn, StitchDir::Clockwise);
    // Rule 6.4: the tuck beside the first node's parent, on the side the yarn travels.
    const int s0 = row[0];
    if (col_in[s0].empty()) return unsupported("a short row with nothing below its first node has nowhere to tuck", s0);
    const int parent = col_in[s0].front();
    const int q = row_prev[parent];
    if (q < 0 || second[q] == kNone) return unsupported("the short row's turn has no loop beside it to tuck on", s0);
    if (col_out[q].size() != 1)
      return unsupported("the short row would tuck on node " + std::to_string(q) + ", whose column ends or splits there", s0);
    Stitch t;
    t.yarn = yarn;
    t.type = StitchType::Tuck;
    t.dir = StitchDir::Clockwise;
    t.position = g.nodes[q].position;
    t.in[0] = second[q];
    const std::int32_t tid = static_cast<std::int32_t>(out.stitches.size());
    out.stitches[second[q]].out[0] = tid;
    push(t);
    Stitch m = t;
    m.type = StitchType::Miss;
    m.dir = StitchDir::Anticlockwise;
    m.in[0] = tid;
    const std::int32_t mid = tid + 1;
    out.stitches[tid].out[0] = mid;
    push(m);
    second[q] = mid;  // the column above q goes on from the miss
    for (int k = 0; k < len; ++k) second_stitch(row[k], yarn, StitchDir::Anticlockwise);
    done[r] = true;
    for (int a : above[r]) --rows_below_left[a];
    return true;
  };

  std::uint32_t yarn = 0;
  int rows_done = 0;
  while (rows_done < nr) {
    // Rule 6.1: a new yarn on the lowest-numbered ready row.
    int r = -1;
    for (int q = 0; q < nr && r < 0; ++q)
      if (ready(q)) r = q;
    if (r < 0) return make_error(ErrorCode::Internal, "trace: no row is ready (the graph is not helix-free)");
    ++yarn;
    int start = 0;
    for (;;) {
      if (chain[r]) {
        auto ok = knit_short_row(r, yarn);
        if (!ok) return ok.error();
        ++st.short_rows;
      } else {
        knit_row(r, start, yarn);
      }
      ++rows_done;
      // Rule 6.2: go on to a ready row above, beside the last stitch.
      const int last = chain[r] ? rows[r].back() : rows[r][(start + static_cast<int>(rows[r].size()) - 1) % rows[r].size()];
      int next = -1, next_start = 0;
      for (int c : col_out[last])
        if (ready(row_of[c])) {
          next = row_of[c];
          next_start = index_in_row[c];
          break;
        }
      if (next < 0)
        for (int a : above[r])
          if (ready(a)) {
            next = a;
            double best = std::numeric_limits<double>::infinity();
            for (int u : rows[a])
              if (double d = dist2(g.nodes[u].position, g.nodes[last].position); d < best)
                best = d, next_start = index_in_row[u];
            break;
          }
      if (next < 0) break;  // rule 6.6: the yarn ends
      // The row starts one node on from the node above, which it knits last
      // (of an increase's two children, one on from the later): the yarn steps
      // up diagonally, and the row's first stitch is not made on the loop the
      // yarn has just made. autoknit's tracer does the same, and its scheduler
      // cannot read a trace that does not. Not into or out of a short row, and
      // not while another branch's loops wait beside this one: the scheduler
      // keeps the branches as arcs of one tube, and a start moving round one
      // of them rolls it against the others.
      auto another_branch_waits = [&] {
        for (int q = 0; q < nr; ++q)
          if (done[q])
            for (int a : above[q])
              if (!done[a] && a != next) return true;
        return false;
      };
      if (options.step_up == StepUp::Diagonal ? !chain[next] : !chain[r] && !chain[next] && !another_branch_waits()) {
        const int len = static_cast<int>(rows[next].size());
        for (int c : col_out[last])
          if (row_of[c] == next && rows[next][(next_start + 1) % len] == c) next_start = index_in_row[c];
        next_start = (next_start + 1) % len;
      }
      r = next;
      start = next_start;
    }
  }
  st.yarns = static_cast<int>(yarn);
  if (auto errs = check(out); !errs.empty())
    return make_error(ErrorCode::Internal, "trace produced an inconsistent yarn: " + errs.front().to_string());
  if (stats) *stats = st;
  return out;
}

}  // namespace knitd::trace
