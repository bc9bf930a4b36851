#include "cli/preview_commands.hpp"

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include <nlohmann/json.hpp>

#include "cli/knitout_commands.hpp"
#include "cli/mesh_commands.hpp"
#include "core/asm/stitch_mesh.hpp"
#include "core/asm/yarn_geometry.hpp"
#include "core/io/files.hpp"
#include "core/knitout/parser.hpp"
#include "preview/preview.hpp"

namespace knitd::cli {

namespace {
using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }
}  // namespace

Expected<MeshPreviews> render_mesh_previews(const stitchmesh::StitchMesh& sm, const stitchmesh::FaceLibrary& lib,
                                            bool tubes) {
  MeshPreviews out;
  out.faces = sm.faces.size();
  auto t = Clock::now();
  auto pattern = preview::render_pattern(sm, lib);
  if (!pattern) return pattern.error();
  out.pattern_svg = std::move(pattern->svg);
  out.pattern_png = std::move(pattern->png);
  out.pattern_seconds = since(t);
  t = Clock::now();
  auto lines = stitchmesh::yarn_polylines(sm, lib);
  if (!lines) return lines.error();
  preview::GlbOptions gopt;
  if (tubes) gopt.style = preview::YarnStyle::Tubes;
  auto glb = preview::yarn_glb(*lines, gopt);
  if (!glb) return glb.error();
  out.yarn_glb = std::move(*glb);
  out.yarn_seconds = since(t);
  return out;
}

int run_preview(const PreviewCommandOptions& opt) {
  // Every message names the file it is about.
  auto fail = [](const std::string& file, Error e, int code) {
    if (e.where.file.empty()) e.where.file = file;
    std::string msg = e.to_string();
    if (msg.rfind(file, 0) != 0) msg = file + ": " + msg;
    std::cerr << "knitctl: " << msg << "\n";
    return code;
  };
  auto lib = face_library(opt.faces);
  if (!lib) return fail(opt.faces, lib.error(), kExitInvalid);

  // The mesh previews: those given, or rendered here from asm_in.
  std::optional<MeshPreviews> own;
  if (!opt.ready) {
    auto text = io::read_file(opt.asm_in);
    if (!text) return fail(opt.asm_in, text.error(), kExitUnreadable);
    auto sm = stitchmesh::read_json(*text, opt.asm_in);
    if (!sm) return fail(opt.asm_in, sm.error(), kExitInvalid);
    if (auto errs = stitchmesh::check(*sm, *lib); !errs.empty()) return fail(opt.asm_in, errs.front(), kExitInvalid);
    auto r = render_mesh_previews(*sm, *lib, opt.tubes);
    if (!r) return fail(opt.asm_in, r.error(), kExitInvalid);
    own = std::move(*r);
  }
  const MeshPreviews* rendered = opt.ready ? opt.ready : &*own;

  std::optional<knitout::Program> program;
  std::optional<knitout::MachineProfile> profile;
  if (!opt.program.empty()) {
    auto ktext = io::read_file(opt.program);
    if (!ktext) return fail(opt.program, ktext.error(), kExitUnreadable);
    auto p = knitout::parse_program(*ktext, opt.program);
    if (!p) return fail(opt.program, p.error(), kExitInvalid);
    auto prof = choose_profile(opt.machine, &*p);
    if (!prof) return fail(opt.machine, prof.error(), kExitUnreadable);
    program = std::move(*p);
    profile = std::move(*prof);
  } else if (!opt.machine.empty()) {
    std::cerr << "knitctl: --machine needs --program\n";
    return kExitUnreadable;
  }

  nlohmann::ordered_json report;
  report["asm"] = opt.asm_in;
  report["faces"] = rendered->faces;
  report["seconds"]["pattern"] = rendered->pattern_seconds;

  std::optional<std::string> timeline;
  if (program) {
    auto t = Clock::now();
    auto tl = preview::render_timeline(*program, *profile);
    if (!tl) return fail(opt.program, tl.error(), kExitInvalid);
    timeline = std::move(tl->svg);
    report["seconds"]["timeline"] = since(t);
    report["machine"] = profile->name;
  }

  report["seconds"]["yarn"] = rendered->yarn_seconds;

  std::error_code ec;
  std::filesystem::create_directories(opt.out_dir, ec);
  if (ec) {
    std::cerr << "knitctl: " << opt.out_dir << ": cannot create the folder: " << ec.message() << "\n";
    return kExitUnreadable;
  }
  auto put = [&](const char* name, const std::string& bytes) {
    const std::string path = (std::filesystem::path(opt.out_dir) / name).string();
    auto w = io::write_file(path, bytes);
    if (!w) return fail(path, w.error(), kExitUnreadable);
    report["files"][name] = bytes.size();
    return int(kExitOk);
  };
  if (int rc = put("pattern.svg", rendered->pattern_svg)) return rc;
  if (int rc = put("pattern.png", rendered->pattern_png)) return rc;
  if (timeline)
    if (int rc = put("timeline.svg", *timeline)) return rc;
  if (int rc = put("yarn.glb", rendered->yarn_glb)) return rc;

  if (opt.json) {
    std::cout << report.dump(2) << "\n";
  } else {
    for (const auto& [name, size] : report["files"].items())
      std::printf("%s/%s: %zu bytes\n", opt.out_dir.c_str(), name.c_str(), size.get<std::size_t>());
  }
  return kExitOk;
}

}  // namespace knitd::cli
