#include "cli/mesh_commands.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <future>
#include <iostream>
#include <optional>

#include <nlohmann/json.hpp>

#include "cli/knitout_commands.hpp"
#include "cli/preview_commands.hpp"
#include "core/asm/smobj.hpp"
#include "core/asm/stitch_mesh.hpp"
#include "core/asm/yarn_geometry.hpp"
#include "core/field/time_field.hpp"
#include "core/io/files.hpp"
#include "core/knitgraph/knitgraph.hpp"
#include "core/remesh/remesh.hpp"
#include "core/schedule/compile.hpp"
#include "core/trace/trace.hpp"
#include "core/pipeline_run.hpp"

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

// The built-in faces plus every *.json in `dir` (sorted, later files win).
Expected<stitchmesh::FaceLibrary> face_library(const std::string& dir) {
  stitchmesh::FaceLibrary lib = stitchmesh::builtin_library();
  if (dir.empty()) return lib;
  std::error_code ec;
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec))
    if (e.path().extension() == ".json") files.push_back(e.path().string());
  if (ec) return make_error(ErrorCode::Io, "cannot read the face directory: " + ec.message(), Where{dir});
  std::sort(files.begin(), files.end());
  for (const auto& f : files) {
    auto text = io::read_file(f);
    if (!text) return text.error();
    auto r = stitchmesh::add_faces(lib, *text, f);
    if (!r) return r.error();
  }
  auto errs = stitchmesh::check_library(lib);
  if (!errs.empty()) {
    std::string m = "the face library has " + std::to_string(errs.size()) + " problem(s); the first: " + errs.front().message;
    return make_error(ErrorCode::InvalidArgument, m, Where{dir});
  }
  return lib;
}

namespace {

// Reads a stitch mesh: a traced-yarn file (.st, ours or autoknit's, converted
// by thesis 6.1.4), an smobj file (.smobj) or our JSON. On failure `exit_code`
// says whether the file could not be read or its contents are invalid.
Expected<stitchmesh::StitchMesh> read_stitch_mesh(const std::string& path, const stitchmesh::FaceLibrary& lib,
                                                  int& exit_code) {
  auto ends_with = [&](std::string_view suffix) {
    return path.size() > suffix.size() && path.compare(path.size() - suffix.size(), suffix.size(), suffix) == 0;
  };
  auto text = io::read_file(path);
  if (!text) return exit_code = kExitUnreadable, text.error();
  exit_code = kExitInvalid;
  if (ends_with(".st")) {
    auto ty = trace::read_st(*text, path);
    if (!ty) return ty.error();
    return stitchmesh::from_traced(*ty, lib);
  }
  if (ends_with(".smobj")) return stitchmesh::read_smobj(*text, lib, path);
  return stitchmesh::read_json(*text, path);
}

// Writes the ASM and yarn geometry files asked for; fills `report`.
int write_asm_outputs(const stitchmesh::StitchMesh& sm, const stitchmesh::FaceLibrary& lib, const std::string& asm_path,
                      const std::string& yarn_path, nlohmann::ordered_json& report) {
  const auto st = stitchmesh::stats(sm, lib);
  report["asm"] = {{"faces", st.faces},           {"connections", st.connections}, {"yarns", st.yarns},
                   {"knit", st.knit},             {"purl", st.purl},               {"increases", st.increases},
                   {"decreases", st.decreases},   {"turns", st.turns},             {"tucks", st.tucks},
                   {"misses", st.misses},         {"cables", st.cables}};
  if (!asm_path.empty()) {
    auto w = io::write_file(asm_path, stitchmesh::write_json(sm));
    if (!w) return std::cerr << "knitctl: " << w.error().to_string() << "\n", kExitUnreadable;
  }
  if (!yarn_path.empty()) {
    auto lines = stitchmesh::yarn_polylines(sm, lib);
    if (!lines) return std::cerr << "knitctl: " << lines.error().to_string() << "\n", kExitInvalid;
    auto w = io::write_file(yarn_path, stitchmesh::write_obj(*lines));
    if (!w) return std::cerr << "knitctl: " << w.error().to_string() << "\n", kExitUnreadable;
  }
  return kExitOk;
}

nlohmann::ordered_json program_report(const schedule::CompileResult& r);

// Peak resident memory of this process, in MiB (Linux VmHWM).
double peak_rss_mb() {
  std::FILE* f = std::fopen("/proc/self/status", "r");
  if (!f) return 0;
  char line[256];
  double kb = 0;
  while (std::fgets(line, sizeof line, f))
    if (std::sscanf(line, "VmHWM: %lf kB", &kb) == 1) break;
  std::fclose(f);
  return kb / 1024.0;
}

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
  pipeline::DesignParams params;
  params.size_mm = opt.size_mm;
  params.scale = opt.scale;
  params.stitch_width = opt.stitch_width;
  params.stitch_height = opt.stitch_height;
  params.axis = opt.axis;
  params.closed = opt.closed;
  params.end = opt.end;
  params.decrease = opt.decrease;
  params.rows = opt.rows;
  pipeline::DesignOptions dopt;
  dopt.trace.step_up = opt.steps == "autoknit" ? trace::StepUp::Diagonal : trace::StepUp::Auto;
  if (!opt.constraints.empty()) {
    auto text = io::read_file(opt.constraints);
    if (!text) return fail(text.error(), kExitUnreadable);
    auto c = opt.constraints.size() > 5 && opt.constraints.compare(opt.constraints.size() - 5, 5, ".cons") == 0
                 ? field::parse_autoknit_cons({reinterpret_cast<const std::byte*>(text->data()), text->size()},
                                              opt.constraints)
                 : field::parse_time_constraints_json(*text, opt.constraints);
    if (!c) return fail(c.error(), kExitInvalid);
    dopt.constraints = std::move(*c);
  }
  const bool want_asm = !opt.asm_out.empty() || !opt.yarn.empty() || !opt.program.empty();
  dopt.until = want_asm ? pipeline::Until::Asm : !opt.traced.empty() ? pipeline::Until::Traced : pipeline::Until::Graph;
  Expected<stitchmesh::FaceLibrary> lib = stitchmesh::FaceLibrary{};
  if (want_asm) {
    lib = face_library(opt.faces);
    if (!lib) return fail(lib.error(), kExitInvalid);
  }

