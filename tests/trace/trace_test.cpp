#include "core/trace/trace.hpp"

// The one-page pipeline header must stay compilable.
#include "core/pipeline.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <iterator>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "core/field/time_field.hpp"
#include "core/io/files.hpp"
#include "core/remesh/remesh.hpp"
#include "tests/knitgraph/graphs.hpp"

namespace knitd::trace {
namespace {

using knitgraph::KnitGraph;

using test::tube;
using test::tube_with_short_row;

// The bound of thesis 6.1.2: n starting rows plus (k - 1) per k-way split.
int yarn_bound(const KnitGraph& g) {
  std::vector<int> row_of(g.nodes.size(), -1);
  std::vector<int> next(g.nodes.size(), -1);
  for (const auto& e : g.rows) next[e.from] = e.to;
  int nr = 0;
  for (std::size_t v = 0; v < g.nodes.size(); ++v) {
    if (row_of[v] >= 0) continue;
    for (int u = static_cast<int>(v); row_of[u] < 0; u = next[u]) row_of[u] = nr;
    ++nr;
  }
  std::vector<std::set<int>> below(nr), above(nr);
  for (const auto& e : g.columns) {
    below[row_of[e.to]].insert(row_of[e.from]);
    above[row_of[e.from]].insert(row_of[e.to]);
  }
  int bound = 0;
  for (int r = 0; r < nr; ++r) {
    bound += below[r].empty();
    if (above[r].size() > 1) bound += static_cast<int>(above[r].size()) - 1;
  }
  return bound;
}

TEST(Trace, TubeIsOneYarnKnittingEveryNodeTwice) {
  KnitGraph g = tube(6, 4);
  TraceStats st;
  auto t = trace(g, &st);
  ASSERT_TRUE(t) << t.error().to_string();
  EXPECT_EQ(st.yarns, 1);
  ASSERT_EQ(t->stitches.size(), 2 * g.nodes.size());
  EXPECT_TRUE(check(*t).empty());
  int starts = 0, ends = 0;
  for (const auto& s : t->stitches) {
    starts += s.type == StitchType::Start;
    ends += s.type == StitchType::End;
    EXPECT_EQ(s.yarn, 1u);
  }
  EXPECT_EQ(starts, 6);  // the first course of the bottom row
  EXPECT_EQ(ends, 6);    // the second course of the top row
  // Yarn order: bottom row twice around, then the next row.
  EXPECT_EQ(t->stitches[0].type, StitchType::Start);
  EXPECT_EQ(t->stitches[6].in[0], 0);  // second course pulls through the first
  // Rule 6.2: the next row starts one node on from the node above the last
  // stitch (node 5's second course, stitch 11), pulling through node 0's
  // (stitch 6); the node above node 5 is knit last, through stitch 11.
  EXPECT_EQ(t->stitches[12].in[0], 6);
  EXPECT_EQ(t->stitches[17].in[0], 11);
  // Round trip through the .st format.
  auto back = read_st(write_st(*t), "tube.st");
  ASSERT_TRUE(back) << back.error().to_string();
  EXPECT_EQ(back->stitches.size(), t->stitches.size());
}

// Adds a cycle of n nodes round the unit circle at height (and time) z; returns its first node.
int add_ring(KnitGraph& g, int n, double z) {
  const int base = static_cast<int>(g.nodes.size());
  for (int i = 0; i < n; ++i) g.nodes.push_back({{std::cos(2 * M_PI * i / n), std::sin(2 * M_PI * i / n), z}, -1, {}, z});
  for (int i = 0; i < n; ++i) g.rows.push_back({base + i, base + (i + 1) % n});
  return base;
}

KnitGraph remeshed(const std::string& name, double size_mm = 150);  // a shared mesh by distance, below

// Stitches whose first loop is the one the yarn made just before (the yarn
// stepping straight up a column, not after a turn). autoknit's scheduler
// cannot read a trace with one: it takes the yarn's last loop and the next
// stitch's as two loops side by side.
int straight_up_steps(const TracedYarn& t) {
  int n = 0;
  for (std::size_t i = 1; i < t.stitches.size(); ++i) {
    const Stitch& s = t.stitches[i];
    const Stitch& before = t.stitches[i - 1];
    n += s.in[0] == static_cast<std::int32_t>(i - 1) && s.yarn == before.yarn && s.type != StitchType::Tuck &&
         s.type != StitchType::Miss && before.type != StitchType::Tuck && before.type != StitchType::Miss;
  }
  return n;
}

TEST(Trace, RowsStartOneNodeOnFromTheNodeAbove) {
  // Row 0 of 4 nodes whose last node feeds two (row 1 has 5): row 1 starts
  // after both of that increase's children, at the node above node 0, so the
  // increase is not split between the start and the end of the course.
  KnitGraph g;
  auto ring = [&](int n, double z) { return add_ring(g, n, z); };
  int a = ring(4, 0), b = ring(5, 1);
  g.columns = {{a + 0, b + 0}, {a + 1, b + 1}, {a + 2, b + 2}, {a + 3, b + 3}, {a + 3, b + 4}};
  auto t = trace(g);
  ASSERT_TRUE(t) << t.error().to_string();
  EXPECT_EQ(t->stitches[8].in[0], 4);  // node a+0's second stitch
  EXPECT_EQ(straight_up_steps(*t), 0);
  // Shapes with no branch waiting beside another trace without a straight
  // step up; the glove's fingers wait beside each other, and their rows start
  // straight above (a start moving round one branch would roll it against
  // the others in the scheduler's tube).
  for (const char* name : {"gen-open-cylinder.obj", "sphere.obj", "gen-glove.obj"}) {
    auto tr = trace(remeshed(name));
    ASSERT_TRUE(tr) << name;
    if (std::string(name) == "gen-glove.obj") EXPECT_GT(straight_up_steps(*tr), 0) << name;
    else EXPECT_EQ(straight_up_steps(*tr), 0) << name;
  }
}

TEST(Trace, IncreasesAndDecreasesBecomeIAndD) {
  // Row 0: 4 nodes; row 1: 5 nodes (node 0 feeds two); row 2: 4 (two feed one).
  KnitGraph g;
  auto ring = [&](int n, double z) { return add_ring(g, n, z); };
  int a = ring(4, 0), b = ring(5, 1), c = ring(4, 2);
  g.columns = {{a + 0, b + 0}, {a + 0, b + 1}, {a + 1, b + 2}, {a + 2, b + 3}, {a + 3, b + 4},
               {b + 0, c + 0}, {b + 1, c + 1}, {b + 2, c + 1}, {b + 3, c + 2}, {b + 4, c + 3}};
  auto t = trace(g);
  ASSERT_TRUE(t) << t.error().to_string();
  int inc = 0, dec = 0;
  for (const auto& s : t->stitches) {
    inc += s.type == StitchType::Increase;
    dec += s.type == StitchType::Decrease;
  }
  EXPECT_EQ(inc, 1);
  EXPECT_EQ(dec, 1);
  EXPECT_TRUE(check(*t).empty());
}

TEST(Trace, ShortRowIsTuckedAndTurned) {
  const KnitGraph g = tube_with_short_row();
  ASSERT_TRUE(knitgraph::check_structure(g).empty());
  TraceStats st;
  auto t = trace(g, &st);
  ASSERT_TRUE(t) << t.error().to_string();
  EXPECT_TRUE(check(*t).empty());
  EXPECT_EQ(st.short_rows, 1);
  EXPECT_EQ(st.yarns, 1);
  // Every node knit twice, plus one tuck and one miss for the turn.
  EXPECT_EQ(t->stitches.size(), 2 * g.nodes.size() + 2);
  int tucks = 0, misses = 0;
  for (std::size_t i = 0; i < t->stitches.size(); ++i) {
    const Stitch& s = t->stitches[i];
    if (s.type == StitchType::Tuck) {
      ++tucks;
      // Rule 6.4: a reversed miss over the tuck follows it on the yarn.
      ASSERT_LT(i + 1, t->stitches.size());
      const Stitch& m = t->stitches[i + 1];
      EXPECT_EQ(m.type, StitchType::Miss);
      EXPECT_EQ(m.in[0], static_cast<std::int32_t>(i));
      EXPECT_NE(m.dir, s.dir);
      // The tuck sits beside the short row's first node's parent (node 7): on node 6.
      EXPECT_EQ(s.position, g.nodes[6].position);
      // The stitch below it is row 1's second stitch at node 6, and the miss feeds row 2 above node 6.
      EXPECT_EQ(t->stitches[s.in[0]].position, g.nodes[6].position);
      EXPECT_EQ(t->stitches[m.out[0]].position, g.nodes[12].position);
    }
    misses += s.type == StitchType::Miss;
  }
  EXPECT_EQ(tucks, 1);
  EXPECT_EQ(misses, 1);
  // The short row is knit against the row order, then with it (rules 6.4, 6.5).
  std::vector<std::pair<std::array<double, 3>, StitchDir>> short_row;
  for (const auto& s : t->stitches)
    for (int k = 18; k < 21; ++k)
      if (s.position == g.nodes[k].position) short_row.push_back({s.position, s.dir});
  ASSERT_EQ(short_row.size(), 6u);
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(short_row[k].first, g.nodes[20 - k].position);
    EXPECT_EQ(short_row[k].second, StitchDir::Clockwise);
    EXPECT_EQ(short_row[3 + k].first, g.nodes[18 + k].position);
    EXPECT_EQ(short_row[3 + k].second, StitchDir::Anticlockwise);
  }
  // In the stitch mesh the tuck and the miss over it are one turn face, and the mesh is acyclic.
  const auto& lib = stitchmesh::builtin_library();
  auto m = stitchmesh::from_traced(*t, lib);
  ASSERT_TRUE(m) << m.error().to_string();
  EXPECT_TRUE(stitchmesh::check(*m, lib).empty());
  EXPECT_TRUE(stitchmesh::topological_order(*m));
  EXPECT_EQ(stitchmesh::stats(*m, lib).turns, 1u);
}

TEST(Trace, ShortRowWithNowhereToTuckIsRefusedNamingANode) {
  // The same short row with nothing above node 6: its column ends there.
  KnitGraph g = tube_with_short_row();
  std::erase_if(g.columns, [](const knitgraph::Edge& e) { return e.from == 6; });
  auto t = trace(g);
  ASSERT_FALSE(t);
  EXPECT_EQ(t.error().code, ErrorCode::Unsupported);
  EXPECT_NE(t.error().message.find("node 18"), std::string::npos) << t.error().message;
}

KnitGraph remeshed(const std::string& name, double size_mm) {
  auto text = io::read_file(std::string(KNITD_MESHES_DIR) + "/" + name);
  EXPECT_TRUE(text);
  mesh::MeshOptions opt;
  opt.size_mm = size_mm;
  auto m = mesh::load_mesh({reinterpret_cast<const std::byte*>(text->data()), text->size()},
                           *mesh::format_from_name(name), opt, name);
  EXPECT_TRUE(m);
  remesh::StitchSize s;
  EXPECT_TRUE(mesh::refine(*m, mesh::max_edge_length(s.width_mm, s.height_mm)));
  auto solver = field::FieldSolver::create(m->tri);
  auto tf = field::time_field(m->tri, m->mm_per_unit, {}, *solver);
  auto g = remesh::remesh_by_distance(m->tri, tf->values, *solver, s);
  EXPECT_TRUE(g) << (g ? "" : g.error().to_string());
  return g ? std::move(*g) : KnitGraph{};
}

TEST(Trace, RemeshedShapesStayWithinTheYarnBound) {
  for (const char* name : {"gen-glove.obj", "torus.obj", "sphere.obj"}) {
    KnitGraph g = remeshed(name);
    ASSERT_FALSE(g.nodes.empty()) << name;
    TraceStats st;
    auto t = trace(g, &st);
    ASSERT_TRUE(t) << name << ": " << t.error().to_string();
    EXPECT_EQ(t->stitches.size(), 2 * g.nodes.size()) << name;
    EXPECT_LE(st.yarns, yarn_bound(g)) << name;
    EXPECT_TRUE(check(*t).empty()) << name;
    // No one-stitch yarns (autoknit's tracer makes them).
    std::map<std::uint32_t, int> per_yarn;
    for (const auto& s : t->stitches) ++per_yarn[s.yarn];
    for (const auto& [y, count] : per_yarn) EXPECT_GE(count, 6) << name << " yarn " << y;
  }
}

// The double torus splits round each hole and merges on the far side, where
// the merged row takes a branch's loops some stitches round from where the
// cycle holds that branch: compile rolls that branch's tube first, in its own
// needles beside the other's, and the program is proven (compile simulates
// it and checks the loop graph against the stitch mesh). Without the roll it
// stops at course 25 ("merges branches that have rolled against each other").
// A shared mesh remeshed, traced and built into a stitch mesh.
std::optional<stitchmesh::StitchMesh> stitch_mesh_of(const std::string& name, double size_mm = 150) {
  KnitGraph g = remeshed(name, size_mm);
  EXPECT_FALSE(g.nodes.empty());
  auto t = trace(g);
  EXPECT_TRUE(t) << t.error().to_string();
  if (!t) return std::nullopt;
  auto sm = stitchmesh::from_traced(*t, stitchmesh::builtin_library());
  EXPECT_TRUE(sm) << sm.error().to_string();
  if (!sm) return std::nullopt;
  return std::move(*sm);
}

// The same, compiled for the SWG-like profile (the proof included).
std::optional<schedule::CompileResult> compiled(const std::string& name, const schedule::CompileOptions& options = {},
                                                const std::string& machine = "swg091n2", double size_mm = 150) {
  auto profile = knitout::builtin_profile(machine);
  EXPECT_TRUE(profile);
  auto sm = stitch_mesh_of(name, size_mm);
  if (!profile || !sm) return std::nullopt;
  auto prog = schedule::compile(*sm, stitchmesh::builtin_library(), *profile, options);
  EXPECT_TRUE(prog) << name << ": " << prog.error().to_string();
  if (!prog) return std::nullopt;
  EXPECT_EQ(prog->stats.loops_left, 0u) << name;
  return std::move(*prog);
}

TEST(PipelineShared, DoubleTorusCompilesOnceABranchRollsBeforeTheMerge) {
  auto prog = compiled("double-torus.obj");
  ASSERT_TRUE(prog);
  EXPECT_GE(prog->yarns, 2);
}

// The double torus at 120 mm, at a merge: where branch layouts pay little for a
// waiting branch lying more on one bed than the other, the branch tube has
// no room to roll on the bed it is short of, and the schedule ends there.
// compile then schedules again with the branches held nearer balanced
// (CompileOptions::branch_balance), and the roll is made. Over the shared
// meshes at 100-250 mm, three runs compile so (the double torus at 120 and
// 220, the torus at 180).
TEST(PipelineShared, AMergeRollsOnceBranchesAreHeldNearerBalanced) {
  auto profile = knitout::builtin_profile("swg091n2");
  ASSERT_TRUE(profile);
  auto sm = stitch_mesh_of("double-torus.obj", 120);
  ASSERT_TRUE(sm);
  schedule::CompileOptions light;
  light.branch_balance = {10.0};
  auto failed = schedule::compile(*sm, stitchmesh::builtin_library(), *profile, light);
  ASSERT_FALSE(failed);
  EXPECT_EQ(failed.error().code, ErrorCode::Unsupported);
  EXPECT_NE(failed.error().message.find("merges branches"), std::string::npos) << failed.error().message;
  auto prog = schedule::compile(*sm, stitchmesh::builtin_library(), *profile, {});
  ASSERT_TRUE(prog) << prog.error().to_string();
  EXPECT_EQ(prog->stats.loops_left, 0u);
  EXPECT_EQ(prog->branch_balance, 100.0);
  schedule::CompileOptions none;
  none.branch_balance.clear();
  auto refused = schedule::compile(*sm, stitchmesh::builtin_library(), *profile, none);
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().code, ErrorCode::InvalidArgument);
}

