#include "core/asm/edit.hpp"

#include <algorithm>
#include <cmath>
#include <optional>
#include <set>

namespace knitd::stitchmesh::edits {

namespace {

using Vec3 = std::array<double, 3>;

Error refuse(std::string_view what, const std::string& msg, std::int64_t face = -1) {
  Where w;
  w.face = face;
  return make_error(ErrorCode::InvalidArgument, std::string(what) + ": " + msg, w);
}

// Edits take a structurally sound mesh (check() empty); anything else is
// refused up front rather than edited.
std::optional<Error> unsound(const StitchMesh& m, const FaceLibrary& lib, std::string_view what) {
  const auto errs = check(m, lib);
  if (errs.empty()) return std::nullopt;
  return refuse(what, "the mesh to edit fails the structural check (" + std::to_string(errs.size()) +
                          " problem(s)); the first: " + errs.front().to_string(), errs.front().where.face);
}

std::string face_name(const StitchMesh& m, FaceId f) { return std::to_string(f) + " (" + m.faces[f].code + ")"; }

// Per face and edge, the connection using it (-1: free).
struct EdgeIndex {
  std::vector<std::vector<int>> conn;
  EdgeIndex(const StitchMesh& m, const FaceLibrary& lib) {
    conn.resize(m.faces.size());
    for (std::size_t f = 0; f < m.faces.size(); ++f) {
      const CodeFace* c = lib.find_code(m.faces[f].code);
      conn[f].assign(c ? c->edges.size() : m.faces[f].vertices.size(), -1);
    }
    for (std::size_t k = 0; k < m.connections.size(); ++k) {
      const Connection& c = m.connections[k];
      if (c.from < conn.size() && c.from_edge < conn[c.from].size()) conn[c.from][c.from_edge] = static_cast<int>(k);
      if (c.to < conn.size() && c.to_edge < conn[c.to].size()) conn[c.to][c.to_edge] = static_cast<int>(k);
    }
  }
  int at(FaceId f, std::uint32_t e) const { return f < conn.size() && e < conn[f].size() ? conn[f][e] : -1; }
};

int find_edge(const CodeFace& c, EdgeDir dir, EdgeType type) {
  for (std::size_t i = 0; i < c.edges.size(); ++i)
    if (c.edges[i].dir == dir && c.edges[i].type == type) return static_cast<int>(i);
  return -1;
}

Expected<const CodeFace*> code_of(const StitchMesh& m, const FaceLibrary& lib, FaceId f, std::string_view what) {
  if (f >= m.faces.size())
    return refuse(what, "face " + std::to_string(f) + " does not exist (the mesh has " + std::to_string(m.faces.size()) + " faces)");
  const CodeFace* c = lib.find_code(m.faces[f].code);
  if (!c) return refuse(what, "face " + face_name(m, f) + " has a code face the library does not know", f);
  return c;
}

// The face the yarn goes to from `f` (through its yarn-out edge), or -1.
std::int64_t yarn_next(const StitchMesh& m, const FaceLibrary& lib, const EdgeIndex& ix, FaceId f) {
  const CodeFace* c = lib.find_code(m.faces[f].code);
  if (!c) return -1;
  const int e = find_edge(*c, EdgeDir::Out, EdgeType::Yarn);
  if (e < 0) return -1;
  const int k = ix.at(f, static_cast<std::uint32_t>(e));
  return k < 0 ? -1 : static_cast<std::int64_t>(m.connections[k].to);
}
std::int64_t yarn_prev(const StitchMesh& m, const FaceLibrary& lib, const EdgeIndex& ix, FaceId f) {
  const CodeFace* c = lib.find_code(m.faces[f].code);
  if (!c) return -1;
  const int e = find_edge(*c, EdgeDir::In, EdgeType::Yarn);
  if (e < 0) return -1;
  const int k = ix.at(f, static_cast<std::uint32_t>(e));
  return k < 0 ? -1 : static_cast<std::int64_t>(m.connections[k].from);
}

// The face whose loop lies next to the loop of `below` (the face `stitch` is
// knit through) along the course that made them, going the way `stitch`'s
// yarn runs (`forward`) or against it; that course may run either way. -1 if
// there is none.
std::int64_t loop_beyond(const StitchMesh& m, const FaceLibrary& lib, const EdgeIndex& ix, FaceId below,
                         const CodeFace& stitch, bool forward) {
  const CodeFace* bc = lib.find_code(m.faces[below].code);
  const bool same_way = bc && bc->yarn == stitch.yarn;
  return forward == same_way ? yarn_next(m, lib, ix, below) : yarn_prev(m, lib, ix, below);
}

// Deletes faces (and the connections touching them); `origin` maps the new
// face numbers to the old.
StitchMesh erase_faces(const StitchMesh& m, const std::set<FaceId>& gone, std::vector<std::int64_t>& origin) {
  StitchMesh out;
  out.layers = m.layers;
  std::vector<std::int64_t> renum(m.faces.size(), -1);
  std::vector<std::int64_t> new_origin;
  for (FaceId f = 0; f < m.faces.size(); ++f) {
    if (gone.count(f)) continue;
    renum[f] = static_cast<std::int64_t>(out.faces.size());
    out.faces.push_back(m.faces[f]);
    new_origin.push_back(origin.empty() ? static_cast<std::int64_t>(f) : origin[f]);
  }
  for (const Connection& c : m.connections) {
    if (c.from >= m.faces.size() || c.to >= m.faces.size() || gone.count(c.from) || gone.count(c.to)) continue;
    out.connections.push_back({static_cast<FaceId>(renum[c.from]), c.from_edge, static_cast<FaceId>(renum[c.to]), c.to_edge});
  }
  origin = std::move(new_origin);
  return out;
}

// Face numbers mapping to themselves, for an edit that only adds faces.
std::vector<std::int64_t> identity_origin(std::size_t n) {
  std::vector<std::int64_t> origin(n);
  for (std::size_t i = 0; i < n; ++i) origin[i] = static_cast<std::int64_t>(i);
  return origin;
}

Vec3 centroid(const Face& f) {
  Vec3 c{0, 0, 0};
  for (const auto& v : f.vertices)
    for (int k = 0; k < 3; ++k) c[k] += v[k];
  if (!f.vertices.empty())
    for (double& x : c) x /= static_cast<double>(f.vertices.size());
  return c;
}

// A triangle attached to edge `e` of `host`: the triangle's edge `te` runs
// along it the other way, the third vertex lies outside the host.
std::vector<Vec3> attach_triangle(const Face& host, std::uint32_t e, std::uint32_t te) {
  const std::size_t n = host.vertices.size();
  std::vector<Vec3> tri(3);
  if (n < 2) return tri;
  const Vec3 a = host.vertices[e % n], b = host.vertices[(e + 1) % n];
  const Vec3 c = centroid(host);
  Vec3 mid{}, apex{};
  for (int k = 0; k < 3; ++k) {
    mid[k] = 0.5 * (a[k] + b[k]);
    apex[k] = mid[k] + 0.5 * (mid[k] - c[k]);
  }
  tri[te % 3] = b;
  tri[(te + 1) % 3] = a;
  tri[(te + 2) % 3] = apex;
  return tri;
}

// Adds to `out` the yarn-in or yarn-out triangle `t` of yarn `yarn`, attached
// to edge host_edge of `host` (as placed); returns the triangle and its yarn edge.
std::pair<FaceId, std::uint32_t> add_yarn_triangle(StitchMesh& out, const Face& host, std::uint32_t host_edge,
                                                   const CodeFace& t, std::uint32_t yarn) {
  Face f;
  f.code = t.key;
  f.geometry = t.geometry;
  f.layer = host.layer;
  f.yarn = yarn;
  const int te = find_edge(t, t.family == "yarn-out" ? EdgeDir::In : EdgeDir::Out, EdgeType::Yarn);
  f.vertices = attach_triangle(host, host_edge, static_cast<std::uint32_t>(te));
  out.faces.push_back(std::move(f));  // host may live in out.faces: it is not used after this
  return {static_cast<FaceId>(out.faces.size() - 1), static_cast<std::uint32_t>(te)};
}

// The faces of the yarn through `f`, from the yarn-in end to the yarn-out end.
Expected<std::vector<FaceId>> yarn_run(const StitchMesh& m, const FaceLibrary& lib, const EdgeIndex& ix, FaceId f,
                                       std::string_view what) {
  FaceId start = f;
  std::size_t steps = 0;
  for (std::int64_t p = yarn_prev(m, lib, ix, f); p >= 0; p = yarn_prev(m, lib, ix, static_cast<FaceId>(p))) {
    start = static_cast<FaceId>(p);
    if (++steps > m.faces.size()) return refuse(what, "the yarn through face " + face_name(m, f) + " is closed (a cycle)", f);
  }
  std::vector<FaceId> run{start};
  for (std::int64_t q = yarn_next(m, lib, ix, start); q >= 0; q = yarn_next(m, lib, ix, static_cast<FaceId>(q))) {
    run.push_back(static_cast<FaceId>(q));
    if (run.size() > m.faces.size()) return refuse(what, "the yarn through face " + face_name(m, f) + " is closed (a cycle)", f);
  }
  return run;
}

// yarn_run for an edit on a whole yarn named by one of its faces: refused
// (naming it) when the face is unknown or has no yarn.
Expected<std::vector<FaceId>> yarn_through(const StitchMesh& m, const FaceLibrary& lib, const EdgeIndex& ix, FaceId f,
                                           std::string_view what) {
  auto c = code_of(m, lib, f, what);
  if (!c) return c.error();
  if ((*c)->yarn == YarnDir::None) return refuse(what, "face " + face_name(m, f) + " has no yarn", f);
  return yarn_run(m, lib, ix, f, what);
}

std::string swap_side(const std::string& key) {
  if (key.size() >= 2 && key.compare(key.size() - 2, 2, "-r") == 0) return key.substr(0, key.size() - 2) + "-l";
  if (key.size() >= 2 && key.compare(key.size() - 2, 2, "-l") == 0) return key.substr(0, key.size() - 2) + "-r";
  return {};
}

// The twin of a face in the other yarn direction: the same edges with every
// yarn edge's direction turned round.
std::string reversed_key(const CodeFace& c) {
  std::string k = swap_side(c.key);
  if (k.rfind("yarn-in-", 0) == 0) k = "yarn-out-" + k.substr(8);
  else if (k.rfind("yarn-out-", 0) == 0) k = "yarn-in-" + k.substr(9);
  return k;
}

bool is_reversal(const CodeFace& a, const CodeFace& b) {
  if (a.edges.size() != b.edges.size()) return false;
  for (std::size_t i = 0; i < a.edges.size(); ++i) {
    const CodeEdge &x = a.edges[i], &y = b.edges[i];
    if (x.type != y.type) return false;
    if (x.type == EdgeType::Yarn && x.dir == y.dir) return false;
    if (x.type != EdgeType::Yarn && x.dir != y.dir) return false;
  }
  return true;
}

}  // namespace

namespace {

// The shortest dependency cycle through `s` (breadth-first), or empty.
std::vector<FaceId> shortest_cycle_through(const StitchMesh& m, const std::vector<std::vector<FaceId>>& out, FaceId s) {
  std::vector<std::int64_t> parent(m.faces.size(), -2);
  std::vector<FaceId> queue{s};
  for (std::size_t k = 0; k < queue.size(); ++k) {
    const FaceId v = queue[k];
    for (FaceId w : out[v]) {
      if (w == s) {
        std::vector<FaceId> cyc{v};
        for (std::int64_t u = parent[v]; u >= 0; u = parent[u]) cyc.push_back(static_cast<FaceId>(u));
        if (v != s) cyc.push_back(s);
        std::reverse(cyc.begin(), cyc.end());
        if (cyc.size() > 1 && cyc.back() == s) cyc.pop_back();
        return cyc;
      }
      if (parent[w] != -2) continue;
      parent[w] = v == s ? -1 : static_cast<std::int64_t>(v);
      queue.push_back(w);
    }
  }
  return {};
}

}  // namespace

Expected<StitchMesh> legal(StitchMesh candidate, const FaceLibrary& lib, std::string_view what,
                           const std::vector<std::int64_t>& origin, const std::vector<FaceId>& focus) {
  auto name = [&](FaceId f) {
    const std::int64_t o = origin.empty() ? static_cast<std::int64_t>(f) : (f < origin.size() ? origin[f] : -1);
    return (o < 0 ? std::string("new") : std::to_string(o)) + " (" + candidate.faces[f].code + ")";
  };
  auto order = topological_order(candidate);
  if (!order) {
    // Name a short cycle through a face the edit touched, else any cycle.
    std::vector<std::vector<FaceId>> out(candidate.faces.size());
    for (const auto& c : candidate.connections)
      if (c.from < out.size() && c.to < out.size()) out[c.from].push_back(c.to);
    std::vector<FaceId> cyc;
    for (std::size_t k = 0; k < focus.size() && k < 16 && cyc.empty(); ++k)
      if (focus[k] < candidate.faces.size()) cyc = shortest_cycle_through(candidate, out, focus[k]);
    if (cyc.empty()) cyc = find_cycle(candidate);
    std::string list;
    constexpr std::size_t kMax = 64;
    for (std::size_t k = 0; k < cyc.size() && k < kMax; ++k) list += (k ? " -> " : "") + name(cyc[k]);
    if (cyc.size() > kMax) list += " -> ... (" + std::to_string(cyc.size() - kMax) + " more)";
    if (!cyc.empty()) list += " -> " + name(cyc.front());
    std::int64_t at = -1;
    if (!cyc.empty()) at = origin.empty() ? cyc.front() : origin[cyc.front()];
    return refuse(what, "refused: the edit makes a dependency cycle through " + std::to_string(cyc.size()) + " faces: " + list, at);
  }
  const auto errs = check(candidate, lib);
  if (!errs.empty()) {
    std::int64_t at = errs.front().where.face;
    if (at >= 0 && !origin.empty()) at = static_cast<std::size_t>(at) < origin.size() ? origin[at] : -1;
    std::string msg = "refused: the edited mesh fails the structural check (" + std::to_string(errs.size()) + " problem(s)); the first: ";
    msg += (at >= 0 ? "face " + std::to_string(at) + ": " : std::string()) + errs.front().message;
    return refuse(what, msg, at);
  }
  return candidate;
}

Expected<StitchMesh> set_type(const StitchMesh& mesh, const FaceLibrary& lib, std::span<const FaceId> faces,
                              std::string_view code) {
  constexpr std::string_view what = "set-type";
  if (auto bad = unsound(mesh, lib, what)) return *bad;
  const CodeFace* target = lib.find_code(code);
  if (!target) return refuse(what, "the face library has no code face '" + std::string(code) + "'");
  if (faces.empty()) return refuse(what, "no faces given");
  StitchMesh out = mesh;
  for (FaceId f : faces) {
    auto c = code_of(mesh, lib, f, what);
    if (!c) return c.error();
    if (!edge_compatible(**c, *target) || (*c)->family != target->family)
      return refuse(what,
                    "face " + face_name(mesh, f) + " cannot become '" + target->key + "': " +
                        ((*c)->family != target->family ? "families '" + (*c)->family + "' and '" + target->family + "' differ"
                                                        : std::string("their edges differ")),
                    f);
    out.faces[f].code = target->key;
    out.faces[f].geometry = target->geometry;
  }
  return legal(std::move(out), lib, what);
}

Expected<StitchMesh> reverse_row(const StitchMesh& mesh, const FaceLibrary& lib, FaceId face) {
  constexpr std::string_view what = "reverse-row";
  if (auto bad = unsound(mesh, lib, what)) return *bad;
  const EdgeIndex ix(mesh, lib);
  auto run = yarn_through(mesh, lib, ix, face, what);
  if (!run) return run.error();
  StitchMesh out = mesh;
  std::set<FaceId> in_run(run->begin(), run->end());
  for (FaceId f : *run) {
    const CodeFace* c = lib.find_code(mesh.faces[f].code);
    const std::string k = reversed_key(*c);
    const CodeFace* r = k.empty() ? nullptr : lib.find_code(k);
    if (!r || !is_reversal(*c, *r))
      return refuse(what,
                    "face " + face_name(mesh, f) + " has no twin in the other yarn direction with the same edges" +
                        (r ? " ('" + k + "' has its yarn edges elsewhere)" : std::string()),
                    f);
    out.faces[f].code = r->key;
    out.faces[f].geometry = r->geometry;
  }
  for (Connection& c : out.connections) {
    if (!in_run.count(c.from) || !in_run.count(c.to)) continue;
    const CodeFace* a = lib.find_code(mesh.faces[c.from].code);
    if (c.from_edge >= a->edges.size() || a->edges[c.from_edge].type != EdgeType::Yarn) continue;
    c = {c.to, c.to_edge, c.from, c.from_edge};
  }
  return legal(std::move(out), lib, what, {}, *run);
}

Expected<StitchMesh> insert_cable(const StitchMesh& mesh, const FaceLibrary& lib, std::span<const FaceId> faces,
                                  std::string_view code) {
  constexpr std::string_view what = "insert-cable";
  if (auto bad = unsound(mesh, lib, what)) return *bad;
  const CodeFace* cable = lib.find_code(code);
  if (!cable) return refuse(what, "the face library has no code face '" + std::string(code) + "'");
  const auto cnt = count_edges(*cable);
  if (cable->yarn != YarnDir::None || cnt.yarn_in || cnt.yarn_out || cnt.loop_in < 2 || cnt.loop_in != cnt.loop_out)
    return refuse(what, "'" + cable->key + "' is not a cable face (no yarn, as many loops out as in)");
  if (faces.size() != static_cast<std::size_t>(cnt.loop_in))
    return refuse(what, "'" + cable->key + "' takes " + std::to_string(cnt.loop_in) + " loops; " + std::to_string(faces.size()) +
                            " faces given");
  const EdgeIndex ix(mesh, lib);
  std::vector<std::uint32_t> out_edge;  // per given face, its loop-out edge
  YarnDir dir = YarnDir::None;
  for (FaceId f : faces) {
    auto c = code_of(mesh, lib, f, what);
    if (!c) return c.error();
    if (std::count(faces.begin(), faces.end(), f) > 1) return refuse(what, "face " + face_name(mesh, f) + " is given twice", f);
    if (count_edges(**c).loop_out != 1)
      return refuse(what, "face " + face_name(mesh, f) + " does not have exactly one loop-out edge", f);
    if ((*c)->yarn == YarnDir::None) return refuse(what, "face " + face_name(mesh, f) + " is not a stitch of a course", f);
    if (dir != YarnDir::None && (*c)->yarn != dir)
      return refuse(what, "face " + face_name(mesh, f) + " runs the other way from the others", f);
    dir = (*c)->yarn;
  }
  // Order the faces along the yarn; they must be consecutive.
  std::vector<FaceId> along;
  {
    std::set<FaceId> rest(faces.begin(), faces.end());
    FaceId first = faces[0];
    for (std::size_t guard = 0; guard < faces.size(); ++guard) {
      const std::int64_t p = yarn_prev(mesh, lib, ix, first);
      if (p < 0 || !rest.count(static_cast<FaceId>(p))) break;
      first = static_cast<FaceId>(p);
    }
    along.push_back(first);
    while (along.size() < faces.size()) {
      const std::int64_t q = yarn_next(mesh, lib, ix, along.back());
      if (q < 0 || !rest.count(static_cast<FaceId>(q)) ||
          std::find(along.begin(), along.end(), static_cast<FaceId>(q)) != along.end())
        return refuse(what, "the faces are not consecutive along one yarn (face " + face_name(mesh, along.back()) +
                                " is not followed by another of them)", along.back());
      along.push_back(static_cast<FaceId>(q));
    }
  }
  // Left to right seen from outside: the yarn's order for rightwards faces.
  if (dir == YarnDir::Left) std::reverse(along.begin(), along.end());
  // The cable's loop edges by place (loc), bottom and top.
  std::vector<std::uint32_t> cin, cout;
  for (std::uint32_t e = 0; e < cable->edges.size(); ++e) {
    if (cable->edges[e].type != EdgeType::Loop) continue;
    (cable->edges[e].dir == EdgeDir::In ? cin : cout).push_back(e);
  }
  auto by_loc = [&](std::uint32_t a, std::uint32_t b) { return cable->edges[a].loc < cable->edges[b].loc; };
  std::stable_sort(cin.begin(), cin.end(), by_loc);
  std::stable_sort(cout.begin(), cout.end(), by_loc);

  StitchMesh out = mesh;
  const FaceId cf = static_cast<FaceId>(out.faces.size());
  Face cface;
  cface.code = cable->key;
  cface.geometry = cable->geometry;
  cface.layer = mesh.faces[along[0]].layer;
  cface.yarn = 0;
  std::vector<bool> drop(out.connections.size(), false);
  std::vector<Connection> added;
  std::vector<Vec3> bottom;  // points along the tops of the faces, left to right
  for (std::size_t i = 0; i < along.size(); ++i) {
    const FaceId f = along[i];
    const CodeFace* c = lib.find_code(mesh.faces[f].code);
    const std::uint32_t e = static_cast<std::uint32_t>(find_edge(*c, EdgeDir::Out, EdgeType::Loop));
    const int k = ix.at(f, e);
    added.push_back({f, e, cf, cin[i]});
    if (k >= 0) {
      drop[k] = true;
      added.push_back({cf, cout[i], mesh.connections[k].to, mesh.connections[k].to_edge});
    }
    // The top edge runs right to left (counter-clockwise): its end is the left corner.
    const auto& v = mesh.faces[f].vertices;
    if (v.size() > e) {
      const Vec3 right = v[e], left = v[(e + 1) % v.size()];
      if (i == 0) bottom.push_back(left);
      else for (int q = 0; q < 3; ++q) bottom.back()[q] = 0.5 * (bottom.back()[q] + left[q]);
      bottom.push_back(right);
    }
  }
  // Polygon: bottom corners left to right, then the same raised by a third
  // of the first face's height, right to left; one vertex per edge.
  if (bottom.size() == along.size() + 1 && cable->edges.size() == 2 * bottom.size()) {
    const Face& f0 = mesh.faces[along[0]];
    Vec3 up{0, 0, 0};
    if (f0.vertices.size() >= 4) {
      const CodeFace* c0 = lib.find_code(f0.code);
      const int e = find_edge(*c0, EdgeDir::Out, EdgeType::Loop);
      const int b = find_edge(*c0, EdgeDir::In, EdgeType::Loop);
      if (e >= 0 && b >= 0)
        for (int q = 0; q < 3; ++q)
          up[q] = (0.5 * (f0.vertices[e][q] + f0.vertices[(e + 1) % f0.vertices.size()][q]) -
                   0.5 * (f0.vertices[b][q] + f0.vertices[(b + 1) % f0.vertices.size()][q])) / 3.0;
    }
    for (const Vec3& p : bottom) cface.vertices.push_back(p);
    for (std::size_t i = bottom.size(); i-- > 0;) cface.vertices.push_back({bottom[i][0] + up[0], bottom[i][1] + up[1], bottom[i][2] + up[2]});
  } else {
    cface.vertices.assign(cable->edges.size(), {std::nan(""), std::nan(""), std::nan("")});
  }
  out.faces.push_back(std::move(cface));
  std::vector<Connection> conns;
  for (std::size_t k = 0; k < out.connections.size(); ++k)
    if (!drop[k]) conns.push_back(out.connections[k]);
  conns.insert(conns.end(), added.begin(), added.end());
  out.connections = std::move(conns);
  auto origin = identity_origin(mesh.faces.size());
  origin.push_back(-1);
  return legal(std::move(out), lib, what, origin, {cf});
}

Expected<StitchMesh> remove_cable(const StitchMesh& mesh, const FaceLibrary& lib, FaceId cable) {
  constexpr std::string_view what = "remove-cable";
  if (auto bad = unsound(mesh, lib, what)) return *bad;
  auto c = code_of(mesh, lib, cable, what);
  if (!c) return c.error();
  const auto cnt = count_edges(**c);
  if ((*c)->yarn != YarnDir::None || cnt.yarn_in || cnt.yarn_out || cnt.loop_in < 2 || cnt.loop_in != cnt.loop_out)
    return refuse(what, "face " + face_name(mesh, cable) + " is not a cable face", cable);
  const EdgeIndex ix(mesh, lib);
  std::vector<std::uint32_t> cin, cout;
  for (std::uint32_t e = 0; e < (*c)->edges.size(); ++e) {
    if ((*c)->edges[e].type != EdgeType::Loop) continue;
    ((*c)->edges[e].dir == EdgeDir::In ? cin : cout).push_back(e);
  }
  auto by_loc = [&](std::uint32_t a, std::uint32_t b) { return (*c)->edges[a].loc < (*c)->edges[b].loc; };
  std::stable_sort(cin.begin(), cin.end(), by_loc);
  std::stable_sort(cout.begin(), cout.end(), by_loc);
  StitchMesh tmp = mesh;
  for (std::size_t i = 0; i < cin.size(); ++i) {
    const int a = ix.at(cable, cin[i]), b = ix.at(cable, cout[i]);
    if (a >= 0 && b >= 0)
      tmp.connections.push_back({mesh.connections[a].from, mesh.connections[a].from_edge, mesh.connections[b].to,
                                 mesh.connections[b].to_edge});
  }
  std::vector<std::int64_t> origin;
  StitchMesh out = erase_faces(tmp, {cable}, origin);
  return legal(std::move(out), lib, what, origin);
}

Expected<StitchMesh> glue_yarn(const StitchMesh& mesh, const FaceLibrary& lib, FaceId from, FaceId to) {
  constexpr std::string_view what = "glue-yarn";
  if (auto bad = unsound(mesh, lib, what)) return *bad;
  auto cf = code_of(mesh, lib, from, what);
  if (!cf) return cf.error();
  auto ct = code_of(mesh, lib, to, what);
  if (!ct) return ct.error();
  const EdgeIndex ix(mesh, lib);
  auto family = [&](std::int64_t f) { const CodeFace* c = lib.find_code(mesh.faces[f].code); return c ? c->family : std::string(); };
  // The yarn end after `from` and the yarn start before `to`.
  std::int64_t a = from, t_out = -1, b = to, t_in = -1;
  if ((*cf)->family == "yarn-out") t_out = from, a = yarn_prev(mesh, lib, ix, from);
  else t_out = yarn_next(mesh, lib, ix, from);
  if (a < 0 || t_out < 0 || family(t_out) != "yarn-out")
    return refuse(what, "the yarn does not end after face " + face_name(mesh, from) +
                            (t_out >= 0 ? " (it goes on to face " + face_name(mesh, static_cast<FaceId>(t_out)) + ")" : std::string()),
                  from);
  if ((*ct)->family == "yarn-in") t_in = to, b = yarn_next(mesh, lib, ix, to);
  else t_in = yarn_prev(mesh, lib, ix, to);
  if (b < 0 || t_in < 0 || family(t_in) != "yarn-in")
    return refuse(what, "no yarn starts at face " + face_name(mesh, to) +
                            (t_in >= 0 ? " (its yarn comes from face " + face_name(mesh, static_cast<FaceId>(t_in)) + ")" : std::string()),
                  to);
  if (family(b) == "yarn-out" || family(a) == "yarn-in")
    return refuse(what, "a yarn with no stitches cannot be glued (faces " + face_name(mesh, static_cast<FaceId>(a)) + ", " +
                            face_name(mesh, static_cast<FaceId>(b)) + ")", from);
  const CodeFace* ca = lib.find_code(mesh.faces[a].code);
  const CodeFace* cb = lib.find_code(mesh.faces[b].code);
  StitchMesh tmp = mesh;
  tmp.connections.push_back({static_cast<FaceId>(a), static_cast<std::uint32_t>(find_edge(*ca, EdgeDir::Out, EdgeType::Yarn)),
                             static_cast<FaceId>(b), static_cast<std::uint32_t>(find_edge(*cb, EdgeDir::In, EdgeType::Yarn))});
  const std::uint32_t ya = mesh.faces[a].yarn, yb = mesh.faces[b].yarn;
  if (ya != yb)
    for (Face& f : tmp.faces)
      if (f.yarn == yb) f.yarn = ya;
  std::vector<std::int64_t> origin;
  StitchMesh out = erase_faces(tmp, {static_cast<FaceId>(t_out), static_cast<FaceId>(t_in)}, origin);
  std::vector<FaceId> focus;
  for (FaceId f = 0; f < origin.size(); ++f)
    if (origin[f] == a || origin[f] == b) focus.push_back(f);
  return legal(std::move(out), lib, what, origin, focus);
}

Expected<StitchMesh> glue_loop(const StitchMesh& mesh, const FaceLibrary& lib, FaceId from, std::uint32_t from_edge,
                               FaceId to, std::uint32_t to_edge) {
  constexpr std::string_view what = "glue-loop";
  if (auto bad = unsound(mesh, lib, what)) return *bad;
  auto cf = code_of(mesh, lib, from, what);
  if (!cf) return cf.error();
  auto ct = code_of(mesh, lib, to, what);
  if (!ct) return ct.error();
  const EdgeIndex ix(mesh, lib);
  auto bad_edge = [&](FaceId f, std::uint32_t e, const CodeFace& c, EdgeDir dir) -> std::string {
    if (e >= c.edges.size()) return "face " + face_name(mesh, f) + " has no edge " + std::to_string(e);
    if (c.edges[e].type != EdgeType::Loop || c.edges[e].dir != dir)
      return "edge " + std::to_string(e) + " of face " + face_name(mesh, f) + " is not a loop-" + (dir == EdgeDir::Out ? "out" : "in") + " edge";
    if (ix.at(f, e) >= 0) return "edge " + std::to_string(e) + " of face " + face_name(mesh, f) + " is already connected";
    return {};
  };
  if (auto m = bad_edge(from, from_edge, **cf, EdgeDir::Out); !m.empty()) return refuse(what, m, from);
  if (auto m = bad_edge(to, to_edge, **ct, EdgeDir::In); !m.empty()) return refuse(what, m, to);
  StitchMesh out = mesh;
  out.connections.push_back({from, from_edge, to, to_edge});
  return legal(std::move(out), lib, what, {}, {from, to});
}

Expected<StitchMesh> cut_yarn(const StitchMesh& mesh, const FaceLibrary& lib, FaceId face) {
  constexpr std::string_view what = "cut-yarn";
  if (auto bad = unsound(mesh, lib, what)) return *bad;
  auto c = code_of(mesh, lib, face, what);
  if (!c) return c.error();
  const EdgeIndex ix(mesh, lib);
  const int e = find_edge(**c, EdgeDir::Out, EdgeType::Yarn);
  if (e < 0 || ix.at(face, static_cast<std::uint32_t>(e)) < 0)
    return refuse(what, "face " + face_name(mesh, face) + " passes no yarn on", face);
  if ((*c)->family == "yarn-in") return refuse(what, "cutting after the yarn-in face " + face_name(mesh, face) + " leaves a yarn with no stitches", face);
  const Connection old = mesh.connections[ix.at(face, static_cast<std::uint32_t>(e))];
  const FaceId next = old.to;
  const CodeFace* cn = lib.find_code(mesh.faces[next].code);
  if (!cn || cn->family == "yarn-out") return refuse(what, "the yarn already ends after face " + face_name(mesh, face), face);
  auto side = [](const CodeFace& x) { return x.yarn == YarnDir::Left ? std::string("l") : std::string("r"); };
  const CodeFace* tout = lib.find_code("yarn-out-" + side(**c));
  const CodeFace* tin = lib.find_code("yarn-in-" + side(*cn));
  if (!tout || !tin) return refuse(what, "the face library lacks the yarn-out-" + side(**c) + " or yarn-in-" + side(*cn) + " face", face);
  auto run = yarn_run(mesh, lib, ix, face, what);
  if (!run) return run.error();
  StitchMesh out = mesh;
  const std::uint32_t y = mesh.faces[face].yarn;
  for (Face& f : out.faces)
    if (f.yarn > y) ++f.yarn;
  bool after = false;
  for (FaceId f : *run) {
    if (f == next) after = true;
    if (after) out.faces[f].yarn = y + 1;
  }
  const auto [fo, eo] = add_yarn_triangle(out, mesh.faces[face], old.from_edge, *tout, y);
  const auto [fi, ei] = add_yarn_triangle(out, mesh.faces[next], old.to_edge, *tin, y + 1);
  for (Connection& k : out.connections)
    if (k == old) k = {face, old.from_edge, fo, eo};
  out.connections.push_back({fi, ei, next, old.to_edge});
  auto origin = identity_origin(mesh.faces.size());
  origin.push_back(-1);
  origin.push_back(-1);
  return legal(std::move(out), lib, what, origin, {face, next});
}

namespace {

// An affine frame fitted to a face: template (u, v) -> o + u U + v V, least
// squares over the geometry face's corners and the face's vertices.
struct Affine {
  Vec3 o{}, u{}, v{};
};

Affine fit_frame(const Face& f, const GeometryFace& g) {
  double m[3][3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}};
  double r[3][3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}};  // rhs per coordinate
  const std::size_t n = std::min(f.vertices.size(), g.edges.size());
  for (std::size_t k = 0; k < n; ++k) {
    const double a[3] = {1, g.edges[k].at[0], g.edges[k].at[1]};
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) m[i][j] += a[i] * a[j];
      for (int c = 0; c < 3; ++c) r[c][i] += a[i] * f.vertices[k][c];
    }
  }
  auto det3 = [](const double x[3][3]) {
    return x[0][0] * (x[1][1] * x[2][2] - x[1][2] * x[2][1]) - x[0][1] * (x[1][0] * x[2][2] - x[1][2] * x[2][0]) +
           x[0][2] * (x[1][0] * x[2][1] - x[1][1] * x[2][0]);
  };
  const double d = det3(m);
  Affine out;
  if (std::abs(d) < 1e-12) {
    out.o = centroid(f);
    return out;
  }
  for (int c = 0; c < 3; ++c) {
    double sol[3];
    for (int col = 0; col < 3; ++col) {
      double t[3][3];
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) t[i][j] = j == col ? r[c][i] : m[i][j];
      sol[col] = det3(t) / d;
    }
    out.o[c] = sol[0];
    out.u[c] = sol[1];
    out.v[c] = sol[2];
  }
  return out;
}

