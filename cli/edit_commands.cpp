#include "cli/edit_commands.hpp"

#include <cstdio>
#include <filesystem>
#include <iostream>

#include <nlohmann/json.hpp>

#include "cli/knitout_commands.hpp"
#include "cli/mesh_commands.hpp"
#include "core/asm/edit_script.hpp"
#include "core/asm/png_image.hpp"
#include "core/asm/smobj.hpp"
#include "core/asm/stitch_mesh.hpp"
#include "core/io/files.hpp"

namespace knitd::cli {

namespace {

bool ends_with(const std::string& s, const char* suffix) {
  const std::string x(suffix);
  return s.size() >= x.size() && s.compare(s.size() - x.size(), x.size(), x) == 0;
}

}  // namespace

// Reads a stitch mesh from .smobj or knitd-asm JSON.
Expected<stitchmesh::StitchMesh> read_stitch_mesh(const std::string& path, const stitchmesh::FaceLibrary& lib) {
  auto text = io::read_file(path);
  if (!text) return text.error();
  if (ends_with(path, ".smobj")) return stitchmesh::read_smobj(*text, lib, path);
  return stitchmesh::read_json(*text, path);
}

int run_edit(const EditCommandOptions& opt) {
  auto fail = [&](const Error& e, int code) {
    std::cerr << "knitctl: " << e.to_string() << "\n";
    return code;
  };
  auto lib = face_library(opt.faces);
  if (!lib) return fail(lib.error(), kExitInvalid);
  if (!std::filesystem::exists(opt.input)) return fail(make_error(ErrorCode::NotFound, "no such file", Where{opt.input}), kExitUnreadable);
  auto mesh = read_stitch_mesh(opt.input, *lib);
  if (!mesh) return fail(mesh.error(), mesh.error().code == ErrorCode::Io ? kExitUnreadable : kExitInvalid);
  auto errs = stitchmesh::check(*mesh, *lib);
  for (const auto& e : errs) std::cerr << "knitctl: " << opt.input << ": " << e.to_string() << "\n";
  if (!errs.empty()) return kExitInvalid;
  if (auto order = stitchmesh::topological_order(*mesh); !order) return fail(order.error(), kExitInvalid);

  stitchmesh::ScriptLog log;
  stitchmesh::StitchMesh out = *mesh;
  if (!opt.script.empty()) {
    auto script = io::read_file(opt.script);
    if (!script) return fail(script.error(), kExitUnreadable);
    // Images are named relative to the script's folder (absolute paths as they are).
    const std::filesystem::path base = std::filesystem::path(opt.script).parent_path();
    stitchmesh::ScriptContext ctx;
    ctx.load_image = [&](const std::string& p) -> Expected<stitchmesh::Image> {
      std::filesystem::path ip(p);
      if (ip.is_relative()) ip = base / ip;
      auto bytes = io::read_file(ip.string());
      if (!bytes) return bytes.error();
      return stitchmesh::decode_image(*bytes, ip.string());
    };
    auto r = stitchmesh::apply_script(*mesh, *lib, *script, ctx, &log);
    if (!r) {
      Error e = r.error();
      if (e.where.file.empty()) e.where.file = opt.script;
      return fail(e, kExitInvalid);
    }
    out = std::move(*r);
  }
  if (!opt.output.empty()) {
    const std::string text = ends_with(opt.output, ".smobj") ? stitchmesh::write_smobj(out, *lib) : stitchmesh::write_json(out);
    auto w = io::write_file(opt.output, text);
    if (!w) return fail(w.error(), kExitUnreadable);
  }
  if (!opt.sf.empty()) {
    auto w = io::write_file(opt.sf, stitchmesh::write_sf_for(out, *lib));
    if (!w) return fail(w.error(), kExitUnreadable);
  }
  const auto st = stitchmesh::stats(out, *lib);
  if (opt.json) {
    nlohmann::ordered_json j;
    j["input"] = opt.input;
    j["edits"] = log;
    j["asm"] = {{"faces", st.faces}, {"connections", st.connections}, {"yarns", st.yarns}, {"knit", st.knit},
                {"purl", st.purl},   {"cables", st.cables},           {"turns", st.turns}};
    if (!opt.output.empty()) j["output"] = opt.output;
    std::cout << j.dump(2) << "\n";
  } else {
    for (const auto& l : log) std::printf("%s\n", l.c_str());
    std::printf("%s: %zu faces, %zu connections, %zu yarns (%zu knit, %zu purl, %zu cables); acyclic\n", opt.input.c_str(),
                st.faces, st.connections, st.yarns, st.knit, st.purl, st.cables);
    if (!opt.output.empty()) std::printf("stitch mesh written to %s\n", opt.output.c_str());
    if (!opt.sf.empty()) std::printf("smobj face library written to %s\n", opt.sf.c_str());
  }
  return kExitOk;
}

}  // namespace knitd::cli
