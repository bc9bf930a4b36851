#include "core/mesh/mesh.hpp"

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/IO/importer/BaseImporter.hh>
#include <OpenMesh/Core/System/omstream.hh>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <numeric>
#include <set>
#include <sstream>
#include <unordered_map>
#include <unordered_set>

namespace knitd::mesh {

std::optional<MeshFormat> format_from_name(std::string_view name) {
  auto dot = name.rfind('.');
  if (dot == std::string_view::npos) return std::nullopt;
  std::string ext(name.substr(dot + 1));
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (ext == "obj") return MeshFormat::Obj;
  if (ext == "off") return MeshFormat::Off;
  if (ext == "ply") return MeshFormat::Ply;
  if (ext == "stl") return MeshFormat::Stl;
  return std::nullopt;
}

std::string_view extension(MeshFormat f) {
  switch (f) {
    case MeshFormat::Obj: return "obj";
    case MeshFormat::Off: return "off";
    case MeshFormat::Ply: return "ply";
    case MeshFormat::Stl: return "stl";
  }
  return "";
}

OpenMesh::Vec3d bounding_box_size(const TriMesh& m) {
  if (m.n_vertices() == 0) return {0, 0, 0};
  OpenMesh::Vec3d lo = m.point(*m.vertices_begin()), hi = lo;
  for (auto v : m.vertices()) {
    lo.minimize(m.point(v));
    hi.maximize(m.point(v));
  }
  return hi - lo;
}

namespace {

using OpenMesh::Vec3d;
using OpenMesh::Vec3f;
namespace omio = OpenMesh::IO;

// Receives what OpenMesh's readers parse: vertices and polygons, untouched.
class SoupImporter final : public omio::BaseImporter {
 public:
  std::vector<Vec3d> points;
  std::vector<std::vector<int>> faces;

  OpenMesh::VertexHandle add_vertex(const Vec3f& p) override { return add_vertex(Vec3d(p)); }
  OpenMesh::VertexHandle add_vertex(const Vec3d& p) override {
    points.push_back(p);
    return OpenMesh::VertexHandle(static_cast<int>(points.size() - 1));
  }
  OpenMesh::VertexHandle add_vertex() override { return add_vertex(Vec3d(0, 0, 0)); }
  OpenMesh::HalfedgeHandle add_edge(OpenMesh::VertexHandle, OpenMesh::VertexHandle) override {
    return OpenMesh::HalfedgeHandle();
  }
  OpenMesh::FaceHandle add_face(const VHandles& idx) override {
    std::vector<int> f;
    f.reserve(idx.size());
    for (auto v : idx) f.push_back(v.idx());
    faces.push_back(std::move(f));
    return OpenMesh::FaceHandle(static_cast<int>(faces.size() - 1));
  }
  OpenMesh::FaceHandle add_face(OpenMesh::HalfedgeHandle) override { return OpenMesh::FaceHandle(); }
  void add_face_texcoords(OpenMesh::FaceHandle, OpenMesh::VertexHandle, const std::vector<OpenMesh::Vec2f>&) override {}
  void add_face_texcoords(OpenMesh::FaceHandle, OpenMesh::VertexHandle, const std::vector<Vec3f>&) override {}
  void set_face_texindex(OpenMesh::FaceHandle, int) override {}
  void set_point(OpenMesh::VertexHandle v, const Vec3f& p) override {
    if (v.idx() >= 0 && static_cast<std::size_t>(v.idx()) < points.size()) points[v.idx()] = Vec3d(p);
  }
  void set_halfedge(OpenMesh::VertexHandle, OpenMesh::HalfedgeHandle) override {}
  void set_normal(OpenMesh::VertexHandle, const Vec3f&) override {}
  void set_normal(OpenMesh::VertexHandle, const Vec3d&) override {}
  void set_color(OpenMesh::VertexHandle, const OpenMesh::Vec3uc&) override {}
  void set_color(OpenMesh::VertexHandle, const OpenMesh::Vec4uc&) override {}
  void set_color(OpenMesh::VertexHandle, const Vec3f&) override {}
  void set_color(OpenMesh::VertexHandle, const OpenMesh::Vec4f&) override {}
  void set_texcoord(OpenMesh::VertexHandle, const OpenMesh::Vec2f&) override {}
  void set_status(OpenMesh::VertexHandle, const OpenMesh::Attributes::StatusInfo&) override {}
  void set_next(OpenMesh::HalfedgeHandle, OpenMesh::HalfedgeHandle) override {}
  void set_face(OpenMesh::HalfedgeHandle, OpenMesh::FaceHandle) override {}
  void request_face_texcoords2D() override {}
  void set_texcoord(OpenMesh::HalfedgeHandle, const OpenMesh::Vec2f&) override {}
  void set_texcoord(OpenMesh::VertexHandle, const Vec3f&) override {}
  void set_texcoord(OpenMesh::HalfedgeHandle, const Vec3f&) override {}
  void set_status(OpenMesh::HalfedgeHandle, const OpenMesh::Attributes::StatusInfo&) override {}
  void set_color(OpenMesh::EdgeHandle, const OpenMesh::Vec3uc&) override {}
  void set_color(OpenMesh::EdgeHandle, const OpenMesh::Vec4uc&) override {}
  void set_color(OpenMesh::EdgeHandle, const Vec3f&) override {}
  void set_color(OpenMesh::EdgeHandle, const OpenMesh::Vec4f&) override {}
  void set_status(OpenMesh::EdgeHandle, const OpenMesh::Attributes::StatusInfo&) override {}
  void set_normal(OpenMesh::FaceHandle, const Vec3f&) override {}
  void set_normal(OpenMesh::FaceHandle, const Vec3d&) override {}
  void set_color(OpenMesh::FaceHandle, const OpenMesh::Vec3uc&) override {}
  void set_color(OpenMesh::FaceHandle, const OpenMesh::Vec4uc&) override {}
  void set_color(OpenMesh::FaceHandle, const Vec3f&) override {}
  void set_color(OpenMesh::FaceHandle, const OpenMesh::Vec4f&) override {}
  void set_status(OpenMesh::FaceHandle, const OpenMesh::Attributes::StatusInfo&) override {}
  void add_texture_information(int, std::string) override {}
  std::size_t n_vertices() const override { return points.size(); }
  std::size_t n_faces() const override { return faces.size(); }
  std::size_t n_edges() const override { return 0; }
};

// A read-only, seekable stream buffer over the caller's bytes, so OpenMesh's
// readers see the file without it being copied.
class ByteStreamBuf final : public std::streambuf {
 public:
  explicit ByteStreamBuf(std::string_view data) {
    char* p = const_cast<char*>(data.data());  // never written: no put area
    setg(p, p, p + data.size());
  }