// The template polygon of `g` placed in frame `a`, its u mapped to a + b u.
std::vector<Vec3> place_in(const Affine& f, const GeometryFace& g, double a, double b) {
  std::vector<Vec3> out;
  for (const auto& e : g.edges) {
    const double u = a + b * e.at[0], v = e.at[1];
    out.push_back({f.o[0] + u * f.u[0] + v * f.v[0], f.o[1] + u * f.u[1] + v * f.v[1], f.o[2] + u * f.u[2] + v * f.v[2]});
  }
  return out;
}

// Template `g` placed one row above face `below` (its geometry `g_below`).
std::vector<Vec3> place_above(const Face& below, const GeometryFace& g_below, const GeometryFace& g) {
  Affine a = fit_frame(below, g_below);
  for (int q = 0; q < 3; ++q) a.o[q] += a.v[q];
  return place_in(a, g, 0.0, 1.0);
}

std::string side_of(const CodeFace& c) { return c.yarn == YarnDir::Left ? "l" : "r"; }

// Moves the connections on face f's edges to the edges with the same role
// (direction and type) of its new code face; loop edges in slot order.
void remap_edges(std::vector<Connection>& conns, FaceId f, const CodeFace& from, const CodeFace& to) {
  const auto oi = loop_edges_in_slot_order(from, EdgeDir::In), ni = loop_edges_in_slot_order(to, EdgeDir::In);
  const auto oo = loop_edges_in_slot_order(from, EdgeDir::Out), no = loop_edges_in_slot_order(to, EdgeDir::Out);
  auto map = [&](std::uint32_t e) -> std::uint32_t {
    const CodeEdge& x = from.edges[e];
    if (x.type == EdgeType::Yarn) return static_cast<std::uint32_t>(find_edge(to, x.dir, x.type));
    const auto& os = x.dir == EdgeDir::In ? oi : oo;
    const auto& ns = x.dir == EdgeDir::In ? ni : no;
    for (std::size_t k = 0; k < os.size(); ++k)
      if (os[k] == e) return k < ns.size() ? ns[k] : 0xffffffffu;
    return 0xffffffffu;
  };
  for (Connection& c : conns) {
    if (c.from == f) c.from_edge = map(c.from_edge);
    if (c.to == f) c.to_edge = map(c.to_edge);
  }
}

