#include "core/trace/traced_yarn.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace knitd::trace {
namespace {

Stitch st(StitchType t, std::array<int, 2> in, std::array<int, 2> out, std::uint32_t yarn = 1,
          StitchDir d = StitchDir::Anticlockwise) {
  Stitch s;
  s.yarn = yarn;
  s.type = t;
  s.dir = d;
  s.in = in;
  s.out = out;
  s.position = {1.5 * s.in[0], 2.25, -3.0};
  return s;
}

// Three columns cast on; the first increases into two, the other two decrease into one.
TracedYarn small() {
  TracedYarn t;
  using T = StitchType;
  t.stitches = {
      st(T::Start, {-1, -1}, {3, -1}),  // 0
      st(T::Start, {-1, -1}, {4, -1}),  // 1
      st(T::Start, {-1, -1}, {5, -1}),  // 2
      st(T::Increase, {0, -1}, {6, 7}), // 3: one loop feeds two
      st(T::Knit, {1, -1}, {8, -1}),    // 4
      st(T::Knit, {2, -1}, {8, -1}),    // 5
      st(T::End, {3, -1}, {-1, -1}),    // 6
      st(T::End, {3, -1}, {-1, -1}, 1, StitchDir::Clockwise),  // 7
      st(T::Decrease, {4, 5}, {9, -1}), // 8: pulled through two loops
      st(T::End, {8, -1}, {-1, -1}),    // 9
  };
  return t;
}

TEST(TracedYarn, ValidTraceChecksAndRoundTrips) {
  TracedYarn t = small();
  auto errs = check(t);
  for (const auto& e : errs) ADD_FAILURE() << e.to_string();
  std::string text = write_st(t);
  EXPECT_EQ(text.substr(0, text.find('\n')), "1 s a -1 -1 3 -1 -1.5 2.25 -3");
  auto back = read_st(text, "t.st");
  ASSERT_TRUE(back) << back.error().to_string();
  ASSERT_EQ(back->stitches.size(), t.stitches.size());
  for (std::size_t i = 0; i < t.stitches.size(); ++i) {
    const Stitch &a = t.stitches[i], &b = back->stitches[i];
    EXPECT_EQ(a.yarn, b.yarn);
    EXPECT_EQ(a.type, b.type);
    EXPECT_EQ(a.dir, b.dir);
    EXPECT_EQ(a.in, b.in);
    EXPECT_EQ(a.out, b.out);
    for (int k = 0; k < 3; ++k) EXPECT_DOUBLE_EQ(a.position[k], b.position[k]);
  }
  EXPECT_EQ(write_st(*back), text);
}

TEST(TracedYarn, NanPositionsAreKept) {
  TracedYarn t = small();
  t.stitches[2].position = {NAN, 0, NAN};
  auto back = read_st(write_st(t), "t.st");
  ASSERT_TRUE(back) << back.error().to_string();
  EXPECT_TRUE(std::isnan(back->stitches[2].position[0]));
  EXPECT_EQ(back->stitches[2].position[1], 0.0);
}

TEST(TracedYarn, ReaderNamesTheLine) {
  struct Case {
    std::string text;
    std::int64_t line;
    const char* needle;
  };
  const std::vector<Case> cases = {
      {"1 s a -1 -1 1 -1 0 0 0\n1 e a 0 -1 -1\n", 2, "10 fields"},
      {"1 s a -1 -1 1 -1 0 0 0\n1 q a 0 -1 -1 -1 0 0 0\n", 2, "not one of"},
      {"1 s x -1 -1 1 -1 0 0 0\n", 1, "direction"},
      {"-1 s a -1 -1 -1 -1 0 0 0\n", 1, "non-negative integer"},
      {"1 s a -1 -1 1 -1 0 0 zero\n", 1, "not a number"},
      {"1 s a -1 -1 1 -1 0 0 0\n1 k a 0 -1 -1 -1 0 0 0\n", 2, "needs 1 in and 1 out"},
      {"1 s a -1 -1 1 -1 0 0 0\n1 e a 5 -1 -1 -1 0 0 0\n", 1, "does not list"},
      {"1 s a -1 -1 2 -1 0 0 0\n1 s a -1 -1 2 -1 0 0 0\n1 e a 0 -1 -1 -1 0 0 0\n", 2, "does not list"},
      {"1 s a -1 -1 1 -1 0 0 0\n\n1 e a 0 -1 -1 -1 0 0 0\n", 2, "empty line"},
      {"1 s a -1 -1 2 -1 0 0 0\n2 s a -1 -1 3 -1 0 0 0\n1 e a 0 -1 -1 -1 0 0 0\n2 e a 1 -1 -1 -1 0 0 0\n", 3,
       "one block"},
  };
  for (const auto& c : cases) {
    auto r = read_st(c.text, "x.st");
    ASSERT_FALSE(r) << c.text;
    EXPECT_EQ(r.error().where.line, c.line) << c.text << " -> " << r.error().to_string();
    EXPECT_NE(r.error().message.find(c.needle), std::string::npos) << r.error().to_string();
    EXPECT_EQ(r.error().where.file, "x.st");
  }
}

// autoknit's test files (autoknit-tests' st/test-*.st) number yarns from 0,
// which its scheduler takes: read so, they count from 1.
TEST(TracedYarn, YarnsNumberedFromZeroCountFromOne) {
  auto r = read_st("0 s a -1 -1 1 -1 0 0 0\n0 e a 0 -1 -1 -1 1 0 0\n1 s a -1 -1 3 -1 0 1 0\n1 e a 2 -1 -1 -1 1 1 0\n",
                   "z.st");
  ASSERT_TRUE(r) << r.error().to_string();
  ASSERT_EQ(r->stitches.size(), 4u);
  EXPECT_EQ(r->stitches[0].yarn, 1u);
  EXPECT_EQ(r->stitches[1].yarn, 1u);
  EXPECT_EQ(r->stitches[2].yarn, 2u);
  EXPECT_EQ(r->stitches[3].yarn, 2u);
  EXPECT_TRUE(check(*r).empty());
  // From 1 already: kept as it is.
  auto one = read_st("1 s a -1 -1 1 -1 0 0 0\n1 e a 0 -1 -1 -1 1 0 0\n", "o.st");
  ASSERT_TRUE(one);
  EXPECT_EQ(one->stitches[0].yarn, 1u);
}

TEST(TracedYarn, EmptyFileIsAnEmptyTrace) {
  auto r = read_st("", "e.st");
  ASSERT_TRUE(r);
  EXPECT_TRUE(r->stitches.empty());
}

}  // namespace
}  // namespace knitd::trace