 protected:
  pos_type seekoff(off_type off, std::ios_base::seekdir dir, std::ios_base::openmode which) override {
    if (!(which & std::ios_base::in)) return pos_type(off_type(-1));
    off_type base = dir == std::ios_base::beg ? 0 : dir == std::ios_base::cur ? gptr() - eback() : egptr() - eback();
    off_type to = base + off;
    if (to < 0 || to > egptr() - eback()) return pos_type(off_type(-1));
    setg(eback(), eback() + to, egptr());
    return pos_type(to);
  }
  pos_type seekpos(pos_type pos, std::ios_base::openmode which) override {
    return seekoff(off_type(pos), std::ios_base::beg, which);
  }
};

struct UnionFind {
  std::vector<int> parent;
  explicit UnionFind(std::size_t n) : parent(n) { std::iota(parent.begin(), parent.end(), 0); }
  int find(int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  }
  void unite(int a, int b) { parent[find(a)] = find(b); }
};

std::uint64_t edge_key(int a, int b) {
  if (a > b) std::swap(a, b);
  return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(a)) << 32) | static_cast<std::uint32_t>(b);
}

struct Tri {
  std::array<int, 3> v;
  int source_face;
};

Error fail(std::string msg, std::string_view src, std::int64_t face = -1, std::int64_t vertex = -1) {
  Where w;
  w.file = std::string(src);
  w.face = face;
  w.vertex = vertex;
  return make_error(ErrorCode::InvalidArgument, std::move(msg), std::move(w));
}

bool is_binary_stl(std::span<const std::byte> b) {
  if (b.size() < 84) return false;
  std::uint32_t n;
  std::memcpy(&n, b.data() + 80, 4);
  return b.size() == 84 + static_cast<std::uint64_t>(n) * 50;
}

// Lines of a text file, numbered from 1, without their line ends.
class LineReader {
 public:
  explicit LineReader(std::string_view text) : text_(text) {}
  bool next(std::string& out) {
    if (pos_ >= text_.size()) return false;
    std::size_t end = text_.find('\n', pos_);
    if (end == std::string_view::npos) end = text_.size();
    out.assign(text_.substr(pos_, end - pos_));
    if (!out.empty() && out.back() == '\r') out.pop_back();
    pos_ = end + 1;
    ++line_;
    return true;
  }
  std::int64_t line() const { return line_; }
  std::size_t offset() const { return std::min(pos_, text_.size()); }

 private:
  std::string_view text_;
  std::size_t pos_ = 0;
  std::int64_t line_ = 0;
};

struct TextProblem {
  std::string message;
  std::int64_t line = 0;
  std::int64_t face = -1;
  std::int64_t vertex = -1;
};

bool whole_number(const std::string& t, long long& v) {
  if (t.empty()) return false;
  char* end = nullptr;
  errno = 0;
  v = std::strtoll(t.c_str(), &end, 10);
  return *end == '\0' && errno == 0;
}
bool real_number(const std::string& t) {
  if (t.empty()) return false;
  char* end = nullptr;
  (void)std::strtod(t.c_str(), &end);
  return *end == '\0';
}

