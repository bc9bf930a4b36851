// Knitout parse and simulate throughput.
//
//   build/bin/knitout_bench [--lines N] [--repeat R] [--machine NAME] [SAMPLES_DIR]
//
// For the largest sample programs and a generated program of N lines
// (default 1,000,000), prints one JSON object per input:
//   {"bench":"knitout","input":...,"lines":...,"parse_s":...,"simulate_s":...,
//    "parse_lines_per_s":...,"simulate_lines_per_s":...,"lines_per_s":...,
//    "errors":...,"warnings":...}
// Times are the best of R runs (default 5) on one thread; lines_per_s is
// lines / (parse_s + simulate_s), the figure the goal (2 million) refers to.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "core/io/files.hpp"
#include "core/knitout/parser.hpp"
#include "core/knitout/simulator.hpp"

namespace {

using Clock = std::chrono::steady_clock;

// A sheet knit back and forth on the front bed with a lace-like transfer
// round every 8 rows (move every 6th loop to the back, rack, move it onto its
// neighbour, rack back), cast on with the hook, bound off by dropping. Valid
// on the SWG-like profile.
std::string generate_program(std::size_t target_lines, int width) {
  std::string out;
  out.reserve(target_lines * 14);
  out += ";!knitout-2\n;;Machine: SWG091N2\n;;Gauge: 15\n;;Carriers: 1 2 3 4 5 6 7 8 9 10\n;;Position: Keep\n";
  std::size_t lines = 5;
  auto emit = [&](const std::string& s) {
    out += s;
    out += '\n';
    ++lines;
  };
  const int lo = 10, hi = lo + width - 1;
  emit("inhook 3");
  emit("x-stitch-number 61");
  for (int n = hi; n >= lo; n -= 2) emit("tuck - f" + std::to_string(n) + " 3");
  for (int n = lo + ((hi - lo) % 2 == 0 ? 1 : 0); n <= hi; n += 2) emit("tuck + f" + std::to_string(n) + " 3");
  int row = 0;
  bool released = false;
  while (lines + static_cast<std::size_t>(width) * 2 + 20 < target_lines) {
    if (row % 2 == 0)
      for (int n = hi; n >= lo; --n) emit("knit - f" + std::to_string(n) + " 3");
    else
      for (int n = lo; n <= hi; ++n) emit("knit + f" + std::to_string(n) + " 3");
    ++row;
    if (row == 2 && !released) {
      emit("releasehook 3");
      released = true;
    }
    if (row % 8 == 0) {
      for (int n = lo + 3; n < hi - 3; n += 6) emit("xfer f" + std::to_string(n) + " b" + std::to_string(n));
      emit("rack 1");
      for (int n = lo + 3; n < hi - 3; n += 6) emit("xfer b" + std::to_string(n) + " f" + std::to_string(n + 1));
      emit("rack 0");
    }
  }
  emit("outhook 3");
  for (int n = lo; n <= hi; ++n) emit("drop f" + std::to_string(n));
  return out;
}

struct Result {
  double parse_s = 1e30, simulate_s = 1e30;
  std::size_t lines = 0, errors = 0, warnings = 0;
};

Result measure(const std::string& text, const knitd::knitout::MachineProfile& prof, int repeat) {
  Result r;
  for (int i = 0; i < repeat; ++i) {
    auto t0 = Clock::now();
    auto parsed = knitd::knitout::parse(text);
    auto t1 = Clock::now();
    auto sim = knitd::knitout::simulate(parsed.program, prof);
    auto t2 = Clock::now();
    r.parse_s = std::min(r.parse_s, std::chrono::duration<double>(t1 - t0).count());
    r.simulate_s = std::min(r.simulate_s, std::chrono::duration<double>(t2 - t1).count());
    r.lines = parsed.program.lines.size() + parsed.program.headers.size() + 1;
    r.errors = knitd::knitout::count_errors(parsed.diagnostics) + sim.error_count();
    r.warnings = parsed.diagnostics.size() - knitd::knitout::count_errors(parsed.diagnostics) + sim.warning_count();
  }
  return r;
}

void print(const std::string& input, const Result& r, const std::string& machine) {
  double total = r.parse_s + r.simulate_s;
  std::printf(
      "{\"bench\":\"knitout\",\"input\":\"%s\",\"machine\":\"%s\",\"lines\":%zu,\"parse_s\":%.6f,"
      "\"simulate_s\":%.6f,\"parse_lines_per_s\":%.0f,\"simulate_lines_per_s\":%.0f,\"lines_per_s\":%.0f,"
      "\"errors\":%zu,\"warnings\":%zu}\n",
      input.c_str(), machine.c_str(), r.lines, r.parse_s, r.simulate_s, r.lines / r.parse_s,
      r.lines / r.simulate_s, r.lines / total, r.errors, r.warnings);
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  std::size_t gen_lines = 1000000;
  int repeat = 5;
  std::string machine = "swg091n2";
  std::string samples = KNITD_SAMPLES_DIR;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--lines" && i + 1 < argc) gen_lines = std::strtoull(argv[++i], nullptr, 10);
    else if (a == "--repeat" && i + 1 < argc) repeat = std::max(1, std::atoi(argv[++i]));
    else if (a == "--machine" && i + 1 < argc) machine = argv[++i];
    else if (!a.empty() && a[0] != '-') samples = a;
    else {
      std::fprintf(stderr, "usage: knitout_bench [--lines N] [--repeat R] [--machine NAME] [SAMPLES_DIR]\n");
      return 2;
    }
  }
  auto prof = knitd::io::load_machine_profile(machine);
  if (!prof) {
    std::fprintf(stderr, "knitout_bench: %s\n", prof.error().to_string().c_str());
    return 2;
  }

  // The four largest samples.
  std::vector<std::pair<std::uintmax_t, std::filesystem::path>> files;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(samples, ec)) {
    auto ext = e.path().extension();
    if (ext == ".k" || ext == ".knitout") files.emplace_back(e.file_size(), e.path());
  }
  std::sort(files.rbegin(), files.rend());
  if (files.size() > 4) files.resize(4);
  for (const auto& [size, path] : files) {
    auto text = knitd::io::read_file(path.string());
    if (!text) continue;
    print(path.filename().string(), measure(*text, *prof, repeat), prof->name);
  }

  std::string gen = generate_program(gen_lines, 200);
  print("generated-" + std::to_string(gen_lines), measure(gen, *prof, repeat), prof->name);
  return 0;
}
