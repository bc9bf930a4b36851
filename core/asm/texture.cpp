#include "core/asm/texture.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <map>
#include <string>

#include "core/asm/edit.hpp"

namespace knitd::stitchmesh {

Expected<Image> decode_pgm(std::string_view b, std::string_view source) {
  auto bad = [&](const std::string& m) { return make_error(ErrorCode::InvalidArgument, "PGM: " + m, Where{std::string(source)}); };
  if (b.size() < 2 || b[0] != 'P' || (b[1] != '2' && b[1] != '5')) return bad("not a PGM file (it must start with P2 or P5)");
  const bool binary = b[1] == '5';
  std::size_t p = 2;
  auto skip = [&] {
    while (p < b.size()) {
      if (std::isspace(static_cast<unsigned char>(b[p]))) ++p;
      else if (b[p] == '#') {
        while (p < b.size() && b[p] != '\n') ++p;
      } else break;
    }
  };
  auto number = [&](long& out) -> bool {
    skip();
    if (p >= b.size() || !std::isdigit(static_cast<unsigned char>(b[p]))) return false;
    long v = 0;
    while (p < b.size() && std::isdigit(static_cast<unsigned char>(b[p]))) {
      v = v * 10 + (b[p++] - '0');
      if (v > 1000000000L) return false;
    }
    out = v;
    return true;
  };
  long w = 0, h = 0, maxval = 0;
  if (!number(w) || !number(h) || !number(maxval)) return bad("the header needs width, height and maxval");
  if (w <= 0 || h <= 0 || w > 65536 || h > 65536 || w * h > 64L * 1024 * 1024) return bad("image size " + std::to_string(w) + "x" + std::to_string(h) + " is out of range");
  if (maxval <= 0 || maxval > 65535) return bad("maxval must be in 1..65535");
  Image img;
  img.width = static_cast<int>(w);
  img.height = static_cast<int>(h);
  const std::size_t n = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
  img.grey.resize(n);
  auto scale = [&](long v) { return static_cast<std::uint8_t>(std::lround(255.0 * std::min(v, maxval) / maxval)); };
  if (binary) {
    ++p;  // one whitespace byte after maxval
    const std::size_t bpp = maxval < 256 ? 1 : 2;
    if (b.size() < p + n * bpp) return bad("the pixel data is short (" + std::to_string(b.size() - std::min(b.size(), p)) + " bytes for " + std::to_string(n * bpp) + ")");
    for (std::size_t i = 0; i < n; ++i) {
      long v = static_cast<unsigned char>(b[p + i * bpp]);
      if (bpp == 2) v = v * 256 + static_cast<unsigned char>(b[p + i * bpp + 1]);
      img.grey[i] = scale(v);
    }
  } else {
    for (std::size_t i = 0; i < n; ++i) {
      long v = 0;
      if (!number(v)) return bad("pixel " + std::to_string(i) + " is missing or not a number");
      img.grey[i] = scale(v);
    }
  }
  return img;
}

Parametrization parametrize(const StitchMesh& mesh, const FaceLibrary& lib) {
  const std::size_t n = mesh.faces.size();
  Parametrization out;
  out.faces.assign(n, {});
  std::vector<const CodeFace*> code(n);
  for (std::size_t f = 0; f < n; ++f) code[f] = lib.find_code(mesh.faces[f].code);
  std::vector<std::int64_t> next(n, -1);
  std::vector<bool> has_yarn_in(n, false);
  std::vector<std::vector<FaceId>> producers(n);
  for (const Connection& c : mesh.connections) {
    if (c.from >= n || c.to >= n || !code[c.from] || c.from_edge >= code[c.from]->edges.size()) continue;
    const EdgeType t = code[c.from]->edges[c.from_edge].type;
    if (t == EdgeType::Yarn) next[c.from] = c.to, has_yarn_in[c.to] = true;
    else if (t == EdgeType::Loop) producers[c.to].push_back(c.from);
  }
  auto stitch = [&](FaceId f) {
    if (!code[f] || code[f]->yarn == YarnDir::None) return false;
    for (const auto& e : code[f]->edges)
      if (e.type == EdgeType::Loop) return true;
    return false;
  };
  std::vector<std::vector<FaceId>> courses;
  std::vector<int> course_of(n, -1);
  for (FaceId s = 0; s < n; ++s) {
    if (!code[s] || has_yarn_in[s] || next[s] < 0) continue;  // yarn starts only
    int cur = -1;
    std::size_t guard = 0;
    for (std::int64_t f = s; f >= 0 && guard++ <= n; f = next[f]) {
      const FaceId g = static_cast<FaceId>(f);
      if (!stitch(g) || course_of[g] >= 0) continue;
      bool fresh = cur < 0;
      for (FaceId p : producers[g])
        if (course_of[p] == cur && cur >= 0) fresh = true;
      if (fresh) {
        cur = static_cast<int>(courses.size());
        courses.emplace_back();
      }
      course_of[g] = cur;
      courses[cur].push_back(g);
    }
  }
  // Levels: longest path over "uses loops of" between courses.
  std::vector<std::vector<int>> below(courses.size());
  for (std::size_t c = 0; c < courses.size(); ++c) {
    for (FaceId f : courses[c])
      for (FaceId p : producers[f])
        if (course_of[p] >= 0 && course_of[p] != static_cast<int>(c)) below[c].push_back(course_of[p]);
    std::sort(below[c].begin(), below[c].end());
    below[c].erase(std::unique(below[c].begin(), below[c].end()), below[c].end());
  }
  std::vector<int> level(courses.size(), 0);
  for (std::size_t it = 0; it < courses.size() + 1; ++it) {
    bool changed = false;
    for (std::size_t c = 0; c < courses.size(); ++c)
      for (int d : below[c])
        if (level[d] + 1 > level[c] && level[d] + 1 <= static_cast<int>(courses.size())) level[c] = level[d] + 1, changed = true;
    if (!changed) break;
  }
  int levels = 0;
  for (int l : level) levels = std::max(levels, l + 1);
  out.courses = static_cast<int>(courses.size());
  out.levels = levels;
  // Courses by level; each course's u is its positions turned by the offset
  // that best lines its faces up with the faces their loops come from (a
  // circular mean, so a tube's courses may start anywhere round it).
  std::vector<std::size_t> by_level(courses.size());
  for (std::size_t c = 0; c < courses.size(); ++c) by_level[c] = c;
  std::stable_sort(by_level.begin(), by_level.end(), [&](std::size_t a, std::size_t b) { return level[a] < level[b]; });
  std::vector<bool> placed(n, false);
  for (std::size_t c : by_level) {
    const auto& cs = courses[c];
    const int len = static_cast<int>(cs.size());
    const bool leftwards = code[cs.front()]->yarn == YarnDir::Left;
    double sx = 0, sy = 0;
    int votes = 0;
    for (int i = 0; i < len; ++i) {
      const int index = leftwards ? len - 1 - i : i;
      for (FaceId p : producers[cs[i]]) {
        if (!placed[p] || course_of[p] == static_cast<int>(c)) continue;
        const double d = out.faces[p].u - (index + 0.5) / len;
        sx += std::cos(2 * M_PI * d);
        sy += std::sin(2 * M_PI * d);
        ++votes;
      }
    }
    const double offset = votes && std::hypot(sx, sy) > 1e-9 ? std::atan2(sy, sx) / (2 * M_PI) : 0.0;
    for (int i = 0; i < len; ++i) {
      FaceUV& uv = out.faces[cs[i]];
      uv.course = static_cast<int>(c);
      uv.index = leftwards ? len - 1 - i : i;
      uv.length = len;
      uv.level = level[c];
      const double x = (uv.index + 0.5) / len + offset;
      uv.u = x - std::floor(x);
      uv.v = (level[c] + 0.5) / std::max(levels, 1);
      placed[cs[i]] = true;
    }
  }
  return out;
}

Expected<StitchMesh> apply_texture(const StitchMesh& mesh, const FaceLibrary& lib, const Image& image,
                                   const TextureOptions& options, std::vector<FaceId>* changed) {
  if (image.width <= 0 || image.height <= 0 || image.grey.size() != static_cast<std::size_t>(image.width) * image.height)
    return make_error(ErrorCode::InvalidArgument, "texture: the image is empty or malformed");
  const Parametrization par = parametrize(mesh, lib);
  const std::string from = options.from + "-";
  std::map<std::string, std::vector<FaceId>> by_target;
  for (FaceId f = 0; f < mesh.faces.size(); ++f) {
    const FaceUV& uv = par.faces[f];
    const std::string& key = mesh.faces[f].code;
    if (uv.course < 0 || key.rfind(from, 0) != 0) continue;
    const std::string target = options.to + "-" + key.substr(from.size());
    if (!lib.find_code(target)) continue;
    const int x = std::clamp(static_cast<int>(std::floor(uv.u * image.width)), 0, image.width - 1);
    const int y = std::clamp(image.height - 1 - static_cast<int>(std::floor(uv.v * image.height)), 0, image.height - 1);
    const bool dark = image.at(x, y) < options.threshold;
    if (dark != options.invert) by_target[target].push_back(f);
  }
  StitchMesh out = mesh;
  for (const auto& [target, faces] : by_target) {
    auto r = edits::set_type(out, lib, faces, target);
    if (!r) return make_error(r.error().code, "texture: " + r.error().message, r.error().where);
    out = std::move(*r);
    if (changed) changed->insert(changed->end(), faces.begin(), faces.end());
  }
  if (changed) std::sort(changed->begin(), changed->end());
  return out;
}

}  // namespace knitd::stitchmesh
