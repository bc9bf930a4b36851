#include "core/asm/edit_script.hpp"

#include <cstdlib>
#include <map>

#include <nlohmann/json.hpp>

#include "core/asm/edit.hpp"

namespace knitd::stitchmesh {

namespace {

using nlohmann::json;

struct ScriptError {
  std::string message;
};

FaceId face_arg(const json& v, const std::string& name) {
  if (!v.is_number_unsigned()) throw ScriptError{"\"" + name + "\" must be a face index (a non-negative integer)"};
  const auto x = v.get<std::uint64_t>();
  if (x > 0xffffffffu) throw ScriptError{"\"" + name + "\" " + std::to_string(x) + " is out of range"};
  return static_cast<FaceId>(x);
}

const json& need(const json& e, const std::string& key) {
  if (!e.contains(key)) throw ScriptError{"needs \"" + key + "\""};
  return e[key];
}

std::vector<FaceId> faces_arg(const json& e, const std::string& key) {
  const json& v = need(e, key);
  if (!v.is_array() || v.empty()) throw ScriptError{"\"" + key + "\" must be a non-empty array of face indices"};
  std::vector<FaceId> out;
  for (const auto& x : v) out.push_back(face_arg(x, key));
  return out;
}

std::string string_arg(const json& e, const std::string& key) {
  const json& v = need(e, key);
  if (!v.is_string()) throw ScriptError{"\"" + key + "\" must be a string"};
  return v.get<std::string>();
}

std::pair<FaceId, std::uint32_t> face_edge_arg(const json& e, const std::string& key) {
  const json& v = need(e, key);
  if (!v.is_array() || v.size() != 2) throw ScriptError{"\"" + key + "\" must be [face, edge]"};
  const FaceId f = face_arg(v[0], key);
  if (!v[1].is_number_unsigned() || v[1].get<std::uint64_t>() > 1024) throw ScriptError{"\"" + key + "\": the edge must be a small non-negative integer"};
  return {f, v[1].get<std::uint32_t>()};
}

void check_keys(const json& e, std::initializer_list<const char*> allowed) {
  for (const auto& [k, v] : e.items()) {
    bool ok = k == "op" || k == "comment";
    for (const char* a : allowed) ok = ok || k == a;
    if (!ok) throw ScriptError{"unknown key \"" + k + "\""};
  }
}

}  // namespace

Expected<StitchMesh> apply_script(const StitchMesh& mesh, const FaceLibrary& lib, std::string_view script_json,
                                  const ScriptContext& context, ScriptLog* log) {
  auto bad = [](const std::string& m) { return make_error(ErrorCode::InvalidArgument, m); };
  json doc;
  try {
    doc = json::parse(script_json.begin(), script_json.end());
  } catch (const json::parse_error& e) {
    return bad(std::string("edit script: not valid JSON: ") + e.what());
  }
  if (!doc.is_object() || doc.value("format", "") != "knitd-edits") return bad("edit script: \"format\" must be \"knitd-edits\"");
  if (!doc.contains("version") || !doc["version"].is_number_integer() || doc["version"].get<int>() != 1)
    return bad("edit script: unsupported version (this build reads version 1)");
  if (!doc.contains("edits") || !doc["edits"].is_array()) return bad("edit script: needs an \"edits\" array");
  StitchMesh cur = mesh;
  std::size_t index = 0;
  for (const json& e : doc["edits"]) {
    std::string op = "?";
    const std::string at = "edit " + std::to_string(index);
    try {
      if (!e.is_object() || !e.contains("op") || !e["op"].is_string()) throw ScriptError{"needs an \"op\" string"};
      op = e["op"].get<std::string>();
      Expected<StitchMesh> r = cur;
      std::string summary;
      if (op == "set-type") {
        check_keys(e, {"faces", "code"});
        const auto faces = faces_arg(e, "faces");
        const std::string code = string_arg(e, "code");
        // "purl" means purl-r or purl-l, whichever side each face is.
        std::map<std::string, std::vector<FaceId>> by;
        for (FaceId f : faces) {
          std::string target = code;
          if (!lib.find_code(code) && f < cur.faces.size()) {
            const std::string& k = cur.faces[f].code;
            if (k.size() > 2 && (k.compare(k.size() - 2, 2, "-r") == 0 || k.compare(k.size() - 2, 2, "-l") == 0))
              target = code + k.substr(k.size() - 2);
          }
          by[target].push_back(f);
        }
        for (const auto& [target, fs] : by) {
          r = edits::set_type(*r, lib, fs, target);
          if (!r) break;
        }
        summary = std::to_string(faces.size()) + " face(s) to " + code;
      } else if (op == "reverse-row") {
        check_keys(e, {"face"});
        r = edits::reverse_row(cur, lib, face_arg(need(e, "face"), "face"));
        summary = "the yarn through face " + std::to_string(e["face"].get<std::uint64_t>());
      } else if (op == "insert-cable") {
        check_keys(e, {"faces", "code"});
        const auto faces = faces_arg(e, "faces");
        r = edits::insert_cable(cur, lib, faces, string_arg(e, "code"));
        if (r) summary = "face " + std::to_string(r->faces.size() - 1) + " (" + e["code"].get<std::string>() + ")";
      } else if (op == "remove-cable") {
        check_keys(e, {"face"});
        r = edits::remove_cable(cur, lib, face_arg(need(e, "face"), "face"));
        summary = "face " + std::to_string(e["face"].get<std::uint64_t>());
      } else if (op == "glue-yarn") {
        check_keys(e, {"from", "to"});
        r = edits::glue_yarn(cur, lib, face_arg(need(e, "from"), "from"), face_arg(need(e, "to"), "to"));
        summary = "face " + std::to_string(e["from"].get<std::uint64_t>()) + " to face " + std::to_string(e["to"].get<std::uint64_t>());
      } else if (op == "glue-loop") {
        check_keys(e, {"from", "to"});
        const auto [ff, fe] = face_edge_arg(e, "from");
        const auto [tf, te] = face_edge_arg(e, "to");
        r = edits::glue_loop(cur, lib, ff, fe, tf, te);
        summary = std::to_string(ff) + ":" + std::to_string(fe) + " -> " + std::to_string(tf) + ":" + std::to_string(te);
      } else if (op == "cut-yarn") {
        check_keys(e, {"face"});
        r = edits::cut_yarn(cur, lib, face_arg(need(e, "face"), "face"));
        summary = "after face " + std::to_string(e["face"].get<std::uint64_t>());
      } else if (op == "move-yarn-break") {
        check_keys(e, {"from", "to", "by"});
        const json& by = need(e, "by");
        if (!by.is_number_integer() || by.get<long>() == 0 || std::abs(by.get<long>()) > 1000000)
          throw ScriptError{"\"by\" must be a non-zero integer"};
        r = edits::move_yarn_break(cur, lib, face_arg(need(e, "from"), "from"), face_arg(need(e, "to"), "to"), by.get<int>());
        summary = "by " + std::to_string(by.get<int>());
      } else if (op == "cut-turn") {
        check_keys(e, {"face"});
        const FaceId f = face_arg(need(e, "face"), "face");
        r = edits::cut_turn(cur, lib, f);
        summary = "turn " + std::to_string(f);
      } else if (op == "join-turn") {
        check_keys(e, {"from", "to"});
        r = edits::join_turn(cur, lib, face_arg(need(e, "from"), "from"), face_arg(need(e, "to"), "to"));
        summary = std::to_string(e["from"].get<std::uint64_t>()) + " -> " + std::to_string(e["to"].get<std::uint64_t>());
      } else if (op == "move-yarn-end" || op == "zip-yarn-end") {
        check_keys(e, {"face", "by"});
        const json& by = need(e, "by");
        if (!by.is_number_integer() || by.get<long>() == 0 || std::abs(by.get<long>()) > 100000)
          throw ScriptError{"\"by\" must be a non-zero integer"};
        const FaceId f = face_arg(need(e, "face"), "face");
        r = op == "move-yarn-end" ? edits::move_yarn_end(cur, lib, f, by.get<int>()) : edits::zip_yarn_end(cur, lib, f, by.get<int>());
        summary = "by " + std::to_string(by.get<int>());
      } else if (op == "insert-yarn" || op == "extract-yarn") {
        check_keys(e, {"face"});
        const FaceId f = face_arg(need(e, "face"), "face");
        r = op == "insert-yarn" ? edits::insert_yarn(cur, lib, f) : edits::extract_yarn(cur, lib, f);
        summary = (op == "insert-yarn" ? "a one-stitch yarn above face " : "the yarn through face ") + std::to_string(f);
      } else if (op == "extend-row") {
        check_keys(e, {"faces"});
        const auto faces = faces_arg(e, "faces");
        r = edits::extend_row(cur, lib, faces);
        summary = std::to_string(faces.size()) + " knit face(s) on a new yarn";
      } else if (op == "contract-row") {
        check_keys(e, {"face"});
        r = edits::contract_row(cur, lib, face_arg(need(e, "face"), "face"));
        summary = "the yarn through face " + std::to_string(e["face"].get<std::uint64_t>()) +
                  (r ? " (" + std::to_string(cur.faces.size() - r->faces.size()) + " faces)" : std::string());
      } else if (op == "move-decrease-up" || op == "move-increase-down") {
        check_keys(e, {"face"});
        const FaceId f = face_arg(need(e, "face"), "face");
        r = op == "move-decrease-up" ? edits::move_decrease_up(cur, lib, f) : edits::move_increase_down(cur, lib, f);
        summary = "face " + std::to_string(f) + (r ? ", new face " + std::to_string(r->faces.size() - 1) : std::string());
      } else if (op == "slide-pentagon") {
        check_keys(e, {"face", "step"});
        const FaceId f = face_arg(need(e, "face"), "face");
        const auto& st = need(e, "step");
        if (!st.is_number_integer() || (st.get<int>() != 1 && st.get<int>() != -1))
          throw ScriptError{"\"step\" must be 1 or -1"};
        r = edits::slide_pentagon(cur, lib, f, st.get<int>());
        summary = "face " + std::to_string(f) + " by " + std::to_string(st.get<int>());
      } else if (op == "eliminate-pentagon") {
        check_keys(e, {"face"});
        const FaceId f = face_arg(need(e, "face"), "face");
        r = edits::eliminate_pentagon(cur, lib, f);
        summary = "face " + std::to_string(f) + (r ? ", new face(s) from " + std::to_string(cur.faces.size()) : std::string());
      } else if (op == "introduce-pentagon") {
        check_keys(e, {"face", "family"});
        const FaceId f = face_arg(need(e, "face"), "face");
        const std::string fam = string_arg(e, "family");
        r = edits::introduce_pentagon(cur, lib, f, fam);
        summary = fam + " at face " + std::to_string(f);
      } else if (op == "texture") {
        check_keys(e, {"image", "invert", "threshold", "from", "to"});
        const std::string path = string_arg(e, "image");
        TextureOptions o;
        if (e.contains("invert")) {
          if (!e["invert"].is_boolean()) throw ScriptError{"\"invert\" must be true or false"};
          o.invert = e["invert"].get<bool>();
        }
        if (e.contains("threshold")) {
          if (!e["threshold"].is_number_integer() || e["threshold"].get<int>() < 0 || e["threshold"].get<int>() > 256)
            throw ScriptError{"\"threshold\" must be an integer in 0..256"};
          o.threshold = e["threshold"].get<int>();
        }
        if (e.contains("from")) o.from = string_arg(e, "from");
        if (e.contains("to")) o.to = string_arg(e, "to");
        if (!context.load_image) throw ScriptError{"no image loader (texture edits need the caller to read images)"};
        auto img = context.load_image(path);
        if (!img) throw ScriptError{"image '" + path + "': " + img.error().to_string()};
        std::vector<FaceId> changed;
        r = apply_texture(cur, lib, *img, o, &changed);
        summary = std::to_string(changed.size()) + " face(s) from " + o.from + " to " + o.to + " under '" + path + "'";
      } else {
        throw ScriptError{"unknown op (known: set-type, reverse-row, insert-cable, remove-cable, glue-yarn, glue-loop, cut-yarn, cut-turn, join-turn, move-yarn-break, move-yarn-end, zip-yarn-end, insert-yarn, extract-yarn, extend-row, contract-row, move-decrease-up, move-increase-down, slide-pentagon, eliminate-pentagon, introduce-pentagon, texture)"};
      }
      if (!r) {
        Error err = r.error();
        if (err.message.rfind(op + ": ", 0) == 0) err.message = err.message.substr(op.size() + 2);
        err.message = at + " (" + op + "): " + err.message;
        return err;
      }
      cur = std::move(*r);
      if (log) log->push_back(at + " " + op + ": " + summary);
    } catch (const ScriptError& se) {
      return bad(at + " (" + op + "): " + se.message);
    } catch (const json::exception& je) {
      return bad(at + " (" + op + "): malformed: " + je.what());
    }
    ++index;
  }
  return cur;
}

}  // namespace knitd::stitchmesh