// OpenMesh's OBJ and OFF readers assert (abort the process) on some malformed
// lines, so the statements it reads are checked here first, strictly.
// OpenMesh's OBJ and OFF readers assert (abort the process) on some malformed
// lines, and text readers misread "nan" and "inf", so the statements they read
// are checked here first, strictly.
std::optional<TextProblem> check_text_body(std::string_view text, MeshFormat f) {
  const bool ascii_stl = f == MeshFormat::Stl && text.substr(0, 5) == "solid";
  if (f != MeshFormat::Obj && f != MeshFormat::Off && !ascii_stl) return std::nullopt;
  std::int64_t vertices = 0, faces = 0;
  long long off_nv = -1, off_nf = -1;
  int off_stage = 0;  // 0 keyword/counts, 1 vertices, 2 faces
  LineReader lines(text);
  std::int64_t line_no = 0;
  // Three finite coordinates from tokens [first, first + 3).
  auto coordinates = [&](const std::vector<std::string>& tok, std::size_t first,
                         const char* what) -> std::optional<TextProblem> {
    for (std::size_t i = first; i < first + 3; ++i) {
      if (!real_number(tok[i]))
        return TextProblem{std::string(what) + " coordinate '" + tok[i].substr(0, 20) + "' is not a number", line_no};
      if (!std::isfinite(std::strtod(tok[i].c_str(), nullptr)))
        return TextProblem{"vertex " + std::to_string(vertices) + " has a NaN or infinite coordinate", line_no, -1,
                           vertices};
    }
    return std::nullopt;
  };
  for (std::string line; lines.next(line);) {
    line_no = lines.line();
    if (ascii_stl) {
      std::istringstream in(line);
      std::vector<std::string> tok;
      for (std::string t; in >> t;) tok.push_back(t);
      if (tok.empty() || tok[0] != "vertex") continue;
      if (tok.size() != 4) return TextProblem{"STL vertex needs 3 coordinates", line_no};
      if (auto p = coordinates(tok, 1, "STL vertex")) return p;
      ++vertices;
      continue;
    }
    for (unsigned char c : line)
      if ((c < 0x20 && c != '\t') || c == 0x7f)
        return TextProblem{"control character in the file", line_no};
    std::istringstream in(line);
    std::vector<std::string> tok;
    for (std::string t; in >> t;) tok.push_back(t);
    if (tok.empty() || tok[0][0] == '#') continue;
    if (f == MeshFormat::Obj) {
      const std::string& k = tok[0];
      if (k == "v") {
        if (tok.size() < 4 || tok.size() > 7)
          return TextProblem{"OBJ vertex needs 3 coordinates", line_no};
        if (auto p = coordinates(tok, 1, "OBJ vertex")) return p;
        for (std::size_t i = 4; i < tok.size(); ++i)
          if (!real_number(tok[i])) return TextProblem{"OBJ vertex value '" + tok[i].substr(0, 20) + "' is not a number", line_no};
        ++vertices;
      } else if (k == "f") {
        if (tok.size() < 4) return TextProblem{"OBJ face needs at least 3 vertices", line_no, faces};
        for (std::size_t i = 1; i < tok.size(); ++i) {
          const std::string& t = tok[i];
          std::string parts[3];
          int np = 0;
          std::size_t a = 0;
          for (std::size_t b = 0; b <= t.size(); ++b)
            if (b == t.size() || t[b] == '/') {
              if (np == 3) return TextProblem{"OBJ face corner '" + t.substr(0, 20) + "' has too many parts", line_no, faces};
              parts[np++] = t.substr(a, b - a);
              a = b + 1;
            }
          long long v = 0;
          if (!whole_number(parts[0], v) || v == 0)
            return TextProblem{"OBJ face corner '" + t.substr(0, 20) + "' is not a vertex index", line_no, faces};
          long long resolved = v > 0 ? v : vertices + v + 1;
          if (resolved < 1 || resolved > vertices)
            return TextProblem{"OBJ face refers to vertex " + std::to_string(v) + ", which is not defined before it",
                               line_no, faces};
          for (int q = 1; q < np; ++q) {
            long long x = 0;
            if (!parts[q].empty() && !whole_number(parts[q], x))
              return TextProblem{"OBJ face corner '" + t.substr(0, 20) + "' is malformed", line_no, faces};
          }
        }
        ++faces;
      } else if (k == "vt" || k == "vn" || k == "vp") {
        for (std::size_t i = 1; i < tok.size(); ++i)
          if (!real_number(tok[i])) return TextProblem{"OBJ '" + k + "' value is not a number", line_no};
      } else if (k == "o" || k == "g" || k == "s" || k == "usemtl" || k == "mtllib" || k == "l") {
      } else {
        return TextProblem{"unsupported OBJ statement '" + k.substr(0, 20) + "'", line_no};
      }
    } else {  // OFF
      if (off_stage == 0) {
        std::size_t i = 0;
        if (line_no == 1 && tok[0].find("OFF") != std::string::npos) ++i;
        if (i == tok.size()) continue;
        if (tok.size() - i < 2 || !whole_number(tok[i], off_nv) || !whole_number(tok[i + 1], off_nf) || off_nv < 0 ||
            off_nf < 0)
          return TextProblem{"OFF counts line must give the vertex and face counts", line_no};
        if (off_nv == 0 || off_nf == 0)
          return TextProblem{"empty mesh (" + std::to_string(off_nv) + " vertices, " + std::to_string(off_nf) + " faces)",
                             line_no};
        off_stage = 1;
        continue;
      }
      if (off_stage == 1) {
        if (tok.size() < 3) return TextProblem{"OFF vertex needs 3 coordinates", line_no};
        if (auto p = coordinates(tok, 0, "OFF vertex")) return p;
        if (++vertices == off_nv) off_stage = 2;
        continue;
      }
      if (faces == off_nf) break;  // trailing content is ignored, as OpenMesh does
      long long n = 0;
      if (!whole_number(tok[0], n) || n < 3 || static_cast<std::size_t>(n) + 1 > tok.size())
        return TextProblem{"OFF face must give a vertex count (3 or more) and that many indices", line_no, faces};
      for (long long i = 1; i <= n; ++i) {
        long long v = 0;
        if (!whole_number(tok[i], v) || v < 0 || v >= off_nv)
          return TextProblem{"OFF face refers to vertex '" + tok[i].substr(0, 20) + "', which does not exist", line_no, faces};
      }
      ++faces;
    }
  }
  if (f == MeshFormat::Off && off_stage == 0) return TextProblem{"OFF file has no vertex and face counts", line_no};
  if (f == MeshFormat::Obj && (vertices == 0 || faces == 0))
    return TextProblem{"empty mesh (" + std::to_string(vertices) + " vertices, " + std::to_string(faces) + " faces)",
                       line_no};
  if (f == MeshFormat::Off && off_stage > 0 && (vertices < off_nv || faces < off_nf))
    return TextProblem{"OFF file ends before its " + std::to_string(off_nv) + " vertices and " +
                           std::to_string(off_nf) + " faces",
                       line_no};
  return std::nullopt;
}

