// Machine profiles: the built-in ones, the JSON reader's errors, racking
// rules and loading by name or path.
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "tests/knitout/test_util.hpp"

namespace knitd::knitout {
namespace {

namespace fs = std::filesystem;

TEST(BuiltinProfiles, AllLoad) {
  const auto names = builtin_profile_names();
  for (const char* want : {"ideal", "swg091n2", "kniterate"})
    EXPECT_NE(std::find(names.begin(), names.end(), want), names.end()) << want;
  for (const auto& n : names) {
    auto p = builtin_profile(n);
    ASSERT_TRUE(p) << n << ": " << p.error().to_string();
    EXPECT_EQ(p->name, n);
    EXPECT_FALSE(p->description.empty()) << n;
    EXPECT_GT(p->gauge, 0) << n;
  }
}

TEST(BuiltinProfiles, UnknownNameIsNotFound) {
  auto p = builtin_profile("no-such-machine");
  ASSERT_FALSE(p);
  EXPECT_EQ(p.error().code, ErrorCode::NotFound);
  EXPECT_NE(p.error().message.find("no-such-machine"), std::string::npos);
  EXPECT_NE(p.error().message.find("swg091n2"), std::string::npos) << "lists the known names";
}

TEST(BuiltinProfiles, Ideal) {
  const MachineProfile p = test::profile("ideal");
  EXPECT_FALSE(p.bounded());
  EXPECT_TRUE(p.needle_in_range(-1000000));
  EXPECT_TRUE(std::isinf(p.max_racking));
  EXPECT_TRUE(p.any_racking_fraction);
  EXPECT_TRUE(p.any_carriers);
  EXPECT_TRUE(p.has_carrier("anything"));
  EXPECT_FALSE(p.exact_carriers_header);
  EXPECT_TRUE(p.has_hook);
  EXPECT_TRUE(p.has_sliders);
  EXPECT_EQ(p.max_loops_per_needle, 0);
  EXPECT_EQ(p.max_carriers_per_set, 0);
  EXPECT_EQ(p.slack_factor, 0);
  EXPECT_TRUE(p.racking_allowed(123.456));
}

TEST(BuiltinProfiles, Swg091n2) {
  const MachineProfile p = test::profile("swg091n2");
  EXPECT_EQ(p.machine, "SWG091N2");
  EXPECT_EQ(p.gauge, 15);
  EXPECT_EQ(p.min_needle, 1);
  EXPECT_EQ(p.max_needle, 540);
  EXPECT_EQ(p.bed_width(), 540);
  EXPECT_EQ(p.max_racking, 8);
  EXPECT_EQ(p.racking_fractions, std::vector<double>{0.25});
  EXPECT_FALSE(p.any_racking_fraction);
  EXPECT_EQ(p.max_loops_per_needle, 4);
  EXPECT_EQ(p.carriers, (std::vector<std::string>{"1", "2", "3", "4", "5", "6", "7", "8", "9", "10"}));
  EXPECT_TRUE(p.exact_carriers_header);
  EXPECT_EQ(p.max_carriers_per_set, 2);
  EXPECT_TRUE(p.has_hook);
  EXPECT_EQ(p.hook_clearance_needles, 4);
  EXPECT_TRUE(p.has_sliders);
  EXPECT_EQ(p.slack_factor, 4);
  EXPECT_EQ(p.float_warning_needles, 15);
  EXPECT_TRUE(p.has_carrier("10"));
  EXPECT_FALSE(p.has_carrier("11"));
  EXPECT_FALSE(p.has_carrier("A"));
  EXPECT_NEAR(p.pitch_mm(), 25.4 / 15, 1e-12);
}

TEST(BuiltinProfiles, Kniterate) {
  const MachineProfile p = test::profile("kniterate");
  EXPECT_EQ(p.min_needle, 1);
  EXPECT_EQ(p.max_needle, 252);
  EXPECT_EQ(p.carriers, (std::vector<std::string>{"1", "2", "3", "4", "5", "6"}));
  EXPECT_EQ(p.max_carriers_per_set, 1);
  EXPECT_FALSE(p.has_hook);
  EXPECT_FALSE(p.has_sliders);
  EXPECT_EQ(p.max_racking, 4);
  EXPECT_EQ(p.racking_fractions, (std::vector<double>{0.25, 0.5}));
  EXPECT_TRUE(p.racking_allowed(0.5));
  EXPECT_TRUE(p.racking_allowed(-3.5));
  EXPECT_FALSE(p.racking_allowed(0.75));
  EXPECT_FALSE(p.racking_allowed(4.25));
}

TEST(BuiltinProfiles, SwgRacking) {
  const MachineProfile p = test::profile("swg091n2");
  for (double r : {0.0, 1.0, -1.0, 0.25, -0.75, 2.25, -7.75, 8.0, -8.0}) EXPECT_TRUE(p.racking_allowed(r)) << r;
  for (double r : {0.5, -0.25, 0.75, -0.5, 1.1, 8.25, -8.25, 9.0, -9.0}) EXPECT_FALSE(p.racking_allowed(r)) << r;
  EXPECT_FALSE(p.racking_allowed(std::nan("")));
  EXPECT_FALSE(p.racking_allowed(INFINITY));
}

// --------------------------------------------------------------------------- JSON errors
// A small valid profile; `extra` is spliced in as further top-level members,
// `drop` names a member to leave out.
std::string profile_json(const std::string& extra = "", const std::string& drop = "") {
  std::vector<std::pair<std::string, std::string>> members = {
      {"name", "\"tiny\""},
      {"gauge", "12"},
      {"needles", "{ \"min\": 0, \"max\": 99 }"},
      {"racking", "{ \"max\": 2, \"fractions\": [0.5] }"},
      {"carriers", "[\"a\", \"b\"]"},
      {"hook", "false"},
      {"sliders", "false"},
  };
  std::string out = "{\n";
  bool first = true;
  for (const auto& [k, v] : members) {
    if (k == drop) continue;
    out += (first ? "  \"" : ",\n  \"") + k + "\": " + v;
    first = false;
  }
  if (!extra.empty()) out += (first ? "  " : ",\n  ") + extra;
  return out + "\n}\n";
}

// The error message for a profile that must not load.
std::string error_of(const std::string& json) {
  auto p = parse_machine_profile(json, "test.json");
  EXPECT_FALSE(p) << json;
  if (p) return "";
  EXPECT_EQ(p.error().code, ErrorCode::InvalidArgument);
  EXPECT_EQ(p.error().where.file, "test.json");
  return p.error().message;
}

::testing::AssertionResult Mentions(const std::string& message, const std::string& part) {
  if (message.find(part) != std::string::npos) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << "'" << message << "' does not mention '" << part << "'";
}

TEST(ProfileJson, ValidProfile) {
  auto p = parse_machine_profile(profile_json(), "test.json");
  ASSERT_TRUE(p) << p.error().to_string();
  EXPECT_EQ(p->name, "tiny");
  EXPECT_EQ(p->gauge, 12);
  EXPECT_EQ(p->min_needle, 0);
  EXPECT_EQ(p->max_needle, 99);
  EXPECT_EQ(p->bed_width(), 100);
  EXPECT_EQ(p->racking_fractions, std::vector<double>{0.5});
  EXPECT_EQ(p->carriers, (std::vector<std::string>{"a", "b"}));
  // Defaults for what the file leaves out.
  EXPECT_EQ(p->max_loops_per_needle, 0);
  EXPECT_EQ(p->slack_factor, 0);
  EXPECT_EQ(p->timing.knit_pass_seconds, TimingModel{}.knit_pass_seconds);
  EXPECT_EQ(p->yarn.knit_loop_pitches, YarnModel{}.knit_loop_pitches);
}

TEST(ProfileJson, OptionalSectionsAndSpecialValues) {
  auto p = parse_machine_profile(
      profile_json("\"timing\": { \"rack_seconds\": 0.25 }, \"yarn\": { \"tuck_loop_pitches\": 1.5 }, "
                   "\"max_loops_per_needle\": 3, \"slack_factor\": 2.5 // comments are allowed\n"),
      "t");
  ASSERT_TRUE(p) << p.error().to_string();
  EXPECT_EQ(p->timing.rack_seconds, 0.25);
  EXPECT_EQ(p->timing.carrier_seconds, TimingModel{}.carrier_seconds);
  EXPECT_EQ(p->yarn.tuck_loop_pitches, 1.5);
  EXPECT_EQ(p->max_loops_per_needle, 3);
  EXPECT_EQ(p->slack_factor, 2.5);

  const std::string unbounded =
      "{ \"name\": \"u\", \"gauge\": 5, \"needles\": null, \"racking\": { \"max\": null, \"fractions\": "
      "\"any\" }, \"carriers\": \"any\", \"hook\": true, \"sliders\": true }";
  auto u = parse_machine_profile(unbounded, "u");
  ASSERT_TRUE(u) << u.error().to_string();
  EXPECT_FALSE(u->bounded());
  EXPECT_TRUE(std::isinf(u->max_racking));
  EXPECT_TRUE(u->any_racking_fraction);
  EXPECT_TRUE(u->any_carriers);
}

TEST(ProfileJson, CarriersEnterLeftOnlyWithoutAHook) {
  auto p = parse_machine_profile(profile_json("\"carriers_enter_left\": true"), "t");
  ASSERT_TRUE(p) << p.error().to_string();
  EXPECT_TRUE(p->carriers_enter_left);
  EXPECT_FALSE(parse_machine_profile(profile_json(), "t")->carriers_enter_left);
  EXPECT_TRUE(builtin_profile("kniterate")->carriers_enter_left);
  EXPECT_FALSE(builtin_profile("swg091n2")->carriers_enter_left);
  EXPECT_TRUE(Mentions(error_of(profile_json("\"hook\": true, \"carriers_enter_left\": true", "hook")),
                       "carriers_enter_left: is for machines without a yarn-inserting hook"));
}

TEST(ProfileJson, UnknownKeysNameTheirPath) {
  EXPECT_TRUE(Mentions(error_of(profile_json("\"colour\": \"red\"")), "colour: unknown key"));
  std::string nested = profile_json("\"timing\": { \"rack_secs\": 1 }");
  EXPECT_TRUE(Mentions(error_of(nested), "timing.rack_secs: unknown key"));
  EXPECT_TRUE(Mentions(error_of(profile_json("\"yarn\": { \"knit\": 1 }")), "yarn.knit: unknown key"));
}

TEST(ProfileJson, WrongTypesNameTheirPath) {
  EXPECT_TRUE(Mentions(error_of(profile_json("\"max_loops_per_needle\": 2.5")),
              "max_loops_per_needle: must be an integer"));
  EXPECT_TRUE(Mentions(error_of(profile_json("\"exact_carriers_header\": 1")),
              "exact_carriers_header: must be true or false"));
  EXPECT_TRUE(Mentions(error_of(profile_json("\"description\": 7")), "description: must be a string"));
  EXPECT_TRUE(Mentions(error_of(profile_json("\"timing\": { \"pause_seconds\": \"long\" }")),
              "timing.pause_seconds: must be a number"));
  EXPECT_TRUE(Mentions(error_of(profile_json("\"timing\": 3")), "timing: must be an object"));
  EXPECT_TRUE(Mentions(error_of(profile_json("\"hook_clearance_needles\": 99999999999")),
              "hook_clearance_needles: out of range"));
  EXPECT_TRUE(Mentions(error_of("[1, 2]"), "(top level): must be an object"));
}

TEST(ProfileJson, RequiredMembers) {
  EXPECT_TRUE(Mentions(error_of(profile_json("", "name")), "name: missing"));
  EXPECT_TRUE(Mentions(error_of(profile_json("", "gauge")), "gauge: missing"));
  EXPECT_TRUE(Mentions(error_of(profile_json("", "needles")), "needles: missing"));
  EXPECT_TRUE(Mentions(error_of(profile_json("", "racking")), "racking: missing"));
  EXPECT_TRUE(Mentions(error_of(profile_json("", "hook")), "hook: missing"));
  EXPECT_TRUE(Mentions(error_of(profile_json("", "carriers")), "carriers:"));
}

// A profile with one member replaced.
std::string with(const std::string& key, const std::string& value) { return profile_json("\"" + key + "\": " + value, key); }

TEST(ProfileJson, BadValues) {
  EXPECT_TRUE(Mentions(error_of(with("name", "\"\"")), "name: must not be empty"));
  EXPECT_TRUE(Mentions(error_of(with("gauge", "0")), "gauge: must be positive"));
  EXPECT_TRUE(Mentions(error_of(with("needles", "{ \"min\": 10, \"max\": 5 }")), "needles: max is below min"));
  EXPECT_TRUE(Mentions(error_of(with("needles", "{ \"min\": 1 }")), "needles.max: missing"));
  EXPECT_TRUE(Mentions(error_of(with("racking", "{ \"max\": -1 }")), "racking.max: must not be negative"));
  EXPECT_TRUE(Mentions(error_of(with("racking", "{ \"fractions\": [0.5] }")), "racking.max: missing"));
  EXPECT_TRUE(Mentions(error_of(with("carriers", "[]")), "carriers:"));
  EXPECT_TRUE(Mentions(error_of(with("carriers", "[\"a\", \"a\"]")), "carriers: carrier 'a' listed twice"));
  EXPECT_TRUE(Mentions(error_of(with("carriers", "[\"a b\"]")), "contains a space"));
  EXPECT_TRUE(Mentions(error_of(with("carriers", "[\"\"]")), "carriers: each carrier name"));
  EXPECT_TRUE(Mentions(error_of(profile_json("\"max_carriers_per_set\": -1")), "max_carriers_per_set: must not be negative"));
  EXPECT_TRUE(Mentions(error_of(profile_json("\"slack_factor\": -0.5")), "slack_factor: must not be negative"));
}

TEST(ProfileJson, BadFractions) {
  for (const char* f : {"[1.5]", "[0]", "[1]", "[-0.25]", "[0.25, 2]"})
    EXPECT_TRUE(Mentions(error_of(with("racking", std::string("{ \"max\": 2, \"fractions\": ") + f + " }")),
                "racking.fractions: each fraction must lie in (0,1)"))
        << f;
  EXPECT_TRUE(Mentions(error_of(with("racking", "{ \"max\": 2, \"fractions\": [\"half\"] }")), "racking.fractions"));
  EXPECT_TRUE(Mentions(error_of(with("racking", "{ \"max\": 2, \"fractions\": \"some\" }")), "racking.fractions"));
  EXPECT_TRUE(Mentions(error_of(with("racking", "{ \"max\": 2, \"fraction\": [0.5] }")), "racking.fraction: unknown key"));
}

TEST(ProfileJson, ExactCarriersHeaderNeedsAList) {
  std::string j = "{ \"name\": \"x\", \"gauge\": 5, \"needles\": null, \"racking\": { \"max\": 1 }, "
                  "\"carriers\": \"any\", \"exact_carriers_header\": true, \"hook\": false, \"sliders\": false }";
  EXPECT_TRUE(Mentions(error_of(j), "exact_carriers_header"));
}

TEST(ProfileJson, SyntaxErrors) {
  EXPECT_TRUE(Mentions(error_of("{ \"name\": "), "invalid JSON"));
  EXPECT_TRUE(Mentions(error_of(""), "invalid JSON"));
}

TEST(ProfileRacking, WholeRackingsAlwaysAllowedWithinTheLimit) {
  MachineProfile p;
  p.max_racking = 3;
  EXPECT_TRUE(p.racking_allowed(3));
  EXPECT_TRUE(p.racking_allowed(-3));
  EXPECT_FALSE(p.racking_allowed(3.0001));
  EXPECT_FALSE(p.racking_allowed(0.5)) << "no fractions by default";
  p.any_racking_fraction = true;
  EXPECT_TRUE(p.racking_allowed(0.123));
  EXPECT_FALSE(p.racking_allowed(3.5)) << "still beyond the limit";
}

// --------------------------------------------------------------------------- io::load_machine_profile
class LoadProfile : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("knitd_profile_test_" + std::string(info->name()) + "_" +
                                        std::to_string(static_cast<long>(::getpid())));
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  std::string write(const std::string& name, const std::string& text) {
    const fs::path p = dir_ / name;
    std::ofstream(p) << text;
    return p.string();
  }
  fs::path dir_;
};

TEST_F(LoadProfile, LoadByName) {
  auto p = io::load_machine_profile("swg091n2");
  ASSERT_TRUE(p) << p.error().to_string();
  EXPECT_EQ(p->name, "swg091n2");
  EXPECT_EQ(p->max_needle, 540);
}

TEST_F(LoadProfile, LoadByPath) {
  const std::string path = write("tiny.json", profile_json());
  auto p = io::load_machine_profile(path);
  ASSERT_TRUE(p) << p.error().to_string();
  EXPECT_EQ(p->name, "tiny");
  EXPECT_EQ(p->max_needle, 99);

  // Errors in the file name the file.
  const std::string bad = write("bad.json", profile_json("\"colour\": 1"));
  auto e = io::load_machine_profile(bad);
  ASSERT_FALSE(e);
  EXPECT_EQ(e.error().code, ErrorCode::InvalidArgument);
  EXPECT_EQ(e.error().where.file, bad);
  EXPECT_NE(e.error().to_string().find("colour"), std::string::npos);
}

TEST_F(LoadProfile, MissingFileIsAnIoError) {
  auto p = io::load_machine_profile((dir_ / "absent.json").string());
  ASSERT_FALSE(p);
  EXPECT_EQ(p.error().code, ErrorCode::Io);
}

TEST_F(LoadProfile, UnknownNameIsNotFound) {
  ::unsetenv("KNITD_MACHINES_DIR");
  auto p = io::load_machine_profile("no-such-machine");
  ASSERT_FALSE(p);
  EXPECT_EQ(p.error().code, ErrorCode::NotFound);
}

TEST_F(LoadProfile, NamesAreAlsoLookedUpInTheMachinesDir) {
  write("tiny.json", profile_json());
  ::setenv("KNITD_MACHINES_DIR", dir_.c_str(), 1);
  auto p = io::load_machine_profile("tiny");
  auto builtin = io::load_machine_profile("ideal");  // built-ins come first
  auto absent = io::load_machine_profile("other");
  ::unsetenv("KNITD_MACHINES_DIR");
  ASSERT_TRUE(p) << p.error().to_string();
  EXPECT_EQ(p->name, "tiny");
  ASSERT_TRUE(builtin);
  EXPECT_EQ(builtin->name, "ideal");
  ASSERT_FALSE(absent);
  EXPECT_EQ(absent.error().code, ErrorCode::NotFound);
}

}  // namespace
}  // namespace knitd::knitout

namespace knitd::knitout {
namespace {

// The SWG backend splits the Carriers header on runs of spaces.
TEST(ExactCarriersHeader, ExtraSpacesAreAcceptedOtherNamesAreNot) {
  auto swg = builtin_profile("swg091n2");
  ASSERT_TRUE(swg);
  auto run = [&](const std::string& header) {
    auto p = parse(";!knitout-2\n;;Carriers: " + header + "\nin 3\nknit + f1 3\nout 3\ndrop f1\n");
    EXPECT_TRUE(p.ok());
    return simulate(p.program, *swg);
  };
  EXPECT_TRUE(run("1 2 3 4 5 6 7 8 9 10").ok());
  EXPECT_TRUE(run("1  2 3 4 5\t6 7 8 9 10").ok());
  auto bad = run("1 2 3 4 5 6 7 8 9");
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.diagnostics[0].kind, DiagKind::BadHeader);
  EXPECT_EQ(bad.diagnostics[0].line, 2u);
}

}  // namespace
}  // namespace knitd::knitout
