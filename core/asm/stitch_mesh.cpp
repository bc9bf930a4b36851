#include "core/asm/stitch_mesh.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include <nlohmann/json.hpp>

namespace knitd::stitchmesh {

namespace {

using trace::kNone;
using trace::Stitch;
using trace::StitchType;
using Vec3 = std::array<double, 3>;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

Vec3 add(Vec3 a, Vec3 b) { return {a[0] + b[0], a[1] + b[1], a[2] + b[2]}; }
Vec3 sub(Vec3 a, Vec3 b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec3 mul(Vec3 a, double s) { return {a[0] * s, a[1] * s, a[2] * s}; }
Vec3 mid(Vec3 a, Vec3 b) { return mul(add(a, b), 0.5); }
bool finite(Vec3 a) { return std::isfinite(a[0]) && std::isfinite(a[1]) && std::isfinite(a[2]); }

Error stitch_error(std::size_t i, const std::string& msg) {
  Where w;
  w.line = static_cast<std::int64_t>(i + 1);
  return make_error(ErrorCode::InvalidArgument, "stitch " + std::to_string(i + 1) + ": " + msg, w);
}

Error face_error(std::size_t f, const std::string& msg) {
  Where w;
  w.face = static_cast<std::int64_t>(f);
  return make_error(ErrorCode::InvalidArgument, msg, w);  // to_string() adds "face N:"
}

}  // namespace

// Loop edges of a face in the slot order of the traced stitch format: the
// order the yarn meets them. Bottom edges run left to right counter-clockwise,
// top edges right to left.
std::vector<std::uint32_t> loop_edges_in_slot_order(const CodeFace& face, EdgeDir dir) {
  std::vector<std::uint32_t> idx;
  for (std::uint32_t i = 0; i < face.edges.size(); ++i)
    if (face.edges[i].type == EdgeType::Loop && face.edges[i].dir == dir) idx.push_back(i);
  const bool top = dir == EdgeDir::Out;
  std::stable_sort(idx.begin(), idx.end(), [&](std::uint32_t a, std::uint32_t b) {
    const int la = face.edges[a].loc, lb = face.edges[b].loc;
    if (la != lb) return la < lb;
    return top ? a > b : a < b;  // left to right
  });
  if (face.yarn == YarnDir::Left) std::reverse(idx.begin(), idx.end());
  return idx;
}

namespace {

int find_edge(const CodeFace& face, EdgeDir dir, EdgeType type) {
  for (std::size_t i = 0; i < face.edges.size(); ++i)
    if (face.edges[i].dir == dir && face.edges[i].type == type) return static_cast<int>(i);
  return -1;
}

// The placement frame of a stitch face: bottom and top edge midpoints and the
// yarn's travel vector (one stitch step).
struct Frame {
  Vec3 bottom{}, top{}, travel{};
};

}  // namespace

Expected<StitchMesh> from_traced(const trace::TracedYarn& traced, const FaceLibrary& lib) {
  const auto& st = traced.stitches;
  const std::size_t n = st.size();
  StitchMesh mesh;
  std::vector<FaceId> stitch_face(n, 0);
  std::vector<const CodeFace*> code_of;  // per face

  auto new_face = [&](const std::string& key, std::uint32_t yarn, std::size_t stitch) -> Expected<FaceId> {
    const CodeFace* c = lib.find_code(key);
    if (!c) return stitch_error(stitch, "the face library has no code face '" + key + "'");
    Face f;
    f.code = key;
    f.geometry = c->geometry;
    f.yarn = yarn;
    mesh.faces.push_back(std::move(f));
    code_of.push_back(c);
    return static_cast<FaceId>(mesh.faces.size() - 1);
  };

  // Faces, yarn by yarn (a yarn is a block of the file in yarn order).
  std::vector<std::pair<FaceId, FaceId>> yarn_ends;  // yarn-in, yarn-out triangle per yarn
  std::vector<std::vector<FaceId>> yarn_faces;        // faces along each yarn, in order
  for (std::size_t i = 0; i < n;) {
    std::size_t j = i;
    while (j < n && st[j].yarn == st[i].yarn) ++j;
    const std::uint32_t y = st[i].yarn;
    const char* first_side = st[i].dir == trace::StitchDir::Anticlockwise ? "r" : "l";
    const char* last_side = st[j - 1].dir == trace::StitchDir::Anticlockwise ? "r" : "l";
    auto in_tri = new_face(std::string("yarn-in-") + first_side, y, i);
    if (!in_tri) return in_tri.error();
    std::vector<FaceId> along{*in_tri};
    for (std::size_t k = i; k < j; ++k) {
      const Stitch& s = st[k];
      const char* side = s.dir == trace::StitchDir::Anticlockwise ? "r" : "l";
      std::string kind;
      bool turn = false;
      switch (s.type) {
        case StitchType::Start: kind = "cast-on"; break;
        case StitchType::Knit:
        case StitchType::End: kind = "knit"; break;
        case StitchType::Increase: kind = "increase"; break;
        case StitchType::Decrease: kind = "decrease"; break;
        case StitchType::Miss: kind = "miss"; break;
        case StitchType::Tuck:
          // A tuck whose loop the next stitch misses going back is a turn.
          turn = k + 1 < j && st[k + 1].type == StitchType::Miss && st[k + 1].in[0] == static_cast<std::int32_t>(k) &&
                 st[k + 1].dir != s.dir;
          kind = turn ? "turn" : "tuck";
          break;
      }
      auto f = new_face(kind + "-" + side, y, k);
      if (!f) return f.error();
      mesh.faces[*f].stitches.push_back(static_cast<std::int32_t>(k));
      stitch_face[k] = *f;
      if (turn) {
        ++k;
        mesh.faces[*f].stitches.push_back(static_cast<std::int32_t>(k));
        stitch_face[k] = *f;
      }
      along.push_back(*f);
    }
    auto out_tri = new_face(std::string("yarn-out-") + last_side, y, j - 1);
    if (!out_tri) return out_tri.error();
    along.push_back(*out_tri);
    yarn_ends.emplace_back(*in_tri, *out_tri);
    yarn_faces.push_back(std::move(along));
    i = j;
  }

  // Yarn-wise connections.
  for (const auto& along : yarn_faces) {
    for (std::size_t k = 0; k + 1 < along.size(); ++k) {
      const int eo = find_edge(*code_of[along[k]], EdgeDir::Out, EdgeType::Yarn);
      const int ei = find_edge(*code_of[along[k + 1]], EdgeDir::In, EdgeType::Yarn);
      if (eo < 0 || ei < 0) return face_error(along[k], "no yarn edge to continue the yarn");
      mesh.connections.push_back({along[k], static_cast<std::uint32_t>(eo), along[k + 1], static_cast<std::uint32_t>(ei)});
    }
  }

  // Loop-wise connections: a face's ins are its first stitch's, its outs its last stitch's.
  for (std::size_t i = 0; i < n; ++i) {
    const FaceId fc = stitch_face[i];
    const Face& child = mesh.faces[fc];
    if (child.stitches.front() != static_cast<std::int32_t>(i)) continue;  // ins come from the face's first stitch
    const auto child_ins = loop_edges_in_slot_order(*code_of[fc], EdgeDir::In);
    for (int slot = 0; slot < 2; ++slot) {
      const std::int32_t p = st[i].in[slot];
      if (p == kNone) continue;
      if (p < 0 || static_cast<std::size_t>(p) >= n) return stitch_error(i, "an in link is out of range");
      const FaceId fp = stitch_face[p];
      if (fp == fc) continue;
      const Face& parent = mesh.faces[fp];
      if (parent.stitches.back() != p) return stitch_error(i, "pulls through a loop inside another face");
      int out_slot = st[p].out[0] == static_cast<std::int32_t>(i) ? 0 : st[p].out[1] == static_cast<std::int32_t>(i) ? 1 : -1;
      if (out_slot < 0) return stitch_error(i, "stitch " + std::to_string(p + 1) + " does not list it as an out link");
      const auto parent_outs = loop_edges_in_slot_order(*code_of[fp], EdgeDir::Out);
      if (static_cast<std::size_t>(out_slot) >= parent_outs.size() || static_cast<std::size_t>(slot) >= child_ins.size())
        return stitch_error(i, "face '" + child.code + "' or '" + parent.code + "' lacks the loop edge for this link");
      mesh.connections.push_back({fp, parent_outs[out_slot], fc, child_ins[slot]});
    }
  }

  // Polygons from the stitch positions.
  auto pos = [&](std::int32_t k) { return st[k].position; };
  std::vector<Frame> frames(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Face& f = mesh.faces[stitch_face[i]];
    const Stitch& first = st[f.stitches.front()];
    const Stitch& last = st[f.stitches.back()];
    const Vec3 p = pos(static_cast<std::int32_t>(i));
    Frame fr;
    int nb = 0, nt = 0;
    Vec3 b{}, t{};
    for (std::int32_t q : first.in)
      if (q != kNone) b = add(b, mid(p, pos(q))), ++nb;
    for (std::int32_t q : last.out)
      if (q != kNone) t = add(t, mid(p, pos(q))), ++nt;
    if (nb) b = mul(b, 1.0 / nb);
    if (nt) t = mul(t, 1.0 / nt);
    // A face with nothing below (or above) mirrors the other side about the
    // stitch; two stitches at one point (a node knit twice) stack.
    if (!nb && nt) b = sub(p, sub(t, p));
    if (!nt && nb) t = add(p, sub(p, b));
    if (!nb && !nt) b = t = p;
    fr.bottom = b;
    fr.top = t;
    // Travel: half the way from the previous to the next stitch of the yarn.
    const bool has_prev = i > 0 && st[i - 1].yarn == st[i].yarn;
    const bool has_next = i + 1 < n && st[i + 1].yarn == st[i].yarn;
    Vec3 tr{};
    if (has_prev && has_next) tr = mul(sub(pos(static_cast<std::int32_t>(i + 1)), pos(static_cast<std::int32_t>(i - 1))), 0.5);
    else if (has_next) tr = sub(pos(static_cast<std::int32_t>(i + 1)), p);
    else if (has_prev) tr = sub(p, pos(static_cast<std::int32_t>(i - 1)));
    fr.travel = tr;
    frames[i] = fr;
  }
  auto place_face = [&](FaceId fid, const Frame& fr, double shift) {
    Face& f = mesh.faces[fid];
    const GeometryFace* g = lib.find_geometry(f.geometry);
    const CodeFace& c = *code_of[fid];
    if (!g) return;
    double umin = 1e300, umax = -1e300;
    for (const auto& e : g->edges) umin = std::min(umin, e.at[0]), umax = std::max(umax, e.at[0]);
    const double cu = 0.5 * (umin + umax);
    // +u is the yarn's travel for rightwards faces, against it for leftwards.
    const Vec3 ux = c.yarn == YarnDir::Left ? mul(fr.travel, -1) : fr.travel;
    const bool ok = finite(fr.bottom) && finite(fr.top) && finite(fr.travel);
    for (const auto& e : g->edges) {
      if (!ok) {
        f.vertices.push_back({kNaN, kNaN, kNaN});
        continue;
      }
      const Vec3 base = add(fr.bottom, mul(sub(fr.top, fr.bottom), e.at[1]));
      f.vertices.push_back(add(base, add(mul(ux, e.at[0] - cu), mul(fr.travel, shift))));
    }
  };
  for (std::size_t i = 0; i < n; ++i)
    if (mesh.faces[stitch_face[i]].stitches.front() == static_cast<std::int32_t>(i)) place_face(stitch_face[i], frames[i], 0);
  std::size_t y = 0;
  for (std::size_t i = 0; i < n; ++y) {
    std::size_t j = i;
    while (j < n && st[j].yarn == st[i].yarn) ++j;
    place_face(yarn_ends[y].first, frames[i], -1.0);
    place_face(yarn_ends[y].second, frames[j - 1], 1.0);
    i = j;
  }
  return mesh;
}

std::vector<Error> check(const StitchMesh& mesh, const FaceLibrary& lib) {
  std::vector<Error> errs;
  std::vector<const CodeFace*> code(mesh.faces.size(), nullptr);
  for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
    const Face& face = mesh.faces[f];
    code[f] = lib.find_code(face.code);
    if (!code[f]) {
      errs.push_back(face_error(f, "unknown code face '" + face.code + "'"));
      continue;
    }
    const GeometryFace* g = lib.find_geometry(face.geometry);
    if (!g) errs.push_back(face_error(f, "unknown geometry face '" + face.geometry + "'"));
    else if (g->edges.size() != code[f]->edges.size())
      errs.push_back(face_error(f, "code face '" + face.code + "' has " + std::to_string(code[f]->edges.size()) +
                                       " edges, geometry face '" + face.geometry + "' " + std::to_string(g->edges.size())));
    if (face.vertices.size() != code[f]->edges.size())
      errs.push_back(face_error(f, "has " + std::to_string(face.vertices.size()) + " vertices for the " +
                                       std::to_string(code[f]->edges.size()) + " edges of '" + face.code + "'"));
    if (face.layer < 0 || face.layer >= std::max(mesh.layers, 1))
      errs.push_back(face_error(f, "layer " + std::to_string(face.layer) + " is outside 0.." + std::to_string(mesh.layers - 1)));
  }
  std::vector<std::vector<int>> used(mesh.faces.size());
  for (std::size_t f = 0; f < mesh.faces.size(); ++f)
    if (code[f]) used[f].assign(code[f]->edges.size(), 0);
  for (std::size_t k = 0; k < mesh.connections.size(); ++k) {
    const Connection& c = mesh.connections[k];
    const std::string what = "connection " + std::to_string(k) + " (" + std::to_string(c.from) + ":" + std::to_string(c.from_edge) +
                             " -> " + std::to_string(c.to) + ":" + std::to_string(c.to_edge) + ")";
    if (c.from >= mesh.faces.size() || c.to >= mesh.faces.size()) {
      errs.push_back(make_error(ErrorCode::InvalidArgument, what + ": no such face"));
      continue;
    }
    if (!code[c.from] || !code[c.to]) continue;
    if (c.from_edge >= code[c.from]->edges.size() || c.to_edge >= code[c.to]->edges.size()) {
      errs.push_back(face_error(c.from_edge >= code[c.from]->edges.size() ? c.from : c.to, what + ": no such edge"));
      continue;
    }
    const CodeEdge& a = code[c.from]->edges[c.from_edge];
    const CodeEdge& b = code[c.to]->edges[c.to_edge];
    if (a.dir != EdgeDir::Out) errs.push_back(face_error(c.from, what + ": edge " + std::to_string(c.from_edge) + " of '" + code[c.from]->key + "' is not an out edge"));
    if (b.dir != EdgeDir::In) errs.push_back(face_error(c.to, what + ": edge " + std::to_string(c.to_edge) + " of '" + code[c.to]->key + "' is not an in edge"));
    if (a.type != b.type)
      errs.push_back(face_error(c.to, what + ": joins a " + std::string(to_string(a.type)) + " edge to a " + to_string(b.type) + " edge"));
    if (++used[c.from][c.from_edge] == 2) errs.push_back(face_error(c.from, what + ": edge " + std::to_string(c.from_edge) + " is in two connections"));
    if (++used[c.to][c.to_edge] == 2) errs.push_back(face_error(c.to, what + ": edge " + std::to_string(c.to_edge) + " is in two connections"));
  }
  // Yarn edges must be connected: a yarn is continuous between its in and out triangles.
  for (std::size_t f = 0; f < mesh.faces.size(); ++f) {
    if (!code[f]) continue;
    for (std::size_t e = 0; e < code[f]->edges.size(); ++e)
      if (code[f]->edges[e].type == EdgeType::Yarn && used[f][e] == 0)
        errs.push_back(face_error(f, "yarn edge " + std::to_string(e) + " of '" + code[f]->key + "' is not connected"));
  }
  return errs;
}

std::vector<FaceId> find_cycle(const StitchMesh& mesh) {
  const std::size_t n = mesh.faces.size();
  std::vector<std::vector<FaceId>> out(n);
  for (const auto& c : mesh.connections)
    if (c.from < n && c.to < n) out[c.from].push_back(c.to);
  // Iterative DFS with colours; a grey target closes a cycle.
  std::vector<std::uint8_t> colour(n, 0);
  std::vector<FaceId> parent(n, 0);
  std::vector<std::pair<FaceId, std::size_t>> stack;
  for (FaceId s = 0; s < n; ++s) {
    if (colour[s]) continue;
    stack.push_back({s, 0});
    colour[s] = 1;
    while (!stack.empty()) {
      auto& [v, k] = stack.back();
      if (k < out[v].size()) {
        const FaceId w = out[v][k++];
        if (colour[w] == 0) {
          colour[w] = 1;
          parent[w] = v;
          stack.push_back({w, 0});
        } else if (colour[w] == 1) {
          std::vector<FaceId> cyc{w};
          for (FaceId u = v; u != w; u = parent[u]) cyc.push_back(u);
          std::reverse(cyc.begin() + 1, cyc.end());
          return cyc;
        }
      } else {
        colour[v] = 2;
        stack.pop_back();
      }
    }
  }
  return {};
}

Expected<std::vector<FaceId>> topological_order(const StitchMesh& mesh) {
  const std::size_t n = mesh.faces.size();
  std::vector<std::vector<FaceId>> out(n);
  std::vector<std::uint32_t> indeg(n, 0);
  for (const auto& c : mesh.connections) {
    if (c.from >= n || c.to >= n) return make_error(ErrorCode::InvalidArgument, "a connection names a face that does not exist");
    out[c.from].push_back(c.to);
    ++indeg[c.to];
  }
  std::vector<FaceId> order;
  order.reserve(n);
  for (FaceId f = 0; f < n; ++f)
    if (!indeg[f]) order.push_back(f);
  for (std::size_t k = 0; k < order.size(); ++k)
    for (FaceId w : out[order[k]])
      if (--indeg[w] == 0) order.push_back(w);
  if (order.size() == n) return order;
  const auto cyc = find_cycle(mesh);
  std::string list;
  for (std::size_t k = 0; k < cyc.size() && k < 32; ++k) list += (k ? " -> " : "") + std::to_string(cyc[k]) + " (" + mesh.faces[cyc[k]].code + ")";
  if (cyc.size() > 32) list += " -> ...";
  if (!cyc.empty()) list += " -> " + std::to_string(cyc.front());
  Where w;
  if (!cyc.empty()) w.face = cyc.front();
  return make_error(ErrorCode::InvalidArgument,
                    "the stitch mesh has a dependency cycle through " + std::to_string(cyc.size()) + " faces: " + list, w);
}

std::string write_json(const StitchMesh& mesh) {
  using nlohmann::ordered_json;
  ordered_json j;
  j["format"] = "knitd-asm";
  j["version"] = 1;
  j["layers"] = mesh.layers;
  auto faces = ordered_json::array();
  for (const auto& f : mesh.faces) {
    ordered_json o;
    o["code"] = f.code;
    o["geometry"] = f.geometry;
    o["layer"] = f.layer;
    o["yarn"] = f.yarn;
    o["stitches"] = f.stitches;
    auto vs = ordered_json::array();
    for (const auto& v : f.vertices) {
      auto a = ordered_json::array();
      for (double x : v) {
        if (std::isfinite(x)) a.push_back(std::round(x * 1e6) / 1e6);
        else a.push_back(nullptr);
      }
      vs.push_back(a);
    }
    o["vertices"] = vs;
    faces.push_back(o);
  }
  j["faces"] = faces;
  auto cs = ordered_json::array();
  for (const auto& c : mesh.connections) cs.push_back({c.from, c.from_edge, c.to, c.to_edge});
  j["connections"] = cs;
  return j.dump() + "\n";
}

Expected<StitchMesh> read_json(std::string_view text, std::string_view source) {
  using nlohmann::json;
  const std::string src(source);
  auto bad = [&](const std::string& m) { return make_error(ErrorCode::InvalidArgument, m, Where{src}); };
  json j;
  try {
    j = json::parse(text.begin(), text.end());
  } catch (const json::parse_error& e) {
    return bad(std::string("not valid JSON: ") + e.what());
  }
  if (!j.is_object() || j.value("format", "") != "knitd-asm") return bad("not a knitd-asm document (\"format\" must be \"knitd-asm\")");
  if (!j.contains("version") || !j["version"].is_number_integer() || j["version"].get<int>() != 1)
    return bad("unsupported knitd-asm version (this build reads version 1)");
  StitchMesh m;
  try {
    m.layers = j.value("layers", 1);
    if (m.layers < 1 || m.layers > 64) return bad("\"layers\" must be in 1..64");
    if (!j.contains("faces") || !j["faces"].is_array()) return bad("no \"faces\" array");
    std::size_t fi = 0;
    for (const auto& o : j["faces"]) {
      const std::string what = "face " + std::to_string(fi);
      if (!o.is_object() || !o.contains("code") || !o["code"].is_string()) return bad(what + ": needs a \"code\" key");
      Face f;
      f.code = o["code"].get<std::string>();
      f.geometry = o.value("geometry", f.code);
      f.layer = o.value("layer", 0);
      f.yarn = o.value("yarn", 0u);
      if (o.contains("stitches")) f.stitches = o["stitches"].get<std::vector<std::int32_t>>();
      if (!o.contains("vertices") || !o["vertices"].is_array()) return bad(what + ": needs \"vertices\"");
      for (const auto& v : o["vertices"]) {
        if (!v.is_array() || v.size() != 3) return bad(what + ": a vertex is [x, y, z]");
        Vec3 p{};
        for (int k = 0; k < 3; ++k) {
          if (v[k].is_null()) p[k] = kNaN;
          else if (v[k].is_number()) p[k] = v[k].get<double>();
          else return bad(what + ": vertex coordinates are numbers or null");
        }
        f.vertices.push_back(p);
      }
      m.faces.push_back(std::move(f));
      ++fi;
    }
    if (!j.contains("connections") || !j["connections"].is_array()) return bad("no \"connections\" array");
    std::size_t ci = 0;
    for (const auto& c : j["connections"]) {
      if (!c.is_array() || c.size() != 4) return bad("connection " + std::to_string(ci) + ": is [from_face, from_edge, to_face, to_edge]");
      for (const auto& x : c)
        if (!x.is_number_unsigned()) return bad("connection " + std::to_string(ci) + ": indices are non-negative integers");
      Connection k{c[0].get<FaceId>(), c[1].get<std::uint32_t>(), c[2].get<FaceId>(), c[3].get<std::uint32_t>()};
      if (k.from >= m.faces.size() || k.to >= m.faces.size()) return bad("connection " + std::to_string(ci) + ": no such face");
      m.connections.push_back(k);
      ++ci;
    }
  } catch (const json::exception& e) {
    return bad(std::string("malformed knitd-asm document: ") + e.what());
  }
  return m;
}

MeshStats stats(const StitchMesh& mesh, const FaceLibrary& lib) {
  MeshStats s;
  s.faces = mesh.faces.size();
  s.connections = mesh.connections.size();
  std::vector<std::uint32_t> ys;
  for (const auto& f : mesh.faces) {
    if (f.yarn) ys.push_back(f.yarn);
    const CodeFace* c = lib.find_code(f.code);
    const std::string fam = c ? c->family : "";
    const std::string& k = f.code;
    if (k.rfind("knit", 0) == 0) ++s.knit;
    else if (k.rfind("purl", 0) == 0) ++s.purl;
    else if (k.rfind("tuck", 0) == 0) ++s.tucks;
    else if (k.rfind("miss", 0) == 0) ++s.misses;
    if (fam == "increase") ++s.increases;
    if (fam == "decrease") ++s.decreases;
    if (fam == "turn") ++s.turns;
    if (fam.rfind("cable", 0) == 0) ++s.cables;
  }
  std::sort(ys.begin(), ys.end());
  s.yarns = static_cast<std::size_t>(std::unique(ys.begin(), ys.end()) - ys.begin());
  return s;
}

}  // namespace knitd::stitchmesh
