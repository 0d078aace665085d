#include "static_mesh.h"

#include <charconv>
#include <cstring>
#include <iterator>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <string_view>
#include <filesystem>
#include <mutex>
#include <set>
#include <sstream>
#include <vector>

#include <OpenMesh/Core/IO/IOManager.hh>
#include <OpenMesh/Core/IO/importer/BaseImporter.hh>
#include <OpenMesh/Core/IO/reader/PLYReader.hh>
#include <OpenMesh/Core/IO/reader/STLReader.hh>
#include <OpenMesh/Core/System/omstream.hh>

#include "dtx/error.h"

namespace dtx {

namespace {

using OpenMesh::EdgeHandle;
using OpenMesh::FaceHandle;
using OpenMesh::HalfedgeHandle;
using OpenMesh::Vec2f;
using OpenMesh::Vec3d;
using OpenMesh::Vec3f;
using OpenMesh::Vec3uc;
using OpenMesh::Vec4f;
using OpenMesh::Vec4uc;
using OpenMesh::VertexHandle;
using Status = OpenMesh::Attributes::StatusInfo;

// Collects vertices and polygons exactly as the file lists them. A PolyMesh
// would duplicate vertices around non-manifold faces (and drop degenerate
// ones), shifting every later vertex index; correspondence markers index the
// file's `v` list, so that must not happen.
class ListImporter final : public OpenMesh::IO::BaseImporter {
 public:
  std::vector<double> points;  // xyz per vertex
  std::vector<int> triangles;  // 3 per triangle
  std::size_t polygons = 0;
  std::size_t bad_faces = 0;   // faces referencing a vertex that does not exist
  std::size_t short_faces = 0; // faces with fewer than 3 vertices
  long bad_index = 0;

  VertexHandle add_vertex(const Vec3f& p) override { return push(p[0], p[1], p[2]); }
  VertexHandle add_vertex(const Vec3d& p) override { return push(p[0], p[1], p[2]); }
  VertexHandle add_vertex() override { return push(0.0, 0.0, 0.0); }
  void set_point(VertexHandle vh, const Vec3f& p) override {
    if (!vh.is_valid() || std::size_t(vh.idx()) >= n_vertices()) return;
    for (int k = 0; k < 3; ++k) points[3 * std::size_t(vh.idx()) + k] = p[k];
  }

  FaceHandle add_face(const VHandles& vs) override {
    ++polygons;
    if (vs.size() < 3) {
      ++short_faces;
      return FaceHandle(int(polygons - 1));
    }
    const long n = long(n_vertices());
    for (const VertexHandle& v : vs)
      if (v.idx() < 0 || v.idx() >= n) {
        if (bad_faces++ == 0) bad_index = v.idx();
        return FaceHandle(int(polygons - 1));
      }
    for (std::size_t k = 1; k + 1 < vs.size(); ++k) {
      triangles.push_back(vs[0].idx());
      triangles.push_back(vs[k].idx());
      triangles.push_back(vs[k + 1].idx());
    }
    return FaceHandle(int(polygons - 1));
  }

  // Everything below is attribute data dtx does not read from static meshes.
  HalfedgeHandle add_edge(VertexHandle, VertexHandle) override { return HalfedgeHandle(); }
  FaceHandle add_face(HalfedgeHandle) override { return FaceHandle(); }
  void add_face_texcoords(FaceHandle, VertexHandle, const std::vector<Vec2f>&) override {}
  void add_face_texcoords(FaceHandle, VertexHandle, const std::vector<Vec3f>&) override {}
  void set_face_texindex(FaceHandle, int) override {}
  void set_halfedge(VertexHandle, HalfedgeHandle) override {}
  void set_normal(VertexHandle, const Vec3f&) override {}
  void set_normal(VertexHandle, const Vec3d&) override {}
  void set_color(VertexHandle, const Vec3uc&) override {}
  void set_color(VertexHandle, const Vec4uc&) override {}
  void set_color(VertexHandle, const Vec3f&) override {}
  void set_color(VertexHandle, const Vec4f&) override {}
  void set_texcoord(VertexHandle, const Vec2f&) override {}
  void set_status(VertexHandle, const Status&) override {}
  void set_next(HalfedgeHandle, HalfedgeHandle) override {}
  void set_face(HalfedgeHandle, FaceHandle) override {}
  void request_face_texcoords2D() override {}
  void set_texcoord(HalfedgeHandle, const Vec2f&) override {}
  void set_texcoord(VertexHandle, const Vec3f&) override {}
  void set_texcoord(HalfedgeHandle, const Vec3f&) override {}
  void set_status(HalfedgeHandle, const Status&) override {}
  void set_color(EdgeHandle, const Vec3uc&) override {}
  void set_color(EdgeHandle, const Vec4uc&) override {}
  void set_color(EdgeHandle, const Vec3f&) override {}
  void set_color(EdgeHandle, const Vec4f&) override {}
  void set_status(EdgeHandle, const Status&) override {}
  void set_normal(FaceHandle, const Vec3f&) override {}
  void set_normal(FaceHandle, const Vec3d&) override {}
  void set_color(FaceHandle, const Vec3uc&) override {}
  void set_color(FaceHandle, const Vec4uc&) override {}
  void set_color(FaceHandle, const Vec3f&) override {}
  void set_color(FaceHandle, const Vec4f&) override {}
  void set_status(FaceHandle, const Status&) override {}
  void add_texture_information(int, std::string) override {}

