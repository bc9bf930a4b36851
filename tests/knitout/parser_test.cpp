// The knitout parser and writer: the public samples, and one test per feature
// of the format.
#include <algorithm>
#include <cctype>
#include <filesystem>

#include "tests/knitout/test_util.hpp"

namespace knitd::knitout {
namespace {

namespace fs = std::filesystem;
using test::dump;
using test::has;

// --------------------------------------------------------------------------- samples
std::vector<fs::path> sample_files() {
  std::vector<fs::path> out;
  const fs::path dir(KNITD_SAMPLES_DIR);
  if (fs::is_directory(dir))
    for (const auto& e : fs::directory_iterator(dir))
      if (e.is_regular_file() && (e.path().extension() == ".k" || e.path().extension() == ".knitout"))
        out.push_back(e.path());
  std::sort(out.begin(), out.end());
  return out;
}

// The two tutorial programs name carriers other than 1..10.
bool swg_refuses_carriers(const fs::path& p) {
  const std::string n = p.filename().string();
  return n == "Tutorial1_helloworld.k" || n == "Tutorial2_rib1x1.k";
}

class Sample : public ::testing::TestWithParam<fs::path> {
 protected:
  void SetUp() override {
    auto text = io::read_file(GetParam().string());
    ASSERT_TRUE(text) << text.error().to_string();
    text_ = std::move(*text);
    parsed_ = parse(text_);
  }
  std::string text_;
  ParseResult parsed_;
};

TEST_P(Sample, ParsesWithoutErrors) {
  EXPECT_TRUE(parsed_.ok()) << dump(parsed_.diagnostics);
  EXPECT_FALSE(parsed_.program.lines.empty());
  EXPECT_EQ(parsed_.program.version, 2);
}

TEST_P(Sample, RoundTrips) {
  ASSERT_TRUE(parsed_.ok()) << dump(parsed_.diagnostics);
  const std::string once = write(parsed_.program);
  ParseResult again = parse(once);
  EXPECT_TRUE(again.ok()) << dump(again.diagnostics);
  EXPECT_TRUE(again.program == parsed_.program) << "parse(write(p)) != p";
  EXPECT_EQ(write(again.program), once) << "write is not a fixed point";
  // Every line of the file is a line of the program, and keeps its number.
  const auto file_lines = static_cast<std::size_t>(std::count(text_.begin(), text_.end(), '\n')) +
                          (!text_.empty() && text_.back() != '\n');
  EXPECT_EQ(1 + parsed_.program.headers.size() + parsed_.program.lines.size(), file_lines);
  for (std::size_t i = 0; i < parsed_.program.lines.size(); ++i)
    ASSERT_EQ(parsed_.program.lines[i].line_number, 2 + parsed_.program.headers.size() + i);
}

TEST_P(Sample, SimulatesOnIdeal) {
  ASSERT_TRUE(parsed_.ok());
  Simulation s = simulate(parsed_.program, test::profile("ideal"));
  EXPECT_TRUE(s.ok()) << dump(s.diagnostics);
  EXPECT_GT(s.stats.loops_formed, 0u);
  EXPECT_GT(s.stats.passes, 0u);
}

TEST_P(Sample, SimulatesOnSwg) {
  ASSERT_TRUE(parsed_.ok());
  Simulation s = simulate(parsed_.program, test::profile("swg091n2"));
  if (swg_refuses_carriers(GetParam())) {
    ASSERT_EQ(s.error_count(), 1u) << dump(s.diagnostics);
    auto it = std::find_if(s.diagnostics.begin(), s.diagnostics.end(),
                           [](const Diagnostic& d) { return d.severity == Severity::Error; });
    EXPECT_EQ(it->kind, DiagKind::BadHeader) << format(*it);
    const std::size_t carriers_line =
        2 + static_cast<std::size_t>(std::find_if(parsed_.program.headers.begin(), parsed_.program.headers.end(),
                                                  [](const Header& h) { return h.name == "Carriers"; }) -
                                     parsed_.program.headers.begin());
    EXPECT_EQ(it->line, carriers_line);
  } else {
    EXPECT_TRUE(s.ok()) << dump(s.diagnostics);
  }
}

std::string sample_name(const ::testing::TestParamInfo<fs::path>& info) {
  std::string s = info.param.filename().string();
  for (char& c : s)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return s;
}

INSTANTIATE_TEST_SUITE_P(Samples, Sample, ::testing::ValuesIn(sample_files()), sample_name);

TEST(Samples, AreThere) {
  auto files = sample_files();
  EXPECT_GE(files.size(), 10u) << KNITD_SAMPLES_DIR;
  EXPECT_EQ(std::count_if(files.begin(), files.end(), swg_refuses_carriers), 2);
}

TEST(Samples, HyperbolicPlaneNeedsTheSwgRackingLimit) {
  // It racks to 5: within the SWG's limit of 8, beyond the Kniterate's 4.
  auto text = io::read_file(std::string(KNITD_SAMPLES_DIR) + "/hyperbolic-plane.knitout");
  ASSERT_TRUE(text);
  Program p = test::parse_ok(*text);
  Simulation swg = simulate(p, test::profile("swg091n2"));
  EXPECT_TRUE(swg.ok()) << dump(swg.diagnostics);
  EXPECT_EQ(swg.stats.max_racking, 5);
  Simulation kn = simulate(p, test::profile("kniterate"));
  EXPECT_TRUE(std::any_of(kn.diagnostics.begin(), kn.diagnostics.end(),
                          [](const Diagnostic& d) { return d.kind == DiagKind::RackingTooFar; }));
}

// --------------------------------------------------------------------------- features
std::vector<std::string> carrier_names(const Program& p, const Line& l) {
  std::vector<std::string> out;
  for (CarrierId c : p.carriers(l)) out.emplace_back(p.carrier_name(c));
  return out;
}

std::size_t count_kind(const std::vector<Diagnostic>& ds, DiagKind k) {
  return static_cast<std::size_t>(std::count_if(ds.begin(), ds.end(), [&](const Diagnostic& d) { return d.kind == k; }));
}

TEST(Parser, CommentsAndBlankLinesAreKept) {
  const std::string text =
      ";!knitout-2\n"
      ";;Carriers: A\n"
      "; a comment line\n"                  // 3
      "\n"                                  // 4
      "knit + f1 A ; after an operation\n"  // 5
      "knit + f2 A ;!source: shape.cpp:42\n"
      "knit + f3 A ;\n"                     // 7: an empty comment
      "knit + f4 A\n";
  ParseResult r = parse(text);
  ASSERT_TRUE(r.ok()) << dump(r.diagnostics);
  const Program& p = r.program;
  ASSERT_EQ(p.lines.size(), 6u);
  EXPECT_EQ(p.lines[0].op, OpCode::None);
  EXPECT_TRUE(p.lines[0].has_comment);
  EXPECT_EQ(p.comment(p.lines[0]), " a comment line");
  EXPECT_EQ(p.lines[0].line_number, 3u);
  EXPECT_EQ(p.lines[1].op, OpCode::None);
  EXPECT_FALSE(p.lines[1].has_comment);
  EXPECT_EQ(p.lines[2].op, OpCode::Knit);
  EXPECT_EQ(p.comment(p.lines[2]), " after an operation");
  EXPECT_FALSE(p.source_comment(p.lines[2]));
  ASSERT_TRUE(p.source_comment(p.lines[3]));
  EXPECT_EQ(*p.source_comment(p.lines[3]), "shape.cpp:42");
  EXPECT_TRUE(p.lines[4].has_comment);
  EXPECT_EQ(p.comment(p.lines[4]), "");
  EXPECT_FALSE(p.lines[5].has_comment);
  EXPECT_EQ(p.lines[5].line_number, 8u);
  // Already in the writer's spelling, so written back byte for byte.
  EXPECT_EQ(write(p), text);
}

TEST(Parser, SourceCommentOnlyWithTheTag) {
  Program p = test::parse_ok(";!knitout-2\n;;Carriers: A\n;!source:x.js:1\n; !source: no\n");
  ASSERT_EQ(p.lines.size(), 2u);
  ASSERT_TRUE(p.source_comment(p.lines[0]));
  EXPECT_EQ(*p.source_comment(p.lines[0]), "x.js:1");
  EXPECT_FALSE(p.source_comment(p.lines[1]));
}

TEST(Parser, HeadersInOrderIncludingUnknownOnes) {
  const std::string text =
      ";!knitout-2\n"
      ";;Machine: SWG091N2\n"      // 2
      ";;Width: 530\n"             // 3: not in the specification
      ";;Carriers: 1 2 3\n"        // 4
      ";;Yarn-1: wool\n"           // 5
      ";;Gauge: 15\n"              // 6
      ";;Position: Center\n"       // 7
      ";;X-Presser: on\n"          // 8: an extension header
      "in 1\n";
  ParseResult r = parse(text);
  ASSERT_TRUE(r.ok()) << dump(r.diagnostics);
  const std::vector<Header> want = {{"Machine", "SWG091N2"}, {"Width", "530"},  {"Carriers", "1 2 3"},
                                    {"Yarn-1", "wool"},      {"Gauge", "15"},   {"Position", "Center"},
                                    {"X-Presser", "on"}};
  EXPECT_EQ(r.program.headers, want);
  EXPECT_EQ(r.diagnostics.size(), 2u) << dump(r.diagnostics);
  EXPECT_TRUE(has(r.diagnostics, DiagKind::UnknownHeader, 3));
  EXPECT_TRUE(has(r.diagnostics, DiagKind::UnsupportedExtension, 8));
  for (const auto& d : r.diagnostics) EXPECT_EQ(d.severity, Severity::Warning);
  EXPECT_EQ(r.program.header("Width"), std::optional<std::string_view>("530"));
  EXPECT_FALSE(r.program.header("Height"));
  // Carriers are interned in header order.
  ASSERT_EQ(r.program.carrier_count(), 3u);
  EXPECT_EQ(r.program.carrier_name(0), "1");
  EXPECT_EQ(r.program.carrier_name(2), "3");
  EXPECT_EQ(r.program.lines.size(), 1u);
  ParseResult again = parse(write(r.program));
  EXPECT_EQ(again.program.headers, want);
}

TEST(Parser, HeadersEndAtTheFirstOtherLine) {
  ParseResult r = parse(";!knitout-2\n;;Carriers: A\n; comment\n;;Gauge: 15\n");
  ASSERT_TRUE(r.ok());
  ASSERT_EQ(r.program.headers.size(), 1u);
  ASSERT_EQ(r.program.lines.size(), 2u);
  EXPECT_EQ(r.program.comment(r.program.lines[1]), ";Gauge: 15");
}

TEST(Parser, CarrierLayout) {
  Program p = test::parse_ok(";!knitout-2\n;;Carriers: A,B C;D,E\n");
  auto rails = p.carrier_layout();
  ASSERT_TRUE(rails);
  ASSERT_EQ(rails->size(), 2u);
  EXPECT_EQ((*rails)[0].names, (std::vector<std::string>{"A", "B"}));
  EXPECT_EQ((*rails)[0].split, -1);
  EXPECT_EQ((*rails)[1].names, (std::vector<std::string>{"C", "D", "E"}));
  EXPECT_EQ((*rails)[1].split, 1);
  EXPECT_FALSE(parse_carrier_layout("A,,B"));
  EXPECT_FALSE(parse_carrier_layout("A;B;C"));
}

TEST(Parser, NeedlesOnAllFourBedsWithNegativeIndices) {
  Program p = test::parse_ok(
      ";!knitout-2\n;;Carriers: A\n"
      "knit - f-3 A\n"
      "xfer b-12 fs-12\n"
      "xfer bs0 f7\n"
      "drop f-0\n");
  ASSERT_EQ(p.lines.size(), 4u);
  EXPECT_EQ(p.lines[0].needle, (Needle{Bed::Front, -3}));
  EXPECT_EQ(p.lines[0].dir, Direction::Minus);
  EXPECT_EQ(p.lines[1].needle, (Needle{Bed::Back, -12}));
  EXPECT_EQ(p.lines[1].needle2, (Needle{Bed::FrontSlider, -12}));
  EXPECT_EQ(p.lines[2].needle, (Needle{Bed::BackSlider, 0}));
  EXPECT_EQ(p.lines[2].needle2, (Needle{Bed::Front, 7}));
  EXPECT_EQ(p.lines[3].needle, (Needle{Bed::Front, 0}));
  EXPECT_EQ(to_string(p.lines[1].needle2), "fs-12");
  EXPECT_EQ(to_string(p.lines[2].needle), "bs0");
  EXPECT_NE(write(p).find("xfer b-12 fs-12\nxfer bs0 f7\n"), std::string::npos);
}

TEST(Parser, BadNeedles) {
  for (const char* bad : {"f", "fs", "x1", "f1.5", "f+1", "F1", "f1b", "fb1", "f99999999999"}) {
    ParseResult r = parse(std::string(";!knitout-2\n;;Carriers: A\ndrop ") + bad + "\n");
    EXPECT_TRUE(has(r.diagnostics, DiagKind::BadNeedle, 3)) << bad << "\n" << dump(r.diagnostics);
    EXPECT_TRUE(r.program.lines.empty()) << bad << ": the bad line must be left out";
  }
}

TEST(Parser, Racking) {
  Program p = test::parse_ok(";!knitout-2\n;;Carriers: A\nrack -0.75\nrack +1\nrack 0.25\nrack -2\nrack 1e0\n");
  ASSERT_EQ(p.lines.size(), 5u);
  EXPECT_EQ(p.lines[0].op, OpCode::Rack);
  EXPECT_EQ(p.lines[0].value, -0.75);
  EXPECT_EQ(p.lines[1].value, 1.0);
  EXPECT_EQ(p.lines[2].value, 0.25);
  EXPECT_EQ(p.lines[3].value, -2.0);
  EXPECT_EQ(p.lines[4].value, 1.0);
  EXPECT_EQ(write(p), ";!knitout-2\n;;Carriers: A\nrack -0.75\nrack 1\nrack 0.25\nrack -2\nrack 1\n");
  for (const char* bad : {"inf", "nan", "-inf", "1/2", "+-1", "0x1", "", "1,5"}) {
    ParseResult r = parse(std::string(";!knitout-2\n;;Carriers: A\nrack ") + bad + "\n");
    EXPECT_FALSE(r.ok()) << "'" << bad << "'";
    EXPECT_TRUE(has(r.diagnostics, *bad ? DiagKind::BadNumber : DiagKind::MissingArgument, 3))
        << "'" << bad << "'\n" << dump(r.diagnostics);
  }
}

TEST(Parser, StitchAndPause) {
  Program p = test::parse_ok(";!knitout-2\n;;Carriers: A\nstitch 5 -2.5\npause\n");
  ASSERT_EQ(p.lines.size(), 2u);
  EXPECT_EQ(p.lines[0].op, OpCode::Stitch);
  EXPECT_EQ(p.lines[0].value, 5);
  EXPECT_EQ(p.lines[0].value2, -2.5);
  EXPECT_EQ(p.lines[1].op, OpCode::Pause);
  EXPECT_TRUE(has(parse(";!knitout-2\n;;Carriers: A\npause now\n").diagnostics, DiagKind::ExtraArgument, 3));
  EXPECT_TRUE(has(parse(";!knitout-2\n;;Carriers: A\nstitch 5\n").diagnostics, DiagKind::MissingArgument, 3));
}

TEST(Parser, CarrierSets) {
  Program p = test::parse_ok(
      ";!knitout-2\n;;Carriers: A B C\n"
      "in C A\n"
      "knit + f1 A B C\n"
      "split - f2 b2 B A\n"
      "knit + f3\n"
      "out C A\n");
  ASSERT_EQ(p.lines.size(), 5u);
  EXPECT_EQ(carrier_names(p, p.lines[0]), (std::vector<std::string>{"C", "A"}));
  EXPECT_EQ(carrier_names(p, p.lines[1]), (std::vector<std::string>{"A", "B", "C"}));
  EXPECT_EQ(carrier_names(p, p.lines[2]), (std::vector<std::string>{"B", "A"}));
  EXPECT_EQ(p.lines[2].needle2, (Needle{Bed::Back, 2}));
  EXPECT_TRUE(carrier_names(p, p.lines[3]).empty());
  EXPECT_EQ(p.carrier_count(), 3u);
  // Names other than the header's are accepted by the parser (the simulator judges them).
  Program q = test::parse_ok(";!knitout-2\n;;Carriers: A\nin Zed-2\n");
  EXPECT_EQ(carrier_names(q, q.lines[0]), std::vector<std::string>{"Zed-2"});
  // in/out need at least one carrier.
  EXPECT_TRUE(has(parse(";!knitout-2\n;;Carriers: A\nin\n").diagnostics, DiagKind::MissingArgument, 3));
}

TEST(Parser, KnownExtensionsAreParsedIntoValues) {
  ParseResult r = parse(
      ";!knitout-2\n;;Carriers: A\n"
      "x-stitch-number 105\n"
      "x-speed-number 15\n"
      "x-presser-mode auto\n"
      "x-sub-roller-number 0\n"
      "x-presser-mode on\n"
      "x-presser-mode off\n");
  ASSERT_TRUE(r.ok()) << dump(r.diagnostics);
  EXPECT_TRUE(r.diagnostics.empty()) << dump(r.diagnostics);
  const auto& l = r.program.lines;
  ASSERT_EQ(l.size(), 6u);
  EXPECT_EQ(l[0].op, OpCode::XStitchNumber);
  EXPECT_EQ(l[0].value, 105);
  EXPECT_EQ(l[1].op, OpCode::XSpeedNumber);
  EXPECT_EQ(l[1].value, 15);
  EXPECT_EQ(l[2].op, OpCode::XPresserMode);
  EXPECT_EQ(l[2].presser, PresserMode::Auto);
  EXPECT_EQ(l[3].op, OpCode::XSubRollerNumber);
  EXPECT_EQ(l[3].value, 0);
  EXPECT_EQ(l[4].presser, PresserMode::On);
  EXPECT_EQ(l[5].presser, PresserMode::Off);
  EXPECT_NE(write(r.program).find("x-stitch-number 105\nx-speed-number 15\nx-presser-mode auto\n"),
            std::string::npos);
}

TEST(Parser, LargeExtensionNumbersRoundTrip) {
  // Written as integers: the shortest double form of 100000 is "1e+05", which
  // the integer reader of x-stitch-number refuses.
  const std::string text =
      ";!knitout-2\n;;Carriers: A\nx-stitch-number 100000\nx-stitch-number 2147483647\nx-stitch-number 0\n"
      "x-speed-number 10\nx-sub-roller-number 20\n";
  ParseResult r = parse(text);
  ASSERT_TRUE(r.ok()) << dump(r.diagnostics);
  EXPECT_EQ(write(r.program), text);
  ParseResult again = parse(write(r.program));
  EXPECT_TRUE(again.ok()) << dump(again.diagnostics);
  EXPECT_TRUE(again.program == r.program);
}

TEST(Parser, KnownExtensionsCheckTheirValues) {
  struct Case {
    const char* line;
    DiagKind kind;
    std::uint32_t column;
  };
  for (const Case& c : {Case{"x-speed-number 16", DiagKind::BadExtensionValue, 16},
                        Case{"x-speed-number -1", DiagKind::BadExtensionValue, 16},
                        Case{"x-sub-roller-number 32", DiagKind::BadExtensionValue, 21},
                        Case{"x-presser-mode sometimes", DiagKind::BadExtensionValue, 16},
                        Case{"x-stitch-number 1.5", DiagKind::BadNumber, 17},
                        Case{"x-stitch-number -1", DiagKind::BadExtensionValue, 17},
                        Case{"x-stitch-number 3 4", DiagKind::ExtraArgument, 19},
                        Case{"x-stitch-number", DiagKind::MissingArgument, 16}}) {
    ParseResult r = parse(std::string(";!knitout-2\n;;Carriers: A\n") + c.line + "\n");
    ASSERT_EQ(r.diagnostics.size(), 1u) << c.line << "\n" << dump(r.diagnostics);
    EXPECT_EQ(r.diagnostics[0].kind, c.kind) << c.line;
    EXPECT_EQ(r.diagnostics[0].line, 3u) << c.line;
    EXPECT_EQ(r.diagnostics[0].column, c.column) << c.line;
  }
}

TEST(Parser, OtherExtensionsAreKeptVerbatim) {
  const std::string text = ";!knitout-2\n;;Carriers: A\nx-vendor-thing  f1   3 ; note\nx-flag\n";
  ParseResult r = parse(text);
  ASSERT_TRUE(r.ok()) << dump(r.diagnostics);
  ASSERT_EQ(r.program.lines.size(), 2u);
  const Line& l = r.program.lines[0];
  EXPECT_EQ(l.op, OpCode::XOther);
  EXPECT_EQ(r.program.extension(l), "x-vendor-thing  f1   3");
  EXPECT_EQ(r.program.comment(l), " note");
  EXPECT_EQ(r.program.extension(r.program.lines[1]), "x-flag");
  EXPECT_EQ(count_kind(r.diagnostics, DiagKind::UnsupportedExtension), 2u);
  EXPECT_TRUE(has(r.diagnostics, DiagKind::UnsupportedExtension, 3));
  EXPECT_TRUE(has(r.diagnostics, DiagKind::UnsupportedExtension, 4));
  EXPECT_EQ(write(r.program), ";!knitout-2\n;;Carriers: A\nx-vendor-thing  f1   3 ; note\nx-flag\n");
}

TEST(Parser, ErrorPositionsAndFormat) {
  ParseResult r = parse(";!knitout-2\n;;Carriers: A\nknit * f1 A\nknit + f1 A\n   frob\n");
  ASSERT_EQ(r.diagnostics.size(), 2u) << dump(r.diagnostics);
  const Diagnostic& d = r.diagnostics[0];
  EXPECT_EQ(d.kind, DiagKind::BadDirection);
  EXPECT_EQ(d.severity, Severity::Error);
  EXPECT_EQ(d.line, 3u);
  EXPECT_EQ(d.column, 6u);
  EXPECT_EQ(format(d).rfind("3:6: error: ", 0), 0u) << format(d);
  EXPECT_NE(format(d).find("'*'"), std::string::npos) << format(d);
  EXPECT_EQ(r.diagnostics[1].kind, DiagKind::UnknownOperation);
  EXPECT_EQ(r.diagnostics[1].line, 5u);
  EXPECT_EQ(r.diagnostics[1].column, 4u);
  // Parsing goes on after an error; the bad lines are left out.
  ASSERT_EQ(r.program.lines.size(), 1u);
  EXPECT_EQ(r.program.lines[0].line_number, 4u);
  EXPECT_FALSE(r.ok());
}

TEST(Parser, FormatLeavesOutUnknownPositions) {
  EXPECT_EQ(format({Severity::Warning, DiagKind::LongFloat, 7, 0, "far"}), "7: warning: far");
  EXPECT_EQ(format({Severity::Error, DiagKind::CarrierLeftIn, 0, 0, "whole"}), "error: whole");
  EXPECT_EQ(format({Severity::Error, DiagKind::BadNeedle, 2, 9, "x"}), "2:9: error: x");
}

TEST(Parser, ArgumentCounts) {
  struct Case {
    const char* line;
    DiagKind kind;
    std::uint32_t column;
  };
  for (const Case& c : {Case{"knit +", DiagKind::MissingArgument, 7},
                        Case{"knit", DiagKind::MissingArgument, 5},
                        Case{"xfer f1", DiagKind::MissingArgument, 8},
                        Case{"split + f1 A", DiagKind::BadNeedle, 12},
                        Case{"rack 1 2", DiagKind::ExtraArgument, 8},
                        Case{"drop f1 A", DiagKind::CarriersNotAllowed, 9},
                        Case{"amiss f1 A", DiagKind::CarriersNotAllowed, 10},
                        Case{"xfer f1 b1 A", DiagKind::CarriersNotAllowed, 12},
                        Case{"in A A", DiagKind::DuplicateCarrier, 6},
                        Case{"knit + f1 A,B", DiagKind::BadCarrierName, 11},
                        Case{"Knit + f1 A", DiagKind::UnknownOperation, 1},
                        Case{"knit ++ f1 A", DiagKind::BadDirection, 6}}) {
    ParseResult r = parse(std::string(";!knitout-2\n;;Carriers: A\n") + c.line + "\n");
    ASSERT_EQ(r.diagnostics.size(), 1u) << c.line << "\n" << dump(r.diagnostics);
    EXPECT_EQ(r.diagnostics[0].kind, c.kind) << c.line;
    EXPECT_EQ(r.diagnostics[0].column, c.column) << c.line;
    EXPECT_TRUE(r.program.lines.empty()) << c.line;
  }
}

TEST(Parser, CrlfWarnsAndParses) {
  ParseResult r = parse(";!knitout-2\r\n;;Carriers: A\r\nin A\r\nknit + f1 A ; c\r\nout A\r\n");
  ASSERT_TRUE(r.ok()) << dump(r.diagnostics);
  ASSERT_EQ(r.diagnostics.size(), 1u) << dump(r.diagnostics);
  EXPECT_EQ(r.diagnostics[0].kind, DiagKind::NonStandardText);
  EXPECT_EQ(r.diagnostics[0].severity, Severity::Warning);
  EXPECT_EQ(r.program.header("Carriers"), std::optional<std::string_view>("A"));
  ASSERT_EQ(r.program.lines.size(), 3u);
  EXPECT_EQ(r.program.comment(r.program.lines[1]), " c");
  EXPECT_EQ(write(r.program), ";!knitout-2\n;;Carriers: A\nin A\nknit + f1 A ; c\nout A\n");
  EXPECT_TRUE(r.program == parse(";!knitout-2\n;;Carriers: A\nin A\nknit + f1 A ; c\nout A\n").program);
}

TEST(Parser, MagicLine) {
  ParseResult empty = parse("");
  EXPECT_FALSE(empty.ok());
  EXPECT_TRUE(has(empty.diagnostics, DiagKind::MissingMagic, 1)) << dump(empty.diagnostics);

  ParseResult no_version = parse(";!knitout-\n;;Carriers: A\n");
  EXPECT_TRUE(has(no_version.diagnostics, DiagKind::MissingMagic, 1));

  ParseResult v1 = parse(";!knitout-1\n;;Carriers: A\n");
  EXPECT_TRUE(v1.ok());
  EXPECT_EQ(v1.program.version, 1);
  EXPECT_TRUE(v1.diagnostics.empty()) << dump(v1.diagnostics);
  EXPECT_EQ(write(v1.program), ";!knitout-1\n;;Carriers: A\n");

  ParseResult v3 = parse(";!knitout-3\n;;Carriers: A\n");
  EXPECT_TRUE(v3.ok());
  EXPECT_EQ(v3.program.version, 3);
  EXPECT_TRUE(has(v3.diagnostics, DiagKind::NewerVersion, 1));

  // Without the magic string the first line is still read as a line of the program.
  ParseResult op_first = parse("knit + f1 A\n");
  EXPECT_TRUE(has(op_first.diagnostics, DiagKind::MissingMagic, 1));
  ASSERT_EQ(op_first.program.lines.size(), 1u);
  EXPECT_EQ(op_first.program.lines[0].op, OpCode::Knit);
}

TEST(Parser, MissingCarriersHeaderWarns) {
  ParseResult r = parse(";!knitout-2\nin A\n");
  EXPECT_TRUE(r.ok());
  EXPECT_TRUE(has(r.diagnostics, DiagKind::MissingCarriersHeader, 1)) << dump(r.diagnostics);
}

TEST(Parser, NoFinalNewline) {
  ParseResult r = parse(";!knitout-2\n;;Carriers: A\nin A");
  ASSERT_TRUE(r.ok());
  ASSERT_EQ(r.program.lines.size(), 1u);
  EXPECT_EQ(r.program.lines[0].op, OpCode::In);
  EXPECT_EQ(write(r.program), ";!knitout-2\n;;Carriers: A\nin A\n");
}

TEST(Parser, TabsSeparateTokens) {
  Program p = test::parse_ok(";!knitout-2\n;;Carriers: A\n\tknit\t+  f1\tA  \n");
  ASSERT_EQ(p.lines.size(), 1u);
  EXPECT_EQ(p.lines[0].op, OpCode::Knit);
  EXPECT_EQ(p.lines[0].needle, (Needle{Bed::Front, 1}));
  EXPECT_EQ(write(p), ";!knitout-2\n;;Carriers: A\nknit + f1 A\n");
}

TEST(Parser, ParseProgramReturnsTheFirstError) {
  auto bad = parse_program(";!knitout-2\n;;Carriers: A\nin A\nknit * f1 A\nfrob\n", "shape.k");
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error().code, ErrorCode::InvalidArgument);
  EXPECT_EQ(bad.error().where.file, "shape.k");
  EXPECT_EQ(bad.error().where.line, 4);
  EXPECT_EQ(bad.error().where.column, 6);
  EXPECT_EQ(bad.error().to_string().rfind("shape.k:4:6: ", 0), 0u) << bad.error().to_string();

