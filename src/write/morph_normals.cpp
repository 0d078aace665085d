#include "morph_normals.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <numeric>

#include <Eigen/LU>
#include <Eigen/SVD>


namespace dtx {

std::vector<int> weld_by_position(const Points& V, double tolerance) {
  const int n = int(V.rows());
  std::vector<int> map(n);
  std::iota(map.begin(), map.end(), 0);
  if (n == 0) return map;
  const double cell = tolerance > 0 ? tolerance : 1e-30;
  std::vector<std::array<long long, 3>> key(n);
  for (int i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) key[i][c] = (long long)std::llround(V(i, c) / cell);
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return key[a] < key[b]; });
  for (int i = 1; i < n; ++i)
    if (key[order[i]] == key[order[i - 1]]) map[order[i]] = map[order[i - 1]];
  return map;
}

namespace {
// rest or deformed frame of a triangle: two edges and the area normal scaled
// to edge length, so that a rigid motion maps the three columns exactly
Eigen::Matrix3d triangle_frame(const Points& V, const Triangles& F, int f) {
  const Eigen::Vector3d a = V.row(F(f, 0)), b = V.row(F(f, 1)), c = V.row(F(f, 2));
  Eigen::Matrix3d E;
  E.col(0) = b - a;
  E.col(1) = c - a;
  const Eigen::Vector3d n = E.col(0).cross(E.col(1));
  const double l = n.norm();
  E.col(2) = l > 0 ? Eigen::Vector3d(n / std::sqrt(l)) : Eigen::Vector3d::Zero();
  return E;
}
// Rotation of the polar decomposition of M (the rotation maximizing
// trace(R^T M)): scaled Newton iteration X <- (g X + X^-T / g) / 2 (Higham),
// quadratic and far cheaper than a 3x3 SVD; the SVD only where M is near
// singular or a reflection.
Eigen::Matrix3d polar_rotation(const Eigen::Matrix3d& M) {
  const double n = M.norm();
  const double det = M.determinant();
  if (n > 0 && det > 1e-9 * n * n * n) {
    // Starting from det X = 1 (the first step's determinant scaling) makes
    // the near-rigid matrices of a deformation converge in a few unscaled
    // steps: the scaling's cube root is taken again only while X is far from
    // orthogonal. Convergence is quadratic, so a step changing X by < 1e-8
    // leaves it orthogonal to rounding.
    Eigen::Matrix3d X = M / std::cbrt(det);
    double change = 1;
    for (int it = 0; it < 30; ++it) {
      // X^-T = cofactor(X) / det(X)
      Eigen::Matrix3d cof;
      cof.col(0) = X.col(1).cross(X.col(2));
      cof.col(1) = X.col(2).cross(X.col(0));
      cof.col(2) = X.col(0).cross(X.col(1));
      const double d = X.col(0).dot(cof.col(0));
      const double g = change < 0.1 || it == 0 ? 1.0 : std::cbrt(1.0 / std::abs(d));
      const Eigen::Matrix3d Y = 0.5 * (g * X + cof / (d * g));
      change = (Y - X).cwiseAbs().maxCoeff();
      X = Y;
      if (change < 1e-8) break;
    }
    return X;
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d U = svd.matrixU();
  if ((U * svd.matrixV().transpose()).determinant() < 0) U.col(2) = -U.col(2);
  return U * svd.matrixV().transpose();
}
}  // namespace

NormalRotator::NormalRotator(const TriMesh& rest, const Eigen::MatrixX3d& normals, double tolerance) {
  const int nv = int(rest.V.rows()), nf = int(rest.F.rows());
  const std::vector<int> weld = weld_by_position(rest.V, tolerance);
  F_.resize(nf, 3);
  for (int f = 0; f < nf; ++f)
    for (int c = 0; c < 3; ++c) F_(f, c) = weld[rest.F(f, c)];

  // face area normals at rest and the faces around each welded vertex / original vertex
  Eigen::MatrixX3d area(nf, 3);
  rest_frames_.resize(nf);
  std::vector<std::vector<int>> around(nv), own(nv);
  for (int f = 0; f < nf; ++f) {
    const Eigen::Vector3d a = rest.V.row(rest.F(f, 0)), b = rest.V.row(rest.F(f, 1)), c = rest.V.row(rest.F(f, 2));
    area.row(f) = (b - a).cross(c - a);
    rest_frames_[f] = triangle_frame(rest.V, F_, f);
    for (int k = 0; k < 3; ++k) {
      own[rest.F(f, k)].push_back(f);
      if (F_(f, k) != F_(f, (k + 1) % 3) && F_(f, k) != F_(f, (k + 2) % 3)) around[F_(f, k)].push_back(f);
    }
  }

  const double flat_cos = std::cos(2.0 * M_PI / 180.0), crease_cos = std::cos(60.0 * M_PI / 180.0);
  // Vertices with the same set (the copies of a smooth vertex split at a UV
  // seam) share one rotation: sets are stored once.
  std::map<std::vector<int>, int> set_id;
  start_.assign(1, 0);
  set_of_.assign(nv, -1);
  std::vector<Eigen::Vector3d> rest_sums;
  for (int v = 0; v < nv; ++v) {
    const Eigen::Vector3d n = normals.row(v);
    auto unit_dot = [&](int f) {
      double l = area.row(f).norm();
      return l > 0 ? area.row(f).dot(n) / l : -2.0;
    };
    std::vector<int> set;
    if (n.squaredNorm() > 0) {
      bool flat = !own[v].empty();
      for (int f : own[v]) flat = flat && unit_dot(f) >= flat_cos;
      if (flat) set = own[v];
      else
        for (int f : around[weld[v]])
          if (unit_dot(f) >= crease_cos) set.push_back(f);
    }
    if (set.empty()) set = around[weld[v]];
    if (set.empty()) continue;  // no triangle: the identity
    std::sort(set.begin(), set.end());
    const auto [it, added] = set_id.emplace(set, int(rest_sums.size()));
    set_of_[v] = it->second;
    if (!added) continue;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (int f : set) sum += area.row(f).transpose();
    rest_sums.push_back(sum);
    faces_.insert(faces_.end(), set.begin(), set.end());
    start_.push_back(int(faces_.size()));
  }
  rest_sum_.resize(Eigen::Index(rest_sums.size()), 3);
  for (std::size_t k = 0; k < rest_sums.size(); ++k) rest_sum_.row(Eigen::Index(k)) = rest_sums[k].transpose();
}

std::vector<Eigen::Quaterniond> NormalRotator::rotations(const Points& deformed) const {
  // Per vertex: the rotation best mapping its triangles' rest frames onto the
  // deformed ones (rotation of the polar decomposition of sum D R^T, exact for
  // rigid motions), then corrected by the smallest rotation that takes the
  // rotated rest area-weighted normal onto the deformed one (flat shading
  // stays flat).
  const int nf = int(F_.rows()), nv = int(set_of_.size()), sets = int(rest_sum_.rows());
  // per-frame scratch kept between calls (a frame of a 44k-triangle mesh is
  // 4 MB: freshly mapped every frame, its page faults cost more than the work)
  // (one set per thread: the writer rotates several frames at once)
  thread_local Eigen::MatrixX3d area;
  thread_local std::vector<Eigen::Matrix3d> cov;
  thread_local std::vector<Eigen::Quaterniond> of_set;
  area.resize(nf, 3);
  cov.resize(std::size_t(nf));
  for (int f = 0; f < nf; ++f) {
    const Eigen::Matrix3d D = triangle_frame(deformed, F_, f);
    area.row(f) = D.col(0).cross(D.col(1)).transpose();
    cov[f] = D * rest_frames_[f].transpose();
  }
  of_set.resize(std::size_t(sets));
  for (int k = 0; k < sets; ++k) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
    for (int i = start_[k]; i < start_[k + 1]; ++i) {
      sum += area.row(faces_[i]).transpose();
      M += cov[faces_[i]];
    }
    const Eigen::Vector3d r = rest_sum_.row(k).transpose();
    Eigen::Quaterniond R(polar_rotation(M));
    if (r.squaredNorm() > 0 && sum.squaredNorm() > 0)
      R = Eigen::Quaterniond::FromTwoVectors(R * r, sum) * R;
    of_set[k] = R.normalized();
  }
  std::vector<Eigen::Quaterniond> out(nv, Eigen::Quaterniond::Identity());
  for (int v = 0; v < nv; ++v)
    if (set_of_[v] >= 0) out[v] = of_set[set_of_[v]];
  return out;
}

}  // namespace dtx
