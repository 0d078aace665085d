#include <algorithm>
#include <array>
#include <cstdint>
#include <numeric>

#include <Eigen/Geometry>

#include "dtx/prepare.h"
#include "dtx/union_find.h"
#include "finite_bbox.h"

namespace dtx {

namespace {

using detail::UnionFind;

bool valid_triangle(const TriMesh& mesh, Eigen::Index f) {
  const Eigen::Index n = mesh.V.rows();
  for (int k = 0; k < 3; ++k)
    if (mesh.F(f, k) < 0 || mesh.F(f, k) >= n) return false;
  return true;
}

bool repeated_index(const TriMesh& mesh, Eigen::Index f) {
  return mesh.F(f, 0) == mesh.F(f, 1) || mesh.F(f, 1) == mesh.F(f, 2) || mesh.F(f, 0) == mesh.F(f, 2);
}

}  // namespace

std::vector<int> triangle_components(const TriMesh& mesh, int* count) {
  const Eigen::Index nf = mesh.F.rows();
  UnionFind uf(static_cast<int>(mesh.V.rows()));
  for (Eigen::Index f = 0; f < nf; ++f)
    if (valid_triangle(mesh, f)) {
      uf.unite(mesh.F(f, 0), mesh.F(f, 1));
      uf.unite(mesh.F(f, 1), mesh.F(f, 2));
    }
  std::vector<int> label(mesh.V.rows(), -1), out(nf);
  int next = 0;
  for (Eigen::Index f = 0; f < nf; ++f) {
    if (!valid_triangle(mesh, f)) {
      out[f] = next++;
      continue;
    }
    int& l = label[uf.find(mesh.F(f, 0))];
    if (l < 0) l = next++;
    out[f] = l;
  }
  if (count) *count = next;
  return out;
}

MeshReport analyze(const TriMesh& mesh) {
  MeshReport r;
  r.vertices = static_cast<int>(mesh.V.rows());
  r.triangles = static_cast<int>(mesh.F.rows());
  triangle_components(mesh, &r.components);

  const double diag = finite_bbox_diagonal(mesh.V);
  // Twice the area below this counts as zero: a triangle flatter than
  // float-rounding noise at the mesh's own scale.
  const double zero_area2 = 1e-12 * diag * diag;

  std::vector<char> referenced(mesh.V.rows(), 0);
  std::vector<std::uint64_t> edges;
  edges.reserve(static_cast<std::size_t>(mesh.F.rows()) * 3);
  std::vector<std::array<int, 3>> sorted_triangles;  // vertex sets, for duplicates
  sorted_triangles.reserve(static_cast<std::size_t>(mesh.F.rows()));

  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    if (!valid_triangle(mesh, f)) {
      ++r.invalid_triangles;
      ++r.degenerate_triangles;
      continue;
    }
    std::array<int, 3> t{mesh.F(f, 0), mesh.F(f, 1), mesh.F(f, 2)};
    for (int v : t) referenced[v] = 1;
    const bool repeated = repeated_index(mesh, f);
    if (repeated) {
      ++r.degenerate_triangles;
    } else {
      const Eigen::Vector3d a = mesh.V.row(t[0]), b = mesh.V.row(t[1]), c = mesh.V.row(t[2]);
      const double area2 = (b - a).cross(c - a).norm();
      if (!(area2 > zero_area2)) ++r.degenerate_triangles;  // also catches NaN
      for (int k = 0; k < 3; ++k) {
        const auto u = static_cast<std::uint32_t>(t[k]), w = static_cast<std::uint32_t>(t[(k + 1) % 3]);
        edges.push_back(static_cast<std::uint64_t>(std::min(u, w)) << 32 | std::max(u, w));
      }
    }
    std::sort(t.begin(), t.end());
    sorted_triangles.push_back(t);
  }

  // Every member of a group with one vertex set but the first is a duplicate.
  std::sort(sorted_triangles.begin(), sorted_triangles.end());
  for (std::size_t k = 1; k < sorted_triangles.size(); ++k)
    if (sorted_triangles[k] == sorted_triangles[k - 1]) ++r.duplicate_triangles;