  nlohmann::ordered_json report;
  nlohmann::ordered_json stages = nlohmann::ordered_json::object();
  ProgressBar bar;
  auto d = pipeline::design({reinterpret_cast<const std::byte*>(bytes->data()), bytes->size()}, *fmt, opt.mesh, params,
                            *lib, dopt, [&](double f, std::string_view msg) {
                              bar.show(f, msg);
                              return true;
                            });
  bar.done();
  if (!d) return fail(d.error(), kExitInvalid);
  for (const auto& st : d->times) stages[st.stage] = st.seconds;
  const auto* m = &d->mesh;
  const auto* g = &d->graph;
  const auto& violations = d->violations;
  auto q = knitgraph::edge_length_stats(*g);
  if (!opt.output.empty()) {
    auto w = io::write_file(opt.output, knitgraph::to_json(*g));
    if (!w) return fail(w.error(), kExitUnreadable);
  }
  std::optional<trace::TraceStats> traced;
  nlohmann::ordered_json compiled;
  std::optional<Error> compile_error;  // the design is still reported and kept
  if (d->traced) {
    if (!opt.traced.empty()) {
      auto w = io::write_file(opt.traced, trace::write_st(*d->traced));
      if (!w) return fail(w.error(), kExitUnreadable);
    }
    traced = d->trace_stats;
    if (d->stitch_mesh) {
      const auto& sm = *d->stitch_mesh;
      if (int rc = write_asm_outputs(sm, *lib, opt.asm_out, opt.yarn, report); rc != kExitOk) return rc;
      if (opt.before_compile) opt.before_compile(sm, *lib);
      if (!opt.program.empty()) {
        auto profile = io::load_machine_profile(opt.machine);
        if (!profile) return fail(profile.error(), kExitUnreadable);
        auto t = Clock::now();
        auto r = pipeline::compile(sm, *lib, *profile, params, [&](double f, std::string_view msg) {
          bar.show(f, msg);
          return true;
        });
        bar.done();
        stages["compile"] = std::chrono::duration<double>(Clock::now() - t).count();
        if (r) {
          auto w = io::write_file(opt.program, r->text);
          if (!w) return fail(w.error(), kExitUnreadable);
          compiled = program_report(*r);
          compiled["machine"] = profile->name;
        } else {
          compile_error = r.error();
        }
      }
    }
  }
  report["mesh"] = opt.mesh;
  report["stages"] = stages;
  report["vertices"] = m->tri.n_vertices();
  nlohmann::ordered_json repairs = nlohmann::ordered_json::object();
  for (const auto& rp : m->repairs) repairs[rp.what] = rp.count;
  report["repairs"] = repairs;
  report["time_method"] = d->time_method;
  report["time_reversed"] = d->time_reversed;
  report["nodes"] = g->nodes.size();
  report["stitches"] = 2 * g->nodes.size();
  if (traced) report["yarns"] = traced->yarns;
  report["tips_cut"] = d->remesh_stats.tips_cut;
  report["quality"] = {{"row_within_10pct", q.rows.within_tolerance},
                       {"column_within_10pct", q.columns.within_tolerance},
                       {"row_mean_error", q.rows.mean_relative_error},
                       {"column_mean_error", q.columns.mean_relative_error}};
  auto vlist = nlohmann::ordered_json::array();
  for (const auto& v : violations) vlist.push_back({{"property", v.property}, {"message", v.message}});
  report["property_violations"] = vlist;
  if (!compiled.is_null()) report["program"] = compiled;
  if (compile_error) {
    nlohmann::ordered_json e = {{"stage", "compile"}, {"message", compile_error->to_string()}};
    if (compile_error->where.face >= 0) e["face"] = compile_error->where.face;
    report["error"] = e;
  }
  report["peak_rss_mb"] = peak_rss_mb();
  if (!opt.report_file.empty()) {
    auto w = io::write_file(opt.report_file, report.dump(2) + "\n");
    if (!w) return fail(w.error(), kExitUnreadable);
  }
  if (compile_error) return fail(*compile_error, kExitInvalid);
  if (opt.json) {
    std::cout << report.dump(2) << "\n";
  } else {
    std::printf("%s: %zu nodes (%zu stitches), time from %s\n", opt.mesh.c_str(), g->nodes.size(),
                2 * g->nodes.size(), (d->time_method + (d->time_reversed ? " (from its highest end)" : "")).c_str());
    std::printf("rows within 10%% of the stitch width: %.1f%%, columns within 10%% of twice its height: %.1f%%\n",
                100 * q.rows.within_tolerance, 100 * q.columns.within_tolerance);
    for (const auto& rp : m->repairs) std::printf("repair: %s: %zu\n", rp.what.c_str(), rp.count);
    for (const auto& v : violations) std::printf("property %s: %s\n", v.property.c_str(), v.message.c_str());
    if (!opt.output.empty()) std::printf("knit graph written to %s\n", opt.output.c_str());
    if (traced && !opt.traced.empty()) std::printf("traced yarn (%d yarns) written to %s\n", traced->yarns, opt.traced.c_str());
    if (!opt.asm_out.empty()) std::printf("stitch mesh (%zu faces) written to %s\n", report["asm"]["faces"].get<std::size_t>(), opt.asm_out.c_str());
    if (!opt.yarn.empty()) std::printf("yarn geometry written to %s\n", opt.yarn.c_str());
    if (!compiled.is_null())
      std::printf("program for %s: %zu lines, %llu passes, %llu transfers, %.0f s, %.0f mm of yarn; proven, written to %s\n",
                  compiled["machine"].get<std::string>().c_str(), compiled["lines"].get<std::size_t>(),
                  static_cast<unsigned long long>(compiled["passes"].get<std::uint64_t>()),
                  static_cast<unsigned long long>(compiled["transfers"].get<std::uint64_t>()),
                  compiled["machine_seconds"].get<double>(), compiled["yarn_mm"].get<double>(), opt.program.c_str());
  }
  // A compiled program is proven; property warnings about the graph do not fail a run.
  if (!compiled.is_null()) return kExitOk;
  return violations.empty() ? kExitOk : kExitInvalid;
}