// A PLY file checked completely before OpenMesh reads it: OpenMesh 9.0's PLY
// reader crashes on malformed headers and allocates without bound on
// malformed ascii bodies. Header lines must be well formed; an ascii body must
// hold exactly the records the header declares; a binary body must be large
// enough for them.
enum class PlyEncoding { Ascii, BinaryLittleEndian, BinaryBigEndian };

std::optional<std::pair<std::string, std::int64_t>> check_ply(std::string_view text, PlyEncoding& encoding) {
  using Problem = std::pair<std::string, std::int64_t>;
  static const std::map<std::string, int> kSize = {
      {"char", 1},  {"uchar", 1},  {"int8", 1},  {"uint8", 1},  {"short", 2},   {"ushort", 2},
      {"int16", 2}, {"uint16", 2}, {"int", 4},   {"uint", 4},   {"int32", 4},   {"uint32", 4},
      {"float", 4}, {"float32", 4}, {"double", 8}, {"float64", 8}};
  struct Property {
    bool list = false;
    int count_size = 0, value_size = 0;
    std::string name;
  };
  struct Element {
    std::string name;
    std::uint64_t count = 0;
    std::vector<Property> props;
  };
  std::vector<Element> elements;
  LineReader lines(text);
  std::int64_t line_no = 1;
  bool format = false, ascii = false, ended = false;
  std::string l;
  if (!lines.next(l) || l != "ply") return Problem{"PLY file must start with 'ply'", 1};
  while (!ended && lines.next(l)) {
    line_no = lines.line();
    for (unsigned char c : l)
      if ((c < 0x20 && c != '\t') || c == 0x7f) return Problem{"control character in the PLY header", line_no};
    std::istringstream in(l);
    std::vector<std::string> tok;
    for (std::string t; in >> t;) tok.push_back(t);
    const std::string w = tok.empty() ? "" : tok[0];
    if (w == "format") {
      if (tok.size() != 3 || tok[2] != "1.0" ||
          (tok[1] != "ascii" && tok[1] != "binary_little_endian" && tok[1] != "binary_big_endian") || format ||
          !elements.empty())
        return Problem{"PLY format line must be 'format ascii|binary_little_endian|binary_big_endian 1.0', once, first",
                       line_no};
      format = true;
      ascii = tok[1] == "ascii";
      encoding = ascii ? PlyEncoding::Ascii
                       : tok[1] == "binary_big_endian" ? PlyEncoding::BinaryBigEndian : PlyEncoding::BinaryLittleEndian;
    } else if (w == "comment" || w == "obj_info") {
    } else if (w == "element") {
      long long count = -1;
      if (!format || tok.size() != 3 || !whole_number(tok[2], count) || count < 0)
        return Problem{"PLY element line must be 'element NAME COUNT', after the format line", line_no};
      elements.push_back({tok[1], static_cast<std::uint64_t>(count), {}});
    } else if (w == "property") {
      if (elements.empty()) return Problem{"PLY property before any element", line_no};
      Property p;
      if (tok.size() == 5 && tok[1] == "list" && kSize.count(tok[2]) && kSize.count(tok[3])) {
        p = {true, kSize.at(tok[2]), kSize.at(tok[3]), tok[4]};
      } else if (tok.size() == 3 && kSize.count(tok[1])) {
        p = {false, 0, kSize.at(tok[1]), tok[2]};
      } else {
        return Problem{"PLY property line must be 'property TYPE NAME' or 'property list TYPE TYPE NAME'", line_no};
      }
      elements.back().props.push_back(p);
    } else if (w == "end_header" && tok.size() == 1) {
      ended = true;
    } else {
      return Problem{"unexpected PLY header line '" + l.substr(0, 40) + "'", line_no};
    }
  }
  if (!format) return Problem{"PLY header has no format line", 2};
  if (!ended) return Problem{"PLY header has no end_header", line_no};
  const Element* vertex = nullptr;
  const Element* face = nullptr;
  for (const auto& e : elements) {
    if (e.name == "vertex") vertex = &e;
    if (e.name == "face") face = &e;
  }
  if (!vertex || !face) return Problem{"PLY file needs vertex and face elements", line_no};
  int xyz = 0;
  for (const auto& p : vertex->props) xyz += !p.list && (p.name == "x" || p.name == "y" || p.name == "z");
  if (xyz != 3) return Problem{"PLY vertex element needs x, y and z properties", line_no};
  bool has_list = false;
  for (const auto& p : face->props) has_list |= p.list;
  if (!has_list) return Problem{"PLY face element needs a vertex index list", line_no};

  const std::size_t pos = lines.offset();
  const std::uint64_t remaining = text.size() - pos;
  if (!ascii) {
    std::uint64_t need = 0;
    for (const auto& e : elements) {
      std::uint64_t rec = 0;
      for (const auto& p : e.props) rec += p.list ? static_cast<std::uint64_t>(p.count_size) : p.value_size;
      if (rec && e.count > remaining / rec) return Problem{"PLY element '" + e.name + "' is larger than the file", line_no};
      need += rec * e.count;
    }
    if (need > remaining) return Problem{"PLY binary body is shorter than its header declares", line_no};
    return std::nullopt;
  }
  // ascii: walk the tokens record by record.
  std::istringstream body{std::string(text.substr(pos))};
  const std::int64_t body_line = line_no;
  for (const auto& e : elements) {
    if (e.count > remaining) return Problem{"PLY element '" + e.name + "' count exceeds the file size", body_line};
    for (std::uint64_t r = 0; r < e.count; ++r)
      for (const auto& p : e.props) {
        std::string t;
        if (p.list) {
          long long n = -1;
          if (!(body >> t) || !whole_number(t, n) || n < 0 || n > 1000)
            return Problem{"PLY " + e.name + " " + std::to_string(r) + ": bad list length", body_line};
          for (long long k = 0; k < n; ++k) {
            long long v = 0;
            if (!(body >> t) || !real_number(t))
              return Problem{"PLY " + e.name + " " + std::to_string(r) + ": list value missing or not a number", body_line};
            if (&e == face && p.name.find("vertex") != std::string::npos &&
                (!whole_number(t, v) || v < 0 || static_cast<std::uint64_t>(v) >= vertex->count))
              return Problem{"PLY face " + std::to_string(r) + " refers to vertex " + t.substr(0, 20) + ", which does not exist",
                             body_line};
          }
        } else if (!(body >> t) || !real_number(t)) {
          return Problem{"PLY " + e.name + " " + std::to_string(r) + ": value missing or not a number", body_line};
        }
      }
  }
  return std::nullopt;
}

}  // namespace

