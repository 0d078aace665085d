// Gradient rotation of the transfer: identity, snapped to an axis-aligned
// rotation, or as measured (docs/transfer.md, "Targets in another orientation").

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

#include <Eigen/LU>
#include <Eigen/SVD>

#include "dtx/error.h"
#include "dtx/transfer.h"

namespace dtx {
namespace {

// The 24 rotations that map the coordinate axes onto (signed) coordinate axes.
const std::array<Eigen::Matrix3d, 24>& axis_rotations() {
  static const std::array<Eigen::Matrix3d, 24> all = [] {
    std::array<Eigen::Matrix3d, 24> out;
    std::size_t n = 0;
    const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
    for (const auto& p : perms)
      for (int signs = 0; signs < 8; ++signs) {
        Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
        for (int r = 0; r < 3; ++r) M(r, p[r]) = (signs >> r) & 1 ? -1.0 : 1.0;
        if (M.determinant() > 0) out[n++] = M;
      }
    return out;
  }();
  return all;
}

// Closest rotation (polar factor); the identity when there is none.
Eigen::Matrix3d closest_rotation(const Eigen::Matrix3d& M) {
  if (!M.allFinite()) return Eigen::Matrix3d::Identity();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d R = svd.matrixU() * svd.matrixV().transpose();
  if (R.determinant() < 0) {
    Eigen::Matrix3d U = svd.matrixU();
    U.col(2) = -U.col(2);
    R = U * svd.matrixV().transpose();
  }
  return R.allFinite() ? R : Eigen::Matrix3d::Identity();
}

}  // namespace

const char* orientation_name(Orientation o) noexcept {
  switch (o) {
    case Orientation::Auto: return "auto";
    case Orientation::Identity: return "identity";
    case Orientation::Fitted: return "fitted";
    case Orientation::Snapped: return "snapped";
  }
  return "auto";
}

Orientation parse_orientation(const std::string& name) {
  if (name == "auto") return Orientation::Auto;
  if (name == "identity") return Orientation::Identity;
  if (name == "fitted") return Orientation::Fitted;
  throw UsageError("--orientation must be auto, identity or fitted, not '" + name + "'");
}

double rotation_degrees(const Eigen::Matrix3d& R) {
  const double c = std::clamp((R.trace() - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(c) * 180.0 / std::numbers::pi;
}

Eigen::Matrix3d nearest_axis_rotation(const Eigen::Matrix3d& R) {
  const auto& all = axis_rotations();
  std::size_t best = 0;
  double best_trace = -1e300;
  for (std::size_t i = 0; i < all.size(); ++i) {
    const double t = (all[i].transpose() * R).trace();  // larger trace = smaller angle
    if (t > best_trace) best_trace = t, best = i;
  }
  return all[best];
}

OrientationChoice choose_orientation(const Eigen::Matrix3d& measured, Orientation requested, double identity_degrees,
                                     double snap_degrees) {
  OrientationChoice c;
  const Eigen::Matrix3d R = closest_rotation(measured);
  const Eigen::Matrix3d A = nearest_axis_rotation(R);
  c.measured_degrees = rotation_degrees(R);
  c.snap_degrees = rotation_degrees(A.transpose() * R);
  switch (requested) {
    case Orientation::Identity: c.used = Orientation::Identity; break;
    case Orientation::Fitted:
      c.used = Orientation::Fitted;
      c.rotation = R;
      break;
    case Orientation::Snapped:
    case Orientation::Auto:
      if (c.measured_degrees < identity_degrees) {
        c.used = Orientation::Identity;
      } else if (c.snap_degrees < snap_degrees || requested == Orientation::Snapped) {
        c.used = A.isIdentity(0) ? Orientation::Identity : Orientation::Snapped;
        c.rotation = A;
      } else {
        c.used = Orientation::Fitted;
        c.rotation = R;
      }
      break;
  }
  c.used_degrees = rotation_degrees(c.rotation);
  return c;
}

}  // namespace dtx