int run_pipeline(RemeshCommandOptions opt, const std::string& outdir) {
  std::error_code ec;
  std::filesystem::create_directories(outdir, ec);
  if (ec) {
    std::cerr << "knitctl: " << outdir << ": cannot create the output folder: " << ec.message() << "\n";
    return kExitUnreadable;
  }
  const std::string d = outdir + "/";
  opt.output = d + "knitgraph.json";
  opt.traced = d + "traced.st";
  opt.asm_out = d + "asm.json";
  opt.yarn = d + "yarn.obj";
  opt.program = d + "program.k";
  opt.report_file = d + "report.json";
  // Never leave an earlier run's files beside this run's (a failed stage
  // writes nothing after it).
  for (const auto& f : {opt.output, opt.traced, opt.asm_out, opt.yarn, opt.program, opt.report_file})
    std::filesystem::remove(f, ec);
  for (const char* f : {"pattern.svg", "pattern.png", "timeline.svg", "yarn.glb"}) std::filesystem::remove(d + f, ec);
  // The pattern and yarn previews need only the stitch mesh: they render on
  // the second core while compile runs (from copies, so nothing is shared),
  // from the stitch mesh as asm.json holds it, as `knitctl preview` would.
  std::future<Expected<MeshPreviews>> mesh_previews;
  opt.before_compile = [&](const stitchmesh::StitchMesh& sm, const stitchmesh::FaceLibrary& lib) {
    mesh_previews = std::async(std::launch::async, [text = stitchmesh::write_json(sm), lib, path = opt.asm_out]()
                                                       -> Expected<MeshPreviews> {
      auto stored = stitchmesh::read_json(text, path);
      if (!stored) return stored.error();
      return render_mesh_previews(*stored, lib, false);
    });
  };
  const int rc = run_remesh(opt);
  // A design that does not compile is still worth seeing: its report (with
  // the error), its files and the pattern and yarn previews stay.
  const bool designed = rc == kExitInvalid && std::filesystem::exists(opt.asm_out);
  if (rc != kExitOk && !designed) return rc;
  std::optional<MeshPreviews> rendered;
  if (mesh_previews.valid()) {
    auto r = mesh_previews.get();
    if (!r) {
      std::cerr << "knitctl: " << opt.asm_out << ": " << r.error().to_string() << "\n";
      return kExitInvalid;
    }
    rendered = std::move(*r);
  }
  // Previews of the pattern, the machine's work and the yarn.
  PreviewCommandOptions popt;
  popt.asm_in = opt.asm_out;
  popt.program = rc == kExitOk ? opt.program : std::string();
  popt.machine = rc == kExitOk ? opt.machine : std::string();
  popt.out_dir = outdir;
  popt.faces = opt.faces;
  popt.ready = rendered ? &*rendered : nullptr;
  const int prc = run_preview(popt);
  return rc != kExitOk ? rc : prc;
}