  void reserve(unsigned int nv, unsigned int, unsigned int nf) override {
    // Header counts come from the file: cap them so a lying header cannot
    // force a huge allocation.
    points.reserve(3 * std::min(nv, 1u << 24));
    triangles.reserve(3 * std::min(nf, 1u << 24));
  }
  std::size_t n_vertices() const override { return points.size() / 3; }
  std::size_t n_faces() const override { return polygons; }
  std::size_t n_edges() const override { return 0; }

 private:
  VertexHandle push(double x, double y, double z) {
    points.push_back(x);
    points.push_back(y);
    points.push_back(z);
    return VertexHandle(int(n_vertices() - 1));
  }
};

// OpenMesh's IOManager and its omerr/omlog streams are process-wide; one
// read at a time, with both streams captured instead of printed.
std::mutex g_openmesh_mutex;

// Keeps the first `cap` characters written to it and drops the rest, so a
// reader stuck printing the same complaint cannot exhaust memory.
class CappedBuffer : public std::streambuf {
 public:
  explicit CappedBuffer(std::size_t cap) : cap_(cap) {}
  const std::string& text() const { return text_; }

 protected:
  int_type overflow(int_type c) override {
    if (c != traits_type::eof() && text_.size() < cap_) text_.push_back(char(c));
    return traits_type::not_eof(c);
  }
  std::streamsize xsputn(const char* s, std::streamsize n) override {
    if (text_.size() < cap_) text_.append(s, std::min<std::size_t>(std::size_t(n), cap_ - text_.size()));
    return n;
  }

 private:
  std::string text_;
  std::size_t cap_;
};

// Swaps the streams' buffers rather than connecting targets: OpenMesh's
// multiplexer leaks every target it disconnects.
class CaptureOpenMeshLog {
 public:
  CaptureOpenMeshLog()
      : err_old_(::omerr().rdbuf(&err_)), log_old_(::omlog().rdbuf(&discard_)), out_old_(::omout().rdbuf(&discard_)) {}
  ~CaptureOpenMeshLog() {
    ::omerr().rdbuf(err_old_);
    ::omlog().rdbuf(log_old_);
    ::omout().rdbuf(out_old_);
  }
  std::string errors() const { return err_.text(); }

 private:
  CappedBuffer err_{4096}, discard_{0};
  std::streambuf* err_old_;
  std::streambuf* log_old_;
  std::streambuf* out_old_;
};

std::vector<std::string> tokens(const std::string& line) {
  std::vector<std::string> t;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i]))) ++i;
    std::size_t j = i;
    while (j < line.size() && !std::isspace(static_cast<unsigned char>(line[j]))) ++j;
    if (j > i) t.push_back(line.substr(i, j - i));
    i = j;
  }
  return t;
}

bool parse_count(const std::string& w, std::uint64_t& out) {
  auto [p, ec] = std::from_chars(w.data(), w.data() + w.size(), out);
  return ec == std::errc() && p == w.data() + w.size();
}

