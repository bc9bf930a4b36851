#include "core/pipeline_run.hpp"

#include <chrono>
#include <cmath>

#include <nlohmann/json.hpp>

#include "core/asm/yarn_geometry.hpp"
#include "core/field/field.hpp"
#include "core/field/time_field.hpp"
#include "core/remesh/remesh.hpp"
#include "core/trace/traced_yarn.hpp"

namespace knitd::pipeline {

namespace {

using json = nlohmann::json;
using ojson = nlohmann::ordered_json;

Error bad(const std::string& field, const std::string& why) {
  return make_error(ErrorCode::InvalidArgument, "design parameter '" + field + "': " + why, Where{"params"});
}

Expected<double> positive(const json& j, const char* field) {
  if (!j.is_number()) return bad(field, "must be a number");
  double v = j.get<double>();
  if (!std::isfinite(v) || v <= 0) return bad(field, "must be a positive finite number");
  return v;
}

}  // namespace

Expected<DesignParams> parse_design_params(std::string_view text) {
  DesignParams p;
  if (text.find_first_not_of(" \t\r\n") == std::string_view::npos) return p;
  json j = json::parse(text, nullptr, false);
  if (j.is_discarded()) return bad("(all)", "not valid JSON");
  if (!j.is_object()) return bad("(all)", "must be a JSON object");
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string& k = it.key();
    const json& v = it.value();
    if (k == "size_mm" || k == "scale") {
      if (v.is_null()) continue;
      auto x = positive(v, k.c_str());
      if (!x) return x.error();
      (k == "size_mm" ? p.size_mm : p.scale) = *x;
    } else if (k == "stitch_width" || k == "stitch_height") {
      auto x = positive(v, k.c_str());
      if (!x) return x.error();
      (k == "stitch_width" ? p.stitch_width : p.stitch_height) = *x;
    } else if (k == "axis") {
      if (!v.is_string() || (v != "x" && v != "y" && v != "z")) return bad(k, "must be \"x\", \"y\" or \"z\"");
      p.axis = v.get<std::string>();
    } else if (k == "closed") {
      if (!v.is_string() || (v != "fiedler" && v != "axis")) return bad(k, "must be \"fiedler\" or \"axis\"");
      p.closed = v.get<std::string>();
    } else if (k == "end") {
      if (!v.is_string() || (v != "waste" && v != "drop" && v != "bind-off")) return bad(k, "must be \"waste\", \"drop\" or \"bind-off\"");
      p.end = v.get<std::string>();
    } else if (k == "decrease") {
      if (!v.is_string() || (v != "plain" && v != "k2tog" && v != "ssk")) return bad(k, "must be \"plain\", \"k2tog\" or \"ssk\"");
      p.decrease = v.get<std::string>();
    } else if (k == "rows") {
      if (!v.is_string() || (v != "distance" && v != "incremental")) return bad(k, "must be \"distance\" or \"incremental\"");
      p.rows = v.get<std::string>();
    } else if (k == "constraints") {
      if (v.is_null()) continue;
      if (!v.is_object() && !v.is_array()) return bad(k, "must be a time-constraints JSON value");
      p.constraints_json = v.dump();
      auto c = field::parse_time_constraints_json(p.constraints_json, "params.constraints");
      if (!c) return bad(k, c.error().message);
    } else {
      return bad(k, "unknown parameter (known: size_mm, scale, stitch_width, stitch_height, axis, closed, constraints, end, decrease, rows)");
    }
  }
  if (p.size_mm && p.scale) return bad("scale", "give size_mm or scale, not both");
  return p;
}

std::string canonical_json(const DesignParams& p) {
  ojson j;
  j["size_mm"] = p.size_mm ? ojson(*p.size_mm) : ojson(nullptr);
  j["scale"] = p.scale ? ojson(*p.scale) : ojson(nullptr);
  j["stitch_width"] = p.stitch_width;
  j["stitch_height"] = p.stitch_height;
  j["axis"] = p.axis;
  j["closed"] = p.closed;
  // Re-dumped through the sorted-key json so equal constraints give equal text.
  j["constraints"] = p.constraints_json.empty() ? ojson(nullptr) : ojson::parse(json::parse(p.constraints_json).dump());
  j["end"] = p.end;
  // Written only when not the default, so earlier designs keep their text (and reuse).
  if (p.decrease != "plain") j["decrease"] = p.decrease;
  if (p.rows != "distance") j["rows"] = p.rows;
  return j.dump();
}

