#include "cli/mesh_commands.hpp"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <iostream>
#include <optional>
#include <nlohmann/json.hpp>

#include "cli/knitout_commands.hpp"
#include "core/field/time_field.hpp"
#include "core/io/files.hpp"
#include "core/knitgraph/knitgraph.hpp"
#include "core/remesh/remesh.hpp"
#include "core/trace/trace.hpp"

namespace knitd::cli {

namespace {

using Clock = std::chrono::steady_clock;

// A one-line progress bar on stderr when it is a terminal.
class ProgressBar {
 public:
  ProgressBar() : tty_(isatty(STDERR_FILENO) != 0) {}
  ~ProgressBar() { done(); }
  void show(double fraction, std::string_view msg) {
    if (!tty_) return;
    int filled = static_cast<int>(fraction * 30 + 0.5);
    std::fprintf(stderr, "\r[%-30s] %3d%% %-40.40s", std::string(static_cast<std::size_t>(filled), '#').c_str(),
                 static_cast<int>(fraction * 100 + 0.5), std::string(msg).c_str());
    std::fflush(stderr);
    shown_ = true;
  }
  void done() {
    if (shown_) std::fprintf(stderr, "\r%-80s\r", "");
    shown_ = false;
  }

 private:
  bool tty_;
  bool shown_ = false;
};

}  // namespace

int run_remesh(const RemeshCommandOptions& opt) {
  auto fail = [&](const Error& e, int code) {
    std::cerr << "knitctl: " << e.to_string() << "\n";
    return code;
  };
  auto fmt = mesh::format_from_name(opt.mesh);
  if (!fmt) {
    std::cerr << "knitctl: " << opt.mesh << ": unknown mesh format (use .obj, .off, .ply or .stl)\n";
    return kExitUnreadable;
  }
  auto bytes = io::read_file(opt.mesh);
  if (!bytes) return fail(bytes.error(), kExitUnreadable);
  field::TimeConstraints cons;
  if (!opt.constraints.empty()) {
    auto text = io::read_file(opt.constraints);
    if (!text) return fail(text.error(), kExitUnreadable);
    auto c = opt.constraints.size() > 5 && opt.constraints.compare(opt.constraints.size() - 5, 5, ".cons") == 0
                 ? field::parse_autoknit_cons({reinterpret_cast<const std::byte*>(text->data()), text->size()},
                                              opt.constraints)
                 : field::parse_time_constraints_json(*text, opt.constraints);
    if (!c) return fail(c.error(), kExitInvalid);
    cons = std::move(*c);
  }
  field::TimeOptions topt;
  topt.axis = opt.axis == "x" ? 0 : opt.axis == "z" ? 2 : 1;
  topt.closed = opt.closed == "axis" ? field::ClosedMeshTime::AxisHeight : field::ClosedMeshTime::Fiedler;

  nlohmann::ordered_json report;
  nlohmann::ordered_json stages = nlohmann::ordered_json::object();
  auto t = Clock::now();
  auto lap = [&](const char* name) {
    auto now = Clock::now();
    stages[name] = std::chrono::duration<double>(now - t).count();
    t = now;
  };
  ProgressBar bar;
  bar.show(0, "loading mesh");
  mesh::MeshOptions mopt;
  mopt.size_mm = opt.size_mm;
  mopt.scale_mm_per_unit = opt.scale;
  auto m = mesh::load_mesh({reinterpret_cast<const std::byte*>(bytes->data()), bytes->size()}, *fmt, mopt, opt.mesh);
  if (!m) return bar.done(), fail(m.error(), kExitInvalid);
  lap("load");
  remesh::StitchSize stitch{opt.stitch_width, opt.stitch_height};
  bar.show(0.05, "refining");
  auto r = mesh::refine(*m, mesh::max_edge_length(stitch.width_mm, stitch.height_mm), 2'000'000);
  if (!r) return bar.done(), fail(r.error(), kExitInvalid);
  lap("refine");
  bar.show(0.1, "building the Laplacian");
  auto solver = field::FieldSolver::create(m->tri);
  if (!solver) return bar.done(), fail(solver.error(), kExitInvalid);
  lap("laplacian");
  bar.show(0.2, "time function");
  auto tf = field::time_field(m->tri, m->mm_per_unit, cons, *solver, topt);
  if (!tf) return bar.done(), fail(tf.error(), kExitInvalid);
  lap("time");
  auto g = remesh::remesh_by_distance(m->tri, tf->values, *solver, stitch,
                                      [&](double f, std::string_view msg) {
                                        bar.show(0.3 + 0.7 * f, msg);
                                        return true;
                                      });
  bar.done();
  if (!g) return fail(g.error(), kExitInvalid);
  lap("remesh");
  auto violations = knitgraph::check_properties(*g);
  auto q = knitgraph::edge_length_stats(*g);
  if (!opt.output.empty()) {
    auto w = io::write_file(opt.output, knitgraph::to_json(*g));
    if (!w) return fail(w.error(), kExitUnreadable);
  }
  std::optional<trace::TraceStats> traced;
  if (!opt.traced.empty()) {
    trace::TraceStats ts;
    auto ty = trace::trace(*g, &ts);
    if (!ty) return fail(ty.error(), kExitInvalid);
    lap("trace");
    auto w = io::write_file(opt.traced, trace::write_st(*ty));
    if (!w) return fail(w.error(), kExitUnreadable);
    traced = ts;
  }
  report["mesh"] = opt.mesh;
  report["stages"] = stages;
  report["vertices"] = m->tri.n_vertices();
  nlohmann::ordered_json repairs = nlohmann::ordered_json::object();
  for (const auto& rp : m->repairs) repairs[rp.what] = rp.count;
  report["repairs"] = repairs;
  report["time_method"] = tf->method;
  report["nodes"] = g->nodes.size();
  report["stitches"] = 2 * g->nodes.size();
  if (traced) report["yarns"] = traced->yarns;
  report["quality"] = {{"row_within_10pct", q.rows.within_tolerance},
                       {"column_within_10pct", q.columns.within_tolerance},
                       {"row_mean_error", q.rows.mean_relative_error},
                       {"column_mean_error", q.columns.mean_relative_error}};
  auto vlist = nlohmann::ordered_json::array();
  for (const auto& v : violations) vlist.push_back({{"property", v.property}, {"message", v.message}});
  report["property_violations"] = vlist;
  if (opt.json) {
    std::cout << report.dump(2) << "\n";
  } else {
    std::printf("%s: %zu nodes (%zu stitches), time from %s\n", opt.mesh.c_str(), g->nodes.size(),
                2 * g->nodes.size(), tf->method.c_str());
    std::printf("rows within 10%% of the stitch width: %.1f%%, columns within 10%% of twice its height: %.1f%%\n",
                100 * q.rows.within_tolerance, 100 * q.columns.within_tolerance);
    for (const auto& rp : m->repairs) std::printf("repair: %s: %zu\n", rp.what.c_str(), rp.count);
    for (const auto& v : violations) std::printf("property %s: %s\n", v.property.c_str(), v.message.c_str());
    if (!opt.output.empty()) std::printf("knit graph written to %s\n", opt.output.c_str());
    if (traced) std::printf("traced yarn (%d yarns) written to %s\n", traced->yarns, opt.traced.c_str());
  }
  return violations.empty() ? kExitOk : kExitInvalid;
}

}  // namespace knitd::cli