// S1 and S5: a pentagon `pent` whose loop edges of direction `split_dir`
// (loop-in for a decrease, loop-out for an increase) are two splits into two
// quads (itself and a new face after it along the yarn), and its neighbour
// across the single loop edge on the other side becomes the pentagon.
Expected<StitchMesh> move_pentagon(const StitchMesh& mesh, const FaceLibrary& lib, FaceId pent, std::string_view what,
                                   const char* family) {
  if (auto bad = unsound(mesh, lib, what)) return *bad;
  auto cp = code_of(mesh, lib, pent, what);
  if (!cp) return cp.error();
  const CodeFace& pc = **cp;
  const bool decrease = std::string(family) == "decrease";
  if (pc.family != family) return refuse(what, "face " + face_name(mesh, pent) + " is not " + (decrease ? "a decrease" : "an increase"), pent);
  const EdgeIndex ix(mesh, lib);
  const EdgeDir two = decrease ? EdgeDir::In : EdgeDir::Out, one = decrease ? EdgeDir::Out : EdgeDir::In;
  const auto twos = loop_edges_in_slot_order(pc, two);
  const auto ones = loop_edges_in_slot_order(pc, one);
  if (twos.size() != 2 || ones.size() != 1) return refuse(what, "face " + face_name(mesh, pent) + " is not a pentagon with two loops on one side", pent);
  const int kn = ix.at(pent, ones[0]);
  if (kn < 0)
    return refuse(what, "face " + face_name(mesh, pent) + " is at the " + (decrease ? "top" : "bottom") +
                            " boundary (no face " + (decrease ? "above" : "below") + " to move to)", pent);
  const FaceId nb = decrease ? mesh.connections[kn].to : mesh.connections[kn].from;
  const CodeFace* nc = lib.find_code(mesh.faces[nb].code);
  if (!nc || nc->family != "quad" || nc->key.rfind("knit-", 0) != 0)
    return refuse(what, "face " + face_name(mesh, nb) + " " + (decrease ? "above" : "below") + " it is not a knit face", nb);
  if (nc->yarn != pc.yarn) return refuse(what, "face " + face_name(mesh, nb) + " runs the other way from face " + face_name(mesh, pent), nb);
  const CodeFace* quad = lib.find_code("knit-" + side_of(pc));
  const CodeFace* npent = lib.find_code(std::string(family) + "-" + side_of(*nc));
  if (!quad || !npent) return refuse(what, "the face library lacks knit-" + side_of(pc) + " or " + family + "-" + side_of(*nc));
  const int ey_out = find_edge(pc, EdgeDir::Out, EdgeType::Yarn);
  const int ky = ix.at(pent, static_cast<std::uint32_t>(ey_out));
  if (ky < 0) return refuse(what, "face " + face_name(mesh, pent) + " passes no yarn on", pent);

  StitchMesh out = mesh;
  const FaceId k = static_cast<FaceId>(out.faces.size());
  // Geometry: the pentagon's two halves (in yarn order) and the neighbour widened.
  const GeometryFace* gp = lib.find_geometry(mesh.faces[pent].geometry);
  const GeometryFace* gn = lib.find_geometry(mesh.faces[nb].geometry);
  const GeometryFace* gq = lib.find_geometry(quad->geometry);
  const GeometryFace* gnp = lib.find_geometry(npent->geometry);
  Face kf = mesh.faces[pent];
  kf.code = quad->key;
  kf.geometry = quad->geometry;
  kf.stitches.clear();
  if (gp && gq && gn && gnp) {
    const Affine fp = fit_frame(mesh.faces[pent], *gp), fn = fit_frame(mesh.faces[nb], *gn);
    const bool left = pc.yarn == YarnDir::Left;  // a leftwards yarn meets the right half first
    out.faces[pent].vertices = place_in(fp, *gq, left ? 0.5 : -0.5, 1.0);
    kf.vertices = place_in(fp, *gq, left ? -0.5 : 0.5, 1.0);
    out.faces[nb].vertices = place_in(fn, *gnp, 0.25, 0.5);
  }
  out.faces.push_back(std::move(kf));
  // Connections: first retype the two faces (by role), then split.
  remap_edges(out.connections, nb, *nc, *npent);
  const auto n_twos = loop_edges_in_slot_order(*npent, two == EdgeDir::In ? EdgeDir::In : EdgeDir::Out);
  std::vector<Connection> conns;
  const int q_loop_two = find_edge(*quad, two, EdgeType::Loop), q_loop_one = find_edge(*quad, one, EdgeType::Loop);
  const std::uint32_t q_yin = static_cast<std::uint32_t>(find_edge(*quad, EdgeDir::In, EdgeType::Yarn));
  const std::uint32_t q_yout = static_cast<std::uint32_t>(find_edge(*quad, EdgeDir::Out, EdgeType::Yarn));
  for (std::size_t c = 0; c < out.connections.size(); ++c) {
    Connection x = out.connections[c];
    if (x.from == pent || x.to == pent) {
      const std::uint32_t e = x.from == pent ? x.from_edge : x.to_edge;
      const CodeEdge& pe = pc.edges[e];
      if (pe.type == EdgeType::Yarn && pe.dir == EdgeDir::In) x.to_edge = q_yin;
      else if (pe.type == EdgeType::Yarn) x = {k, q_yout, x.to, x.to_edge};  // the new face passes the yarn on
      else if (e == twos[0]) (two == EdgeDir::In ? x.to_edge : x.from_edge) = static_cast<std::uint32_t>(q_loop_two);
      else if (e == twos[1]) {
        if (two == EdgeDir::In) x = {x.from, x.from_edge, k, static_cast<std::uint32_t>(q_loop_two)};
        else x = {k, static_cast<std::uint32_t>(q_loop_two), x.to, x.to_edge};
      } else if (e == ones[0]) continue;  // rebuilt below
    }
    conns.push_back(x);
  }
  conns.push_back({pent, q_yout, k, q_yin});
  // The two quads' single loops go to (come from) the neighbour's two slots.
  if (decrease) {
    conns.push_back({pent, static_cast<std::uint32_t>(q_loop_one), nb, n_twos[0]});
    conns.push_back({k, static_cast<std::uint32_t>(q_loop_one), nb, n_twos[1]});
  } else {
    conns.push_back({nb, n_twos[0], pent, static_cast<std::uint32_t>(q_loop_one)});
    conns.push_back({nb, n_twos[1], k, static_cast<std::uint32_t>(q_loop_one)});
  }
  out.connections = std::move(conns);
  out.faces[pent].code = quad->key;
  out.faces[pent].geometry = quad->geometry;
  out.faces[nb].code = npent->key;
  out.faces[nb].geometry = npent->geometry;
  auto origin = identity_origin(mesh.faces.size());
  origin.push_back(-1);
  return legal(std::move(out), lib, what, origin, {pent, nb, k});
}

}  // namespace

