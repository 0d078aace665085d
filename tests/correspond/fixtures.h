#pragma once
// Small synthetic meshes for the correspond tests.

#include <map>
#include <utility>

#include <Eigen/Geometry>

#include "dtx/mesh.h"
#include "dtx/prepare.h"

namespace dtx::test {

//! Unit icosphere subdivided `levels` times (levels 2: 162 vertices, 320 triangles), outward CCW.
inline TriMesh icosphere(int levels) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Eigen::Vector3d> v = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                                    {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  for (auto& p : v) p.normalize();
  std::vector<Eigen::Vector3i> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                    {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                    {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                    {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      v.push_back((v[a] + v[b]).normalized());
      return mid[key] = static_cast<int>(v.size()) - 1;
    };
    std::vector<Eigen::Vector3i> g;
    for (const auto& tri : f) {
      const int a = midpoint(tri[0], tri[1]), b = midpoint(tri[1], tri[2]), c = midpoint(tri[2], tri[0]);
      g.push_back({tri[0], a, c});
      g.push_back({tri[1], b, a});
      g.push_back({tri[2], c, b});
      g.push_back({a, b, c});
    }
    f = g;
  }
  TriMesh m;
  m.V.resize(v.size(), 3);
  m.F.resize(f.size(), 3);
  for (std::size_t i = 0; i < v.size(); ++i) m.V.row(i) = v[i].transpose();
  for (std::size_t i = 0; i < f.size(); ++i) m.F.row(i) = f[i].transpose();
  return m;
}

//! WeldedMesh with identity maps (the mesh needs no welding).
inline WeldedMesh identity_weld(const TriMesh& m) {
  WeldedMesh w;
  w.mesh = m;
  for (int i = 0; i < m.V.rows(); ++i) {
    w.to_welded.push_back(i);
    w.to_original.push_back(i);
  }
  return w;
}

//! V transformed by x -> s R x + t.
inline Points similarity(const Points& V, double s, const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  Points out(V.rows(), 3);
  for (Eigen::Index i = 0; i < V.rows(); ++i) out.row(i) = (s * R * V.row(i).transpose() + t).transpose();
  return out;
}

}  // namespace dtx::test
