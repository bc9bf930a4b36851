// Mesh to knit graph (and on to a proven program), stage by stage.
//
//   build/bin/remesh_bench [--size MM] [--rows distance|incremental] [--compile MACHINE] [MESH...]
//       (default: every shared mesh but teapot.obj, rows by distance)
//
// With --compile the pipeline goes on: trace, asm (stitch mesh and DAG
// check), compile (schedule, knitout, proof by simulation) for MACHINE, and
// the program's passes, transfers and racks are printed too. Each mesh runs in
// its own process, so peak_rss_mb is that mesh's own peak.
// Prints one JSON object per mesh: per-stage seconds (load, refine,
// laplacian: building L and M, time: the time function (Fiedler solves
// factor their own matrix), remesh: including the heat method's two
// factorizations on its first distance query), mesh and graph sizes, the
// length-quality fractions, time_reversed (a closed mesh knit from the
// Fiedler vector's other end, remesh_from_better_end; the remesh stage then
// includes both remeshes and the property checks), peak resident memory of the
// process so far, and the error when a stage fails.
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "core/field/time_field.hpp"
#include "core/io/files.hpp"
#include "core/knitgraph/knitgraph.hpp"
#include "core/remesh/remesh.hpp"
#include "core/schedule/compile.hpp"
#include "core/trace/trace.hpp"

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }
double peak_rss_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;
}
std::string json_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    if (static_cast<unsigned char>(c) >= 0x20) o += c;
  }
  return o;
}