int run_asm(const AsmCommandOptions& opt) {
  auto fail = [&](const Error& e, int code) {
    std::cerr << "knitctl: " << e.to_string() << "\n";
    return code;
  };
  auto lib = face_library(opt.faces);
  if (!lib) return fail(lib.error(), kExitInvalid);
  int read_rc = kExitOk;
  auto loaded = read_stitch_mesh(opt.input, *lib, read_rc);
  if (!loaded) return fail(loaded.error(), read_rc);
  stitchmesh::StitchMesh sm = std::move(*loaded);
  auto errs = stitchmesh::check(sm, *lib);
  for (const auto& e : errs) std::cerr << "knitctl: " << opt.input << ": " << e.to_string() << "\n";
  if (!errs.empty()) return kExitInvalid;
  auto order = stitchmesh::topological_order(sm);
  if (!order) return fail(order.error(), kExitInvalid);
  nlohmann::ordered_json report;
  report["input"] = opt.input;
  if (int rc = write_asm_outputs(sm, *lib, opt.output, opt.yarn, report); rc != kExitOk) return rc;
  if (opt.json) {
    std::cout << report.dump(2) << "\n";
  } else {
    const auto& a = report["asm"];
    std::printf("%s: %zu faces, %zu connections, %zu yarns; acyclic\n", opt.input.c_str(), a["faces"].get<std::size_t>(),
                a["connections"].get<std::size_t>(), a["yarns"].get<std::size_t>());
    if (!opt.output.empty()) std::printf("stitch mesh written to %s\n", opt.output.c_str());
    if (!opt.yarn.empty()) std::printf("yarn geometry written to %s\n", opt.yarn.c_str());
  }
  return kExitOk;
}