// The torus splits round its hole into two branches, knit one after the
// other. Each branch lies round an edge of the tube on both beds (the
// waiting one too), so each is knit as a tube and the other's loops never
// sit between its stitches; the loops of columns that end at the crotch are
// bound off where they end. Without the branch layouts it stopped at course
// 73 (the merge could not roll a branch whose loops lay under the other's).
// Blub (a fish: fins split off the body) needs the same, and ended loops
// both before and after the waiting branch bound off; it stopped at course 9.
TEST(PipelineShared, BranchesLieRoundTheTubesEdges) {
  for (const char* name : {"torus.obj", "blub.obj"}) {
    auto prog = compiled(name);
    ASSERT_TRUE(prog) << name;
    EXPECT_GE(prog->yarns, 2) << name;
    EXPECT_GE(prog->bound_off, 1) << name;
  }
}

// The duck's neck narrows by seven decreases on one side of the back while
// the tube rolls round its corners (course 47): the staged roll makes the
// decreases on the way, and the whole duck compiles.
// The Kniterate's carriers come in from the left of the bed, and its public
// backend needs a carrier's first pass to run rightward. Three of the glove's
// yarns start on a leftward course (a finger's back bed); each is first taken
// rightward to its first needle by a miss.
TEST(PipelineShared, KniterateYarnsEnterFromTheLeft) {
  auto prog = compiled("gen-glove.obj", {}, "kniterate");
  ASSERT_TRUE(prog);
  std::istringstream in(prog->text);
  std::map<std::string, int> entering;  // carrier -> line of its 'in'
  int line = 0, missed_in = 0, yarns_in = 0;
  for (std::string l; std::getline(in, l);) {
    ++line;
    std::istringstream words(l);
    std::vector<std::string> w{std::istream_iterator<std::string>(words), {}};
    if (w.empty()) continue;
    if (w[0] == "in") {
      entering[w.at(1)] = line, ++yarns_in;
      continue;
    }
    if (w[0] != "knit" && w[0] != "tuck" && w[0] != "miss") continue;
    ASSERT_GE(w.size(), 4u) << line;
    if (!entering.erase(w[3])) continue;
    EXPECT_EQ(w[1], "+") << "line " << line << ": " << l;
    if (w[0] == "miss") ++missed_in;
  }
  EXPECT_TRUE(entering.empty());
  EXPECT_GE(yarns_in, 6);
  EXPECT_GE(missed_in, 3);
}