// ASCII OFF, parsed here: OpenMesh's reader ignores counts on the keyword
// line and loops for ever when the counts it reads overpromise.
TriMesh parse_off(const std::string& path, Diagnostics& diag, const ReadOptions& options) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open file");
  std::string line;
  long line_no = 0;
  auto bad = [&](const std::string& why) {
    throw InputError(path + ": line " + std::to_string(line_no) + ": " + why);
  };
  // Next line with content (comments and blank lines skipped), as tokens.
  auto next = [&](std::vector<std::string>& t) {
    while (std::getline(in, line)) {
      ++line_no;
      const std::size_t hash = line.find('#');
      if (hash != std::string::npos) line.resize(hash);
      t = tokens(line);
      if (!t.empty()) return true;
    }
    return false;
  };
  std::vector<std::string> t;
  if (!next(t)) throw InputError(path + ": empty OFF file");
  const std::string& kw = t[0];
  const bool keyword_ok = kw.size() >= 3 && kw.compare(kw.size() - 3, 3, "OFF") == 0 &&
                          kw.substr(0, kw.size() - 3).find_first_not_of("STCN") == std::string::npos;
  if (!keyword_ok) {
    if (kw.find("OFF") != std::string::npos)
      throw UnsupportedError(path + ": OFF variant '" + kw.substr(0, 16) + "' is not supported");
    bad("expected an OFF header");
  }
  if (t.size() > 1 && t[1] == "BINARY") throw UnsupportedError(path + ": binary OFF is not supported");
  std::vector<std::string> counts(t.begin() + 1, t.end());
  while (counts.size() < 2) {
    if (!next(t)) bad("missing vertex and face counts");
    counts.insert(counts.end(), t.begin(), t.end());
  }
  std::uint64_t nv = 0, nf = 0;
  if (!parse_count(counts[0], nv) || !parse_count(counts[1], nf)) bad("malformed vertex/face counts");
  if (nv > options.max_elements || nf > options.max_elements)
    throw InputError(path + ": " + std::to_string(nv) + " vertices / " + std::to_string(nf) +
                     " faces exceed the limit of " + std::to_string(options.max_elements));
  TriMesh mesh;
  mesh.V.resize(Eigen::Index(nv), 3);
  std::vector<int> tris;
  std::vector<int> poly;
  long short_faces = 0;
  for (std::uint64_t v = 0; v < nv; ++v) {
    if (!next(t))
      throw InputError(path + ": file ends after " + std::to_string(v) + " of " + std::to_string(nv) + " vertices");
    if (t.size() < 3) bad("vertex " + std::to_string(v) + " has fewer than 3 coordinates");
    for (int k = 0; k < 3; ++k) {
      double x = 0.0;
      const std::string& w = t[std::size_t(k)];
      auto [p, ec] = std::from_chars(w.data(), w.data() + w.size(), x);
      if (ec == std::errc() && p != w.data() + w.size()) ec = std::errc::invalid_argument;  // `1.5,75`
      if (ec != std::errc() || !std::isfinite(x))
        bad("vertex " + std::to_string(v) + " has a " + (ec == std::errc() ? "non-finite" : "malformed") +
            " coordinate");
      mesh.V(Eigen::Index(v), k) = x;
    }
  }
  for (std::uint64_t f = 0; f < nf; ++f) {
    if (!next(t))
      throw InputError(path + ": file ends after " + std::to_string(f) + " of " + std::to_string(nf) + " faces");
    std::uint64_t k = 0;
    if (!parse_count(t[0], k) || k + 1 > t.size()) bad("face " + std::to_string(f) + " is malformed");
    poly.clear();
    for (std::uint64_t i = 1; i <= k; ++i) {
      std::uint64_t idx = 0;
      if (!parse_count(t[std::size_t(i)], idx)) bad("face " + std::to_string(f) + " has a malformed index");
      if (idx >= nv)
        bad("face " + std::to_string(f) + " references vertex " + std::to_string(idx) + " (" + std::to_string(nv) +
            " vertices)");
      poly.push_back(int(idx));
    }
    if (poly.size() < 3) {
      ++short_faces;
      continue;
    }
    for (std::size_t i = 1; i + 1 < poly.size(); ++i) tris.insert(tris.end(), {poly[0], poly[i], poly[i + 1]});
    if (tris.size() / 3 > options.max_elements)
      throw InputError(path + ": triangle count exceeds the limit of " + std::to_string(options.max_elements));
  }
  const std::size_t nf3 = tris.size() / 3;
  if (nf3 == 0) throw InputError(path + ": mesh has no triangles (" + std::to_string(nv) + " vertices)");
  if (short_faces > 0)
    diag.warn(path + ": skipped " + std::to_string(short_faces) + " face(s) with fewer than 3 vertices");
  mesh.F = Eigen::Map<const Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>>(tris.data(), Eigen::Index(nf3), 3);
  return mesh;
}