Expected<StitchMesh> move_decrease_up(const StitchMesh& mesh, const FaceLibrary& lib, FaceId decrease) {
  return move_pentagon(mesh, lib, decrease, "move-decrease-up", "decrease");
}

Expected<StitchMesh> move_increase_down(const StitchMesh& mesh, const FaceLibrary& lib, FaceId increase) {
  return move_pentagon(mesh, lib, increase, "move-increase-down", "increase");
}

namespace {

// Where an edge of a face goes when the face changes code: (face, edge) to
// (to_face, to_edge).
struct EdgeMove {
  FaceId face;
  std::uint32_t edge;
  FaceId to_face;
  std::uint32_t to_edge;
};

// The edge of `to` with the role edge e has in `from`: yarn edges by
// direction, loop edges by direction and slot order.
std::uint32_t same_role(const CodeFace& from, const CodeFace& to, std::uint32_t e) {
  const CodeEdge& x = from.edges[e];
  if (x.type == EdgeType::Yarn) return static_cast<std::uint32_t>(find_edge(to, x.dir, x.type));
  const auto os = loop_edges_in_slot_order(from, x.dir), ns = loop_edges_in_slot_order(to, x.dir);
  for (std::size_t k = 0; k < os.size(); ++k)
    if (os[k] == e) return k < ns.size() ? ns[k] : 0xffffffffu;
  return 0xffffffffu;
}

// Applies the moves to both ends of every connection (each end moves once).
void move_ends(std::vector<Connection>& conns, const std::vector<EdgeMove>& moves) {
  for (Connection& c : conns) {
    bool from_done = false, to_done = false;
    for (const EdgeMove& m : moves) {
      if (!from_done && c.from == m.face && c.from_edge == m.edge) {
        c.from = m.to_face, c.from_edge = m.to_edge, from_done = true;
      } else if (!to_done && c.to == m.face && c.to_edge == m.edge) {
        c.to = m.to_face, c.to_edge = m.to_edge, to_done = true;
      }
    }
  }
}

// Every edge of `f` (code `from`) re-pointed by role onto code `to`, except
// the edges listed in `skip`.
void remap_by_role(std::vector<EdgeMove>& moves, FaceId f, const CodeFace& from, const CodeFace& to,
                   std::initializer_list<std::uint32_t> skip) {
  for (std::uint32_t e = 0; e < from.edges.size(); ++e) {
    if (from.edges[e].type == EdgeType::None || std::find(skip.begin(), skip.end(), e) != skip.end()) continue;
    moves.push_back({f, e, f, same_role(from, to, e)});
  }
}

// Redraws face f of `out` with code face `c`: its new template, shifted by
// `shift` stitch widths, in the frame fitted to its old polygon.
void redraw(StitchMesh& out, const StitchMesh& mesh, const FaceLibrary& lib, FaceId f, const CodeFace& c, double shift) {
  const GeometryFace* g0 = lib.find_geometry(mesh.faces[f].geometry);
  const GeometryFace* g1 = lib.find_geometry(c.geometry);
  out.faces[f].code = c.key;
  out.faces[f].geometry = c.geometry;
  if (g0 && g1) out.faces[f].vertices = place_in(fit_frame(mesh.faces[f], *g0), *g1, shift, 1.0);
}

// The frame of a face spanning faces a and b (b after a in the template's u
// direction, both one stitch wide in their own frames), for a template whose
// u runs from u0 to u1.
Affine spanning(const Affine& a, const Affine& b, double u0, double u1) {
  Affine s;
  for (int c = 0; c < 3; ++c) {
    const double start = a.o[c], end = b.o[c] + b.u[c];
    s.u[c] = (end - start) / (u1 - u0);
    s.o[c] = start - u0 * s.u[c];
    s.v[c] = 0.5 * (a.v[c] + b.v[c]);
  }
  return s;
}

}  // namespace

