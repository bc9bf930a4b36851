#include "core/field/time_field.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

namespace knitd::field {

namespace {

Error fail(const std::string& msg, std::string_view src) {
  return make_error(ErrorCode::InvalidArgument, msg, Where{std::string(src)});
}

double point_segment_distance(const OpenMesh::Vec3d& p, const OpenMesh::Vec3d& a, const OpenMesh::Vec3d& b) {
  OpenMesh::Vec3d ab = b - a;
  double len2 = ab.sqrnorm();
  double t = len2 > 0 ? std::clamp(((p - a) | ab) / len2, 0.0, 1.0) : 0.0;
  return (p - (a + ab * t)).norm();
}

}  // namespace

Expected<TimeConstraints> parse_time_constraints_json(std::string_view text, std::string_view src) {
  nlohmann::json j = nlohmann::json::parse(text.begin(), text.end(), nullptr, false);
  if (j.is_discarded() || !j.is_object()) return fail("time constraints: not a JSON object", src);
  if (j.value("format", "") != "knitd-time-constraints")
    return fail("time constraints: \"format\" must be \"knitd-time-constraints\"", src);
  if (!j.contains("version") || !j["version"].is_number_integer() || j["version"].get<int>() != 1)
    return fail("time constraints: unsupported \"version\" (this build reads 1)", src);
  TimeConstraints out;
  std::string units = j.value("units", "mesh");
  if (units == "mm") out.in_mesh_units = false;
  else if (units != "mesh") return fail("time constraints: \"units\" must be \"mesh\" or \"mm\"", src);
  if (!j.contains("constraints") || !j["constraints"].is_array())
    return fail("time constraints: \"constraints\" must be an array", src);
  for (std::size_t i = 0; i < j["constraints"].size(); ++i) {
    const auto& c = j["constraints"][i];
    std::string where = "time constraints: constraints[" + std::to_string(i) + "]";
    if (!c.is_object()) return fail(where + " must be an object", src);
    TimeConstraint tc;
    if (!c.contains("value") || !c["value"].is_number()) return fail(where + ".value must be a number", src);
    tc.value = c["value"].get<double>();
    if (c.contains("radius")) {
      if (!c["radius"].is_number() || c["radius"].get<double>() < 0)
        return fail(where + ".radius must be a non-negative number", src);
      tc.radius = c["radius"].get<double>();
    }
    if (!c.contains("points") || !c["points"].is_array() || c["points"].empty())
      return fail(where + ".points must be a non-empty array of [x, y, z]", src);
    for (std::size_t k = 0; k < c["points"].size(); ++k) {
      const auto& p = c["points"][k];
      if (!p.is_array() || p.size() != 3 || !p[0].is_number() || !p[1].is_number() || !p[2].is_number())
        return fail(where + ".points[" + std::to_string(k) + "] must be [x, y, z]", src);
      tc.chain.push_back({p[0].get<double>(), p[1].get<double>(), p[2].get<double>()});
    }
    out.constraints.push_back(std::move(tc));
  }
  return out;
}

std::string to_json(const TimeConstraints& c) {
  nlohmann::ordered_json j;
  j["format"] = "knitd-time-constraints";
  j["version"] = 1;
  j["units"] = c.in_mesh_units ? "mesh" : "mm";
  auto arr = nlohmann::ordered_json::array();
  for (const auto& tc : c.constraints) {
    nlohmann::ordered_json o;
    o["value"] = tc.value;
    o["radius"] = tc.radius;
    o["points"] = tc.chain;
    arr.push_back(o);
  }
  j["constraints"] = arr;
  return j.dump(1);
}

Expected<TimeConstraints> parse_autoknit_cons(std::span<const std::byte> b, std::string_view src) {
  std::size_t pos = 0;
  auto u32 = [&](std::uint32_t& v) {
    if (pos + 4 > b.size()) return false;
    std::uint8_t x[4];
    std::memcpy(x, b.data() + pos, 4);
    v = x[0] | (x[1] << 8) | (x[2] << 16) | (static_cast<std::uint32_t>(x[3]) << 24);
    pos += 4;
    return true;
  };
  auto f32 = [&](float& f) {
    std::uint32_t v;
    if (!u32(v)) return false;
    std::memcpy(&f, &v, 4);
    return true;
  };
  std::uint32_t n = 0;
  if (!u32(n)) return fail(".cons: truncated before the position count", src);
  if (static_cast<std::uint64_t>(n) * 12 > b.size()) return fail(".cons: position count " + std::to_string(n) + " exceeds the file", src);
  std::vector<std::array<double, 3>> pts(n);
  for (std::uint32_t i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) {
      float f;
      if (!f32(f)) return fail(".cons: truncated in position " + std::to_string(i), src);
      if (!std::isfinite(f)) return fail(".cons: position " + std::to_string(i) + " is not finite", src);
      pts[i][c] = f;
    }
  std::uint32_t m = 0;
  if (!u32(m)) return fail(".cons: truncated before the constraint count", src);
  if (static_cast<std::uint64_t>(m) * 12 > b.size() - pos) return fail(".cons: constraint count " + std::to_string(m) + " exceeds the file", src);
  TimeConstraints out;
  std::size_t next = 0;
  for (std::uint32_t k = 0; k < m; ++k) {
    std::uint32_t count;
    float value, radius;
    if (!u32(count) || !f32(value) || !f32(radius)) return fail(".cons: truncated in constraint " + std::to_string(k), src);
    if (count == 0) return fail(".cons: constraint " + std::to_string(k) + " has no positions", src);
    if (next + count > pts.size())
      return fail(".cons: constraint " + std::to_string(k) + " needs positions " + std::to_string(next) + ".." +
                      std::to_string(next + count - 1) + " but the file has " + std::to_string(pts.size()),
                  src);
    if (!std::isfinite(value) || !std::isfinite(radius) || radius < 0)
      return fail(".cons: constraint " + std::to_string(k) + " has a bad value or radius", src);
    TimeConstraint tc;
    tc.value = value;
    tc.radius = radius;
    tc.chain.assign(pts.begin() + static_cast<std::ptrdiff_t>(next), pts.begin() + static_cast<std::ptrdiff_t>(next + count));
    next += count;
    out.constraints.push_back(std::move(tc));
  }
  if (pos != b.size()) return fail(".cons: " + std::to_string(b.size() - pos) + " unexpected bytes after the constraints", src);
  return out;
}

std::vector<std::byte> to_autoknit_cons(const TimeConstraints& c) {
  std::vector<std::byte> out;
  auto u32 = [&](std::uint32_t v) {
    for (int i = 0; i < 4; ++i) out.push_back(static_cast<std::byte>((v >> (8 * i)) & 0xff));
  };
  auto f32 = [&](double d) {
    float f = static_cast<float>(d);
    std::uint32_t v;
    std::memcpy(&v, &f, 4);
    u32(v);
  };
  std::uint32_t n = 0;
  for (const auto& tc : c.constraints) n += static_cast<std::uint32_t>(tc.chain.size());
  u32(n);
  for (const auto& tc : c.constraints)
    for (const auto& p : tc.chain)
      for (double x : p) f32(x);
  u32(static_cast<std::uint32_t>(c.constraints.size()));
  for (const auto& tc : c.constraints) {
    u32(static_cast<std::uint32_t>(tc.chain.size()));
    f32(tc.value);
    f32(tc.radius);
  }
  return out;
}

Expected<TimeField> time_field(const mesh::TriMesh& m, double mm_per_unit, const TimeConstraints& cons,
                               FieldSolver& solver, const TimeOptions& opt) {
  if (opt.axis < 0 || opt.axis > 2) return make_error(ErrorCode::InvalidArgument, "time: axis must be 0, 1 or 2");
  std::vector<OpenMesh::Vec3d> pts;
  pts.reserve(m.n_vertices());
  for (auto v : m.vertices()) pts.push_back(m.point(v));
  TimeField out;

  if (!cons.constraints.empty()) {
    const double s = cons.in_mesh_units ? mm_per_unit : 1.0;
    std::map<int, double> pinned;
    std::set<double> values;
    for (std::size_t k = 0; k < cons.constraints.size(); ++k) {
      const TimeConstraint& tc = cons.constraints[k];
      if (tc.chain.empty())
        return make_error(ErrorCode::InvalidArgument, "time: constraint " + std::to_string(k) + " has no points");
      std::vector<OpenMesh::Vec3d> chain;
      for (const auto& p : tc.chain) {
        if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]))
          return make_error(ErrorCode::InvalidArgument, "time: constraint " + std::to_string(k) + " has a non-finite point");
        chain.emplace_back(p[0] * s, p[1] * s, p[2] * s);
      }
      auto pin = [&](int v) -> std::optional<Error> {
        auto [it, inserted] = pinned.emplace(v, tc.value);
        if (!inserted && it->second != tc.value)
          return make_error(ErrorCode::InvalidArgument,
                            "time: vertex pinned to two values by overlapping constraints (" +
                                std::to_string(it->second) + " and " + std::to_string(tc.value) + ")",
                            Where{{}, 0, 0, -1, v});
        return std::nullopt;
      };
      for (const auto& p : chain)
        if (auto e = pin(nearest_vertex(m, {p[0], p[1], p[2]}))) return *e;
      const double r = tc.radius * s;
      if (r > 0)
        for (std::size_t v = 0; v < pts.size(); ++v) {
          double d = std::numeric_limits<double>::infinity();
          if (chain.size() == 1) d = (pts[v] - chain[0]).norm();
          for (std::size_t i = 0; i + 1 < chain.size(); ++i)
            d = std::min(d, point_segment_distance(pts[v], chain[i], chain[i + 1]));
          if (d <= r)
            if (auto e = pin(static_cast<int>(v))) return *e;
        }
      values.insert(tc.value);
    }
    if (values.size() < 2)
      return make_error(ErrorCode::InvalidArgument,
                        "time: constraints need at least two different values (a start and an end)");
    std::vector<VertexValue> vv;
    for (const auto& [v, val] : pinned) vv.push_back({v, val});
    auto u = solver.harmonic(vv);
    if (!u) return u.error();
    out.values = std::move(*u);
    out.method = "constraints";
    return out;
  }

  auto loops = boundary_loops(m);
  if (loops.size() >= 2) {
    // The loop lowest along the axis starts; all others end.
    std::size_t lowest = 0;
    double best = std::numeric_limits<double>::infinity();
    for (std::size_t i = 0; i < loops.size(); ++i) {
      double mean = 0;
      for (int v : loops[i]) mean += pts[v][opt.axis];
      mean /= static_cast<double>(loops[i].size());
      if (mean < best) {
        best = mean;
        lowest = i;
      }
    }
    std::vector<VertexValue> vv;
    for (std::size_t i = 0; i < loops.size(); ++i)
      for (int v : loops[i]) vv.push_back({v, i == lowest ? 0.0 : 1.0});
    auto u = solver.harmonic(vv);
    if (!u) return u.error();
    out.values = std::move(*u);
    out.method = "boundary loops";
    return out;
  }
  if (loops.size() == 1) {
    auto d = solver.geodesic_distance(loops[0]);
    if (!d) return d.error();
    out.values = std::move(*d);
    out.method = "boundary distance";
    return out;
  }
  if (opt.closed == ClosedMeshTime::Fiedler) {
    auto f = solver.fiedler();
    if (!f) return f.error();
    out.values = std::move(*f);
    // Knit upwards: orient the vector so it grows along the axis.
    double mean_t = 0, mean_h = 0, cov = 0;
    for (std::size_t v = 0; v < pts.size(); ++v) {
      mean_t += out.values[v];
      mean_h += pts[v][opt.axis];
    }
    mean_t /= static_cast<double>(pts.size());
    mean_h /= static_cast<double>(pts.size());
    for (std::size_t v = 0; v < pts.size(); ++v) cov += (out.values[v] - mean_t) * (pts[v][opt.axis] - mean_h);
    if (cov < 0)
      for (double& t : out.values) t = -t;
    out.method = "fiedler";
    return out;
  }
  out.values.resize(pts.size());
  for (std::size_t v = 0; v < pts.size(); ++v) out.values[v] = pts[v][opt.axis];
  out.method = "axis height";
  return out;
}

}  // namespace knitd::field