Expected<DesignResult> design(std::span<const std::byte> bytes, mesh::MeshFormat format, std::string_view source,
                              const DesignParams& params, const stitchmesh::FaceLibrary& lib,
                              const DesignOptions& options, const Progress& progress) {
  using Clock = std::chrono::steady_clock;
  DesignResult out;
  auto t = Clock::now();
  auto lap = [&](const char* name) {
    auto now = Clock::now();
    out.times.push_back({name, std::chrono::duration<double>(now - t).count()});
    t = now;
  };
  auto cancelled = [] { return make_error(ErrorCode::Cancelled, "design cancelled"); };

  field::TimeConstraints cons;
  if (options.constraints) {
    cons = *options.constraints;
  } else if (!params.constraints_json.empty()) {
    auto c = field::parse_time_constraints_json(params.constraints_json, options.constraints_source);
    if (!c) return c.error();
    cons = std::move(*c);
  }
  field::TimeOptions topt;
  topt.axis = params.axis == "x" ? 0 : params.axis == "z" ? 2 : 1;
  topt.closed = params.closed == "axis" ? field::ClosedMeshTime::AxisHeight : field::ClosedMeshTime::Fiedler;

  if (!report(progress, 0, "loading mesh")) return cancelled();
  mesh::MeshOptions mopt;
  mopt.size_mm = params.size_mm;
  mopt.scale_mm_per_unit = params.scale;
  mopt.max_faces = options.max_faces;
  auto m = mesh::load_mesh(bytes, format, mopt, source);
  if (!m) return m.error();
  out.mesh = std::move(*m);
  lap("load");
  const remesh::StitchSize stitch{params.stitch_width, params.stitch_height};
  if (!report(progress, 0.05, "refining")) return cancelled();
  auto r = mesh::refine(out.mesh, mesh::max_edge_length(stitch.width_mm, stitch.height_mm), options.max_faces);
  if (!r) return r.error();
  lap("refine");
  if (!report(progress, 0.1, "building the Laplacian")) return cancelled();
  auto solver = field::FieldSolver::create(out.mesh.tri);
  if (!solver) return solver.error();
  lap("laplacian");
  if (!report(progress, 0.2, "time function")) return cancelled();
  auto tf = field::time_field(out.mesh.tri, out.mesh.mm_per_unit, cons, *solver, topt);
  if (!tf) return tf.error();
  out.time_method = tf->method;
  lap("time");
  const double remesh_end = options.until == Until::Graph ? 1.0 : 0.9;
  const Progress remesh_progress = [&](double f, std::string_view msg) {
    return report(progress, 0.3 + (remesh_end - 0.3) * f, msg);
  };
  const bool incremental = params.rows == "incremental";
  // A remesh error names a face of the refined mesh; the user's file has its own.
  auto in_file = [&](const Error& e) { return mesh::in_input_faces(out.mesh, e, source); };
  if (tf->method == "fiedler" && !incremental) {
    // The Fiedler vector's sign is arbitrary: either end may start.
    auto c = remesh::remesh_from_better_end(out.mesh.tri, tf->values, *solver, stitch, remesh_progress);
    if (!c) return in_file(c.error());
    out.graph = std::move(c->graph);
    out.violations = std::move(c->violations);
    out.remesh_stats = c->stats;
    out.time_reversed = c->reversed;
    out.other_end_tried = c->both_tried;
    lap("remesh");
  } else {
    auto g = incremental
                 ? remesh::remesh_incremental(out.mesh.tri, tf->values, *solver, stitch, remesh_progress, &out.remesh_stats)
                 : remesh::remesh_by_distance(out.mesh.tri, tf->values, *solver, stitch, remesh_progress, &out.remesh_stats);
    if (!g) return in_file(g.error());
    out.graph = std::move(*g);
    lap("remesh");
    out.violations = knitgraph::check_properties(out.graph);
  }
  if (options.until == Until::Graph) return out;

  if (!report(progress, 0.9, "tracing")) return cancelled();
  auto ty = trace::trace(out.graph, &out.trace_stats, options.trace);
  if (!ty) return ty.error();
  out.traced = std::move(*ty);
  lap("trace");
  if (options.until == Until::Traced) return out;

  if (!report(progress, 0.95, "building the stitch mesh")) return cancelled();
  auto sm = stitchmesh::from_traced(*out.traced, lib);
  if (!sm) return sm.error();
  if (params.decrease != "plain") {
    // The tracer makes plain decreases; the order asks for a lean.
    for (auto& f : sm->faces) {
      if (f.code != "decrease-r" && f.code != "decrease-l") continue;
      const std::string key = params.decrease + f.code.substr(8);
      if (!lib.find_code(key)) return make_error(ErrorCode::InvalidArgument, "the face library has no '" + key + "' face");
      f.code = key;
    }
  }
  auto order = stitchmesh::topological_order(*sm);
  if (!order) return order.error();
  out.stitch_mesh = std::move(*sm);
  lap("asm");
  report(progress, 1.0, "designed");
  return out;
}