  // Warnings are not errors.
  auto good = parse_program(";!knitout-2\n;;Width: 3\nin A\n", "ok.k");
  ASSERT_TRUE(good) << good.error().to_string();
  EXPECT_EQ(good->lines.size(), 1u);
}

TEST(Parser, ProgramsBuiltInCodeWriteAndParseBack) {
  Program p;
  p.set_header("Carriers", "A B");
  p.set_header("Carriers", "A B C");  // replaces
  const CarrierId a = p.intern_carrier("A");
  const CarrierId both[] = {a, p.intern_carrier("B")};
  p.add_carrier_op(OpCode::In, both);
  p.add_knit(Direction::Plus, {Bed::Front, 1}, both);
  p.add_rack(-0.75);
  p.add_split(Direction::Minus, {Bed::Front, 2}, {Bed::Back, 3}, std::span(&a, 1));
  p.add_xfer({Bed::FrontSlider, 4}, {Bed::Back, 4});
  p.add_drop({Bed::Back, -1});
  p.add_comment("!source: gen.cpp:7");
  const std::string text = write(p);
  EXPECT_EQ(text,
            ";!knitout-2\n;;Carriers: A B C\nin A B\nknit + f1 A B\nrack -0.75\nsplit - f2 b3 A\nxfer fs4 b4\n"
            "drop b-1\n;!source: gen.cpp:7\n");
  ParseResult r = parse(text);
  ASSERT_TRUE(r.ok()) << dump(r.diagnostics);
  EXPECT_TRUE(r.program == p);
}

TEST(Parser, EqualityNoticesDifferences) {
  const std::string base = ";!knitout-2\n;;Carriers: A B\nknit + f1 A ; c\n";
  const Program p = test::parse_ok(base);
  EXPECT_TRUE(p == test::parse_ok(base));
  for (const char* other : {";!knitout-2\n;;Carriers: A B\nknit + f1 B ; c\n",
                            ";!knitout-2\n;;Carriers: A B\nknit - f1 A ; c\n",
                            ";!knitout-2\n;;Carriers: A B\nknit + b1 A ; c\n",
                            ";!knitout-2\n;;Carriers: A B\nknit + f1 A ; d\n",
                            ";!knitout-2\n;;Carriers: A B\nknit + f1 A\n",
                            ";!knitout-2\n;;Carriers: A B\ntuck + f1 A ; c\n",
                            ";!knitout-2\n;;Carriers: A\nknit + f1 A ; c\n",
                            ";!knitout-1\n;;Carriers: A B\nknit + f1 A ; c\n"})
    EXPECT_FALSE(p == test::parse_ok(other)) << other;
}

}  // namespace
}  // namespace knitd::knitout