Expected<Mesh> load_mesh(std::span<const std::byte> bytes, MeshFormat format, const MeshOptions& opt,
                         std::string_view src) {
  if (opt.scale_mm_per_unit && opt.size_mm)
    return fail("give either a scale (mm per unit) or a size (mm), not both", src);
  if (opt.scale_mm_per_unit && !(*opt.scale_mm_per_unit > 0 && std::isfinite(*opt.scale_mm_per_unit)))
    return fail("scale must be a positive number of millimetres per mesh unit", src);
  if (opt.size_mm && !(*opt.size_mm > 0 && std::isfinite(*opt.size_mm)))
    return fail("size must be a positive number of millimetres", src);

  // --- read the soup with OpenMesh's reader for the format
  if (bytes.empty()) return fail("empty file", src);
  // OpenMesh prints reader warnings (missing .mtl files, ...) to stderr;
  // knitd reports problems through its errors instead.
  omerr().disable();
  omlog().disable();
  omout().disable();
  SoupImporter soup;
  {
    const std::string_view data(reinterpret_cast<const char*>(bytes.data()), bytes.size());
    PlyEncoding ply = PlyEncoding::Ascii;
    if (auto bad = format == MeshFormat::Ply ? check_ply(data, ply) : std::nullopt) {
      Where w;
      w.file = std::string(src);
      w.line = bad->second;
      return make_error(ErrorCode::InvalidArgument, bad->first, std::move(w));
    }
    if (auto bad = check_text_body(data, format)) {
      Where w;
      w.file = std::string(src);
      w.line = bad->line;
      w.face = bad->face;
      w.vertex = bad->vertex;
      return make_error(ErrorCode::InvalidArgument, bad->message, std::move(w));
    }
    ByteStreamBuf buffer(data);
    std::istream in(&buffer);
    omio::Options ro;
    if (format == MeshFormat::Stl && is_binary_stl(bytes)) ro += omio::Options::Binary;
    if (format == MeshFormat::Ply && ply != PlyEncoding::Ascii) {
      ro += omio::Options::Binary;
      ro += ply == PlyEncoding::BinaryBigEndian ? omio::Options::MSB : omio::Options::LSB;
    }
    if (!omio::IOManager().read(in, std::string(extension(format)), soup, ro))
      return fail("cannot read the file as " + std::string(extension(format)) + " (unreadable or malformed)", src);
  }
  const auto nv = soup.points.size();
  if (nv == 0 || soup.faces.empty())
    return fail("empty mesh (" + std::to_string(nv) + " vertices, " + std::to_string(soup.faces.size()) + " faces)",
                src);
  for (std::size_t i = 0; i < nv; ++i) {
    const Vec3d& p = soup.points[i];
    if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]))
      return fail("vertex " + std::to_string(i) + " has a NaN or infinite coordinate", src, -1,
                  static_cast<std::int64_t>(i));
  }
  std::size_t tri_count = 0;
  for (std::size_t f = 0; f < soup.faces.size(); ++f) {
    const auto& face = soup.faces[f];
    if (face.size() < 3)
      return fail("face " + std::to_string(f) + " has " + std::to_string(face.size()) + " vertices (needs 3 or more)",
                  src, static_cast<std::int64_t>(f));
    for (std::size_t k = 0; k < face.size(); ++k) {
      if (face[k] < 0 || static_cast<std::size_t>(face[k]) >= nv)
        return fail("face " + std::to_string(f) + " refers to vertex " + std::to_string(face[k]) + ", which does not exist (" +
                        std::to_string(nv) + " vertices)",
                    src, static_cast<std::int64_t>(f));
      for (std::size_t j = 0; j < k; ++j)
        if (face[j] == face[k])
          return fail("degenerate face " + std::to_string(f) + ": vertex " + std::to_string(face[k]) + " appears twice",
                      src, static_cast<std::int64_t>(f), face[k]);
    }
    tri_count += face.size() - 2;
  }
  if (tri_count > opt.max_faces)
    return fail("mesh has " + std::to_string(tri_count) + " triangles, more than the limit of " +
                    std::to_string(opt.max_faces),
                src);

  // --- weld vertices closer than the tolerance (grid hashing)
  Vec3d lo = soup.points[0], hi = lo;
  for (const auto& p : soup.points) {
    lo.minimize(p);
    hi.maximize(p);
  }
  const double diag = (hi - lo).norm();
  const double tol = opt.weld_tolerance * diag;
  std::vector<int> rep(nv);
  std::size_t welded = 0;
  {
    const double cell = tol > 0 ? tol : 1.0;
    auto key = [&](const Vec3d& p, int dx, int dy, int dz) {
      // Grid cell of a coordinate, clamped so huge coordinates cannot overflow.
      auto c = [&](double x, int d) {
        double q = std::floor(x / cell);
        q = std::isfinite(q) ? std::clamp(q, -4.0e18, 4.0e18) : 0.0;
        return static_cast<std::int64_t>(q) + d;
      };
      std::uint64_t h = static_cast<std::uint64_t>(c(p[0], dx)) * 73856093u ^
                        static_cast<std::uint64_t>(c(p[1], dy)) * 19349663u ^
                        static_cast<std::uint64_t>(c(p[2], dz)) * 83492791u;
      return h;
    };
    std::unordered_multimap<std::uint64_t, int> grid;
    grid.reserve(nv * 2);
    for (std::size_t i = 0; i < nv; ++i) {
      const Vec3d& p = soup.points[i];
      int found = -1;
      if (tol > 0) {
        for (int dx = -1; dx <= 1 && found < 0; ++dx)
          for (int dy = -1; dy <= 1 && found < 0; ++dy)
            for (int dz = -1; dz <= 1 && found < 0; ++dz) {
              auto range = grid.equal_range(key(p, dx, dy, dz));
              for (auto it = range.first; it != range.second; ++it)
                if ((soup.points[it->second] - p).norm() <= tol) {
                  found = it->second;
                  break;
                }
            }
      } else {
        auto range = grid.equal_range(key(p, 0, 0, 0));
        for (auto it = range.first; it != range.second; ++it)
          if (soup.points[it->second] == p) {
            found = it->second;
            break;
          }
      }
      if (found >= 0) {
        rep[i] = found;
        ++welded;
      } else {
        rep[i] = static_cast<int>(i);
        grid.emplace(key(p, 0, 0, 0), static_cast<int>(i));
      }
    }
  }

  // --- triangulate (fans), drop faces collapsed by welding or of zero area
  // A quad takes its other diagonal where the fan's is already an edge (of a
  // polygon, or a diagonal taken before): two quads round a vertex of
  // valence two would otherwise both cut along the same diagonal, an edge
  // of four triangles.
  std::unordered_set<std::uint64_t> taken;
  const bool quads = std::any_of(soup.faces.begin(), soup.faces.end(), [](const auto& face) { return face.size() == 4; });
  if (quads)
    for (const auto& face : soup.faces)
      for (std::size_t k = 0; k < face.size(); ++k) taken.insert(edge_key(rep[face[k]], rep[face[(k + 1) % face.size()]]));
  std::vector<Tri> tris;
  tris.reserve(tri_count);
  std::size_t zero_area = 0;
  const double area_eps = 1e-14 * diag * diag;
  std::vector<int> quad(4);
  for (std::size_t f = 0; f < soup.faces.size(); ++f) {
    const auto* face = &soup.faces[f];
    if (face->size() == 4) {
      const int a = rep[(*face)[0]], b = rep[(*face)[1]], c = rep[(*face)[2]], d = rep[(*face)[3]];
      const bool other = taken.count(edge_key(a, c)) && !taken.count(edge_key(b, d));
      quad = other ? std::vector<int>{(*face)[1], (*face)[2], (*face)[3], (*face)[0]} : *face;
      taken.insert(other ? edge_key(b, d) : edge_key(a, c));
      face = &quad;
    }
    for (std::size_t k = 1; k + 1 < face->size(); ++k) {
      Tri t{{rep[(*face)[0]], rep[(*face)[k]], rep[(*face)[k + 1]]}, static_cast<int>(f)};
      const Vec3d &a = soup.points[t.v[0]], &b = soup.points[t.v[1]], &c = soup.points[t.v[2]];
      if (t.v[0] == t.v[1] || t.v[1] == t.v[2] || t.v[0] == t.v[2] || 0.5 * ((b - a) % (c - a)).norm() <= area_eps) {
        ++zero_area;
        continue;
      }
      tris.push_back(t);
    }
  }
  if (tris.empty()) return fail("every face has zero area", src);

  // --- edges: manifold and consistently oriented
  struct EdgeUse {
    int tri;
    int from;  // the directed edge in this triangle goes from -> to
  };
  std::unordered_map<std::uint64_t, std::vector<EdgeUse>> edges;
  edges.reserve(tris.size() * 2);
  for (std::size_t t = 0; t < tris.size(); ++t)
    for (int k = 0; k < 3; ++k) {
      int a = tris[t].v[k], b = tris[t].v[(k + 1) % 3];
      edges[edge_key(a, b)].push_back({static_cast<int>(t), a});
    }
  std::size_t boundary_edges = 0;
  for (const auto& [key, uses] : edges) {
    int a = static_cast<int>(key >> 32), b = static_cast<int>(key & 0xffffffffu);
    if (uses.size() > 2) {
      // The file's faces, each once (a polygon's triangles name one face).
      std::vector<int> faces;
      for (const auto& u : uses)
        if (std::find(faces.begin(), faces.end(), tris[u.tri].source_face) == faces.end())
          faces.push_back(tris[u.tri].source_face);
      std::string fs;
      for (int f : faces) fs += (fs.empty() ? "" : ", ") + std::to_string(f);
      const std::string what = faces.size() == uses.size()
                                   ? std::to_string(uses.size()) + " faces (" + fs + ")"
                                   : std::to_string(uses.size()) + " triangles of faces " + fs;
      return fail("non-manifold edge between vertices " + std::to_string(a) + " and " + std::to_string(b) + ": shared by " +
                      what,
                  src, tris[uses[0].tri].source_face, a);
    }
    if (uses.size() == 1) ++boundary_edges;
    if (uses.size() == 2 && uses[0].from == uses[1].from)
      return fail("inconsistent orientation: faces " + std::to_string(tris[uses[0].tri].source_face) + " and " +
                      std::to_string(tris[uses[1].tri].source_face) + " traverse the edge between vertices " +
                      std::to_string(a) + " and " + std::to_string(b) + " in the same direction",
                  src, tris[uses[1].tri].source_face, a);
  }

  // --- connected components
  {
    UnionFind uf(tris.size());
    for (const auto& [key, uses] : edges)
      if (uses.size() == 2) uf.unite(uses[0].tri, uses[1].tri);
    std::unordered_map<int, std::size_t> sizes;
    for (std::size_t t = 0; t < tris.size(); ++t) ++sizes[uf.find(static_cast<int>(t))];
    if (sizes.size() > 1) {
      std::vector<std::size_t> s;
      for (const auto& kv : sizes) s.push_back(kv.second);
      std::sort(s.rbegin(), s.rend());
      std::string list;
      for (std::size_t i = 0; i < s.size() && i < 8; ++i) list += (i ? ", " : "") + std::to_string(s[i]);
      if (s.size() > 8) list += ", ...";
      return fail("mesh has " + std::to_string(sizes.size()) + " connected components (" + list +
                      " triangles); knitd knits one connected surface",
                  src);
    }
  }

  // --- vertices: the faces around each must form one fan
  {
    std::vector<std::vector<int>> vf(nv);
    for (std::size_t t = 0; t < tris.size(); ++t)
      for (int v : tris[t].v) vf[v].push_back(static_cast<int>(t));
    for (std::size_t v = 0; v < nv; ++v) {
      const auto& around = vf[v];
      if (around.size() < 2) continue;
      UnionFind uf(around.size());
      for (std::size_t i = 0; i < around.size(); ++i) {
        const Tri& ti = tris[around[i]];
        for (int k = 0; k < 3; ++k) {
          int w = ti.v[k];
          if (w == static_cast<int>(v)) continue;
          for (const auto& u : edges[edge_key(static_cast<int>(v), w)]) {
            auto j = std::find(around.begin(), around.end(), u.tri) - around.begin();
            uf.unite(static_cast<int>(i), static_cast<int>(j));
          }
        }
      }
      int fans = 0;
      for (std::size_t i = 0; i < around.size(); ++i) fans += uf.find(static_cast<int>(i)) == static_cast<int>(i);
      if (fans > 1)
        return fail("non-manifold vertex " + std::to_string(v) + ": its faces form " + std::to_string(fans) +
                        " separate fans (the surface touches itself there)",
                    src, tris[around[0]].source_face, static_cast<std::int64_t>(v));
    }
  }

  // --- build the TriMesh from referenced vertices only
  Mesh out;
  std::vector<int> new_index(nv, -1);
  std::size_t used = 0;
  for (const auto& t : tris)
    for (int v : t.v)
      if (new_index[v] < 0) new_index[v] = static_cast<int>(used++);
  const std::size_t unreferenced = nv - welded - used;
  std::vector<int> order(used);
  for (std::size_t v = 0; v < nv; ++v)
    if (new_index[v] >= 0) order[new_index[v]] = static_cast<int>(v);
  double scale = 1.0;
  if (opt.scale_mm_per_unit) scale = *opt.scale_mm_per_unit;
  if (opt.size_mm) {
    Vec3d ext = hi - lo;
    double longest = std::max({ext[0], ext[1], ext[2]});
    if (!(longest > 0)) return fail("mesh has no extent; cannot scale it to a size", src);
    scale = *opt.size_mm / longest;
  }
  out.mm_per_unit = scale;
  out.tri.reserve(used, tris.size() * 3 / 2, tris.size());
  for (int v : order) out.tri.add_vertex(soup.points[v] * scale);
  for (const auto& t : tris) {
    auto fh = out.tri.add_face(OpenMesh::VertexHandle(new_index[t.v[0]]), OpenMesh::VertexHandle(new_index[t.v[1]]),
                               OpenMesh::VertexHandle(new_index[t.v[2]]));
    if (!fh.is_valid())
      return make_error(ErrorCode::Internal, "could not add face " + std::to_string(t.source_face) + " to the mesh",
                        Where{std::string(src), 0, 0, t.source_face, -1});
    out.source_face.push_back(t.source_face);
  }
  if (welded) out.repairs.push_back({"welded duplicate vertices", welded});
  if (zero_area) out.repairs.push_back({"dropped zero-area faces", zero_area});
  if (unreferenced) out.repairs.push_back({"dropped unreferenced vertices", unreferenced});

  // Boundary loops: walk boundary halfedges.
  {
    std::vector<bool> seen(out.tri.n_halfedges(), false);
    for (auto h : out.tri.halfedges()) {
      if (!out.tri.is_boundary(h) || seen[h.idx()]) continue;
      ++out.boundary_loops;
      auto c = h;
      do {
        seen[c.idx()] = true;
        c = out.tri.next_halfedge_handle(c);
      } while (c != h && !seen[c.idx()]);
    }
  }
  (void)boundary_edges;
  return out;
}