// The torus at 180 mm: before its merge the branch tube's back layer
// shifts a slot while the other branch holds the front needles beside it;
// only a racking past the other branch's edge makes room, and the planner
// now tries one (TransferPlan.BesideAnotherBranchALoopCrossesPastItsEdge).
// It stopped at course 89: "the branch tube cannot roll 9 of its 37 loops
// round first: closing its corners".
TEST(PipelineShared, TheTorusMergesAt180mm) {
  auto prog = compiled("torus.obj", {}, "swg091n2", 180);
  ASSERT_TRUE(prog);
  EXPECT_GE(prog->yarns, 2);
}

// The short rows before gen-elbow's slanted end boundary (and gen-pants'
// legs') turn one column further on each layer, and each turn tucks on the
// column before it: those columns' needles hold a loop and a tuck. Linked
// two into one boundary node, their decrease stacked four loops on a needle,
// and the Kniterate holds three: the proof refused both programs. Two such
// columns no longer share a decrease.
TEST(PipelineShared, TwoTuckedLoopsNeverShareADecrease) {
  for (const char* name : {"gen-elbow.obj", "gen-pants.obj"}) {
    auto prog = compiled(name, {}, "kniterate");
    EXPECT_TRUE(prog) << name;
  }
}

// Blub at 180 mm: the chain that binds off a yarn's last loops turns the
// tube's corner with a racking of 5, and two loops another yarn left waiting
// on opposite beds were then 9 needle spacings apart (made 2 apart, slack
// factor 4): the proof refused the program. The chain is cut before a step
// whose racking stretches waiting yarn.
TEST(PipelineShared, ABindOffChainDoesNotRackWaitingYarnBeyondSlack) {
  EXPECT_TRUE(compiled("blub.obj", {}, "swg091n2", 180));
}

