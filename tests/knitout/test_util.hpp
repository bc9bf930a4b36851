// Helpers shared by the knitout tests.
#pragma once

#include <gtest/gtest.h>

#include <string>

#include "core/io/files.hpp"
#include "core/knitout/machine_profile.hpp"
#include "core/knitout/parser.hpp"
#include "core/knitout/simulator.hpp"

namespace knitd::test {

inline knitout::MachineProfile profile(const std::string& name) {
  auto p = knitout::builtin_profile(name);
  EXPECT_TRUE(p.has_value()) << (p ? "" : p.error().to_string());
  return p ? *p : knitout::MachineProfile{};
}

inline knitout::Program parse_ok(const std::string& text) {
  auto r = knitout::parse(text);
  for (const auto& d : r.diagnostics)
    EXPECT_NE(d.severity, knitout::Severity::Error) << knitout::format(d);
  return std::move(r.program);
}

inline knitout::Simulation run(const std::string& text, const std::string& machine = "ideal") {
  knitout::Program p = parse_ok(text);
  return knitout::simulate(p, profile(machine));
}

// True if a diagnostic of this kind was reported on this line.
inline bool has(const std::vector<knitout::Diagnostic>& ds, knitout::DiagKind k, std::uint32_t line) {
  for (const auto& d : ds)
    if (d.kind == k && d.line == line) return true;
  return false;
}

inline std::string dump(const std::vector<knitout::Diagnostic>& ds) {
  std::string s;
  for (const auto& d : ds) s += knitout::format(d) + " [" + std::string(knitout::kind_name(d.kind)) + "]\n";
  return s;
}

}  // namespace knitd::test
