#include "core/knitgraph/knitgraph.hpp"

#include "tests/knitgraph/graphs.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace knitd::knitgraph {
namespace {

using test::tube;

bool has_property(const std::vector<Violation>& vs, const std::string& p) {
  for (const auto& v : vs)
    if (v.property == p) return true;
  return false;
}

TEST(KnitGraphChecks, TubePassesEveryProperty) {
  KnitGraph g = tube(8, 4);
  CheckOptions opt;
  opt.min_close_fraction = 0.9;
  auto vs = check_properties(g, opt);
  for (const auto& v : vs) ADD_FAILURE() << v.property << ": " << v.message;
  auto s = edge_length_stats(g);
  EXPECT_NEAR(s.rows.within_tolerance, 1.0, 1e-12);
  EXPECT_NEAR(s.columns.within_tolerance, 1.0, 1e-12);
  EXPECT_LT(s.rows.max_relative_error, 1e-9);
}

TEST(KnitGraphChecks, Structure) {
  KnitGraph g = tube(4, 2);
  g.rows.push_back({0, 99});
  EXPECT_TRUE(has_property(check_structure(g), "structure"));
  g = tube(4, 2);
  g.columns.push_back(g.columns[0]);
  EXPECT_TRUE(has_property(check_structure(g), "structure"));
}

TEST(KnitGraphChecks, Property61ReversedRow) {
  KnitGraph g = tube(4, 2);
  // Reverse the second row's direction.
  for (auto& e : g.rows)
    if (e.from >= 4) std::swap(e.from, e.to);
  auto v = check_consistently_oriented(g);
  ASSERT_FALSE(v.empty());
  EXPECT_EQ(v[0].property, "6.1");
  EXPECT_EQ(v[0].nodes.size(), 4u);
}

TEST(KnitGraphChecks, Property62Helix) {
  KnitGraph g = tube(4, 3);
  // A column edge from the top row back down to the bottom one closes a cycle.
  g.columns.push_back({9, 1});
  EXPECT_TRUE(has_property(check_helix_free(g), "6.2"));
  // A column edge inside one row is a helix too.
  KnitGraph h = tube(4, 2);
  h.columns.push_back({0, 2});
  EXPECT_TRUE(has_property(check_helix_free(h), "6.2"));
}

TEST(KnitGraphChecks, Property63Degree) {
  KnitGraph g = tube(4, 3);
  g.columns.push_back({0, 5});
  g.columns.push_back({0, 7});  // node 0 now has three outgoing column edges
  auto v = check_node_degree(g);
  ASSERT_EQ(v.size(), 1u);
  EXPECT_EQ(v[0].nodes, std::vector<int>{0});
}

TEST(KnitGraphChecks, Property64ShortRowEnd) {
  // Two full cycles with a short row of three nodes on top whose end has two
  // column edges in.
  KnitGraph g = tube(6, 2);
  int base = static_cast<int>(g.nodes.size());
  for (int i = 0; i < 3; ++i) g.nodes.push_back({{0, 0, 10.0 + i}, -1, {}, 2.0});
  g.rows.push_back({base, base + 1});
  g.rows.push_back({base + 1, base + 2});
  g.columns.push_back({6, base});
  g.columns.push_back({7, base + 1});
  g.columns.push_back({8, base + 2});
  EXPECT_TRUE(check_simple_short_rows(g).size() == 2u);  // ends lack an outgoing column edge
  g.columns.push_back({9, base + 2});
  auto v = check_simple_short_rows(g);
  bool named = false;
  for (const auto& x : v) named |= x.nodes == std::vector<int>{base + 2};
  EXPECT_TRUE(named);
}

// A cycle of 8 splitting into two cycles of 4.
KnitGraph split_graph(bool twisted) {
  KnitGraph g;
  g.stitch_width_mm = 1;
  g.stitch_height_mm = 1;
  for (int i = 0; i < 8; ++i) g.nodes.push_back({{double(i), 0, 0}, -1, {}, 0.0});
  for (int i = 0; i < 8; ++i) g.nodes.push_back({{double(i), 0, 2}, -1, {}, 1.0});
  for (int i = 0; i < 8; ++i) g.rows.push_back({i, (i + 1) % 8});
  // Children: nodes 8..11 and 12..15 as cycles; each linked 1-1 above the parent.
  std::vector<int> a = {8, 9, 10, 11}, b = {12, 13, 14, 15};
  for (int i = 0; i < 4; ++i) {
    g.rows.push_back({a[i], a[(i + 1) % 4]});
    g.rows.push_back({b[i], b[(i + 1) % 4]});
  }
  // Contiguous arcs: parent 0..3 -> child a, 4..7 -> child b. Twisted:
  // interleave, which no tube layout can keep unstretched.
  for (int i = 0; i < 8; ++i) {
    int child = twisted ? (i % 2 == 0 ? a[i / 2] : b[i / 2]) : (i < 4 ? a[i] : b[i - 4]);
    g.columns.push_back({i, child});
  }
  return g;
}

TEST(KnitGraphChecks, Property65And66Splits) {
  KnitGraph ok = split_graph(false);
  EXPECT_TRUE(check_simple_splits_merges(ok).empty());
  EXPECT_TRUE(check_feasible_splits_merges(ok).empty());
  KnitGraph bad = split_graph(true);
  EXPECT_TRUE(check_simple_splits_merges(bad).empty());
  EXPECT_TRUE(has_property(check_feasible_splits_merges(bad), "6.6"));
  // Breaking 1-1: a child node fed by two parents.
  KnitGraph two = split_graph(false);
  two.columns.push_back({1, 8});
  EXPECT_TRUE(has_property(check_simple_splits_merges(two), "6.5"));
  // A short row on a tube changes no topology: no split or merge, though
  // the cycle above takes loops from the short row and the cycle below.
  EXPECT_TRUE(check_simple_splits_merges(test::tube_with_short_row()).empty());
  EXPECT_TRUE(check_simple_short_rows(test::tube_with_short_row()).empty());
}

// A 24-node cycle goes on to a short row over half of it (1-1) and, over
// the other half, straight to the cycle above, which narrows there by four
// decreases side by side (gen-elbow's last row before its slanted end
// boundary). Each decrease's stitch is made where both its loops are, on
// either's needle, so neighbouring stitches join needles one apart: 6.6
// holds. Taking one loop of each (the later) put them two apart, three
// times in six needles, which no fold of a tube layout can absorb.
TEST(KnitGraphChecks, Property66CountsADecreaseOnEitherNeedle) {
  KnitGraph g;
  g.stitch_width_mm = 1;
  g.stitch_height_mm = 1;
  auto node = [&](double x, double z, double t) {
    g.nodes.push_back({{x, 0, z}, -1, {}, t});
    return static_cast<int>(g.nodes.size()) - 1;
  };
  std::vector<int> below, chain, above;
  for (int i = 0; i < 24; ++i) below.push_back(node(i, 0, 0));
  for (int i = 0; i < 12; ++i) chain.push_back(node(i, 2, 1));
  for (int i = 0; i < 24; ++i) g.rows.push_back({below[i], below[(i + 1) % 24]});
  for (int i = 0; i + 1 < 12; ++i) g.rows.push_back({chain[i], chain[i + 1]});
  for (int i = 0; i < 12; ++i) g.columns.push_back({below[i], chain[i]});
  // The cycle above: over the chain 1-1, then over below[12..23]: four
  // decreases (12+13, 14+15, 16+17, 18+19), then 20..23 1-1.
  for (int i = 0; i < 12; ++i) g.columns.push_back({chain[i], above.emplace_back(node(i, 4, 2))});
  for (int d = 0; d < 4; ++d) {
    const int n = above.emplace_back(node(12.5 + 2 * d, 4, 2));
    g.columns.push_back({below[12 + 2 * d], n});
    g.columns.push_back({below[13 + 2 * d], n});
  }
  for (int i = 20; i < 24; ++i) g.columns.push_back({below[i], above.emplace_back(node(i, 4, 2))});
  for (std::size_t i = 0; i < above.size(); ++i) g.rows.push_back({above[i], above[(i + 1) % above.size()]});
  EXPECT_TRUE(check_feasible_splits_merges(g).empty());
  // The same cycle above fed by loops that lie apart is still refused: its
  // first four nodes over below[12, 16, 20, 0] instead.
  KnitGraph far = g;
  far.columns.clear();
  for (int i = 0; i < 12; ++i) far.columns.push_back({below[i], chain[i]});
  for (int i = 0; i < 12; ++i) far.columns.push_back({chain[i], above[i]});
  for (int d = 0; d < 4; ++d) far.columns.push_back({below[(12 + 4 * d) % 24], above[12 + d]});
  for (int i = 20; i < 24; ++i) far.columns.push_back({below[i], above[16 + i - 20]});
  EXPECT_TRUE(has_property(check_feasible_splits_merges(far), "6.6"));
}

TEST(KnitGraphChecks, Property67Time) {
  KnitGraph g = tube(4, 3);
  g.nodes[5].time = 0.0;  // below its column predecessor
  auto v = check_time_aligned(g, 0.5);
  ASSERT_FALSE(v.empty());
  EXPECT_EQ(v[0].property, "6.7");
  KnitGraph r = tube(4, 3);
  r.nodes[4].time = 1.9;  // a row edge spanning most of a row step
  EXPECT_TRUE(has_property(check_time_aligned(r, 0.5), "6.7"));
}

TEST(KnitGraphChecks, Property68Stretch) {
  KnitGraph g = tube(8, 3, 3.66, 1.73);
  g.stitch_width_mm = 5.0;  // rows now 27% short of the target
  auto v = check_low_stretch(g, 0.10, 0.9);
  ASSERT_EQ(v.size(), 1u);
  EXPECT_EQ(v[0].property, "6.8");
  EXPECT_NEAR(edge_length_stats(g).rows.within_tolerance, 0.0, 1e-12);
}

TEST(KnitGraphJson, RoundTrip) {
  KnitGraph g = tube(5, 3);
  g.nodes[2].face = 7;
  g.nodes[2].bary = {0.2, 0.3, 0.5};
  auto back = from_json(to_json(g));
  ASSERT_TRUE(back) << back.error().to_string();
  EXPECT_EQ(back->rows, g.rows);
  EXPECT_EQ(back->columns, g.columns);
  ASSERT_EQ(back->nodes.size(), g.nodes.size());
  EXPECT_EQ(back->nodes[2].face, 7);
  EXPECT_DOUBLE_EQ(back->nodes[2].bary[2], 0.5);
  EXPECT_DOUBLE_EQ(back->nodes[3].position[1], g.nodes[3].position[1]);
  EXPECT_DOUBLE_EQ(back->stitch_width_mm, g.stitch_width_mm);
  EXPECT_FALSE(from_json("{\"format\":\"knitd-knitgraph\",\"version\":1,\"nodes\":[],\"rows\":[[0,1]]}"));
  EXPECT_FALSE(from_json("[1,2]"));
}

}  // namespace
}  // namespace knitd::knitgraph