// The duck (a long test: about 20 s): a chain binding off ended columns
// inside a course racked the beds by 2 while two loops of the first yarn
// waited on opposite beds 8 spacings apart (made 2 apart, the most slack
// factor 4 allows): at the rack they were 10 apart, and the proof refused the
// program. Such a chain is not made there. First seen at 250 mm; since levels
// come nearer where columns slant, the duck's graphs differ; at 275 mm the
// rule stops such a chain twelve times, though with the rule off that program
// passes the proof too (as at every size tried, 200-320 mm): this now checks
// that the duck compiles where the rule acts.
TEST(PipelineShared, AnInCourseBindOffDoesNotRackWaitingYarnBeyondSlack) {
  EXPECT_TRUE(compiled("bob-duck.obj", {}, "swg091n2", 275));
}

TEST(PipelineShared, DuckNarrowsWhileItRolls) { EXPECT_TRUE(compiled("bob-duck.obj")); }

// The bunny at 290 mm (a long test: about 12 s): a branch's yarn starts
// beside ended columns, which its first face binds off before it knits. The
// hook let go of the yarn before that chain, right after the yarn came in,
// and the machine refuses a releasehook before a stitch holds the yarn (the
// proof stopped the compile). The hook now lets go after the chain.
TEST(PipelineShared, AYarnBindingOffFirstIsReleasedAfterTheChain) {
  auto prog = compiled("bunny-closed.off", {}, "swg091n2", 290);
  ASSERT_TRUE(prog);
  EXPECT_GT(prog->bound_off, 0);
}