namespace {

// The program's statistics as report.json's "program" object.
nlohmann::ordered_json program_report(const schedule::CompileResult& r) {
  std::size_t lines = 0;
  for (char c : r.text) lines += c == '\n';
  int transfers = 0, tpasses = 0;
  for (const auto& c : r.courses) transfers += c.transfers, tpasses += c.transfer_passes;
  return {{"lines", lines},
          {"passes", r.stats.passes},
          {"knit_passes", r.stats.knit_passes},
          {"transfer_passes", r.stats.transfer_passes},
          {"transfers", r.stats.transfers},
          {"racks", r.stats.racks},
          {"machine_seconds", r.stats.machine_seconds},
          {"yarn_mm", r.stats.yarn_mm},
          {"needles", {r.min_needle, r.max_needle}},
          {"courses", r.courses.size()},
          {"transfers_per_course", r.courses.empty() ? 0.0 : double(transfers) / r.courses.size()},
          {"transfer_passes_per_course", r.courses.empty() ? 0.0 : double(tpasses) / r.courses.size()}};
}

}  // namespace

int run_compile(const CompileCommandOptions& opt) {
  auto fail = [&](const Error& e, int code) {
    std::cerr << "knitctl: " << opt.input << ": " << e.to_string() << "\n";
    return code;
  };
  auto lib = face_library(opt.faces);
  if (!lib) return fail(lib.error(), kExitInvalid);
  auto profile = io::load_machine_profile(opt.machine);
  if (!profile) return fail(profile.error(), kExitUnreadable);
  int read_rc = kExitOk;
  auto loaded = read_stitch_mesh(opt.input, *lib, read_rc);
  if (!loaded) return fail(loaded.error(), read_rc);
  stitchmesh::StitchMesh sm = std::move(*loaded);
  // The same compile step as `knitctl run` and the service's workers
  // (structure and DAG checks first, then schedule::compile).
  pipeline::DesignParams params;
  params.end = opt.end;
  params.stitch_width = opt.stitch_width;
  ProgressBar bar;
  auto r = pipeline::compile(sm, *lib, *profile, params, [&](double f, std::string_view m) {
    bar.show(f, m);
    return true;
  });
  bar.done();
  if (!r) return fail(r.error(), kExitInvalid);
  if (!opt.output.empty()) {
    auto w = io::write_file(opt.output, r->text);
    if (!w) return fail(w.error(), kExitUnreadable);
  }
  nlohmann::ordered_json report;
  report["input"] = opt.input;
  report["machine"] = profile->name;
  report["yarns"] = r->yarns;
  report["program"] = program_report(*r);
  if (opt.json) {
    std::cout << report.dump(2) << "\n";
  } else {
    const auto& p = report["program"];
    std::printf("%s: %zu lines for %s, %llu passes, %llu transfers, %llu racks, %.0f s, %.0f mm of yarn; proven\n",
                opt.input.c_str(), p["lines"].get<std::size_t>(), profile->name.c_str(),
                static_cast<unsigned long long>(r->stats.passes), static_cast<unsigned long long>(r->stats.transfers),
                static_cast<unsigned long long>(r->stats.racks), r->stats.machine_seconds, r->stats.yarn_mm);
    if (!opt.output.empty()) std::printf("program written to %s\n", opt.output.c_str());
  }
  return kExitOk;
}

int run_faces(const std::string& faces_dir, bool json) {
  auto lib = face_library(faces_dir);
  if (!lib) {
    std::cerr << "knitctl: " << lib.error().to_string() << "\n";
    return kExitInvalid;
  }
  nlohmann::ordered_json out = nlohmann::ordered_json::array();
  for (const auto& [key, c] : lib->code) {
    const auto n = stitchmesh::count_edges(c);
    if (json) {
      out.push_back({{"key", key}, {"family", c.family}, {"geometry", c.geometry}, {"description", c.description},
                     {"loops_in", n.loop_in}, {"loops_out", n.loop_out}, {"yarn_in", n.yarn_in}, {"yarn_out", n.yarn_out}});
    } else {
      std::printf("%-14s %-10s loops %d->%d  %s\n", key.c_str(), c.family.c_str(), n.loop_in, n.loop_out, c.description.c_str());
    }
  }
  if (json) std::cout << out.dump(2) << "\n";
  return kExitOk;
}

}  // namespace knitd::cli