Expected<std::size_t> refine(Mesh& mesh, double max_edge, std::size_t max_faces) {
  if (!(max_edge > 0) || !std::isfinite(max_edge))
    return make_error(ErrorCode::InvalidArgument, "refine: the edge length limit must be a positive number");
  TriMesh& m = mesh.tri;
  std::size_t splits = 0;
  const double max2 = max_edge * max_edge;
  // Each split adds two faces; estimate the total before starting.
  {
    double need = 0;
    for (auto f : m.faces()) {
      double longest = 0;
      for (auto h : m.fh_range(f)) longest = std::max(longest, m.calc_edge_sqr_length(h));
      need += std::max(1.0, longest / max2);  // faces scale with (edge / limit)^2
    }
    if (!(need <= static_cast<double>(max_faces))) {  // also catches inf and NaN
      char estimate[32];
      std::snprintf(estimate, sizeof estimate, "%.3g", need);
      return make_error(ErrorCode::InvalidArgument,
                        std::string("refine: about ") + estimate +
                            " faces would be needed for edges of at most " + std::to_string(max_edge) +
                            " mm, more than the limit of " + std::to_string(max_faces) + " (is the mesh scaled right?)");
    }
  }
  // Each face remembers the face it was split from (split_copy copies it).
  OpenMesh::FPropHandleT<int> origin;
  m.add_property(origin);
  for (auto f : m.faces()) m.property(origin, f) = f.idx();
  auto keep_sources = [&] {
    std::vector<std::int64_t> src(m.n_faces());
    for (auto f : m.faces()) {
      const int o = m.property(origin, f);
      src[f.idx()] = static_cast<std::size_t>(o) < mesh.source_face.size() ? mesh.source_face[o] : o;
    }
    mesh.source_face = std::move(src);
    m.remove_property(origin);
  };
  for (;;) {
    std::vector<OpenMesh::EdgeHandle> long_edges;
    for (auto e : m.edges()) {
      auto h = m.halfedge_handle(e, 0);
      if ((m.point(m.to_vertex_handle(h)) - m.point(m.from_vertex_handle(h))).sqrnorm() > max2) long_edges.push_back(e);
    }
    if (long_edges.empty()) break;
    // Longest first keeps the triangles well shaped.
    std::sort(long_edges.begin(), long_edges.end(), [&](auto a, auto b) {
      return m.calc_edge_sqr_length(a) > m.calc_edge_sqr_length(b);
    });
    for (auto e : long_edges) {
      if (m.calc_edge_sqr_length(e) <= max2) continue;
      auto h = m.halfedge_handle(e, 0);
      auto mid = (m.point(m.to_vertex_handle(h)) + m.point(m.from_vertex_handle(h))) * 0.5;
      m.split_copy(e, m.add_vertex(mid));
      ++splits;
      if (m.n_faces() > max_faces) {
        keep_sources();
        return make_error(ErrorCode::InvalidArgument,
                          "refine: more than " + std::to_string(max_faces) + " faces; stopped");
      }
    }
  }
  keep_sources();
  return splits;
}

Error in_input_faces(const Mesh& mesh, Error e, std::string_view source) {
  if (e.where.face >= 0 && static_cast<std::size_t>(e.where.face) < mesh.source_face.size())
    e.where.face = mesh.source_face[static_cast<std::size_t>(e.where.face)];
  if (e.where.face >= 0 && e.where.file.empty()) e.where.file = std::string(source);
  return e;
}

}  // namespace knitd::mesh
