// libFuzzer target: the knitout parser, writer and simulator on arbitrary bytes.
// Properties checked beyond "does not crash": a program that parsed without
// errors writes back to text that parses to the same program, and writing is
// a fixed point.
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "core/knitout/machine_profile.hpp"
#include "core/knitout/parser.hpp"
#include "core/knitout/simulator.hpp"

namespace {
const knitd::knitout::MachineProfile& profile(const char* name) {
  static const auto ideal = *knitd::knitout::builtin_profile("ideal");
  static const auto swg = *knitd::knitout::builtin_profile("swg091n2");
  return name[0] == 'i' ? ideal : swg;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::string_view text(reinterpret_cast<const char*>(data), size);
  auto parsed = knitd::knitout::parse(text);
  if (parsed.ok()) {
    std::string once = knitd::knitout::write(parsed.program);
    auto again = knitd::knitout::parse(once);
    if (!again.ok() || !(again.program == parsed.program)) std::abort();
    if (knitd::knitout::write(again.program) != once) std::abort();
  }
  (void)knitd::knitout::simulate(parsed.program, profile("ideal"));
  (void)knitd::knitout::simulate(parsed.program, profile("swg"));
  return 0;
}
