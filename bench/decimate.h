#pragma once
// Mesh variants for the accuracy and overlap benchmarks, built with OpenMesh:
// a decimated copy (edge collapses keep the surviving vertex where it was, so
// every kept vertex is an original vertex) and a remesh (split, decimated and
// smoothed: a new triangulation whose vertices lie off the original surface).
#include <algorithm>
#include <map>
#include <set>
#include <vector>

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModNormalFlippingT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>

#include "dtx/mesh.h"

namespace dtx_bench {

struct OmTraits : OpenMesh::DefaultTraits {
  using Point = OpenMesh::Vec3d;
  using Normal = OpenMesh::Vec3d;
};
using OMesh = OpenMesh::TriMesh_ArrayKernelT<OmTraits>;

struct Decimated {
  dtx::TriMesh mesh;
  std::vector<int> original;  // original vertex of each kept vertex (-1 after remeshing)
};

inline OMesh to_openmesh(const dtx::TriMesh& in, OpenMesh::VPropHandleT<int>* orig) {
  OMesh m;
  std::vector<OMesh::VertexHandle> vh;
  for (Eigen::Index v = 0; v < in.V.rows(); ++v) vh.push_back(m.add_vertex(OMesh::Point(in.V(v, 0), in.V(v, 1), in.V(v, 2))));
  for (Eigen::Index f = 0; f < in.F.rows(); ++f) m.add_face(vh[in.F(f, 0)], vh[in.F(f, 1)], vh[in.F(f, 2)]);
  m.add_property(*orig);
  for (Eigen::Index v = 0; v < in.V.rows(); ++v) m.property(*orig, vh[v]) = static_cast<int>(v);
  return m;
}

inline Decimated from_openmesh(OMesh& m, const OpenMesh::VPropHandleT<int>& orig, bool keep_origin) {
  Decimated out;
  out.mesh.V.resize(static_cast<Eigen::Index>(m.n_vertices()), 3);
  for (const auto v : m.vertices()) {
    const auto p = m.point(v);
    out.mesh.V.row(v.idx()) << p[0], p[1], p[2];
    out.original.push_back(keep_origin ? m.property(orig, v) : -1);
  }
  out.mesh.F.resize(static_cast<Eigen::Index>(m.n_faces()), 3);
  for (const auto f : m.faces()) {
    int k = 0;
    for (const auto v : m.fv_range(f)) out.mesh.F(f.idx(), k++) = v.idx();
  }
  return out;
}

inline void decimate_to(OMesh& m, int vertices) {
  m.request_face_normals();
  m.update_face_normals();
  OpenMesh::Decimater::DecimaterT<OMesh> dec(m);
  OpenMesh::Decimater::ModQuadricT<OMesh>::Handle quadric;
  OpenMesh::Decimater::ModNormalFlippingT<OMesh>::Handle flips;
  dec.add(quadric);
  dec.add(flips);
  dec.module(quadric).unset_max_err();
  dec.initialize();
  dec.decimate_to(static_cast<std::size_t>(vertices));
  m.garbage_collection();  // while the decimater holds the status attributes it needs
}

//! Decimated to about `vertices` vertices, each kept vertex an original one.
inline Decimated decimate(const dtx::TriMesh& mesh, int vertices) {
  OpenMesh::VPropHandleT<int> orig;
  OMesh m = to_openmesh(mesh, &orig);
  decimate_to(m, vertices);
  return from_openmesh(m, orig, true);
}

//! A new triangulation of the same surface whose vertices moved off it:
//! decimated to `vertices` / 4, each triangle split in four at its edge
//! midpoints (back to about `vertices`), then one Taubin smoothing step
//! (lambda 0.5, mu -0.53), which moves every vertex a little.
inline Decimated remesh(const dtx::TriMesh& mesh, int vertices) {
  const dtx::TriMesh coarse = decimate(mesh, vertices / 4).mesh;
  std::map<std::pair<int, int>, int> mid;
  std::vector<Eigen::RowVector3d> V;
  for (Eigen::Index v = 0; v < coarse.V.rows(); ++v) V.push_back(coarse.V.row(v));
  auto midpoint = [&](int a, int b) {
    const std::pair<int, int> key{std::min(a, b), std::max(a, b)};
    const auto [it, fresh] = mid.emplace(key, static_cast<int>(V.size()));
    if (fresh) V.push_back(0.5 * (coarse.V.row(a) + coarse.V.row(b)));
    return it->second;
  };
  std::vector<Eigen::RowVector3i> F;
  for (Eigen::Index f = 0; f < coarse.F.rows(); ++f) {
    const int a = coarse.F(f, 0), b = coarse.F(f, 1), c = coarse.F(f, 2);
    const int ab = midpoint(a, b), bc = midpoint(b, c), ca = midpoint(c, a);
    F.emplace_back(a, ab, ca);
    F.emplace_back(ab, b, bc);
    F.emplace_back(ca, bc, c);
    F.emplace_back(ab, bc, ca);
  }
  Decimated d;
  d.mesh.V.resize(static_cast<Eigen::Index>(V.size()), 3);
  for (std::size_t v = 0; v < V.size(); ++v) d.mesh.V.row(static_cast<Eigen::Index>(v)) = V[v];
  d.mesh.F.resize(static_cast<Eigen::Index>(F.size()), 3);
  for (std::size_t f = 0; f < F.size(); ++f) d.mesh.F.row(static_cast<Eigen::Index>(f)) = F[f];
  d.original.assign(V.size(), -1);
  // Taubin step on the umbrella operator (neighbours from the triangles).
  std::vector<std::set<int>> nb(static_cast<std::size_t>(d.mesh.V.rows()));
  for (Eigen::Index f = 0; f < d.mesh.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      nb[d.mesh.F(f, k)].insert(d.mesh.F(f, (k + 1) % 3));
      nb[d.mesh.F(f, (k + 1) % 3)].insert(d.mesh.F(f, k));
    }
  for (const double w : {0.5, -0.53}) {
    dtx::Points next = d.mesh.V;
    for (std::size_t v = 0; v < nb.size(); ++v) {
      if (nb[v].empty()) continue;
      Eigen::RowVector3d avg = Eigen::RowVector3d::Zero();
      for (int u : nb[v]) avg += d.mesh.V.row(u);
      avg /= double(nb[v].size());
      next.row(static_cast<Eigen::Index>(v)) += w * (avg - d.mesh.V.row(static_cast<Eigen::Index>(v)));
    }
    d.mesh.V = next;
  }
  return d;
}

// Farthest-point spread of `count` vertices of V (deterministic, from vertex 0):
// the marker vertices of the accuracy and overlap benchmarks.
inline std::vector<int> spread(const dtx::Points& V, int count) {
  std::vector<int> picked{0};
  Eigen::VectorXd d = (V.rowwise() - V.row(0)).rowwise().norm();
  while (static_cast<int>(picked.size()) < count) {
    Eigen::Index far;
    d.maxCoeff(&far);
    picked.push_back(static_cast<int>(far));
    d = d.cwiseMin((V.rowwise() - V.row(far)).rowwise().norm());
  }
  return picked;
}

}  // namespace dtx_bench