Expected<StitchMesh> slide_pentagon(const StitchMesh& mesh, const FaceLibrary& lib, FaceId pent, int step) {
  constexpr std::string_view what = "slide-pentagon";
  if (auto bad = unsound(mesh, lib, what)) return *bad;
  if (step != 1 && step != -1) return refuse(what, "step must be +1 (along the yarn) or -1 (back along it)");
  auto cp = code_of(mesh, lib, pent, what);
  if (!cp) return cp.error();
  const CodeFace& pc = **cp;
  if (pc.family != "increase" && pc.family != "decrease")
    return refuse(what, "face " + face_name(mesh, pent) + " is not an increase or a decrease", pent);
  const bool decrease = pc.family == "decrease";
  const EdgeIndex ix(mesh, lib);
  const std::int64_t nbi = step > 0 ? yarn_next(mesh, lib, ix, pent) : yarn_prev(mesh, lib, ix, pent);
  const CodeFace* nc = nbi >= 0 ? lib.find_code(mesh.faces[nbi].code) : nullptr;
  if (!nc || nc->family != "quad" || nc->key.rfind("knit-", 0) != 0)
    return refuse(what,
                  "the face " + std::string(step > 0 ? "after" : "before") + " face " + face_name(mesh, pent) +
                      " along its yarn is " +
                      (nbi >= 0 ? "not a knit face: " + face_name(mesh, static_cast<FaceId>(nbi)) : std::string("missing")),
                  nbi >= 0 ? nbi : static_cast<std::int64_t>(pent));
  const FaceId nb = static_cast<FaceId>(nbi);
  if (nc->yarn != pc.yarn) return refuse(what, "face " + face_name(mesh, nb) + " runs the other way", nb);
  const CodeFace* quad = lib.find_code("knit-" + side_of(pc));
  const CodeFace* npent = lib.find_code(pc.family + "-" + side_of(pc));
  if (!quad || !npent) return refuse(what, "the face library lacks knit-" + side_of(pc) + " or " + pc.family + "-" + side_of(pc));
  const EdgeDir two = decrease ? EdgeDir::In : EdgeDir::Out;
  const auto twos = loop_edges_in_slot_order(pc, two);
  const auto nb_loop = loop_edges_in_slot_order(*nc, two);
  const auto n_twos = loop_edges_in_slot_order(*npent, two);
  const auto q_loop = loop_edges_in_slot_order(*quad, two);
  if (twos.size() != 2 || n_twos.size() != 2 || nb_loop.size() != 1 || q_loop.size() != 1)
    return refuse(what, "face " + face_name(mesh, pent) + " is not a pentagon with two loops on one side", pent);
  // The loop nearer the neighbour goes over to it. The yarn meets loops in
  // slot order, so seen from after the pentagon the moved loop comes first.
  const std::uint32_t moving = step > 0 ? twos[1] : twos[0], keeping = step > 0 ? twos[0] : twos[1];
  std::vector<EdgeMove> moves = {{pent, moving, nb, step > 0 ? n_twos[0] : n_twos[1]},
                                 {pent, keeping, pent, q_loop[0]},
                                 {nb, nb_loop[0], nb, step > 0 ? n_twos[1] : n_twos[0]}};
  remap_by_role(moves, pent, pc, *quad, {moving, keeping});
  remap_by_role(moves, nb, *nc, *npent, {nb_loop[0]});
  StitchMesh out = mesh;
  move_ends(out.connections, moves);
  // The quad keeps the pentagon's far half, the new pentagon spans its near
  // half and the neighbour (a leftwards yarn runs against the template's u).
  const double shift = (pc.yarn == YarnDir::Left) != (step < 0) ? 0.5 : -0.5;
  redraw(out, mesh, lib, pent, *quad, shift);
  redraw(out, mesh, lib, nb, *npent, shift);
  return legal(std::move(out), lib, what, identity_origin(mesh.faces.size()), {pent, nb});
}

Expected<StitchMesh> eliminate_pentagon(const StitchMesh& mesh, const FaceLibrary& lib, FaceId pent) {
  constexpr std::string_view what = "eliminate-pentagon";
  if (auto bad = unsound(mesh, lib, what)) return *bad;
  auto cp = code_of(mesh, lib, pent, what);
  if (!cp) return cp.error();
  const CodeFace& pc = **cp;
  if (pc.family != "increase" && pc.family != "decrease")
    return refuse(what, "face " + face_name(mesh, pent) + " is not an increase or a decrease", pent);
  const bool decrease = pc.family == "decrease";
  const EdgeIndex ix(mesh, lib);
  const EdgeDir two = decrease ? EdgeDir::In : EdgeDir::Out, one = decrease ? EdgeDir::Out : EdgeDir::In;
  const auto twos = loop_edges_in_slot_order(pc, two), ones = loop_edges_in_slot_order(pc, one);
  if (twos.size() != 2 || ones.size() != 1)
    return refuse(what, "face " + face_name(mesh, pent) + " is not a pentagon with two loops on one side", pent);
  const int single = ix.at(pent, ones[0]);
  // The boundary: nothing above a decrease; a cast-on (the fabric's first
  // course) below an increase.
  std::int64_t cast = -1;
  const CodeFace* cc = nullptr;
  if (decrease) {
    if (single >= 0)
      return refuse(what, "decrease " + face_name(mesh, pent) + " is not at the top boundary (face " +
                              face_name(mesh, mesh.connections[single].to) + " uses its loop; move it up with S5 first)",
                    pent);
  } else {
    if (single >= 0) cast = mesh.connections[single].from;
    cc = cast >= 0 ? lib.find_code(mesh.faces[cast].code) : nullptr;
    if (!cc || cc->family != "cast-on")
      return refuse(what, "increase " + face_name(mesh, pent) + " is not at the bottom boundary (its loop comes from " +
                              (cast >= 0 ? "face " + face_name(mesh, static_cast<FaceId>(cast)) : std::string("nowhere")) +
                              ", not a cast-on; move it down with S1 first)",
                    pent);
  }
  const CodeFace* quad = lib.find_code("knit-" + side_of(pc));
  if (!quad) return refuse(what, "the face library lacks knit-" + side_of(pc));
  const std::uint32_t p_yout = static_cast<std::uint32_t>(find_edge(pc, EdgeDir::Out, EdgeType::Yarn));
  if (ix.at(pent, p_yout) < 0) return refuse(what, "face " + face_name(mesh, pent) + " passes no yarn on", pent);
  const auto q_two = loop_edges_in_slot_order(*quad, two), q_one = loop_edges_in_slot_order(*quad, one);
  const std::uint32_t q_yin = static_cast<std::uint32_t>(find_edge(*quad, EdgeDir::In, EdgeType::Yarn));
  const std::uint32_t q_yout = static_cast<std::uint32_t>(find_edge(*quad, EdgeDir::Out, EdgeType::Yarn));

  StitchMesh out = mesh;
  const FaceId k = static_cast<FaceId>(out.faces.size());  // the second stitch, after pent along its yarn
  Face kf = mesh.faces[pent];
  kf.stitches.clear();
  out.faces.push_back(kf);
  // pent keeps the first loop, k takes the second and passes the yarn on.
  std::vector<EdgeMove> moves = {{pent, twos[0], pent, q_two[0]}, {pent, twos[1], k, q_two[0]}, {pent, p_yout, k, q_yout}};
  remap_by_role(moves, pent, pc, *quad, {twos[0], twos[1], p_yout});
  move_ends(out.connections, moves);
  out.connections.push_back({pent, q_yout, k, q_yin});
  std::vector<FaceId> focus = {pent, k};
  if (!decrease) {
    // A new cast-on after the old one along the cast-on yarn feeds k.
    const FaceId c = static_cast<FaceId>(cast), c2 = static_cast<FaceId>(out.faces.size());
    const std::uint32_t c_yout = static_cast<std::uint32_t>(find_edge(*cc, EdgeDir::Out, EdgeType::Yarn));
    const std::uint32_t c_yin = static_cast<std::uint32_t>(find_edge(*cc, EdgeDir::In, EdgeType::Yarn));
    if (ix.at(c, c_yout) < 0) return refuse(what, "cast-on " + face_name(mesh, c) + " passes no yarn on", c);
    Face cf = mesh.faces[c];
    cf.stitches.clear();
    out.faces.push_back(cf);
    const std::uint32_t c_loop = loop_edges_in_slot_order(*cc, EdgeDir::Out)[0];
    move_ends(out.connections, {{c, c_yout, c2, c_yout}});
    out.connections.push_back({c, c_yout, c2, c_yin});
    out.connections.push_back({c2, c_loop, k, q_one[0]});
    if (const GeometryFace* gc = lib.find_geometry(mesh.faces[c].geometry)) {
      const Affine fc = fit_frame(mesh.faces[c], *gc);
      const bool left = cc->yarn == YarnDir::Left;
      out.faces[c].vertices = place_in(fc, *gc, left ? 0.5 : -0.5, 1.0);
      out.faces[c2].vertices = place_in(fc, *gc, left ? -0.5 : 0.5, 1.0);
    }
    focus.push_back(c2);
  }
  // The pentagon's place split in two quads in yarn order.
  const GeometryFace* gp = lib.find_geometry(mesh.faces[pent].geometry);
  const GeometryFace* gq = lib.find_geometry(quad->geometry);
  out.faces[pent].code = out.faces[k].code = quad->key;
  out.faces[pent].geometry = out.faces[k].geometry = quad->geometry;
  if (gp && gq) {
    const Affine fp = fit_frame(mesh.faces[pent], *gp);
    const bool left = pc.yarn == YarnDir::Left;
    out.faces[pent].vertices = place_in(fp, *gq, left ? 0.5 : -0.5, 1.0);
    out.faces[k].vertices = place_in(fp, *gq, left ? -0.5 : 0.5, 1.0);
  }
  auto origin = identity_origin(mesh.faces.size());
  origin.resize(out.faces.size(), -1);
  return legal(std::move(out), lib, what, origin, focus);
}