// The bunny's tail (a yarn of 14 faces) splits off early, its ears later;
// spot's legs and horns likewise. Knitting the ready course whose yarn has
// the fewest faces left finishes each small branch while the rest waits, so
// no more than one branch waits in the cycle at a time. With the earlier
// yarn first, the tail's loops waited under the head until its ears split:
// three waiting arcs that no tube layout keeps within slack (the bunny
// stopped at course 119, spot at 73).
TEST(PipelineShared, SmallBranchesAreKnitFirst) {
  for (const char* name : {"bunny-closed.off", "spot.obj"}) {
    auto prog = compiled(name);
    ASSERT_TRUE(prog) << name;
    EXPECT_GE(prog->yarns, 3) << name;
  }
}

// With a single carrier for the yarns a branch's yarn cannot start while
// another is in action, so the order waits for a free carrier: the glove's
// fingers are knit one yarn after the other, as with the earlier yarn first.
TEST(PipelineShared, ABranchYarnWaitsForAFreeCarrier) {
  schedule::CompileOptions one;
  one.yarn_carriers = {"3"};
  auto prog = compiled("gen-glove.obj", one);
  ASSERT_TRUE(prog);
  EXPECT_GE(prog->yarns, 2);
  // Each yarn brings the carrier in and takes it out before the next.
  int in_action = 0, most = 0;
  std::istringstream text(prog->text);
  for (std::string line; std::getline(text, line);) {
    if (line.rfind("in 3", 0) == 0 || line.rfind("inhook 3", 0) == 0) most = std::max(most, ++in_action);
    if (line.rfind("out 3", 0) == 0 || line.rfind("outhook 3", 0) == 0) --in_action;
  }
  EXPECT_EQ(most, 1);
}