// OpenMesh's PLY header parser loops forever on some malformed headers
// (an unknown keyword, for one); dtx checks the header grammar first.
std::string check_ply(const std::string& path, const ReadOptions& options) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open file");
  static const std::set<std::string> scalar = {"char",  "uchar", "short",  "ushort", "int",    "uint",
                                               "float", "double", "int8",  "uint8",  "int16",  "uint16",
                                               "int32", "uint32", "float32", "float64"};
  auto bad = [&](long n, const std::string& why) {
    throw InputError(path + ": malformed PLY header, line " + std::to_string(n) + ": " + why);
  };
  std::string line, format;
  std::size_t read = 0;
  struct Element {
    std::uint64_t count = 0;
    std::uint64_t min_bytes = 0;  // per instance in binary files
  };
  std::vector<Element> elements;
  auto size_of = [](const std::string& type) -> std::uint64_t {
    if (type.find("char") != std::string::npos || type.find("8") != std::string::npos) return 1;
    if (type.find("short") != std::string::npos || type.find("16") != std::string::npos) return 2;
    if (type == "double" || type == "float64") return 8;
    return 4;
  };
  long n = 1;
  for (; std::getline(in, line); ++n) {
    read += line.size() + 1;
    if (read > (1u << 20)) bad(n, "no end_header in the first MiB");
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream ls(line);
    std::vector<std::string> t;
    for (std::string w; ls >> w;) t.push_back(w);
    if (n == 1) {
      if (t.size() != 1 || t[0] != "ply") bad(n, "expected 'ply'");
      continue;
    }
    if (t.empty()) bad(n, "empty line");
    const std::string& k = t[0];
    auto is_count = [](const std::string& w) { return !w.empty() && w.size() < 12 && w.find_first_not_of("0123456789") == std::string::npos; };
    if (k == "end_header") break;
    if (k == "comment" || k == "obj_info") continue;
    if (k == "format") {
      if (t.size() != 3 || t[2] != "1.0" ||
          (t[1] != "ascii" && t[1] != "binary_little_endian" && t[1] != "binary_big_endian"))
        bad(n, "bad format line");
      format = t[1];
    } else if (k == "element") {
      if (t.size() != 3 || !is_count(t[2])) bad(n, "bad element line");
      Element e;
      parse_count(t[2], e.count);
      if (e.count > options.max_elements)
        throw InputError(path + ": PLY element '" + t[1].substr(0, 32) + "' count " + t[2] +
                         " exceeds the limit of " + std::to_string(options.max_elements));
      elements.push_back(e);
    } else if (k == "property") {
      const bool list = t.size() == 5 && t[1] == "list" && scalar.count(t[2]) && scalar.count(t[3]);
      const bool plain = t.size() == 3 && scalar.count(t[1]);
      if (!list && !plain) bad(n, "bad property line");
      if (elements.empty()) bad(n, "property before any element");
      elements.back().min_bytes += size_of(list ? t[2] : t[1]);
    } else {
      bad(n, "unknown keyword '" + k.substr(0, 32) + "'");
    }
  }
  if (!in) throw InputError(path + ": malformed PLY header: no end_header");
  if (format.empty()) throw InputError(path + ": malformed PLY header: no format line");
  // The body must hold what the header promises (one line per instance in ASCII).
  std::uint64_t needed = 0;
  if (format == "ascii") {
    for (const Element& e : elements) needed += e.count;
    std::uint64_t lines = 0;
    while (lines < needed && std::getline(in, line))
      if (line.find_first_not_of(" \t\r") != std::string::npos) ++lines;
    if (lines < needed)
      throw InputError(path + ": PLY header promises " + std::to_string(needed) + " element lines, the file has " +
                       std::to_string(lines));
  } else {
    for (const Element& e : elements) needed += e.count * e.min_bytes;
    const std::streamoff body = in.tellg();
    in.seekg(0, std::ios::end);
    const std::uint64_t rest = std::uint64_t(in.tellg() - body);
    if (rest < needed)
      throw InputError(path + ": PLY header promises at least " + std::to_string(needed) + " bytes of data, the file has " +
                       std::to_string(rest));
  }
  return format;
}

