#pragma once
// Small synthetic meshes and deformations for the transfer tests.

#include <cmath>
#include <map>
#include <random>
#include <utility>
#include <vector>

#include <Eigen/Geometry>

#include "dtx/mesh.h"

namespace dtx::test {

// Bumpy nx by ny grid in [0,1]^2 (counter-clockwise triangles, diagonals alternate).
inline TriMesh grid(int nx, int ny, double bump = 0.1) {
  TriMesh m;
  m.V.resize((nx + 1) * (ny + 1), 3);
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i) {
      const double x = double(i) / nx, y = double(j) / ny;
      m.V.row(j * (nx + 1) + i) << x, y, bump * std::sin(3 * x + 1) * std::cos(2 * y);
    }
  m.F.resize(2 * nx * ny, 3);
  int f = 0;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const int a = j * (nx + 1) + i, b = a + 1, c = a + nx + 1, d = c + 1;
      if ((i + j) % 2) {
        m.F.row(f++) << a, b, d;
        m.F.row(f++) << a, d, c;
      } else {
        m.F.row(f++) << a, b, c;
        m.F.row(f++) << b, d, c;
      }
    }
  return m;
}

// Unit icosphere subdivided `level` times.
inline TriMesh icosphere(int level) {
  const double t = (1 + std::sqrt(5.0)) / 2;
  std::vector<Eigen::Vector3d> V = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                                    {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  std::vector<Eigen::Vector3i> F = {{0, 11, 5}, {0, 5, 1}, {0, 1, 7}, {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                                    {11, 10, 2}, {10, 7, 6}, {7, 1, 8}, {3, 9, 4}, {3, 4, 2}, {3, 2, 6}, {3, 6, 8},
                                    {3, 8, 9}, {4, 9, 5}, {2, 4, 11}, {6, 2, 10}, {8, 6, 7}, {9, 8, 1}};
  for (auto& v : V) v.normalize();
  for (int l = 0; l < level; ++l) {
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      V.push_back((V[a] + V[b]).normalized());
      return mid[key] = int(V.size()) - 1;
    };
    std::vector<Eigen::Vector3i> G;
    for (const auto& f : F) {
      const int a = midpoint(f[0], f[1]), b = midpoint(f[1], f[2]), c = midpoint(f[2], f[0]);
      G.push_back({f[0], a, c});
      G.push_back({f[1], b, a});
      G.push_back({f[2], c, b});
      G.push_back({a, b, c});
    }
    F = G;
  }
  TriMesh m;
  m.V.resize(V.size(), 3);
  m.F.resize(F.size(), 3);
  for (std::size_t i = 0; i < V.size(); ++i) m.V.row(i) = V[i].transpose();
  for (std::size_t i = 0; i < F.size(); ++i) m.F.row(i) = F[i].transpose();
  return m;
}

// Disjoint union (b's indices shifted).
inline TriMesh join(const TriMesh& a, const TriMesh& b) {
  TriMesh m;
  m.V.resize(a.V.rows() + b.V.rows(), 3);
  m.V << a.V, b.V;
  m.F.resize(a.F.rows() + b.F.rows(), 3);
  m.F << a.F, (b.F.array() + int(a.V.rows())).matrix();
  return m;
}

inline Eigen::Matrix3d random_rotation(std::mt19937& rng) {
  std::normal_distribution<double> n;
  Eigen::Quaterniond q(n(rng), n(rng), n(rng), n(rng));
  return q.normalized().toRotationMatrix();
}

// Smooth non-rigid deformation: bend about z, twist about x, stretch, per-vertex noise.
inline Points smooth_deform(const Points& V, double amount, std::mt19937& rng, double noise = 0.0) {
  std::normal_distribution<double> n;
  Points X = V;
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    const double x = V(i, 0), y = V(i, 1), z = V(i, 2);
    const double bend = amount * x, twist = 0.7 * amount * y;
    const double y1 = std::cos(twist) * y - std::sin(twist) * z, z1 = std::sin(twist) * y + std::cos(twist) * z;
    X(i, 0) = std::cos(bend) * x - std::sin(bend) * y1 + 0.3 * amount * x * x;
    X(i, 1) = std::sin(bend) * x + std::cos(bend) * y1;
    X(i, 2) = (1 + 0.2 * amount) * z1;
    if (noise > 0) X.row(i) += noise * Eigen::RowVector3d(n(rng), n(rng), n(rng));
  }
  return X;
}

// Largest distance between corresponding rows.
inline double max_row_distance(const Points& A, const Points& B) {
  return (A - B).rowwise().norm().maxCoeff();
}

// Rigid fit B ~ R A + t (Kabsch); returns the largest residual distance.
inline double rigid_residual(const Points& A, const Points& B, Eigen::Matrix3d* R_out = nullptr) {
  const Eigen::Matrix4d T = Eigen::umeyama(A.transpose(), B.transpose(), false);
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = T.topRightCorner<3, 1>();
  if (R_out) *R_out = R;
  return ((A * R.transpose()).rowwise() + t.transpose() - B).rowwise().norm().maxCoeff();
}

}  // namespace dtx::test