void run(const std::string& path, double size_mm, const std::string& machine, bool incremental) {
  using namespace knitd;
  std::string name = std::filesystem::path(path).filename().string();
  std::string stages, error;
  auto stage = [&](const char* s, double secs) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%s\"%s\":%.4f", stages.empty() ? "" : ",", s, secs);
    stages += buf;
  };
  std::size_t vertices = 0, nodes = 0;
  double rows_ok = 0, cols_ok = 0;
  int violations = -1, rows = 0, carried = 0, tips_cut = 0, paired = 0;
  bool reversed = false;
  std::string balance;
  std::string program;
  do {
    auto t = Clock::now();
    auto text = io::read_file(path);
    if (!text) {
      error = text.error().to_string();
      break;
    }
    auto fmt = mesh::format_from_name(path);
    if (!fmt) {
      error = "unknown mesh format";
      break;
    }
    mesh::MeshOptions opt;
    opt.size_mm = size_mm;
    auto m = mesh::load_mesh({reinterpret_cast<const std::byte*>(text->data()), text->size()}, *fmt, opt, name);
    stage("load", since(t));
    if (!m) {
      error = m.error().to_string();
      break;
    }
    remesh::StitchSize s;
    t = Clock::now();
    auto r = mesh::refine(*m, mesh::max_edge_length(s.width_mm, s.height_mm));
    stage("refine", since(t));
    if (!r) {
      error = r.error().to_string();
      break;
    }
    vertices = m->tri.n_vertices();
    t = Clock::now();
    auto solver = field::FieldSolver::create(m->tri);
    stage("laplacian", since(t));
    if (!solver) {
      error = solver.error().to_string();
      break;
    }
    t = Clock::now();
    auto tf = field::time_field(m->tri, m->mm_per_unit, {}, *solver);
    stage("time", since(t));
    if (!tf) {
      error = tf.error().to_string();
      break;
    }
    t = Clock::now();
    // As pipeline::design does: the Fiedler vector from its better end.
    remesh::RemeshStats rs;
    std::optional<knitgraph::KnitGraph> g;
    if (tf->method == "fiedler" && !incremental) {
      auto c = remesh::remesh_from_better_end(m->tri, tf->values, *solver, s);
      if (c) {
        rs = c->stats;
        g = std::move(c->graph);
        violations = static_cast<int>(c->violations.size());
        reversed = c->reversed;
      } else {
        error = mesh::in_input_faces(*m, c.error()).to_string();
      }
    } else {
      auto r = incremental ? remesh::remesh_incremental(m->tri, tf->values, *solver, s, {}, &rs)
                           : remesh::remesh_by_distance(m->tri, tf->values, *solver, s, {}, &rs);
      if (r) {
        g = std::move(*r);
        violations = static_cast<int>(knitgraph::check_properties(*g).size());
      } else {
        error = mesh::in_input_faces(*m, r.error()).to_string();
      }
    }
    rows = rs.rows;
    carried = rs.carried_rows;
    tips_cut = rs.tips_cut;
    paired = rs.paired_splits;
    balance = rs.balance;
    stage("remesh", since(t));
    if (!g) break;
    nodes = g->nodes.size();
    auto q = knitgraph::edge_length_stats(*g);
    rows_ok = q.rows.within_tolerance;
    cols_ok = q.columns.within_tolerance;
    if (machine.empty()) break;
    t = Clock::now();
    auto traced = trace::trace(*g);
    stage("trace", since(t));
    if (!traced) {
      error = traced.error().to_string();
      break;
    }
    t = Clock::now();
    const auto& lib = stitchmesh::builtin_library();
    auto sm = stitchmesh::from_traced(*traced, lib);
    if (sm) {
      if (auto order = stitchmesh::topological_order(*sm); !order) sm = order.error();
    }
    stage("asm", since(t));
    if (!sm) {
      error = sm.error().to_string();
      break;
    }
    auto profile = io::load_machine_profile(machine);
    if (!profile) {
      error = profile.error().to_string();
      break;
    }
    t = Clock::now();
    auto prog = schedule::compile(*sm, lib, *profile);
    stage("compile", since(t));
    if (!prog) {
      error = "compile: " + prog.error().to_string();
      break;
    }
    int transfers = 0;
    for (const auto& c : prog->courses) transfers += c.transfers;
    char buf[256];
    std::snprintf(buf, sizeof buf,
                  ",\"program\":{\"machine\":\"%s\",\"passes\":%llu,\"transfers\":%llu,\"racks\":%llu,\"courses\":%zu,"
                  "\"transfers_per_course\":%.2f,\"machine_seconds\":%.1f,\"bound_off\":%d,\"branch_balance\":%g}",
                  profile->name.c_str(), static_cast<unsigned long long>(prog->stats.passes),
                  static_cast<unsigned long long>(prog->stats.transfers), static_cast<unsigned long long>(prog->stats.racks),
                  prog->courses.size(), prog->courses.empty() ? 0.0 : double(transfers) / prog->courses.size(),
                  prog->stats.machine_seconds, prog->bound_off, prog->branch_balance);
    program = buf;
  } while (false);
  std::string error_json = "null";
  if (!error.empty()) {
    error_json = "\"";
    error_json += json_escape(error);
    error_json += '"';
  }
  std::printf(
      "{\"bench\":\"remesh\",\"mesh\":\"%s\",\"size_mm\":%.0f,\"rows_by\":\"%s\",\"stages\":{%s},\"vertices\":%zu,\"nodes\":%zu,"
      "\"stitches\":%zu,\"rows\":%d,\"carried_rows\":%d,\"tips_cut\":%d,\"paired_splits\":%d,\"balance\":\"%s\",\"time_reversed\":%s,\"row_within_10pct\":%.4f,\"column_within_10pct\":%.4f,\"property_violations\":%d,"
      "\"peak_rss_mb\":%.1f%s,\"error\":%s}\n",
      name.c_str(), size_mm, incremental ? "incremental" : "distance", stages.c_str(), vertices, nodes, 2 * nodes, rows, carried, tips_cut, paired, balance.c_str(), reversed ? "true" : "false", rows_ok, cols_ok,
      violations, peak_rss_mb(),
      program.c_str(), error_json.c_str());
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  double size_mm = 150;
  std::string machine;
  bool incremental = false;
  std::vector<std::string> meshes;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--size" && i + 1 < argc) size_mm = std::atof(argv[++i]);
    else if (a == "--compile" && i + 1 < argc) machine = argv[++i];
    else if (a == "--rows" && i + 1 < argc) incremental = std::string(argv[++i]) == "incremental";
    else meshes.push_back(a);
  }
  if (meshes.empty()) {
    for (const auto& e : std::filesystem::directory_iterator(KNITD_MESHES_DIR))
      if (knitd::mesh::format_from_name(e.path().string()) && e.path().filename() != "teapot.obj")
        meshes.push_back(e.path().string());
    std::sort(meshes.begin(), meshes.end());
  }
  for (const auto& m : meshes) {
    // One process per mesh: its own peak memory, and a crash stays its own.
    const pid_t pid = fork();
    if (pid == 0) {
      run(m, size_mm, machine, incremental);
      std::_Exit(0);
    }
    int status = 0;
    if (pid < 0 || waitpid(pid, &status, 0) < 0 || !WIFEXITED(status) || WEXITSTATUS(status) != 0)
      std::printf("{\"bench\":\"remesh\",\"mesh\":\"%s\",\"error\":\"the benchmark process died (status %d)\"}\n",
                  std::filesystem::path(m).filename().c_str(), status);
    std::fflush(stdout);
  }
  return 0;
}