// ASCII PLY, parsed here: OpenMesh's ASCII reader reads a word that is not a
// number (`nan`, `abc`) as an uninitialised count and then allocates without
// bound. The header was checked by check_ply; every body word is checked
// against its property's type, and element instances are read as a stream of
// words (the format does not require one per line).
TriMesh parse_ply_ascii(const std::string& path, Diagnostics& diag, const ReadOptions& options) {
  const std::string text = [&] {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(path + ": cannot open file");
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
  }();
  struct Property {
    std::string name, type, count_type;  // count_type set for lists
  };
  struct Element {
    std::string name;
    std::uint64_t count = 0;
    std::vector<Property> props;
  };
  std::vector<Element> elements;
  std::size_t pos = 0;
  long line_no = 0;
  // header (grammar already checked)
  while (pos < text.size()) {
    std::size_t eol = text.find('\n', pos);
    if (eol == std::string::npos) eol = text.size();
    ++line_no;
    const std::vector<std::string> t = tokens(text.substr(pos, eol - pos));
    pos = eol + 1;
    if (t.empty()) continue;
    if (t[0] == "end_header") break;
    if (t[0] == "element") {
      Element e;
      e.name = t[1];
      parse_count(t[2], e.count);
      elements.push_back(std::move(e));
    } else if (t[0] == "property") {
      if (t[1] == "list")
        elements.back().props.push_back({t[4], t[3], t[2]});
      else
        elements.back().props.push_back({t[2], t[1], ""});
    }
  }
  ++line_no;  // the body starts on the line after end_header
  auto is_float = [](const std::string& type) {
    return type == "float" || type == "double" || type == "float32" || type == "float64";
  };
  auto bad = [&](const std::string& why) {
    throw InputError(path + ": line " + std::to_string(line_no) + ": " + why);
  };
  // next body word
  auto word = [&](std::string_view& w) {
    for (;;) {
      while (pos < text.size() && (text[pos] == ' ' || text[pos] == '\t' || text[pos] == '\r' || text[pos] == '\n')) {
        if (text[pos] == '\n') ++line_no;
        ++pos;
      }
      if (pos >= text.size()) return false;
      const std::size_t b = pos;
      while (pos < text.size() && !std::isspace(static_cast<unsigned char>(text[pos]))) ++pos;
      w = std::string_view(text).substr(b, pos - b);
      return true;
    }
  };
  auto number = [&](const std::string& type, const std::string& what) -> double {
    std::string_view w;
    if (!word(w)) throw InputError(path + ": file ends inside " + what);
    if (is_float(type)) {
      double x = 0.0;
      auto [p, ec] = std::from_chars(w.data(), w.data() + w.size(), x);
      if (ec != std::errc() || p != w.data() + w.size()) bad(what + ": '" + std::string(w.substr(0, 32)) + "' is not a number");
      if (!std::isfinite(x)) bad(what + " is not finite");
      return x;
    }
    long long v = 0;
    auto [p, ec] = std::from_chars(w.data(), w.data() + w.size(), v);
    if (ec != std::errc() || p != w.data() + w.size())
      bad(what + ": '" + std::string(w.substr(0, 32)) + "' is not an integer (" + type + ")");
    if (type.find('u') == 0 && v < 0) bad(what + " is negative (" + type + ")");
    return double(v);
  };
  std::vector<double> points;
  std::vector<int> tris;
  std::vector<long long> poly;
  std::uint64_t nv = 0;
  bool have_vertices = false;
  long short_faces = 0;
  for (const Element& e : elements) {
    const bool vertex = e.name == "vertex", face = e.name == "face";
    int ix = -1, iy = -1, iz = -1, iface = -1;
    for (std::size_t k = 0; k < e.props.size(); ++k) {
      const Property& pr = e.props[k];
      if (vertex && pr.count_type.empty()) {
        if (pr.name == "x") ix = int(k);
        if (pr.name == "y") iy = int(k);
        if (pr.name == "z") iz = int(k);
      }
      if (face && !pr.count_type.empty() && (pr.name == "vertex_indices" || pr.name == "vertex_index")) iface = int(k);
    }
    if (vertex) {
      if (ix < 0 || iy < 0 || iz < 0) throw InputError(path + ": PLY vertex element lacks x, y or z");
      nv = e.count;
      have_vertices = true;
      points.reserve(std::size_t(std::min<std::uint64_t>(nv, 1u << 24)) * 3);
    }
    if (face && iface < 0) throw InputError(path + ": PLY face element lacks a vertex_indices list");
    if (face && !have_vertices) throw InputError(path + ": PLY faces come before the vertices");
    for (std::uint64_t i = 0; i < e.count; ++i) {
      double xyz[3] = {0, 0, 0};
      for (std::size_t k = 0; k < e.props.size(); ++k) {
        const Property& pr = e.props[k];
        const std::string what = e.name.substr(0, 32) + " " + std::to_string(i) + " " + pr.name.substr(0, 32);
        if (pr.count_type.empty()) {
          const double x = number(pr.type, what);
          if (int(k) == ix) xyz[0] = x;
          if (int(k) == iy) xyz[1] = x;
          if (int(k) == iz) xyz[2] = x;
          continue;
        }
        const double n = number(pr.count_type, what + " count");
        if (n < 0 || n > double(text.size())) bad(what + ": list count " + std::to_string((long long)n) + " is impossible");
        if (int(k) == iface) poly.clear();
        for (long long j = 0; j < (long long)n; ++j) {
          const double v = number(pr.type, what);
          if (int(k) != iface) continue;
          if (is_float(pr.type) || v < 0 || v >= double(nv))
            bad("face " + std::to_string(i) + " references vertex " + std::to_string((long long)v) + " (" +
                std::to_string(nv) + " vertices)");
          poly.push_back((long long)v);
        }
      }
      if (vertex) points.insert(points.end(), xyz, xyz + 3);
      if (face) {
        if (poly.size() < 3) {
          ++short_faces;
          continue;
        }
        for (std::size_t k = 1; k + 1 < poly.size(); ++k)
          tris.insert(tris.end(), {int(poly[0]), int(poly[k]), int(poly[k + 1])});
        if (tris.size() / 3 > options.max_elements)
          throw InputError(path + ": triangle count exceeds the limit of " + std::to_string(options.max_elements));
      }
    }
  }
  std::string_view rest;
  if (word(rest)) diag.warn(path + ": data after the last PLY element ignored");
  const std::size_t nf3 = tris.size() / 3;
  if (nf3 == 0) throw InputError(path + ": mesh has no triangles (" + std::to_string(nv) + " vertices)");
  if (short_faces > 0)
    diag.warn(path + ": skipped " + std::to_string(short_faces) + " face(s) with fewer than 3 vertices");
  TriMesh mesh;
  mesh.V = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>(points.data(),
                                                                                    Eigen::Index(nv), 3);
  mesh.F = Eigen::Map<const Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>>(tris.data(), Eigen::Index(nf3), 3);
  return mesh;
}