Expected<StitchMesh> introduce_pentagon(const StitchMesh& mesh, const FaceLibrary& lib, FaceId face,
                                        std::string_view family) {
  constexpr std::string_view what = "introduce-pentagon";
  if (auto bad = unsound(mesh, lib, what)) return *bad;
  if (family != "increase" && family != "decrease") return refuse(what, "family must be increase or decrease");
  const bool decrease = family == "decrease";
  auto cp = code_of(mesh, lib, face, what);
  if (!cp) return cp.error();
  const CodeFace& fc = **cp;
  const EdgeIndex ix(mesh, lib);
  const std::int64_t nxi = yarn_next(mesh, lib, ix, face);
  const CodeFace* nc = nxi >= 0 ? lib.find_code(mesh.faces[nxi].code) : nullptr;
  auto is_knit = [](const CodeFace* c) { return c && c->family == "quad" && c->key.rfind("knit-", 0) == 0; };
  if (!is_knit(&fc) || !is_knit(nc) || nc->yarn != fc.yarn)
    return refuse(what, "face " + face_name(mesh, face) + " and the next face along its yarn must both be knit faces", face);
  const FaceId nx = static_cast<FaceId>(nxi);
  const CodeFace* pent = lib.find_code(std::string(family) + "-" + side_of(fc));
  if (!pent) return refuse(what, "the face library lacks " + std::string(family) + "-" + side_of(fc));
  const EdgeDir two = decrease ? EdgeDir::In : EdgeDir::Out, one = decrease ? EdgeDir::Out : EdgeDir::In;
  const std::uint32_t f_two = loop_edges_in_slot_order(fc, two)[0], n_two = loop_edges_in_slot_order(*nc, two)[0];
  const std::uint32_t f_one = loop_edges_in_slot_order(fc, one)[0], n_one = loop_edges_in_slot_order(*nc, one)[0];
  const auto p_twos = loop_edges_in_slot_order(*pent, two);
  std::set<FaceId> gone = {nx};
  // The boundary the two stitches sit on: free loops above (a decrease
  // joins them), or two cast-ons one after the other below (an increase
  // grows one loop into both).
  std::int64_t c1 = -1, c2 = -1;
  if (decrease) {
    if (ix.at(face, f_one) >= 0 || ix.at(nx, n_one) >= 0)
      return refuse(what, "faces " + face_name(mesh, face) + " and " + face_name(mesh, nx) +
                              " are not at the top boundary (a face above uses their loops)", face);
  } else {
    const int a = ix.at(face, f_one), b = ix.at(nx, n_one);
    if (a >= 0) c1 = mesh.connections[a].from;
    if (b >= 0) c2 = mesh.connections[b].from;
    const CodeFace* k1 = c1 >= 0 ? lib.find_code(mesh.faces[c1].code) : nullptr;
    const CodeFace* k2 = c2 >= 0 ? lib.find_code(mesh.faces[c2].code) : nullptr;
    if (!k1 || !k2 || k1->family != "cast-on" || k2->family != "cast-on" ||
        yarn_next(mesh, lib, ix, static_cast<FaceId>(c1)) != c2)
      return refuse(what, "faces " + face_name(mesh, face) + " and " + face_name(mesh, nx) +
                              " do not sit on two cast-ons one after the other (the bottom boundary)", face);
    gone.insert(static_cast<FaceId>(c2));
  }
  StitchMesh out = mesh;
  std::vector<EdgeMove> moves = {{face, f_two, face, p_twos[0]}, {nx, n_two, face, p_twos[1]}};
  remap_by_role(moves, face, fc, *pent, {f_two});
  move_ends(out.connections, moves);
  // The yarn goes on from face to what followed nx; likewise past the dropped cast-on.
  auto bridge = [&](FaceId a, const CodeFace& a_code, FaceId b, const CodeFace& b_code) {
    const int on = ix.at(b, static_cast<std::uint32_t>(find_edge(b_code, EdgeDir::Out, EdgeType::Yarn)));
    if (on < 0) return;
    out.connections.push_back({a, static_cast<std::uint32_t>(find_edge(a_code, EdgeDir::Out, EdgeType::Yarn)),
                               mesh.connections[on].to, mesh.connections[on].to_edge});
  };
  bridge(face, *pent, nx, *nc);
  const CodeFace* cast = decrease ? nullptr : lib.find_code(mesh.faces[c2].code);
  if (cast) bridge(static_cast<FaceId>(c1), *cast, static_cast<FaceId>(c2), *cast);
  // The merged stitch (and cast-on) spans both places, in yarn order.
  const GeometryFace* g1 = lib.find_geometry(mesh.faces[face].geometry);
  const GeometryFace* gn = lib.find_geometry(mesh.faces[nx].geometry);
  const GeometryFace* gp = lib.find_geometry(pent->geometry);
  const bool left = fc.yarn == YarnDir::Left;
  out.faces[face].code = pent->key;
  out.faces[face].geometry = pent->geometry;
  if (g1 && gn && gp) {
    const Affine f1 = fit_frame(mesh.faces[face], *g1), f2 = fit_frame(mesh.faces[nx], *gn);
    out.faces[face].vertices = place_in(left ? spanning(f2, f1, -0.5, 1.5) : spanning(f1, f2, -0.5, 1.5), *gp, 0.0, 1.0);
  }
  if (cast) {
    const FaceId a = static_cast<FaceId>(c1), b = static_cast<FaceId>(c2);
    if (const GeometryFace* gc = lib.find_geometry(mesh.faces[a].geometry)) {
      const Affine fa = fit_frame(mesh.faces[a], *gc), fb = fit_frame(mesh.faces[b], *gc);
      const bool cleft = cast->yarn == YarnDir::Left;
      out.faces[a].vertices = place_in(cleft ? spanning(fb, fa, 0.0, 1.0) : spanning(fa, fb, 0.0, 1.0), *gc, 0.0, 1.0);
    }
  }
  auto origin = identity_origin(mesh.faces.size());
  StitchMesh erased = erase_faces(out, gone, origin);
  return legal(std::move(erased), lib, what, origin, {});
}

Expected<StitchMesh> extend_row(const StitchMesh& mesh, const FaceLibrary& lib, std::span<const FaceId> faces) {
  constexpr std::string_view what = "extend-row";
  if (auto bad = unsound(mesh, lib, what)) return *bad;
  if (faces.empty()) return refuse(what, "no faces given");
  const EdgeIndex ix(mesh, lib);
  YarnDir dir = YarnDir::None;
  for (FaceId f : faces) {
    auto c = code_of(mesh, lib, f, what);
    if (!c) return c.error();
    if (std::count(faces.begin(), faces.end(), f) > 1) return refuse(what, "face " + face_name(mesh, f) + " is given twice", f);
    const auto outs = loop_edges_in_slot_order(**c, EdgeDir::Out);
    if (outs.size() != 1) return refuse(what, "face " + face_name(mesh, f) + " does not have exactly one loop-out edge", f);
    if (ix.at(f, outs[0]) >= 0) return refuse(what, "the loop of face " + face_name(mesh, f) + " is already used (the row must go on top)", f);
    if ((*c)->yarn == YarnDir::None || (dir != YarnDir::None && (*c)->yarn != dir))
      return refuse(what, "face " + face_name(mesh, f) + " is not a stitch running the same way as the others", f);
    dir = (*c)->yarn;
  }
  // Yarn order of the faces; they must be consecutive.
  std::set<FaceId> rest(faces.begin(), faces.end());
  FaceId first = faces[0];
  for (std::size_t guard = 0; guard < faces.size(); ++guard) {
    const std::int64_t p = yarn_prev(mesh, lib, ix, first);
    if (p < 0 || !rest.count(static_cast<FaceId>(p)) || static_cast<FaceId>(p) == faces[0]) break;
    first = static_cast<FaceId>(p);
  }
  std::vector<FaceId> along{first};
  while (along.size() < faces.size()) {
    const std::int64_t q = yarn_next(mesh, lib, ix, along.back());
    if (q < 0 || !rest.count(static_cast<FaceId>(q)) || std::find(along.begin(), along.end(), static_cast<FaceId>(q)) != along.end())
      return refuse(what, "the faces are not consecutive along one yarn (face " + face_name(mesh, along.back()) +
                              " is not followed by another of them)", along.back());
    along.push_back(static_cast<FaceId>(q));
  }
  const std::string side = dir == YarnDir::Left ? "l" : "r";
  const CodeFace* knit = lib.find_code("knit-" + side);
  const CodeFace* tin = lib.find_code("yarn-in-" + side);
  const CodeFace* tout = lib.find_code("yarn-out-" + side);
  if (!knit || !tin || !tout) return refuse(what, "the face library lacks knit-" + side + ", yarn-in-" + side + " or yarn-out-" + side);
  const GeometryFace* gk = lib.find_geometry(knit->geometry);
  StitchMesh out = mesh;
  std::uint32_t yarn = 0;
  for (const Face& f : mesh.faces) yarn = std::max(yarn, f.yarn);
  ++yarn;
  const std::uint32_t k_in = static_cast<std::uint32_t>(find_edge(*knit, EdgeDir::In, EdgeType::Yarn));
  const std::uint32_t k_out = static_cast<std::uint32_t>(find_edge(*knit, EdgeDir::Out, EdgeType::Yarn));
  const std::uint32_t k_loop = static_cast<std::uint32_t>(find_edge(*knit, EdgeDir::In, EdgeType::Loop));
  std::vector<FaceId> row;
  for (FaceId f : along) {
    Face k;
    k.code = knit->key;
    k.geometry = knit->geometry;
    k.layer = mesh.faces[f].layer;
    k.yarn = yarn;
    const GeometryFace* g = lib.find_geometry(mesh.faces[f].geometry);
    if (g && gk) {
      k.vertices = place_above(mesh.faces[f], *g, *gk);
    } else {
      k.vertices.assign(knit->edges.size(), {std::nan(""), std::nan(""), std::nan("")});
    }
    const CodeFace* c = lib.find_code(mesh.faces[f].code);
    const FaceId id = static_cast<FaceId>(out.faces.size());
    out.faces.push_back(std::move(k));
    out.connections.push_back({f, loop_edges_in_slot_order(*c, EdgeDir::Out)[0], id, k_loop});
    if (!row.empty()) out.connections.push_back({row.back(), k_out, id, k_in});
    row.push_back(id);
  }
  const auto [ti, ei] = add_yarn_triangle(out, out.faces[row.front()], k_in, *tin, yarn);
  out.connections.push_back({ti, ei, row.front(), k_in});
  const auto [to, eo] = add_yarn_triangle(out, out.faces[row.back()], k_out, *tout, yarn);
  out.connections.push_back({row.back(), k_out, to, eo});
  auto origin = identity_origin(mesh.faces.size());
  origin.resize(out.faces.size(), -1);
  return legal(std::move(out), lib, what, origin, row);
}

Expected<StitchMesh> contract_row(const StitchMesh& mesh, const FaceLibrary& lib, FaceId face) {
  constexpr std::string_view what = "contract-row";
  if (auto bad = unsound(mesh, lib, what)) return *bad;
  const EdgeIndex ix(mesh, lib);
  auto run = yarn_through(mesh, lib, ix, face, what);
  if (!run) return run.error();
  for (FaceId f : *run) {
    const CodeFace* c = lib.find_code(mesh.faces[f].code);
    for (std::uint32_t e = 0; e < c->edges.size(); ++e) {
      if (c->edges[e].type != EdgeType::Loop || c->edges[e].dir != EdgeDir::Out) continue;
      const int k = ix.at(f, e);
      if (k >= 0)
        return refuse(what, "face " + face_name(mesh, f) + " of the yarn holds a loop face " + face_name(mesh, mesh.connections[k].to) +
                                " uses (only a row with nothing above it can be removed)", f);
    }
  }
  std::vector<std::int64_t> origin;
  StitchMesh out = erase_faces(mesh, std::set<FaceId>(run->begin(), run->end()), origin);
  return legal(std::move(out), lib, what, origin);
}

Expected<StitchMesh> move_yarn_break(const StitchMesh& mesh, const FaceLibrary& lib, FaceId from, FaceId to, int by) {
  constexpr std::string_view what = "move-yarn-break";
  if (auto bad = unsound(mesh, lib, what)) return *bad;
  if (by == 0 || by < -1000000 || by > 1000000) return refuse(what, "\"by\" must be a non-zero number of faces (at most a million)");
  auto c = code_of(mesh, lib, from, what);
  if (!c) return c.error();
  // The last stitch before the break, named in the input's numbering.
  const EdgeIndex ix(mesh, lib);
  FaceId a = from;
  if ((*c)->family == "yarn-out") {
    const std::int64_t p = yarn_prev(mesh, lib, ix, from);
    if (p < 0) return refuse(what, "face " + face_name(mesh, from) + " ends no yarn", from);
    a = static_cast<FaceId>(p);
  }
  auto glued = glue_yarn(mesh, lib, from, to);
  if (!glued) return refuse(what, glued.error().message, glued.error().where.face);
  // glue_yarn deletes the two triangles: faces after them move down.
  std::int64_t t_out = yarn_next(mesh, lib, ix, a), t_in = -1;
  {
    auto ct = lib.find_code(mesh.faces[to].code);
    t_in = ct && ct->family == "yarn-in" ? static_cast<std::int64_t>(to) : yarn_prev(mesh, lib, ix, to);
  }
  auto renum = [&](FaceId f) {
    FaceId r = f;
    if (static_cast<std::int64_t>(f) > t_out) --r;
    if (static_cast<std::int64_t>(f) > t_in) --r;
    return r;
  };
  const EdgeIndex gx(*glued, lib);
  std::int64_t at = renum(a);
  for (int k = 0; k < std::abs(by) && at >= 0; ++k)
    at = by > 0 ? yarn_next(*glued, lib, gx, static_cast<FaceId>(at)) : yarn_prev(*glued, lib, gx, static_cast<FaceId>(at));
  if (at < 0) return refuse(what, "the joined yarn is shorter than " + std::to_string(std::abs(by)) + " faces that way", from);
  auto cut = cut_yarn(*glued, lib, static_cast<FaceId>(at));
  if (!cut) return refuse(what, cut.error().message, -1);
  return cut;
}

