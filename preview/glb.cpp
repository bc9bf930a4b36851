// Yarn-level geometry as binary glTF (see preview.hpp), written with tinygltf.
#include <tiny_gltf.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <sstream>

#include "preview/canvas.hpp"
#include "preview/preview.hpp"

namespace knitd::preview {

namespace {

// A qualitative palette (Okabe-Ito, readable by colour-blind viewers), cycled.
constexpr std::uint32_t kYarnPalette[] = {0xe69f00, 0x0072b2, 0xd55e00, 0x009e73,
                                          0xcc79a7, 0x56b4e9, 0xf0e442, 0x000000};

struct YarnGeometry {
  std::vector<float> positions;  // xyz
  std::vector<float> normals;    // xyz, tubes only
  std::vector<std::uint32_t> indices;
  float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  std::uint32_t vertex_count() const { return static_cast<std::uint32_t>(positions.size() / 3); }
  void add_vertex(const double p[3]) {
    for (int k = 0; k < 3; ++k) {
      const float f = static_cast<float>(p[k]);
      positions.push_back(f);
      lo[k] = std::min(lo[k], f);
      hi[k] = std::max(hi[k], f);
    }
  }
};

void add_lines(YarnGeometry& g, const std::vector<std::array<double, 3>>& pts) {
  const std::uint32_t base = g.vertex_count();
  for (const auto& p : pts) g.add_vertex(p.data());
  for (std::uint32_t i = 0; i + 1 < pts.size(); ++i) {
    g.indices.push_back(base + i);
    g.indices.push_back(base + i + 1);
  }
}

using D3 = std::array<double, 3>;
D3 sub(const D3& a, const D3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
D3 cross(const D3& a, const D3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double dot(const D3& a, const D3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
D3 unit(const D3& a, const D3& fallback) {
  const double l = std::sqrt(dot(a, a));
  return l > 1e-12 ? D3{a[0] / l, a[1] / l, a[2] / l} : fallback;
}

// A tube round the polyline: rings of `sides` vertices, frames carried along
// by projecting the previous ring's normal (no twisting at straight runs).
void add_tube(YarnGeometry& g, const std::vector<std::array<double, 3>>& pts, double radius, int sides) {
  // Drop repeated points, whose tangent is undefined.
  std::vector<D3> p;
  for (const auto& q : pts)
    if (p.empty() || dot(sub(q, p.back()), sub(q, p.back())) > 1e-18) p.push_back(q);
  if (p.size() < 2) return;
  const std::uint32_t base = g.vertex_count();
  D3 nrm{0, 0, 0};
  for (std::size_t i = 0; i < p.size(); ++i) {
    const D3 t = unit(i == 0 ? sub(p[1], p[0]) : i + 1 == p.size() ? sub(p[i], p[i - 1]) : sub(p[i + 1], p[i - 1]),
                      D3{1, 0, 0});
    if (i == 0) {
      const D3 helper = std::fabs(t[0]) < 0.9 ? D3{1, 0, 0} : D3{0, 1, 0};
      nrm = unit(cross(t, helper), D3{0, 0, 1});
    } else {
      const double d = dot(nrm, t);
      nrm = unit(D3{nrm[0] - d * t[0], nrm[1] - d * t[1], nrm[2] - d * t[2]}, unit(cross(t, D3{0, 0, 1}), D3{0, 1, 0}));
    }
    const D3 bin = cross(t, nrm);
    for (int s = 0; s < sides; ++s) {
      const double a = 2 * M_PI * s / sides;
      const D3 dir{std::cos(a) * nrm[0] + std::sin(a) * bin[0], std::cos(a) * nrm[1] + std::sin(a) * bin[1],
                   std::cos(a) * nrm[2] + std::sin(a) * bin[2]};
      const double v[3] = {p[i][0] + radius * dir[0], p[i][1] + radius * dir[1], p[i][2] + radius * dir[2]};
      g.add_vertex(v);
      for (int k = 0; k < 3; ++k) g.normals.push_back(static_cast<float>(dir[k]));
    }
  }
  const std::uint32_t n = static_cast<std::uint32_t>(sides);
  for (std::uint32_t i = 0; i + 1 < p.size(); ++i)
    for (std::uint32_t s = 0; s < n; ++s) {
      const std::uint32_t a = base + i * n + s, b = base + i * n + (s + 1) % n;
      const std::uint32_t c = a + n, d = b + n;
      g.indices.insert(g.indices.end(), {a, b, d, a, d, c});
    }
}

// Appends `bytes` to the buffer at a 4-byte boundary and adds a view of them.
int add_view(tinygltf::Model& m, const void* bytes, std::size_t size, int target) {
  auto& buf = m.buffers[0].data;
  while (buf.size() % 4) buf.push_back(0);
  const std::size_t offset = buf.size();
  buf.resize(offset + size);
  std::memcpy(buf.data() + offset, bytes, size);
  tinygltf::BufferView v;
  v.buffer = 0;
  v.byteOffset = offset;
  v.byteLength = size;
  v.target = target;
  m.bufferViews.push_back(v);
  return static_cast<int>(m.bufferViews.size() - 1);
}

int add_accessor(tinygltf::Model& m, int view, int component, int type, std::size_t count,
                 std::vector<double> min = {}, std::vector<double> max = {}) {
  tinygltf::Accessor a;
  a.bufferView = view;
  a.byteOffset = 0;
  a.componentType = component;
  a.type = type;
  a.count = count;
  a.minValues = std::move(min);
  a.maxValues = std::move(max);
  m.accessors.push_back(a);
  return static_cast<int>(m.accessors.size() - 1);
}

}  // namespace

Expected<std::string> yarn_glb(const std::vector<stitchmesh::YarnPolyline>& lines, const GlbOptions& opt) {
  const bool tubes = opt.style == YarnStyle::Tubes;
  if (tubes && !(opt.tube_radius_mm > 0 && std::isfinite(opt.tube_radius_mm) && opt.tube_sides >= 3 &&
                 opt.tube_sides <= 64))
    return make_error(ErrorCode::InvalidArgument, "yarn glTF: tube_radius_mm must be positive and tube_sides 3..64");
  std::map<std::uint32_t, YarnGeometry> yarns;  // by yarn id
  std::size_t usable = 0;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const auto& pl = lines[i];
    for (const auto& p : pl.points)
      for (double c : p)
        if (!std::isfinite(c)) {
          Where w;
          w.face = pl.face;
          return make_error(ErrorCode::InvalidArgument,
                            "yarn polyline " + std::to_string(i) + " (face " + std::to_string(pl.face) +
                                ") has a non-finite point",
                            w);
        }
    if (pl.points.size() < 2) continue;
    ++usable;
    auto& g = yarns[pl.yarn];
    if (tubes) add_tube(g, pl.points, opt.tube_radius_mm, opt.tube_sides);
    else add_lines(g, pl.points);
  }
  if (usable == 0) return make_error(ErrorCode::InvalidArgument, "no yarn polyline with two or more points to write");

  tinygltf::Model m;
  m.asset.version = "2.0";
  m.asset.generator = "knitd preview";
  m.buffers.resize(1);
  tinygltf::Scene scene;
  scene.name = "yarns";
  std::size_t k = 0;
  for (auto& [id, g] : yarns) {
    if (g.indices.empty()) continue;
    tinygltf::Material mat;
    mat.name = "yarn" + std::to_string(id);
    const Rgb c = hex_rgb(kYarnPalette[k++ % std::size(kYarnPalette)]);
    mat.pbrMetallicRoughness.baseColorFactor = {c.r, c.g, c.b, 1.0};
    mat.pbrMetallicRoughness.metallicFactor = 0.0;
    mat.pbrMetallicRoughness.roughnessFactor = 0.9;
    mat.doubleSided = true;
    m.materials.push_back(mat);

    tinygltf::Primitive prim;
    const int pv = add_view(m, g.positions.data(), g.positions.size() * sizeof(float), TINYGLTF_TARGET_ARRAY_BUFFER);
    prim.attributes["POSITION"] =
        add_accessor(m, pv, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3, g.vertex_count(),
                     {g.lo[0], g.lo[1], g.lo[2]}, {g.hi[0], g.hi[1], g.hi[2]});
    if (tubes) {
      const int nv = add_view(m, g.normals.data(), g.normals.size() * sizeof(float), TINYGLTF_TARGET_ARRAY_BUFFER);
      prim.attributes["NORMAL"] = add_accessor(m, nv, TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_TYPE_VEC3,
                                               g.vertex_count());
    }
    const int iv = add_view(m, g.indices.data(), g.indices.size() * sizeof(std::uint32_t),
                            TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
    prim.indices = add_accessor(m, iv, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, TINYGLTF_TYPE_SCALAR, g.indices.size());
    prim.material = static_cast<int>(m.materials.size() - 1);
    prim.mode = tubes ? TINYGLTF_MODE_TRIANGLES : TINYGLTF_MODE_LINE;

    tinygltf::Mesh mesh;
    mesh.name = "yarn" + std::to_string(id);
    mesh.primitives.push_back(std::move(prim));
    m.meshes.push_back(std::move(mesh));
    tinygltf::Node node;
    node.name = "yarn" + std::to_string(id);
    node.mesh = static_cast<int>(m.meshes.size() - 1);
    m.nodes.push_back(std::move(node));
    scene.nodes.push_back(static_cast<int>(m.nodes.size() - 1));
  }
  while (m.buffers[0].data.size() % 4) m.buffers[0].data.push_back(0);
  m.scenes.push_back(scene);
  m.defaultScene = 0;

  tinygltf::TinyGLTF writer;
  std::ostringstream out;
  if (!writer.WriteGltfSceneToStream(&m, out, false, true))
    return make_error(ErrorCode::Internal, "tinygltf could not write the binary glTF");
  return out.str();
}

}  // namespace knitd::preview