Expected<DesignArtifacts> design_artifacts(const DesignResult& d, const stitchmesh::FaceLibrary& lib) {
  if (!d.traced || !d.stitch_mesh)
    return make_error(ErrorCode::Internal, "design_artifacts needs a design run until the stitch mesh");
  DesignArtifacts a;
  a.knitgraph_json = knitgraph::to_json(d.graph);
  a.traced_st = trace::write_st(*d.traced);
  a.asm_json = stitchmesh::write_json(*d.stitch_mesh);
  auto lines = stitchmesh::yarn_polylines(*d.stitch_mesh, lib);
  if (!lines) return lines.error();
  a.yarn_obj = stitchmesh::write_obj(*lines);
  const auto q = knitgraph::edge_length_stats(d.graph);
  const auto st = stitchmesh::stats(*d.stitch_mesh, lib);
  ojson rep;
  rep["vertices"] = d.mesh.tri.n_vertices();
  rep["mm_per_unit"] = d.mesh.mm_per_unit;
  ojson repairs = ojson::object();
  for (const auto& rp : d.mesh.repairs) repairs[rp.what] = rp.count;
  rep["repairs"] = repairs;
  rep["time_method"] = d.time_method;
  rep["time_reversed"] = d.time_reversed;
  rep["nodes"] = d.graph.nodes.size();
  rep["stitches"] = 2 * d.graph.nodes.size();
  rep["yarns"] = d.trace_stats.yarns;
  rep["quality"] = {{"row_within_10pct", q.rows.within_tolerance},
                    {"column_within_10pct", q.columns.within_tolerance},
                    {"row_mean_error", q.rows.mean_relative_error},
                    {"column_mean_error", q.columns.mean_relative_error}};
  auto vlist = ojson::array();
  for (const auto& v : d.violations) vlist.push_back({{"property", v.property}, {"message", v.message}});
  rep["property_violations"] = vlist;
  rep["asm"] = {{"faces", st.faces},         {"connections", st.connections}, {"yarns", st.yarns},
                {"knit", st.knit},           {"purl", st.purl},               {"increases", st.increases},
                {"decreases", st.decreases}, {"turns", st.turns},             {"tucks", st.tucks},
                {"misses", st.misses},       {"cables", st.cables}};
  a.design_json = rep.dump(2) + "\n";
  return a;
}

Expected<schedule::CompileResult> compile(const stitchmesh::StitchMesh& sm, const stitchmesh::FaceLibrary& lib,
                                          const knitout::MachineProfile& profile, const DesignParams& params,
                                          const Progress& progress) {
  auto errs = stitchmesh::check(sm, lib);
  if (!errs.empty()) return errs.front();
  auto order = stitchmesh::topological_order(sm);
  if (!order) return order.error();
  schedule::CompileOptions copt;
  copt.secure_end = params.end == "drop"       ? schedule::SecureEnd::Drop
                   : params.end == "bind-off" ? schedule::SecureEnd::BindOff
                                              : schedule::SecureEnd::Waste;
  copt.stitch_number = profile.stitch_number_for(params.stitch_width);
  return schedule::compile(sm, lib, profile, copt, progress);
}

std::string program_report_json(const schedule::CompileResult& r, std::string_view machine) {
  std::size_t lines = 0;
  for (char c : r.text) lines += c == '\n';
  int transfers = 0, tpasses = 0;
  for (const auto& c : r.courses) transfers += c.transfers, tpasses += c.transfer_passes;
  ojson j = {{"machine", std::string(machine)},
             {"lines", lines},
             {"passes", r.stats.passes},
             {"knit_passes", r.stats.knit_passes},
             {"transfer_passes", r.stats.transfer_passes},
             {"transfers", r.stats.transfers},
             {"racks", r.stats.racks},
             {"machine_seconds", r.stats.machine_seconds},
             {"yarn_mm", r.stats.yarn_mm},
             {"needles", {r.min_needle, r.max_needle}},
             {"courses", r.courses.size()},
             {"yarns", r.yarns},
             {"transfers_per_course", r.courses.empty() ? 0.0 : double(transfers) / r.courses.size()},
             {"transfer_passes_per_course", r.courses.empty() ? 0.0 : double(tpasses) / r.courses.size()}};
  return j.dump(2) + "\n";
}

}  // namespace knitd::pipeline