namespace {

// One step of move_yarn_end on the triangle `tri` (a yarn-in or yarn-out
// face): `grow` knits one more stitch at that end on the next free loop,
// else the end stitch is taken out. Returns the mesh and the triangle's new
// number. Not checked for legality (the caller checks once at the end).
//
// `splice` (Y3, between two rows): the loops are in use. Growing knits the
// new stitch through the next loop and the face that used that loop is knit
// through the new stitch's instead (its column gains a stitch); shrinking
// takes out an end stitch whose loop is in use, and the loop it was knit
// through goes on to that face.
Expected<std::pair<StitchMesh, FaceId>> yarn_end_step(const StitchMesh& mesh, const FaceLibrary& lib, FaceId tri,
                                                      bool grow, bool splice, std::string_view what) {
  const EdgeIndex ix(mesh, lib);
  const CodeFace* tc = lib.find_code(mesh.faces[tri].code);
  const bool end = tc->family == "yarn-out";
  const std::int64_t si = end ? yarn_prev(mesh, lib, ix, tri) : yarn_next(mesh, lib, ix, tri);
  if (si < 0) return refuse(what, "triangle " + face_name(mesh, tri) + " is attached to no stitch", tri);
  const FaceId s = static_cast<FaceId>(si);
  const CodeFace* sc = lib.find_code(mesh.faces[s].code);
  auto plain = [](const CodeFace* c) { return c && c->family == "quad"; };
  if (!plain(sc))
    return refuse(what, "the stitch at the yarn's " + std::string(end ? "end" : "start") + ", face " + face_name(mesh, s) +
                            ", is not a plain stitch (knit, purl, tuck or miss)", s);
  const std::uint32_t s_in = loop_edges_in_slot_order(*sc, EdgeDir::In)[0];
  const std::uint32_t s_out = loop_edges_in_slot_order(*sc, EdgeDir::Out)[0];
  const std::uint32_t s_yin = static_cast<std::uint32_t>(find_edge(*sc, EdgeDir::In, EdgeType::Yarn));
  const std::uint32_t s_yout = static_cast<std::uint32_t>(find_edge(*sc, EdgeDir::Out, EdgeType::Yarn));
  const std::uint32_t t_edge = static_cast<std::uint32_t>(find_edge(*tc, end ? EdgeDir::In : EdgeDir::Out, EdgeType::Yarn));
  if (!grow) {
    // Take the end stitch out: nothing may hang on its loop (Y4), or what
    // hangs on it goes on to the loop it was knit through (Y3); the loop it
    // was knit through becomes free again (Y4).
    const int up = ix.at(s, s_out);
    if (!splice && up >= 0)
      return refuse(what, "face " + face_name(mesh, s) + " cannot be taken out: face " +
                              face_name(mesh, mesh.connections[up].to) + " uses its loop", s);
    const int down = ix.at(s, s_in);
    if (splice && (up < 0 || down < 0))
      return refuse(what, "face " + face_name(mesh, s) + " is not between two rows (its loop is " +
                              (up < 0 ? "free" : "knit through no loop") + "; move-yarn-end zips along the top)", s);
    const std::int64_t pi = end ? yarn_prev(mesh, lib, ix, s) : yarn_next(mesh, lib, ix, s);
    const CodeFace* pc = pi >= 0 ? lib.find_code(mesh.faces[pi].code) : nullptr;
    if (!pc || pc->family == "yarn-in" || pc->family == "yarn-out")
      return refuse(what, "face " + face_name(mesh, s) + " is the yarn's only stitch (remove the whole yarn with " +
                              (splice ? "extract-yarn" : "contract-row") + ")", s);
    const FaceId p = static_cast<FaceId>(pi);
    StitchMesh out = mesh;
    if (splice)
      out.connections.push_back({mesh.connections[down].from, mesh.connections[down].from_edge, mesh.connections[up].to,
                                 mesh.connections[up].to_edge});
    if (end) out.connections.push_back({p, static_cast<std::uint32_t>(find_edge(*pc, EdgeDir::Out, EdgeType::Yarn)), tri, t_edge});
    else out.connections.push_back({tri, t_edge, p, static_cast<std::uint32_t>(find_edge(*pc, EdgeDir::In, EdgeType::Yarn))});
    // The triangle moves onto the new end stitch.
    out.faces[tri].vertices = attach_triangle(out.faces[p], end ? find_edge(*pc, EdgeDir::Out, EdgeType::Yarn)
                                                                : find_edge(*pc, EdgeDir::In, EdgeType::Yarn),
                                              t_edge);
    std::vector<std::int64_t> origin;
    StitchMesh erased = erase_faces(out, {s}, origin);
    return std::pair<StitchMesh, FaceId>{std::move(erased), tri > s ? tri - 1 : tri};
  }
  // Grow: the loop after (before) the one the end stitch was knit through,
  // along the yarn that made those loops, must be free.
  const int below = ix.at(s, s_in);
  if (below < 0) return refuse(what, "face " + face_name(mesh, s) + " is knit through no loop (nothing to go on from)", s);
  const FaceId x = mesh.connections[below].from;
  const std::int64_t xni = loop_beyond(mesh, lib, ix, x, *sc, end);
  const CodeFace* xc = xni >= 0 ? lib.find_code(mesh.faces[xni].code) : nullptr;
  const auto xouts = xc ? loop_edges_in_slot_order(*xc, EdgeDir::Out) : std::vector<std::uint32_t>{};
  const int used = xouts.size() == 1 ? ix.at(static_cast<FaceId>(xni), xouts[0]) : -1;
  if (xouts.size() != 1 || (!splice && used >= 0) || (splice && used < 0))
    return refuse(what, "no " + std::string(splice ? "loop in use" : "free loop") + " " + (end ? "after" : "before") +
                            " the one face " + face_name(mesh, s) + " is knit through (face " + face_name(mesh, x) +
                            "'s neighbour along its yarn)", s);
  const FaceId xn = static_cast<FaceId>(xni);
  StitchMesh out = mesh;
  const FaceId n = static_cast<FaceId>(out.faces.size());
  Face nf;
  nf.code = sc->key.rfind("knit-", 0) == 0 ? sc->key : "knit-" + side_of(*sc);
  const CodeFace* nc = lib.find_code(nf.code);
  if (!nc) return refuse(what, "the face library lacks " + nf.code);
  nf.geometry = nc->geometry;
  nf.layer = mesh.faces[s].layer;
  nf.yarn = mesh.faces[s].yarn;
  const GeometryFace* gx = lib.find_geometry(mesh.faces[xn].geometry);
  const GeometryFace* gn = lib.find_geometry(nc->geometry);
  if (gx && gn) {
    nf.vertices = place_above(mesh.faces[xn], *gx, *gn);
  } else {
    nf.vertices = mesh.faces[s].vertices;
  }
  out.faces.push_back(std::move(nf));
  const std::uint32_t n_yin = static_cast<std::uint32_t>(find_edge(*nc, EdgeDir::In, EdgeType::Yarn));
  const std::uint32_t n_yout = static_cast<std::uint32_t>(find_edge(*nc, EdgeDir::Out, EdgeType::Yarn));
  // s -> n -> triangle at the end; triangle -> n -> s at the start.
  if (end) move_ends(out.connections, {{s, s_yout, n, n_yout}});
  else move_ends(out.connections, {{s, s_yin, n, n_yin}});
  if (end) out.connections.push_back({s, s_yout, n, n_yin});
  else out.connections.push_back({n, n_yout, s, s_yin});
  if (splice) move_ends(out.connections, {{xn, xouts[0], n, loop_edges_in_slot_order(*nc, EdgeDir::Out)[0]}});
  out.connections.push_back({xn, xouts[0], n, loop_edges_in_slot_order(*nc, EdgeDir::In)[0]});
  out.faces[tri].vertices = attach_triangle(out.faces[n], end ? n_yout : n_yin, t_edge);
  return std::pair<StitchMesh, FaceId>{std::move(out), tri};
}

}  // namespace

namespace {

// move_yarn_end (Y4, over free loops) and zip_yarn_end (Y3, between two
// rows, `splice`): the triangle `face` moves `by` stitches along its yarn.
Expected<StitchMesh> move_triangle(const StitchMesh& mesh, const FaceLibrary& lib, FaceId face, int by, bool splice,
                                   std::string_view what) {
  if (auto bad = unsound(mesh, lib, what)) return *bad;
  if (by == 0 || by < -100000 || by > 100000) return refuse(what, "\"by\" must be a non-zero number of stitches (at most 100000)");
  auto c = code_of(mesh, lib, face, what);
  if (!c) return c.error();
  if ((*c)->family != "yarn-in" && (*c)->family != "yarn-out")
    return refuse(what, "face " + face_name(mesh, face) + " is not a yarn end (a yarn-in or yarn-out triangle)", face);
  // Along the yarn: at the end, forwards grows the yarn; at the start it shrinks it.
  const bool grow = ((*c)->family == "yarn-out") == (by > 0);
  StitchMesh cur = mesh;
  FaceId tri = face;
  for (int k = 0; k < std::abs(by); ++k) {
    auto step = yarn_end_step(cur, lib, tri, grow, splice, what);
    if (!step) return step.error();
    cur = std::move(step->first);
    tri = step->second;
  }
  return legal(std::move(cur), lib, what, {}, {tri});
}

}  // namespace

Expected<StitchMesh> move_yarn_end(const StitchMesh& mesh, const FaceLibrary& lib, FaceId face, int by) {
  return move_triangle(mesh, lib, face, by, false, "move-yarn-end");
}

Expected<StitchMesh> zip_yarn_end(const StitchMesh& mesh, const FaceLibrary& lib, FaceId face, int by) {
  return move_triangle(mesh, lib, face, by, true, "zip-yarn-end");
}