// Binary STL: 80-byte header, triangle count, 50 bytes per triangle. OpenMesh
// takes a file as binary when its size matches that count, else as ASCII.
void check_stl(const std::string& path, const ReadOptions& options) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) throw InputError(path + ": cannot open file");
  const std::uint64_t size = std::uint64_t(in.tellg());
  if (size < 84) return;
  in.seekg(80);
  std::uint32_t n = 0;
  in.read(reinterpret_cast<char*>(&n), 4);
  if (size == 84 + 50 * std::uint64_t(n) && n > options.max_elements)
    throw InputError(path + ": " + std::to_string(n) + " triangles exceed the limit of " +
                     std::to_string(options.max_elements));
}


// OBJ is parsed here rather than by OpenMesh: its line-by-line stringstream
// parser takes ~70 ms on the camel (these meshes are read many times), and it
// skips a vertex line it cannot parse, shifting every later index.
TriMesh parse_obj(const std::string& path, Diagnostics& diag, const ReadOptions& options) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open file");
  std::vector<double> points;
  std::vector<int> tris;
  std::vector<long> poly;
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  in.seekg(0, std::ios::beg);
  if (size < 0) throw InputError(path + ": cannot determine the file size");
  std::string text(std::size_t(size), '\0');
  if (!in.read(text.data(), size)) throw InputError(path + ": read error");
  points.reserve(std::size_t(size) / 16);
  tris.reserve(std::size_t(size) / 16);

  long line_no = 0, short_faces = 0;
  const char* p = text.data();
  const char* const end = p + text.size();
  if (text.size() >= 3 && std::memcmp(p, "\xEF\xBB\xBF", 3) == 0) p += 3;  // UTF-8 byte order mark
  auto skip_blank = [](const char*& q, const char* e) {
    while (q < e && (*q == ' ' || *q == '\t' || *q == '\r')) ++q;
  };
  // A number ends at a blank, the end of the line or a comment: `1.5,75` is junk, not 1.5.
  auto ends_word = [](const char* q, const char* e) {
    return q >= e || *q == ' ' || *q == '\t' || *q == '\r' || *q == '#';
  };
  auto junk = [&](const char* what) {
    throw InputError(path + ": line " + std::to_string(line_no) + ": " + what);
  };
  while (p < end) {
    ++line_no;
    const char* eol = static_cast<const char*>(std::memchr(p, '\n', std::size_t(end - p)));
    if (!eol) eol = end;
    const char* q = p;
    skip_blank(q, eol);
    if (eol - q > 1 && q[0] == 'v' && (q[1] == ' ' || q[1] == '\t')) {
      q += 2;
      for (int k = 0; k < 3; ++k) {
        skip_blank(q, eol);
        double x = 0.0;
        auto [next, ec] = std::from_chars(q, eol, x);
        if (ec != std::errc() || !std::isfinite(x) || !ends_word(next, eol))
          throw InputError(path + ": line " + std::to_string(line_no) + ": vertex " +
                           std::to_string(points.size() / 3) + " has a " +
                           (ec == std::errc() && ends_word(next, eol) ? "non-finite" : "malformed") + " coordinate");
        points.push_back(x);
        q = next;
      }
      // Optional w or vertex colours: numbers too, nothing else.
      for (int extra = 0;; ++extra) {
        skip_blank(q, eol);
        if (q >= eol || *q == '#') break;
        double x = 0.0;
        auto [next, ec] = std::from_chars(q, eol, x);
        if (ec != std::errc() || !ends_word(next, eol) || extra >= 4)
          junk(("vertex " + std::to_string(points.size() / 3 - 1) + " is followed by junk").c_str());
        q = next;
      }
      if (points.size() / 3 > options.max_elements)
        throw InputError(path + ": vertex count exceeds the limit of " +
                         std::to_string(options.max_elements));
    } else if (eol - q > 1 && q[0] == 'f' && (q[1] == ' ' || q[1] == '\t')) {
      q += 2;
      poly.clear();
      for (;;) {
        skip_blank(q, eol);
        if (q >= eol || *q == '#') break;
        long idx = 0;
        auto [next, ec] = std::from_chars(q, eol, idx);
        if (ec != std::errc())
          throw InputError(path + ": line " + std::to_string(line_no) + ": malformed face");
        // v, v/vt, v//vn or v/vt/vn, each an integer
        const char* r = next;
        for (int slash = 0; slash < 2 && r < eol && *r == '/'; ++slash) {
          ++r;
          if (slash == 0 && r < eol && *r == '/') continue;
          long ignored = 0;
          auto [after, ec2] = std::from_chars(r, eol, ignored);
          if (ec2 != std::errc()) junk("malformed face (texture or normal index)");
          r = after;
        }
        if (!ends_word(r, eol)) junk("malformed face (junk after a vertex index)");
        const long nv = long(points.size() / 3);
        const long v = idx > 0 ? idx - 1 : nv + idx;  // negative: relative to the last vertex
        if (idx == 0 || v < 0 || v >= nv)
          throw InputError(path + ": line " + std::to_string(line_no) + ": face references vertex " +
                           std::to_string(idx) + " but only " + std::to_string(nv) +
                           " vertices are defined before it");
        poly.push_back(v);
        q = r;
      }
      if (poly.size() < 3) {
        ++short_faces;
      } else {
        for (std::size_t k = 1; k + 1 < poly.size(); ++k) {
          tris.push_back(int(poly[0]));
          tris.push_back(int(poly[k]));
          tris.push_back(int(poly[k + 1]));
        }
        if (tris.size() / 3 > options.max_elements)
          throw InputError(path + ": triangle count exceeds the limit of " +
                           std::to_string(options.max_elements));
      }
    }
    p = eol + (eol < end ? 1 : 0);
  }
  const std::size_t nv = points.size() / 3, nf = tris.size() / 3;
  if (nf == 0) throw InputError(path + ": mesh has no triangles (" + std::to_string(nv) + " vertices)");
  if (short_faces > 0)
    diag.warn(path + ": skipped " + std::to_string(short_faces) + " face(s) with fewer than 3 vertices");
  TriMesh mesh;
  mesh.V = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>(points.data(),
                                                                                    Eigen::Index(nv), 3);
  mesh.F = Eigen::Map<const Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>>(tris.data(),
                                                                                 Eigen::Index(nf), 3);
  return mesh;
}

