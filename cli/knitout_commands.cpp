#include "cli/knitout_commands.hpp"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>

#include "core/io/files.hpp"
#include "core/knitout/parser.hpp"
#include "core/knitout/simulator.hpp"

namespace knitd::cli {

namespace {

using knitout::Diagnostic;
using knitout::MachineProfile;
using knitout::Severity;
using nlohmann::ordered_json;

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

}  // namespace

// The profile named on the command line, or the built-in one whose machine
// matches the program's ;;Machine: header, or "ideal".
Expected<MachineProfile> choose_profile(const std::string& spec, const knitout::Program* program) {
  if (!spec.empty()) return io::load_machine_profile(spec);
  if (program) {
    if (auto m = program->header("Machine")) {
      for (const auto& name : knitout::builtin_profile_names()) {
        auto p = knitout::builtin_profile(name);
        if (p && !p->machine.empty() && lower(p->machine) == lower(*m)) return p;
      }
    }
  }
  return knitout::builtin_profile("ideal");
}

namespace {

ordered_json diag_json(const Diagnostic& d) {
  ordered_json j;
  j["severity"] = d.severity == Severity::Error ? "error" : "warning";
  j["kind"] = std::string(knitout::kind_name(d.kind));
  j["line"] = d.line;
  if (d.column) j["column"] = d.column;
  j["message"] = d.message;
  return j;
}

ordered_json stats_json(const knitout::Statistics& s, const MachineProfile& prof) {
  ordered_json j;
  j["lines"] = s.lines;
  j["operations"] = s.operations;
  ordered_json ops = ordered_json::object();
  for (int i = 1; i < knitout::kOpCodeCount; ++i) {
    if (s.op_counts[i] == 0) continue;
    auto op = static_cast<knitout::OpCode>(i);
    std::string name(op == knitout::OpCode::XOther ? "x-other" : knitout::opcode_name(op));
    ops[name] = s.op_counts[i];
  }
  j["op_counts"] = ops;
  j["passes"] = s.passes;
  j["knit_passes"] = s.knit_passes;
  j["transfer_passes"] = s.transfer_passes;
  j["drop_passes"] = s.drop_passes;
  j["racks"] = s.racks;
  j["max_racking"] = s.max_racking;
  j["transfers"] = s.transfers;
  j["loops_transferred"] = s.loops_transferred;
  j["loops_formed"] = s.loops_formed;
  j["loops_dropped"] = s.loops_dropped;
  j["loops_left"] = s.loops_left;
  if (s.any_needle) {
    j["min_needle"] = s.min_needle;
    j["max_needle"] = s.max_needle;
  }
  j["carriers_used"] = s.carriers_used;
  ordered_json yarn = ordered_json::object();
  for (const auto& [c, mm] : s.yarn_mm_per_carrier) yarn[c] = mm;
  j["yarn_mm_per_carrier"] = yarn;
  j["yarn_mm"] = s.yarn_mm;
  j["machine_seconds"] = s.machine_seconds;
  j["machine"] = prof.name;
  return j;
}

struct Loaded {
  std::string text;
  knitout::ParseResult parsed;
  MachineProfile profile;
};

// Reads, parses and picks the profile; prints the reason and returns the exit
// code on failure.
int load(const KnitoutCommandOptions& opt, Loaded& out) {
  auto text = io::read_file(opt.file);
  if (!text) {
    std::cerr << "knitctl: " << text.error().to_string() << "\n";
    return kExitUnreadable;
  }
  out.text = std::move(*text);
  out.parsed = knitout::parse(out.text);
  auto prof = choose_profile(opt.machine, &out.parsed.program);
  if (!prof) {
    std::cerr << "knitctl: " << prof.error().to_string() << "\n";
    return kExitUnreadable;
  }
  out.profile = std::move(*prof);
  return kExitOk;
}

}  // namespace

int run_validate(const KnitoutCommandOptions& opt) {
  Loaded in;
  if (int rc = load(opt, in); rc != kExitOk) return rc;

  std::vector<Diagnostic> diags = in.parsed.diagnostics;
  bool simulated = false;
  knitout::Statistics stats;
  // A program with syntax errors is not simulated: its missing lines would
  // only produce follow-on errors.
  if (in.parsed.ok()) {
    knitout::SimulationOptions so;
    so.track_history = false;
    so.slack_factor = opt.slack;
    auto sim = knitout::simulate(in.parsed.program, in.profile, so);
    diags.insert(diags.end(), sim.diagnostics.begin(), sim.diagnostics.end());
    stats = sim.stats;
    simulated = true;
  }
  std::stable_sort(diags.begin(), diags.end(),
                   [](const Diagnostic& a, const Diagnostic& b) { return a.line < b.line; });
  const std::size_t errors = knitout::count_errors(diags);
  const std::size_t warnings = diags.size() - errors;
  const bool valid = errors == 0;

  if (opt.json) {
    ordered_json j;
    j["file"] = opt.file;
    j["machine"] = in.profile.name;
    j["valid"] = valid;
    j["errors"] = errors;
    j["warnings"] = warnings;
    j["simulated"] = simulated;
    ordered_json list = ordered_json::array();
    for (const auto& d : diags) list.push_back(diag_json(d));
    j["diagnostics"] = list;
    if (simulated) j["stats"] = stats_json(stats, in.profile);
    std::cout << j.dump(2) << "\n";
  } else {
    constexpr std::size_t kPerKind = 10;
    std::map<knitout::DiagKind, std::size_t> shown;
    std::map<knitout::DiagKind, std::size_t> hidden;
    for (const auto& d : diags) {
      if (d.severity == Severity::Warning && !opt.all_diagnostics && ++shown[d.kind] > kPerKind) {
        ++hidden[d.kind];
        continue;
      }
      std::cout << opt.file << ':' << d.line << ": " << (d.severity == Severity::Error ? "error" : "warning")
                << ": " << d.message;
      if (d.column) std::cout << " (column " << d.column << ")";
      std::cout << " [" << knitout::kind_name(d.kind) << "]\n";
    }
    for (const auto& [kind, n] : hidden)
      std::cout << opt.file << ": note: " << n << " more '" << knitout::kind_name(kind)
                << "' warnings not shown (--all shows them)\n";
    std::cout << opt.file << ": " << (valid ? "valid" : "invalid") << ": " << errors
              << (errors == 1 ? " error, " : " errors, ") << warnings << (warnings == 1 ? " warning" : " warnings")
              << " (machine " << in.profile.name;
    if (simulated) std::cout << ", " << stats.lines << " lines, " << stats.passes << " passes";
    else std::cout << ", not simulated: syntax errors";
    std::cout << ")\n";
  }
  return valid ? kExitOk : kExitInvalid;
}

int run_stats(const KnitoutCommandOptions& opt) {
  Loaded in;
  if (int rc = load(opt, in); rc != kExitOk) return rc;
  if (!in.parsed.ok()) {
    for (const auto& d : in.parsed.diagnostics)
      if (d.severity == Severity::Error) std::cerr << opt.file << ':' << knitout::format(d) << "\n";
    std::cerr << "knitctl: " << opt.file << ": cannot simulate a program with syntax errors\n";
    return kExitInvalid;
  }
  knitout::SimulationOptions so;
  so.track_history = false;
  so.slack_factor = opt.slack;
  auto sim = knitout::simulate(in.parsed.program, in.profile, so);
  const auto& s = sim.stats;
  if (opt.json) {
    ordered_json j = stats_json(s, in.profile);
    j["errors"] = sim.error_count();
    j["warnings"] = sim.warning_count();
    std::cout << j.dump(2) << "\n";
  } else {
    auto row = [](const char* k, const std::string& v) { std::printf("%-18s %s\n", k, v.c_str()); };
    auto num = [](double v, int prec) {
      char buf[64];
      std::snprintf(buf, sizeof buf, "%.*f", prec, v);
      return std::string(buf);
    };
    row("file", opt.file);
    row("machine", in.profile.name);
    row("lines", std::to_string(s.lines));
    row("operations", std::to_string(s.operations));
    std::string ops;
    for (int i = 1; i < knitout::kOpCodeCount; ++i) {
      if (!s.op_counts[i]) continue;
      auto op = static_cast<knitout::OpCode>(i);
      ops += (ops.empty() ? "" : ", ") +
             std::string(op == knitout::OpCode::XOther ? "x-other" : knitout::opcode_name(op)) + " " +
             std::to_string(s.op_counts[i]);
    }
    row("op counts", ops);
    row("passes", std::to_string(s.passes) + " (knit " + std::to_string(s.knit_passes) + ", transfer " +
                      std::to_string(s.transfer_passes) + ", drop " + std::to_string(s.drop_passes) + ")");
    row("racks", std::to_string(s.racks) + " (max |racking| " + num(s.max_racking, 2) + ")");
    row("transfers", std::to_string(s.transfers) + " (" + std::to_string(s.loops_transferred) + " loops moved)");
    row("loops", std::to_string(s.loops_formed) + " formed, " + std::to_string(s.loops_dropped) + " dropped, " +
                     std::to_string(s.loops_left) + " left on needles");
    if (s.any_needle) row("needles", std::to_string(s.min_needle) + ".." + std::to_string(s.max_needle));
    std::string yarn = num(s.yarn_mm, 0) + " mm";
    for (const auto& [c, mm] : s.yarn_mm_per_carrier) yarn += ", carrier " + c + " " + num(mm, 0) + " mm";
    row("yarn", yarn);
    row("machine time", num(s.machine_seconds, 1) + " s (estimate from the profile's timing model)");
    row("diagnostics", std::to_string(sim.error_count()) + " errors, " + std::to_string(sim.warning_count()) +
                           " warnings (knitctl validate lists them)");
  }
  return sim.ok() ? kExitOk : kExitInvalid;
}

}  // namespace knitd::cli