Expected<StitchMesh> insert_yarn(const StitchMesh& mesh, const FaceLibrary& lib, FaceId face) {
  constexpr std::string_view what = "insert-yarn";
  if (auto bad = unsound(mesh, lib, what)) return *bad;
  auto c = code_of(mesh, lib, face, what);
  if (!c) return c.error();
  const CodeFace& fc = **c;
  const EdgeIndex ix(mesh, lib);
  const auto outs = loop_edges_in_slot_order(fc, EdgeDir::Out);
  if (outs.size() != 1 || fc.yarn == YarnDir::None)
    return refuse(what, "face " + face_name(mesh, face) + " is not a stitch with one loop-out edge", face);
  const int up = ix.at(face, outs[0]);
  if (up < 0) return refuse(what, "the loop of face " + face_name(mesh, face) + " is free (put a row on top with extend-row)", face);
  const std::string side = side_of(fc);
  const CodeFace* knit = lib.find_code("knit-" + side);
  const CodeFace* tin = lib.find_code("yarn-in-" + side);
  const CodeFace* tout = lib.find_code("yarn-out-" + side);
  if (!knit || !tin || !tout) return refuse(what, "the face library lacks knit-" + side + ", yarn-in-" + side + " or yarn-out-" + side);
  StitchMesh out = mesh;
  std::uint32_t yarn = 0;
  for (const Face& f : mesh.faces) yarn = std::max(yarn, f.yarn);
  ++yarn;
  Face k;
  k.code = knit->key;
  k.geometry = knit->geometry;
  k.layer = mesh.faces[face].layer;
  k.yarn = yarn;
  const GeometryFace* g = lib.find_geometry(mesh.faces[face].geometry);
  const GeometryFace* gk = lib.find_geometry(knit->geometry);
  if (g && gk) k.vertices = place_above(mesh.faces[face], *g, *gk);
  else k.vertices.assign(knit->edges.size(), {std::nan(""), std::nan(""), std::nan("")});
  const FaceId n = static_cast<FaceId>(out.faces.size());
  out.faces.push_back(std::move(k));
  const std::uint32_t k_in = static_cast<std::uint32_t>(find_edge(*knit, EdgeDir::In, EdgeType::Yarn));
  const std::uint32_t k_out = static_cast<std::uint32_t>(find_edge(*knit, EdgeDir::Out, EdgeType::Yarn));
  // face -> u becomes face -> n -> u.
  move_ends(out.connections, {{face, outs[0], n, loop_edges_in_slot_order(*knit, EdgeDir::Out)[0]}});
  out.connections.push_back({face, outs[0], n, loop_edges_in_slot_order(*knit, EdgeDir::In)[0]});
  const auto [ti, ei] = add_yarn_triangle(out, out.faces[n], k_in, *tin, yarn);
  out.connections.push_back({ti, ei, n, k_in});
  const auto [to, eo] = add_yarn_triangle(out, out.faces[n], k_out, *tout, yarn);
  out.connections.push_back({n, k_out, to, eo});
  auto origin = identity_origin(mesh.faces.size());
  origin.resize(out.faces.size(), -1);
  return legal(std::move(out), lib, what, origin, {n});
}

Expected<StitchMesh> extract_yarn(const StitchMesh& mesh, const FaceLibrary& lib, FaceId face) {
  constexpr std::string_view what = "extract-yarn";
  if (auto bad = unsound(mesh, lib, what)) return *bad;
  const EdgeIndex ix(mesh, lib);
  auto run = yarn_through(mesh, lib, ix, face, what);
  if (!run) return run.error();
  std::vector<FaceId> stitches;
  for (FaceId f : *run) {
    const CodeFace* fc = lib.find_code(mesh.faces[f].code);
    if (fc->family != "yarn-in" && fc->family != "yarn-out") stitches.push_back(f);
  }
  if (stitches.size() != 1)
    return refuse(what, "the yarn through face " + face_name(mesh, face) + " has " + std::to_string(stitches.size()) +
                            " stitches; zip it down to one first (zip-yarn-end)", face);
  const FaceId s = stitches[0];
  const CodeFace* sc = lib.find_code(mesh.faces[s].code);
  const auto ins = loop_edges_in_slot_order(*sc, EdgeDir::In), outs = loop_edges_in_slot_order(*sc, EdgeDir::Out);
  const int down = ins.size() == 1 ? ix.at(s, ins[0]) : -1;
  const int up = outs.size() == 1 ? ix.at(s, outs[0]) : -1;
  if (sc->family != "quad" || down < 0 || up < 0)
    return refuse(what, "face " + face_name(mesh, s) + " is not a plain stitch between two rows (contract-row removes a row on top)", s);
  StitchMesh out = mesh;
  out.connections.push_back({mesh.connections[down].from, mesh.connections[down].from_edge, mesh.connections[up].to,
                             mesh.connections[up].to_edge});
  std::vector<std::int64_t> origin;
  StitchMesh erased = erase_faces(out, std::set<FaceId>(run->begin(), run->end()), origin);
  return legal(std::move(erased), lib, what, origin, {});
}

Expected<StitchMesh> cut_turn(const StitchMesh& mesh, const FaceLibrary& lib, FaceId turn) {
  constexpr std::string_view what = "cut-turn";
  if (auto bad = unsound(mesh, lib, what)) return *bad;
  auto c = code_of(mesh, lib, turn, what);
  if (!c) return c.error();
  const CodeFace& tc = **c;
  if (tc.family != "turn") return refuse(what, "face " + face_name(mesh, turn) + " is not a short-row turn", turn);
  const EdgeIndex ix(mesh, lib);
  const std::int64_t a = yarn_prev(mesh, lib, ix, turn), b = yarn_next(mesh, lib, ix, turn);
  const auto lin = loop_edges_in_slot_order(tc, EdgeDir::In), lout = loop_edges_in_slot_order(tc, EdgeDir::Out);
  const int below = lin.size() == 1 ? ix.at(turn, lin[0]) : -1;
  if (a < 0 || b < 0 || below < 0)
    return refuse(what, "turn " + face_name(mesh, turn) + " lacks its yarn on one side or the loop it tucks on", turn);
  const int above = lout.size() == 1 ? ix.at(turn, lout[0]) : -1;
  const CodeFace* ca = lib.find_code(mesh.faces[a].code);
  const CodeFace* cb = lib.find_code(mesh.faces[b].code);
  // The turn goes: its yarn neighbours meet directly (cut right after), and
  // the loop it tucked on goes on to whoever used the turn's loop.
  StitchMesh tmp = mesh;
  tmp.connections.push_back({static_cast<FaceId>(a), static_cast<std::uint32_t>(find_edge(*ca, EdgeDir::Out, EdgeType::Yarn)),
                             static_cast<FaceId>(b), static_cast<std::uint32_t>(find_edge(*cb, EdgeDir::In, EdgeType::Yarn))});
  if (above >= 0)
    tmp.connections.push_back({mesh.connections[below].from, mesh.connections[below].from_edge, mesh.connections[above].to,
                               mesh.connections[above].to_edge});
  std::vector<std::int64_t> origin;
  StitchMesh joined = erase_faces(tmp, {turn}, origin);
  const FaceId a2 = static_cast<FaceId>(a) > turn ? static_cast<FaceId>(a) - 1 : static_cast<FaceId>(a);
  auto cut = cut_yarn(joined, lib, a2);
  if (!cut) return refuse(what, cut.error().message, cut.error().where.face);
  return cut;
}

Expected<StitchMesh> join_turn(const StitchMesh& mesh, const FaceLibrary& lib, FaceId from, FaceId to) {
  constexpr std::string_view what = "join-turn";
  if (auto bad = unsound(mesh, lib, what)) return *bad;
  auto cf = code_of(mesh, lib, from, what);
  if (!cf) return cf.error();
  auto ct = code_of(mesh, lib, to, what);
  if (!ct) return ct.error();
  const EdgeIndex ix(mesh, lib);
  // The stitches either side of the two yarn ends.
  const std::int64_t ai = (*cf)->family == "yarn-out" ? yarn_prev(mesh, lib, ix, from) : static_cast<std::int64_t>(from);
  const std::int64_t bi = (*ct)->family == "yarn-in" ? yarn_next(mesh, lib, ix, to) : static_cast<std::int64_t>(to);
  if (ai < 0 || bi < 0) return refuse(what, "faces " + face_name(mesh, from) + " and " + face_name(mesh, to) + " are not two yarn ends", from);
  const FaceId a = static_cast<FaceId>(ai), b = static_cast<FaceId>(bi);
  const CodeFace* ca = lib.find_code(mesh.faces[a].code);
  const CodeFace* cb = lib.find_code(mesh.faces[b].code);
  if (!ca || !cb || ca->yarn == YarnDir::None || cb->yarn == YarnDir::None || ca->yarn == cb->yarn)
    return refuse(what, "a turn joins a yarn to one running the other way; faces " + face_name(mesh, a) + " and " +
                            face_name(mesh, b) + " do not (join those with glue-yarn, Y0)", a);
  const CodeFace* turn = lib.find_code("turn-" + side_of(*ca));
  if (!turn) return refuse(what, "the face library lacks turn-" + side_of(*ca));
  // The turn tucks on the next loop beyond the one `a` is knit through.
  const auto a_in = loop_edges_in_slot_order(*ca, EdgeDir::In);
  const int below = a_in.size() == 1 ? ix.at(a, a_in[0]) : -1;
  if (below < 0) return refuse(what, "face " + face_name(mesh, a) + " is knit through no single loop to turn beside", a);
  const FaceId x0 = mesh.connections[below].from;
  const std::int64_t xi = loop_beyond(mesh, lib, ix, x0, *ca, true);
  const CodeFace* cx = xi >= 0 ? lib.find_code(mesh.faces[xi].code) : nullptr;
  const auto x_out = cx ? loop_edges_in_slot_order(*cx, EdgeDir::Out) : std::vector<std::uint32_t>{};
  if (x_out.size() != 1)
    return refuse(what, "there is no loop beyond face " + face_name(mesh, a) + "'s to tuck the turn on", a);
  const FaceId x = static_cast<FaceId>(xi);
  const int up = ix.at(x, x_out[0]);
  // First join the yarns (Y0), then put the turn between them.
  auto glued = glue_yarn(mesh, lib, from, to);
  if (!glued) return refuse(what, glued.error().message, glued.error().where.face);
  const std::int64_t t_out = yarn_next(mesh, lib, ix, a), t_in = yarn_prev(mesh, lib, ix, b);
  auto renum = [&](FaceId f) {
    FaceId r = f;
    if (static_cast<std::int64_t>(f) > t_out) --r;
    if (static_cast<std::int64_t>(f) > t_in) --r;
    return r;
  };
  StitchMesh out = std::move(*glued);
  const FaceId a2 = renum(a), b2 = renum(b), x2 = renum(x);
  const FaceId t = static_cast<FaceId>(out.faces.size());
  Face tf;
  tf.code = turn->key;
  tf.geometry = turn->geometry;
  tf.layer = mesh.faces[a].layer;
  tf.yarn = out.faces[a2].yarn;
  const GeometryFace* gx = lib.find_geometry(mesh.faces[x].geometry);
  const GeometryFace* gt = lib.find_geometry(turn->geometry);
  if (gx && gt) {
    tf.vertices = place_above(mesh.faces[x], *gx, *gt);  // on top of x
  } else {
    tf.vertices = mesh.faces[x].vertices;
  }
  out.faces.push_back(std::move(tf));
  const std::uint32_t a_yout = static_cast<std::uint32_t>(find_edge(*ca, EdgeDir::Out, EdgeType::Yarn));
  const std::uint32_t t_yin = static_cast<std::uint32_t>(find_edge(*turn, EdgeDir::In, EdgeType::Yarn));
  const std::uint32_t t_yout = static_cast<std::uint32_t>(find_edge(*turn, EdgeDir::Out, EdgeType::Yarn));
  const std::uint32_t t_lin = loop_edges_in_slot_order(*turn, EdgeDir::In)[0];
  const std::uint32_t t_lout = loop_edges_in_slot_order(*turn, EdgeDir::Out)[0];
  // a -> b becomes a -> t -> b; x -> y becomes x -> t -> y.
  move_ends(out.connections, {{a2, a_yout, t, t_yout}});
  out.connections.push_back({a2, a_yout, t, t_yin});
  if (up >= 0) move_ends(out.connections, {{x2, x_out[0], t, t_lout}});
  out.connections.push_back({x2, x_out[0], t, t_lin});
  (void)b2;
  std::vector<std::int64_t> origin;
  return legal(std::move(out), lib, what, origin, {t});
}

}  // namespace knitd::stitchmesh::edits