std::string first_lines(const std::string& text, int max_lines) {
  std::istringstream in(text);
  std::string line, out;
  for (int i = 0; i < max_lines && std::getline(in, line);) {
    if (line.empty()) continue;
    if (!out.empty()) out += "; ";
    out += line;
    ++i;
  }
  return out;
}

}  // namespace

TriMesh read_static_mesh(const std::string& path, const std::string& ext, Diagnostics& diag,
                         const ReadOptions& options) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(path + ": file not found");
  if (!fs::is_regular_file(path, ec)) throw InputError(path + ": not a regular file");

  if (ext == "obj") return parse_obj(path, diag, options);
  if (ext == "off") return parse_off(path, diag, options);
  if (ext == "ply" && check_ply(path, options) == "ascii") return parse_ply_ascii(path, diag, options);
  if (ext == "stl") check_stl(path, options);

  ListImporter importer;
  std::string om_errors;
  bool ok = false;
  {
    std::lock_guard lock(g_openmesh_mutex);
    // Referencing the reader singletons registers them with the IOManager.
    (void)OpenMesh::IO::PLYReader();
    (void)OpenMesh::IO::STLReader();
    CaptureOpenMeshLog capture;
    OpenMesh::IO::Options opt;
    try {
      ok = OpenMesh::IO::IOManager().read(path, importer, opt);
    } catch (const std::exception& e) {
      throw InputError(path + ": " + ext + " reader failed: " + e.what());
    }
    om_errors = capture.errors();
  }
  if (!ok) {
    std::string msg = path + ": not a readable " + ext + " mesh";
    if (!om_errors.empty()) msg += " (" + first_lines(om_errors, 3) + ")";
    throw InputError(msg);
  }
  if (importer.bad_faces > 0)
    throw InputError(path + ": " + std::to_string(importer.bad_faces) +
                     " face(s) reference vertices that do not exist (first: index " +
                     std::to_string(importer.bad_index) + ", " +
                     std::to_string(importer.n_vertices()) + " vertices)");
  const std::size_t nv = importer.n_vertices();
  const std::size_t nf = importer.triangles.size() / 3;
  if (nv > options.max_elements)
    throw InputError(path + ": " + std::to_string(nv) + " vertices exceed the limit of " +
                     std::to_string(options.max_elements));
  if (nf > options.max_elements)
    throw InputError(path + ": " + std::to_string(nf) + " triangles exceed the limit of " +
                     std::to_string(options.max_elements));
  if (nf == 0) throw InputError(path + ": mesh has no triangles (" + std::to_string(nv) + " vertices)");
  if (importer.short_faces > 0)
    diag.warn(path + ": skipped " + std::to_string(importer.short_faces) +
              " face(s) with fewer than 3 vertices");
  if (!om_errors.empty()) diag.warn(path + ": " + first_lines(om_errors, 3));

  TriMesh mesh;
  mesh.V.resize(Eigen::Index(nv), 3);
  for (std::size_t i = 0; i < nv; ++i)
    for (int k = 0; k < 3; ++k) {
      const double x = importer.points[3 * i + k];
      if (!std::isfinite(x))
        throw InputError(path + ": vertex " + std::to_string(i) + " has a non-finite coordinate");
      mesh.V(Eigen::Index(i), k) = x;
    }
  mesh.F.resize(Eigen::Index(nf), 3);
  for (std::size_t f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) mesh.F(Eigen::Index(f), k) = importer.triangles[3 * f + k];
  return mesh;
}

}  // namespace dtx