// A real shape with decreases on both beds and at the tube's corners: every
// decrease retyped to one lean (and, with k2tog, every increase to make its
// new loop on the other side) compiles, and compile's proof has checked
// that each knits its loops stacked as the face says.
TEST(PipelineShared, SphereCompilesWithEitherLean) {
  auto sm = stitch_mesh_of("sphere.obj");
  ASSERT_TRUE(sm);
  const auto& lib = stitchmesh::builtin_library();
  auto profile = knitout::builtin_profile("swg091n2");
  ASSERT_TRUE(profile);
  for (const std::string lean : {"k2tog", "ssk"}) {
    stitchmesh::StitchMesh m = *sm;
    int retyped = 0;
    int flipped = 0;
    for (auto& f : m.faces) {
      if (f.code == "decrease-r" || f.code == "decrease-l") f.code = lean + f.code.substr(8), ++retyped;
      // With k2tog, the increases make their new loop behind the yarn too.
      if (lean == "k2tog" && (f.code == "increase-r" || f.code == "increase-l"))
        f.code = f.code == "increase-r" ? "increase-left-r" : "increase-right-l", ++flipped;
    }
    EXPECT_GE(retyped, 20);
    if (lean == "k2tog") {
      EXPECT_GE(flipped, 1);
    }
    auto prog = schedule::compile(m, lib, *profile);
    ASSERT_TRUE(prog) << lean << ": " << prog.error().to_string();
  }
}

}  // namespace
}  // namespace knitd::trace
