#include "core/asm/smobj.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <map>
#include <sstream>
#include <vector>

namespace knitd::stitchmesh {

namespace {

// knitd key -> smobj illustration-library name, where the edge labels agree.
// smobj's decreases are named by their lean: "decrease-left" has the right
// loop on top (knitd's ssk), "decrease-right" the left loop (k2tog). knitd's
// plain decrease leaves the order to the scheduler; it is written as the
// left-leaning one, so reading it back gives ssk.
struct NamePair {
  const char* knitd;
  const char* smobj;
};
constexpr NamePair kNames[] = {
    {"knit-r", "knit+"},          {"knit-l", "knit-"},
    {"purl-r", "purl+"},          {"purl-l", "purl-"},
    {"yarn-in-r", "in+"},         {"yarn-in-l", "in-"},
    {"yarn-out-r", "out+"},       {"yarn-out-l", "out-"},
    {"increase-r", "make-right-tuck-twist+"}, {"increase-l", "make-left-tuck-twist-"},
    {"increase-left-r", "make-left-tuck-twist+"}, {"increase-right-l", "make-right-tuck-twist-"},
    {"ssk-r", "decrease-left+"},              {"ssk-l", "decrease-left-"},
    {"k2tog-r", "decrease-right+"},           {"k2tog-l", "decrease-right-"},
};
constexpr NamePair kAlsoWritten[] = {{"decrease-r", "decrease-left+"}, {"decrease-l", "decrease-left-"}};

std::string label(const CodeEdge& e) {
  if (e.dir == EdgeDir::None || e.type == EdgeType::None) return "x";
  std::string s = e.dir == EdgeDir::In ? "-" : "+";
  s += e.type == EdgeType::Loop ? "l" : "y";
  return s + "X";
}

// Does an smobj label agree with a code edge? The label's text after the
// direction and type letter (smobj's yarn/loop counts, "X") is not checked.
bool label_matches(const std::string& l, const CodeEdge& e) {
  if (e.dir == EdgeDir::None || e.type == EdgeType::None) return l == "x" || (!l.empty() && l[0] != '+' && l[0] != '-');
  if (l.size() < 2) return false;
  const EdgeDir d = l[0] == '-' ? EdgeDir::In : l[0] == '+' ? EdgeDir::Out : EdgeDir::None;
  const EdgeType t = l[1] == 'l' ? EdgeType::Loop : l[1] == 'y' ? EdgeType::Yarn : EdgeType::None;
  return d == e.dir && t == e.type;
}

std::string num(double x) {
  char buf[64];
  auto r = std::to_chars(buf, buf + sizeof buf, x);
  return std::string(buf, r.ptr);
}

}  // namespace

std::string smobj_name(std::string_view key) {
  for (const auto& p : kNames)
    if (key == p.knitd) return p.smobj;
  for (const auto& p : kAlsoWritten)
    if (key == p.knitd) return p.smobj;
  return {};
}

std::string knitd_key_for_smobj(std::string_view name) {
  for (const auto& p : kNames)
    if (name == p.smobj) return p.knitd;
  return {};
}

std::string write_smobj(const StitchMesh& mesh, const FaceLibrary& lib) {
  std::ostringstream out;
  out << "# augmented stitch mesh written by knitd: " << mesh.faces.size() << " faces, " << mesh.connections.size()
      << " connections\n#knitd layers " << mesh.layers << "\n";
  std::map<std::string, int> type_of;
  std::vector<std::string> types;
  for (const Face& f : mesh.faces) {
    if (type_of.count(f.code)) continue;
    type_of[f.code] = static_cast<int>(types.size()) + 1;
    types.push_back(f.code);
  }
  for (const auto& key : types) {
    const CodeFace* c = lib.find_code(key);
    const std::string name = smobj_name(key);
    out << "L " << (name.empty() ? key : name);
    if (c)
      for (const auto& e : c->edges) out << " " << label(e);
    out << "\n";
  }
  for (const Face& f : mesh.faces)
    for (const auto& v : f.vertices) out << "v " << num(v[0]) << " " << num(v[1]) << " " << num(v[2]) << "\n";
  std::size_t base = 1;
  for (const Face& f : mesh.faces) {
    out << "f";
    for (std::size_t k = 0; k < f.vertices.size(); ++k) out << " " << base + k;
    base += f.vertices.size();
    out << "\nT " << type_of[f.code] << "\nN 0\n";
    out << "#knitd yarn " << f.yarn << " layer " << f.layer << " geometry " << f.geometry << " stitches";
    for (auto s : f.stitches) out << " " << s;
    out << "\n";
  }
  for (const Connection& c : mesh.connections)
    out << "e " << c.from + 1 << "/" << c.from_edge + 1 << " " << c.to + 1 << "/-" << c.to_edge + 1 << "\n";
  return out.str();
}

std::string write_sf(const FaceLibrary& lib, const std::vector<std::string>& keys) {
  std::ostringstream out;
  out << "# face library written by knitd (data/faces), for the faces of a .smobj file it wrote\n";
  for (const auto& key : keys) {
    const CodeFace* c = lib.find_code(key);
    const GeometryFace* g = c ? lib.find_geometry(c->geometry) : nullptr;
    if (!c || !g || g->edges.size() != c->edges.size()) continue;
    const std::string name = smobj_name(key);
    out << "face " << (name.empty() ? key : name) << "\n";
    const std::size_t n = g->edges.size();
    for (std::size_t e = 0; e < n; ++e)
      out << "\tedge (" << num(g->edges[e].at[0]) << "," << num(g->edges[e].at[1]) << ") " << label(c->edges[e]) << "\n";
    // A spline end as [edge:along,depth]: the nearest edge segment.
    auto on_edge = [&](const std::array<double, 3>& p) {
      std::size_t best = 0;
      double best_d = 1e300, best_t = 0;
      for (std::size_t e = 0; e < n; ++e) {
        const auto& a = g->edges[e].at;
        const auto& b = g->edges[(e + 1) % n].at;
        const double dx = b[0] - a[0], dy = b[1] - a[1], l2 = dx * dx + dy * dy;
        double t = l2 > 0 ? ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2 : 0;
        t = std::clamp(t, 0.0, 1.0);
        const double ex = a[0] + t * dx - p[0], ey = a[1] + t * dy - p[1], d = ex * ex + ey * ey;
        if (d < best_d) best_d = d, best = e, best_t = t;
      }
      return "[" + std::to_string(best) + ":" + num(best_t) + "," + num(p[2]) + "]";
    };
    for (const auto& y : g->yarns) {
      if (y.size() < 2) continue;
      out << "\tyarn " << on_edge(y.front());
      for (std::size_t k = 1; k + 1 < y.size(); ++k) out << " (" << num(y[k][0]) << "," << num(y[k][1]) << "," << num(y[k][2]) << ")";
      out << " " << on_edge(y.back()) << "\n";
    }
  }
  return out.str();
}

std::string write_sf_for(const StitchMesh& mesh, const FaceLibrary& lib) {
  std::vector<std::string> keys;
  for (const Face& f : mesh.faces)
    if (std::find(keys.begin(), keys.end(), f.code) == keys.end()) keys.push_back(f.code);
  return write_sf(lib, keys);
}

Expected<StitchMesh> read_smobj(std::string_view text, const FaceLibrary& lib, std::string_view source) {
  const std::string src(source);
  std::int64_t lineno = 0;
  auto bad = [&](const std::string& m) {
    Where w{src};
    w.line = lineno;
    return make_error(ErrorCode::InvalidArgument, m, w);
  };
  struct Type {
    const CodeFace* code;
  };
  std::vector<Type> types;
  std::vector<std::array<double, 3>> verts;
  std::vector<std::vector<std::size_t>> face_verts;
  std::vector<int> face_type;
  std::vector<bool> has_extra;
  int declared_layers = 1;
  StitchMesh mesh;
  struct RawConn {
    std::int64_t fa, ea, fb, eb, line;
  };
  std::vector<RawConn> raw;
  auto parse_double = [](const std::string& s, double& x) {
    const char* b = s.data();
    const char* e = b + s.size();
    if (b != e && *b == '+') ++b;
    auto r = std::from_chars(b, e, x);
    return r.ec == std::errc() && r.ptr == e;
  };
  auto parse_int = [](const std::string& s, std::int64_t& x) {
    auto r = std::from_chars(s.data(), s.data() + s.size(), x);
    return r.ec == std::errc() && r.ptr == s.data() + s.size();
  };
  std::size_t pos = 0;
  while (pos <= text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string line(text.substr(pos, end - pos));
    pos = end + 1;
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::string extra;
    if (auto h = line.find('#'); h != std::string::npos) {
      extra = line.substr(h + 1);
      line = line.substr(0, h);
    }
    std::istringstream in(line);
    std::string cmd;
    if (!(in >> cmd)) {
      // A "#knitd ..." comment: the last face's yarn, layer, geometry and stitches.
      std::istringstream ex(extra);
      std::string tag;
      if (!(ex >> tag) || tag != "knitd") continue;
      if (mesh.faces.empty()) {
        std::string k;
        if (!(ex >> k) || k != "layers" || !(ex >> declared_layers) || declared_layers < 1 || declared_layers > 64)
          return bad("before the faces, a #knitd line is '#knitd layers N' (N in 1..64)");
        continue;
      }
      Face& f = mesh.faces.back();
      std::string k;
      while (ex >> k) {
        if (k == "yarn") {
          if (!(ex >> f.yarn)) return bad("#knitd: yarn needs a number");
        } else if (k == "layer") {
          if (!(ex >> f.layer) || f.layer < 0 || f.layer >= 64) return bad("#knitd: layer needs a number in 0..63");
        } else if (k == "geometry") {
          if (!(ex >> f.geometry)) return bad("#knitd: geometry needs a key");
          if (!lib.find_geometry(f.geometry)) return bad("#knitd: unknown geometry face '" + f.geometry + "'");
        } else if (k == "stitches") {
          std::int32_t s;
          while (ex >> s) f.stitches.push_back(s);
        } else {
          return bad("#knitd: unknown field '" + k + "'");
        }
      }
      has_extra.back() = true;
      continue;
    }
    std::vector<std::string> tok;
    for (std::string t; in >> t;) tok.push_back(t);
    if (cmd == "L") {
      if (tok.empty()) return bad("an L line needs a face name");
      const std::string& name = tok[0];
      const CodeFace* c = lib.find_code(name);
      if (!c) {
        const std::string k = knitd_key_for_smobj(name);
        if (!k.empty()) c = lib.find_code(k);
      }
      if (!c) return bad("face type '" + name + "' is not in the face library");
      if (tok.size() - 1 != c->edges.size())
        return bad("face type '" + name + "' has " + std::to_string(tok.size() - 1) + " edges; the library's '" + c->key + "' has " +
                   std::to_string(c->edges.size()));
      for (std::size_t e = 0; e < c->edges.size(); ++e)
        if (!label_matches(tok[e + 1], c->edges[e]))
          return bad("face type '" + name + "': edge " + std::to_string(e + 1) + " is '" + tok[e + 1] + "', the library's '" + c->key +
                     "' has " + label(c->edges[e]));
      types.push_back({c});
    } else if (cmd == "v") {
      if (tok.size() != 3) return bad("a v line is 'v x y z'");
      std::array<double, 3> p{};
      for (int k = 0; k < 3; ++k)
        if (!parse_double(tok[k], p[k])) return bad("'" + tok[k] + "' is not a number");
      verts.push_back(p);
    } else if (cmd == "f") {
      if (tok.size() < 3) return bad("a face needs at least 3 vertices");
      std::vector<std::size_t> vs;
      for (const auto& t : tok) {
        std::int64_t vi = 0;
        const std::string idx = t.substr(0, t.find('/'));
        if (!parse_int(idx, vi)) return bad("'" + t + "' is not a vertex index");
        if (vi < 0) vi = static_cast<std::int64_t>(verts.size()) + vi + 1;
        if (vi < 1 || vi > static_cast<std::int64_t>(verts.size())) return bad("vertex index " + idx + " is out of range");
        vs.push_back(static_cast<std::size_t>(vi - 1));
      }
      face_verts.push_back(std::move(vs));
      Face f;
      for (std::size_t v : face_verts.back()) f.vertices.push_back(verts[v]);
      mesh.faces.push_back(std::move(f));
      face_type.push_back(-1);
      has_extra.push_back(false);
    } else if (cmd == "T") {
      std::int64_t t = 0;
      if (tok.size() != 1 || !parse_int(tok[0], t)) return bad("a T line is 'T type'");
      if (t < 1 || t > static_cast<std::int64_t>(types.size())) return bad("type " + tok[0] + " is not an L line");
      std::size_t k = 0;
      while (k < face_type.size() && face_type[k] >= 0) ++k;  // types are given in face order
      if (k == face_type.size()) return bad("a T line with no face to type");
      face_type[k] = static_cast<int>(t - 1);
      const CodeFace* c = types[t - 1].code;
      Face& f = mesh.faces[k];
      if (f.vertices.size() != c->edges.size())
        return bad("face " + std::to_string(k + 1) + " has " + std::to_string(f.vertices.size()) + " vertices for the " +
                   std::to_string(c->edges.size()) + " edges of '" + c->key + "'");
      f.code = c->key;
      f.geometry = c->geometry;
    } else if (cmd == "e") {
      if (tok.size() != 2) return bad("an e line is 'e face/edge face/edge'");
      std::int64_t v[4];
      for (int s = 0; s < 2; ++s) {
        const auto sl = tok[s].find('/');
        if (sl == std::string::npos || !parse_int(tok[s].substr(0, sl), v[2 * s]) || !parse_int(tok[s].substr(sl + 1), v[2 * s + 1]))
          return bad("'" + tok[s] + "' is not face/edge");
      }
      raw.push_back({v[0], v[1], v[2], v[3], lineno});
    } else if (cmd == "N" || cmd == "h" || cmd == "o" || cmd == "t" || cmd == "I" || cmd == "U" || cmd == "c" ||
               cmd == "l" || cmd == "xfer" || cmd.rfind("vt", 0) == 0 || cmd.rfind("tex", 0) == 0 || cmd == "ci") {
      continue;
    } else {
      return bad("unknown line '" + cmd + "'");
    }
  }
  for (std::size_t k = 0; k < face_type.size(); ++k)
    if (face_type[k] < 0) {
      lineno = 0;
      return bad("face " + std::to_string(k + 1) + " has no T line");
    }
  std::vector<const CodeFace*> code(mesh.faces.size());
  for (std::size_t k = 0; k < mesh.faces.size(); ++k) code[k] = types[face_type[k]].code;
  for (const RawConn& r : raw) {
    lineno = r.line;
    if (r.ea < -65536 || r.ea > 65536 || r.eb < -65536 || r.eb > 65536) return bad("an edge index is out of range");
    const std::int64_t ea = r.ea < 0 ? -r.ea : r.ea, eb = r.eb < 0 ? -r.eb : r.eb;
    if (r.fa < 1 || r.fa > static_cast<std::int64_t>(mesh.faces.size()) || r.fb < 1 || r.fb > static_cast<std::int64_t>(mesh.faces.size()))
      return bad("a face index is out of range");
    const FaceId a = static_cast<FaceId>(r.fa - 1), b = static_cast<FaceId>(r.fb - 1);
    if (ea < 1 || ea > static_cast<std::int64_t>(code[a]->edges.size()) || eb < 1 || eb > static_cast<std::int64_t>(code[b]->edges.size()))
      return bad("an edge index is out of range");
    const CodeEdge& x = code[a]->edges[ea - 1];
    const CodeEdge& y = code[b]->edges[eb - 1];
    if (x.dir == EdgeDir::Out && y.dir == EdgeDir::In)
      mesh.connections.push_back({a, static_cast<std::uint32_t>(ea - 1), b, static_cast<std::uint32_t>(eb - 1)});
    else if (x.dir == EdgeDir::In && y.dir == EdgeDir::Out)
      mesh.connections.push_back({b, static_cast<std::uint32_t>(eb - 1), a, static_cast<std::uint32_t>(ea - 1)});
    else
      return bad("the connection joins edge " + std::to_string(ea) + " of '" + code[a]->key + "' and edge " + std::to_string(eb) +
                 " of '" + code[b]->key + "', which are not one in and one out edge");
  }
  // Yarn ids and layers where no #knitd line gave them.
  bool all_extra = true;
  for (bool e : has_extra) all_extra = all_extra && e;
  if (!all_extra) {
    std::vector<std::int64_t> next(mesh.faces.size(), -1);
    std::vector<bool> fed(mesh.faces.size(), false);
    for (const Connection& c : mesh.connections)
      if (code[c.from]->edges[c.from_edge].type == EdgeType::Yarn) next[c.from] = c.to, fed[c.to] = true;
    std::uint32_t y = 0;
    for (FaceId s = 0; s < mesh.faces.size(); ++s) {
      if (fed[s] || next[s] < 0) continue;
      ++y;
      std::size_t guard = 0;
      for (std::int64_t f = s; f >= 0 && guard++ <= mesh.faces.size(); f = next[f]) mesh.faces[f].yarn = y;
    }
  }
  int layers = declared_layers;
  for (const Face& f : mesh.faces) layers = std::max(layers, f.layer + 1);
  mesh.layers = layers;
  return mesh;
}

}  // namespace knitd::stitchmesh