  std::sort(edges.begin(), edges.end());
  for (std::size_t s = 0; s < edges.size();) {
    std::size_t e = s + 1;
    while (e < edges.size() && edges[e] == edges[s]) ++e;
    ++r.edges;
    if (e - s == 1) ++r.boundary_edges;
    if (e - s > 2) ++r.non_manifold_edges;
    s = e;
  }
  r.unreferenced_vertices = static_cast<int>(std::count(referenced.begin(), referenced.end(), 0));
  return r;
}

namespace {
// Per triangle, its area normal divided by its largest component (zero for
// invalid or zero-area triangles): the fold test only asks for the signs of
// dot products between them, which positive scaling keeps, so no square root;
// the positions are read once into rows (a posed frame is column-major).
void triangle_directions(const TriMesh& rest, const Points& V, std::vector<Eigen::Vector3d>& N) {
  const Eigen::Index nv = rest.V.rows(), nf = rest.F.rows();
  thread_local std::vector<Eigen::Vector3d> P;
  P.resize(static_cast<std::size_t>(nv));
  for (Eigen::Index v = 0; v < nv; ++v) P[std::size_t(v)] = V.row(v).transpose();
  N.assign(static_cast<std::size_t>(nf), Eigen::Vector3d::Zero());
  for (Eigen::Index f = 0; f < nf; ++f) {
    const int a = rest.F(f, 0), b = rest.F(f, 1), c = rest.F(f, 2);
    if (a < 0 || b < 0 || c < 0 || a >= nv || b >= nv || c >= nv) continue;
    const Eigen::Vector3d& pa = P[std::size_t(a)];
    const Eigen::Vector3d n = (P[std::size_t(b)] - pa).cross(P[std::size_t(c)] - pa);
    const double m = n.cwiseAbs().maxCoeff();
    if (m > 0) N[std::size_t(f)] = n / m;
  }
}
}  // namespace

FoldCounter::FoldCounter(const TriMesh& rest) : rest_(rest) {
  const Eigen::Index nv = rest.V.rows(), nf = rest.F.rows();
  // edge -> the triangles on it, by sorting (edge key, triangle)
  std::vector<std::pair<std::uint64_t, int>> edges;
  edges.reserve(static_cast<std::size_t>(3 * nf));
  for (Eigen::Index f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = rest.F(f, k), b = rest.F(f, (k + 1) % 3);
      if (a < 0 || b < 0 || a >= nv || b >= nv || a == b) continue;
      const auto lo = static_cast<std::uint64_t>(std::min(a, b)), hi = static_cast<std::uint64_t>(std::max(a, b));
      edges.emplace_back(lo << 32 | hi, static_cast<int>(f));
    }
  std::sort(edges.begin(), edges.end());
  // A triangle is folded when some edge neighbour's normal makes more than
  // 90 degrees with its own (a crease sharper than a right angle, a spike or
  // an inverted triangle) and did not at rest. Dihedral angles survive rigid
  // motion, so rotating a part folds nothing. Only the neighbour pairs not
  // folded at rest can fold.
  std::vector<Eigen::Vector3d> N0;
  triangle_directions(rest, rest.V, N0);
  for (std::size_t i = 0; i < edges.size();) {
    std::size_t j = i;
    while (j < edges.size() && edges[j].first == edges[i].first) ++j;
    for (std::size_t p = i; p < j; ++p)
      for (std::size_t q = p + 1; q < j; ++q) {
        const int s0 = edges[p].second, s1 = edges[q].second;
        if (N0[std::size_t(s0)].dot(N0[std::size_t(s1)]) >= 0) pairs_.emplace_back(s0, s1);
      }
    i = j;
  }
}

int FoldCounter::count(const Points& posed) const {
  const Eigen::Index nf = rest_.F.rows();
  if (posed.rows() != rest_.V.rows()) return 0;
  thread_local std::vector<Eigen::Vector3d> N1;  // per frame: kept between calls
  thread_local std::vector<char> folded;
  triangle_directions(rest_, posed, N1);
  folded.assign(static_cast<std::size_t>(nf), 0);
  for (const auto& [s0, s1] : pairs_)
    if (N1[std::size_t(s0)].dot(N1[std::size_t(s1)]) < 0) folded[std::size_t(s0)] = folded[std::size_t(s1)] = 1;
  return static_cast<int>(std::count(folded.begin(), folded.end(), 1));
}

int flipped_triangles(const TriMesh& rest, const Points& posed) {
  if (posed.rows() != rest.V.rows()) return 0;
  return FoldCounter(rest).count(posed);
}

}  // namespace dtx
