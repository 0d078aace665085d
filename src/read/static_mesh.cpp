#include "read/static_mesh.h"

#include <charconv>
#include <cstring>
#include <iterator>
#include <cmath>
#include <fstream>
#include <string_view>
#include <filesystem>
#include <mutex>
#include <sstream>
#include <vector>

#include <OpenMesh/Core/IO/IOManager.hh>
#include <OpenMesh/Core/IO/importer/BaseImporter.hh>
#include <OpenMesh/Core/IO/reader/OFFReader.hh>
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

// Swaps the streams' buffers rather than connecting targets: OpenMesh's
// multiplexer leaks every target it disconnects.
class CaptureOpenMeshLog {
 public:
  CaptureOpenMeshLog()
      : err_old_(::omerr().rdbuf(err_.rdbuf())),
        log_old_(::omlog().rdbuf(discard_.rdbuf())),
        out_old_(::omout().rdbuf(discard_.rdbuf())) {}
  ~CaptureOpenMeshLog() {
    ::omerr().rdbuf(err_old_);
    ::omlog().rdbuf(log_old_);
    ::omout().rdbuf(out_old_);
  }
  std::string errors() const { return err_.str(); }

 private:
  std::ostringstream err_, discard_;
  std::streambuf* err_old_;
  std::streambuf* log_old_;
  std::streambuf* out_old_;
};

// OpenMesh's OFF parser skips a vertex line they cannot parse (shifting
// every later index) or leave it uninitialized; check coordinates first.
void check_off_vertices(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open file");
  std::string line;
  long line_no = 0, vertex = 0, off_remaining = -1;
  bool off_header = false;
  auto check_coords = [&](const char* p, const char* end) {
    for (int k = 0; k < 3; ++k) {
      while (p < end && (*p == ' ' || *p == '\t' || *p == '\r')) ++p;
      double x = 0.0;
      auto [next, ec] = std::from_chars(p, end, x);
      if (ec != std::errc() || !std::isfinite(x))
        throw InputError(path + ": line " + std::to_string(line_no) + ": vertex " + std::to_string(vertex) +
                         " has a " + (ec == std::errc() ? "non-finite" : "malformed") + " coordinate");
      p = next;
    }
    ++vertex;
  };
  while (std::getline(in, line)) {
    ++line_no;
    const char* p = line.data();
    const char* end = p + line.size();
    while (p < end && (*p == ' ' || *p == '\t')) ++p;
    if (p == end || *p == '#') continue;
    // OFF: header keyword, then "nv nf ne", then nv vertex lines.
    if (!off_header) {
      if (std::string_view(p, std::size_t(end - p)).rfind("OFF", 0) != 0) return;  // other OFF variants: OpenMesh alone
      if (std::string_view(p, std::size_t(end - p)).find("BINARY") != std::string_view::npos) return;
      off_header = true;
      p += 3;
      while (p < end && (*p == ' ' || *p == '\t' || *p == '\r')) ++p;
      if (p == end) continue;
    }
    if (off_remaining < 0) {
      auto [next, ec] = std::from_chars(p, end, off_remaining);
      if (ec != std::errc() || off_remaining < 0) throw InputError(path + ": malformed OFF header");
      continue;
    }
    if (off_remaining == 0) return;
    check_coords(p, end);
    --off_remaining;
  }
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
  auto skip_blank = [](const char*& q, const char* e) {
    while (q < e && (*q == ' ' || *q == '\t' || *q == '\r')) ++q;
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
        if (ec != std::errc() || !std::isfinite(x))
          throw InputError(path + ": line " + std::to_string(line_no) + ": vertex " +
                           std::to_string(points.size() / 3) + " has a " +
                           (ec == std::errc() ? "non-finite" : "malformed") + " coordinate");
        points.push_back(x);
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
        if (q >= eol) break;
        long idx = 0;
        auto [next, ec] = std::from_chars(q, eol, idx);
        if (ec != std::errc())
          throw InputError(path + ": line " + std::to_string(line_no) + ": malformed face");
        const long nv = long(points.size() / 3);
        const long v = idx > 0 ? idx - 1 : nv + idx;  // negative: relative to the last vertex
        if (idx == 0 || v < 0 || v >= nv)
          throw InputError(path + ": line " + std::to_string(line_no) + ": face references vertex " +
                           std::to_string(idx) + " but only " + std::to_string(nv) +
                           " vertices are defined before it");
        poly.push_back(v);
        q = next;
        while (q < eol && *q != ' ' && *q != '\t' && *q != '\r') ++q;  // skip /vt/vn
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
  if (ext == "off") check_off_vertices(path);

  ListImporter importer;
  std::string om_errors;
  bool ok = false;
  {
    std::lock_guard lock(g_openmesh_mutex);
    // Referencing the reader singletons registers them with the IOManager.
    (void)OpenMesh::IO::OFFReader();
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
