// One hand-written invalid program per diagnostic kind, asserting the kind and
// the line.
//
// Each file in tests/data/knitout/invalid/ is a small knitout program that is
// correct except for the one problem its name says. Its last lines state what
// knitd must report:
//
//   ;expect: MACHINE KIND LINE[:COLUMN]
//
// The file is parsed; if that gives no errors it is simulated on each named
// built-in profile. Every expected diagnostic must be reported, and nothing
// else may be: a program that trips over a second problem is a bad test. On
// each machine the program is invalid exactly when an error is expected there.
// <kind>.k is the file for a kind; <kind>.<variant>.k are further cases.
#include <algorithm>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <set>
#include <sstream>

#include "tests/knitout/test_util.hpp"

namespace knitd::knitout {
namespace {

namespace fs = std::filesystem;
using test::dump;
using test::has;

const fs::path kInvalidDir = fs::path(KNITD_TEST_DATA_DIR) / "knitout" / "invalid";

std::optional<DiagKind> kind_from_name(std::string_view name) {
  for (int k = 0; k < kDiagKindCount; ++k)
    if (kind_name(static_cast<DiagKind>(k)) == name) return static_cast<DiagKind>(k);
  return std::nullopt;
}

struct Expectation {
  std::string machine;
  DiagKind kind{};
  std::uint32_t line = 0;
  std::uint32_t column = 0;  // 0: not checked
  std::string text;          // the ;expect: line, for messages
};

// Reads the ;expect: lines; reports malformed ones as test failures.
std::vector<Expectation> read_expectations(const std::string& text) {
  std::vector<Expectation> out;
  std::istringstream in(text);
  std::string line;
  bool in_trailer = false;
  std::uint32_t line_no = 0;
  constexpr std::string_view kTag = ";expect:";
  while (std::getline(in, line)) {
    ++line_no;
    if (line.rfind(kTag, 0) != 0) {
      EXPECT_FALSE(in_trailer) << "line " << line_no << ": ;expect: lines must end the file";
      continue;
    }
    in_trailer = true;
    std::istringstream fields(line.substr(kTag.size()));
    Expectation e;
    std::string kind, where, rest;
    fields >> e.machine >> kind >> where;
    EXPECT_FALSE(fields >> rest) << "line " << line_no << ": trailing text in '" << line << "'";
    auto k = kind_from_name(kind);
    if (!k) {
      ADD_FAILURE() << "line " << line_no << ": unknown diagnostic kind '" << kind << "'";
      continue;
    }
    e.kind = *k;
    unsigned long ln = 0, col = 0;
    char colon = 0;
    std::istringstream pos(where);
    pos >> ln;
    if (pos >> colon) pos >> col;
    if (ln == 0 || (colon && (colon != ':' || col == 0))) {
      ADD_FAILURE() << "line " << line_no << ": bad position '" << where << "'";
      continue;
    }
    e.line = static_cast<std::uint32_t>(ln);
    e.column = static_cast<std::uint32_t>(col);
    e.text = line;
    out.push_back(e);
  }
  return out;
}

bool matches(const Expectation& e, const Diagnostic& d) {
  return d.kind == e.kind && d.line == e.line && (e.column == 0 || d.column == e.column);
}

std::vector<fs::path> invalid_files() {
  std::vector<fs::path> files;
  if (fs::is_directory(kInvalidDir))
    for (const auto& entry : fs::directory_iterator(kInvalidDir))
      if (entry.is_regular_file() && entry.path().extension() == ".k") files.push_back(entry.path());
  std::sort(files.begin(), files.end());
  return files;
}

// "carrier-not-in.k" -> "carrier-not-in", "bad-header.swg-carriers.k" -> "bad-header".
std::string file_kind(const fs::path& p) {
  std::string stem = p.filename().string();
  return stem.substr(0, stem.find('.'));
}

class InvalidProgram : public ::testing::TestWithParam<fs::path> {};

TEST_P(InvalidProgram, ReportsTheExpectedDiagnostics) {
  const fs::path& path = GetParam();
  auto text = io::read_file(path.string());
  ASSERT_TRUE(text) << text.error().to_string();
  const std::vector<Expectation> expects = read_expectations(*text);
  ASSERT_FALSE(expects.empty()) << path << " has no ;expect: line";

  auto own_kind = kind_from_name(file_kind(path));
  ASSERT_TRUE(own_kind) << path.filename() << " is not named after a diagnostic kind";
  EXPECT_TRUE(std::any_of(expects.begin(), expects.end(), [&](const Expectation& e) { return e.kind == *own_kind; }))
      << path.filename() << " does not expect its own kind '" << kind_name(*own_kind) << "'";

  const ParseResult parsed = parse(*text);
  std::set<std::string> machines;
  for (const auto& e : expects) machines.insert(e.machine);
  for (const std::string& machine : machines) {
    SCOPED_TRACE("machine " + machine);
    auto prof = builtin_profile(machine);
    ASSERT_TRUE(prof) << prof.error().to_string();

    std::vector<Diagnostic> diags = parsed.diagnostics;
    bool sim_ok = true;
    if (parsed.ok()) {
      Simulation sim = simulate(parsed.program, *prof);
      sim_ok = sim.ok();
      diags.insert(diags.end(), sim.diagnostics.begin(), sim.diagnostics.end());
    }
    std::vector<const Expectation*> mine;
    for (const auto& e : expects)
      if (e.machine == machine) mine.push_back(&e);

    for (const Expectation* e : mine)
      EXPECT_TRUE(std::any_of(diags.begin(), diags.end(), [&](const Diagnostic& d) { return matches(*e, d); }))
          << "missing: " << e->text << "\nreported:\n" << dump(diags);
    for (const Diagnostic& d : diags) {
      const bool expected =
          std::any_of(mine.begin(), mine.end(), [&](const Expectation* e) { return matches(*e, d); });
      EXPECT_TRUE(expected) << "unexpected: " << format(d) << " [" << kind_name(d.kind) << "]";
      EXPECT_EQ(d.severity, default_severity(d.kind)) << format(d) << " [" << kind_name(d.kind) << "]";
      EXPECT_FALSE(d.message.empty()) << kind_name(d.kind);
    }
    // Invalid on this machine exactly when an error is expected on it.
    const bool error_expected = std::any_of(mine.begin(), mine.end(), [](const Expectation* e) {
      return default_severity(e->kind) == Severity::Error;
    });
    EXPECT_EQ(!parsed.ok() || !sim_ok, error_expected)
        << (error_expected ? "an error file must be an invalid program" : "only warnings expected, yet invalid");
  }
}

std::string case_name(const ::testing::TestParamInfo<fs::path>& info) {
  std::string s = info.param.stem().string();
  for (char& c : s)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return s;
}

INSTANTIATE_TEST_SUITE_P(Files, InvalidProgram, ::testing::ValuesIn(invalid_files()), case_name);

TEST(InvalidPrograms, EveryKindHasAFile) {
  ASSERT_TRUE(fs::is_directory(kInvalidDir)) << kInvalidDir;
  for (int k = 0; k < kDiagKindCount; ++k) {
    const std::string name(kind_name(static_cast<DiagKind>(k)));
    EXPECT_TRUE(fs::is_regular_file(kInvalidDir / (name + ".k"))) << "no test program for '" << name << "'";
  }
}

TEST(InvalidPrograms, KindNamesAreDistinctKebabCase) {
  std::set<std::string_view> seen;
  for (int k = 0; k < kDiagKindCount; ++k) {
    std::string_view n = kind_name(static_cast<DiagKind>(k));
    ASSERT_FALSE(n.empty()) << k;
    EXPECT_TRUE(seen.insert(n).second) << "duplicate name " << n;
    EXPECT_TRUE(std::all_of(n.begin(), n.end(), [](char c) { return (c >= 'a' && c <= 'z') || c == '-'; })) << n;
    EXPECT_NE(n.front(), '-');
    EXPECT_NE(n.back(), '-');
  }
  EXPECT_EQ(default_severity(DiagKind::SlackExceeded), Severity::Error);
  EXPECT_EQ(default_severity(DiagKind::NonStandardText), Severity::Warning);
  EXPECT_EQ(default_severity(DiagKind::MachineMismatch), Severity::Warning);
}

// ---------------------------------------------------------------------------
// Rules whose boundaries one file per kind does not pin down.

const std::string kSwgHead = ";!knitout-2\n;;Carriers: 1 2 3 4 5 6 7 8 9 10\n";

std::size_t count_kind(const Simulation& s, DiagKind k) {
  return static_cast<std::size_t>(
      std::count_if(s.diagnostics.begin(), s.diagnostics.end(), [&](const Diagnostic& d) { return d.kind == k; }));
}

TEST(SimulatorRules, RackIsCheckedOnlyWhenAnOperationRunsAtIt) {
  // A racking beyond the limit that nothing runs at is harmless.
  Simulation unused = test::run(kSwgHead + "rack 9\nrack 0\ndrop f1\n", "swg091n2");
  EXPECT_TRUE(unused.diagnostics.empty()) << dump(unused.diagnostics);
  EXPECT_EQ(unused.stats.racks, 0u);

  // Carrier operations do not use the racking; the error waits for the xfer
  // but names the rack line.
  Simulation used = test::run(kSwgHead + "rack 9\nin 1\ntuck + f1 1\n", "swg091n2");
  EXPECT_TRUE(has(used.diagnostics, DiagKind::RackingTooFar, 3)) << dump(used.diagnostics);
  EXPECT_EQ(count_kind(used, DiagKind::RackingTooFar), 1u);

  // The limit itself and allowed fractions are fine.
  Simulation edge = test::run(kSwgHead + "rack 8\ndrop f1\nrack -7.75\ndrop f2\n", "swg091n2");
  EXPECT_TRUE(edge.ok()) << dump(edge.diagnostics);
  Simulation frac = test::run(kSwgHead + "rack -0.25\ndrop f1\n", "swg091n2");
  EXPECT_TRUE(has(frac.diagnostics, DiagKind::RackingFraction, 3)) << dump(frac.diagnostics);
  // Kniterate has half-needle racking, the SWG has not.
  Simulation half = test::run(";!knitout-2\n;;Carriers: 1 2 3 4 5 6\nrack 0.5\ndrop f1\n", "kniterate");
  EXPECT_TRUE(half.ok()) << dump(half.diagnostics);
}

// The Kniterate's carriers come in from the left: a first pass leftward is
// refused (its backend would set the carrier's stops reversed), also when a
// carrier comes in a second time; a miss rightward first is the way in.
TEST(SimulatorRules, KniterateCarriersEnterRightward) {
  const std::string head = ";!knitout-2\n;;Carriers: 1 2 3 4 5 6\n";
  Simulation left = test::run(head + "in 2\nknit - f10 2\nknit - f8 2\nout 2\n", "kniterate");
  EXPECT_TRUE(has(left.diagnostics, DiagKind::FirstPassLeftward, 4)) << dump(left.diagnostics);
  EXPECT_EQ(count_kind(left, DiagKind::FirstPassLeftward), 1u);
  EXPECT_EQ(left.error_count(), 1u) << dump(left.diagnostics);

  const std::string missed = head + "in 2\nmiss + f10 2\nknit - f10 2\nknit - f8 2\nout 2\n";
  Simulation ok = test::run(missed, "kniterate");
  EXPECT_TRUE(ok.ok()) << dump(ok.diagnostics);
  Simulation again = test::run(missed + "in 2\nknit - f8 2\nout 2\n", "kniterate");
  EXPECT_TRUE(has(again.diagnostics, DiagKind::FirstPassLeftward, 9)) << dump(again.diagnostics);
  // A machine with a hook brings yarns in either way.
  EXPECT_TRUE(test::run(kSwgHead + "inhook 2\nknit - f10 2\nknit - f8 2\nreleasehook 2\nouthook 2\n", "swg091n2").ok());
}

TEST(SimulatorRules, NeedleRangeIsAbsoluteOnlyWithPositionKeep) {
  // 540 needles wide fits anywhere without Keep, f0 included.
  EXPECT_TRUE(test::run(kSwgHead + "drop f0\ndrop f539\n", "swg091n2").ok());
  EXPECT_TRUE(test::run(kSwgHead + "drop f-1000\n", "swg091n2").ok());
  Simulation wide = test::run(kSwgHead + "drop f0\ndrop f540\n", "swg091n2");
  EXPECT_TRUE(has(wide.diagnostics, DiagKind::NeedleOutOfRange, 4)) << dump(wide.diagnostics);

  const std::string keep = kSwgHead + ";;Position: Keep\n";
  EXPECT_TRUE(test::run(keep + "drop f1\ndrop b540\n", "swg091n2").ok());
  Simulation hi = test::run(keep + "drop f1\ndrop b541\n", "swg091n2");
  EXPECT_TRUE(has(hi.diagnostics, DiagKind::NeedleOutOfRange, 5)) << dump(hi.diagnostics);
  EXPECT_EQ(hi.error_count(), 1u);

  // The ideal machine has no bed limits.
  EXPECT_TRUE(test::run(";!knitout-2\n;;Carriers: A\ndrop f-100000\ndrop b100000\n").ok());
}

TEST(SimulatorRules, WidthCountsBackNeedlesAtTheirRackedPosition) {
  // b1 at racking 4 sits opposite f5: the program spans f5..f544, 540 needles.
  EXPECT_TRUE(test::run(kSwgHead + "rack 4\ndrop b1\ndrop f544\n", "swg091n2").ok());
  Simulation s = test::run(kSwgHead + "rack 4\ndrop b0\ndrop f544\n", "swg091n2");
  EXPECT_TRUE(has(s.diagnostics, DiagKind::NeedleOutOfRange, 5)) << dump(s.diagnostics);
}

TEST(SimulatorRules, LongFloatBoundary) {
  // The SWG profile warns on floats longer than 15 needles: f1 to f17 floats
  // over 15 needles, f1 to f18 over 16.
  const std::string body = "in 1\ntuck + f1 1\ntuck + f%d 1\nout 1\ndrop f1\ndrop f%d\n";
  auto prog = [&](int n) {
    char buf[128];
    std::snprintf(buf, sizeof buf, body.c_str(), n, n);
    return kSwgHead + buf;
  };
  Simulation ok = test::run(prog(17), "swg091n2");
  EXPECT_TRUE(ok.diagnostics.empty()) << dump(ok.diagnostics);
  Simulation warn = test::run(prog(18), "swg091n2");
  EXPECT_TRUE(has(warn.diagnostics, DiagKind::LongFloat, 5)) << dump(warn.diagnostics);
  EXPECT_TRUE(warn.ok());
}

TEST(SimulatorRules, HookClearance) {
  // The hook holds the yarn end to the right of f10 (the carrier came in moving
  // '-'), and the SWG keeps 4 needles clear: f11..f14.
  auto prog = [](const std::string& needle) {
    return kSwgHead + "inhook 1\ntuck - f10 1\ntuck + " + needle + " 1\nreleasehook 1\ntuck - f12 1\nout 1\n" +
           "drop f10\ndrop " + needle + "\ndrop f12\n";
  };
  Simulation near = test::run(prog("f14"), "swg091n2");
  EXPECT_TRUE(has(near.diagnostics, DiagKind::HookInterference, 5)) << dump(near.diagnostics);
  EXPECT_EQ(count_kind(near, DiagKind::HookInterference), 1u) << "f12 after releasehook is clear";
  Simulation far = test::run(prog("f15"), "swg091n2");
  EXPECT_TRUE(far.ok()) << dump(far.diagnostics);
  // The ideal machine has a hook but no clearance rule.
  Simulation ideal = test::run(";!knitout-2\n;;Carriers: 1\ninhook 1\ntuck - f10 1\ntuck + f11 1\nreleasehook 1\n"
                               "out 1\ndrop f10\ndrop f11\n");
  EXPECT_TRUE(ideal.diagnostics.empty()) << dump(ideal.diagnostics);
}

TEST(SimulatorRules, SlackFactorOptionOverridesTheProfile) {
  // Same program as slack-exceeded.k: the pair (f1, f2) made 1 apart is
  // stretched to 6 spacings by racking 4.
  const std::string text = kSwgHead + "in 1\ntuck + f1 1\ntuck + f2 1\nout 1\nxfer f2 b2\nrack 4\ndrop f1\ndrop b2\n";
  Program p = test::parse_ok(text);
  const MachineProfile swg = test::profile("swg091n2");
  EXPECT_EQ(count_kind(simulate(p, swg), DiagKind::SlackExceeded), 1u);
  SimulationOptions off;
  off.slack_factor = 0;
  EXPECT_TRUE(simulate(p, swg, off).ok());
  SimulationOptions loose;
  loose.slack_factor = 6;  // 6 <= 6 * 1: allowed
  EXPECT_TRUE(simulate(p, swg, loose).ok());
  SimulationOptions strict;
  strict.slack_factor = 1.5;  // the xfer to b2 already stretches it to 2
  Simulation s = simulate(p, swg, strict);
  EXPECT_TRUE(has(s.diagnostics, DiagKind::SlackExceeded, 7)) << dump(s.diagnostics);
  EXPECT_EQ(count_kind(s, DiagKind::SlackExceeded), 1u) << "each pair is reported once";
}

TEST(SimulatorRules, MessagesCarrySourceComments) {
  Simulation s = test::run(";!knitout-2\n;;Carriers: A\ntuck + f1 A ;!source: shape.cpp:42\nout A\ndrop f1\n");
  ASSERT_TRUE(has(s.diagnostics, DiagKind::CarrierNotIn, 3)) << dump(s.diagnostics);
  for (const auto& d : s.diagnostics)
    if (d.kind == DiagKind::CarrierNotIn) {
      EXPECT_NE(d.message.find("[source: shape.cpp:42]"), std::string::npos) << d.message;
      EXPECT_EQ(d.severity, Severity::Error);
    }
}

TEST(SimulatorRules, TooManyLoopsCountsTransferredLoops) {
  // Kniterate holds at most 3 loops per needle; here the 4th arrives by xfer.
  auto prog = [](int tucks_on_f1) {
    std::string s = ";!knitout-2\n;;Carriers: 1 2 3 4 5 6\nin 1\n";
    for (int i = 0; i < tucks_on_f1; ++i) s += "tuck + f1 1\n";
    return s + "tuck + f2 1\nout 1\nxfer f2 b2\nrack -1\nxfer b2 f1\n";
  };
  Simulation three = test::run(prog(2), "kniterate");
  EXPECT_EQ(count_kind(three, DiagKind::TooManyLoops), 0u) << dump(three.diagnostics);
  Simulation four = test::run(prog(3), "kniterate");
  EXPECT_TRUE(has(four.diagnostics, DiagKind::TooManyLoops, 11)) << dump(four.diagnostics);
  EXPECT_EQ(four.error_count(), 1u) << dump(four.diagnostics);
}

}  // namespace
}  // namespace knitd::knitout
