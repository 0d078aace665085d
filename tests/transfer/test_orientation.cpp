// Orientation of the gradients: identity, snapped to an axis rotation, or fitted.
#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>
#include <random>

#include <Eigen/Geometry>

#include "dtx/error.h"
#include "dtx/transfer.h"
#include "transfer/meshes.h"

using namespace dtx;
using namespace dtx::test;

namespace {

Eigen::Matrix3d turn(double degrees, const Eigen::Vector3d& axis) {
  return Eigen::AngleAxisd(degrees * std::numbers::pi / 180, axis.normalized()).toRotationMatrix();
}

}  // namespace

TEST_CASE("choose_orientation: small turns are the identity, near-axis turns snap, odd ones are fitted",
          "[transfer][orientation]") {
  const Eigen::Vector3d oblique(1, 2, 3);
  SECTION("the identity and small turns") {
    for (double deg : {0.0, 1.4, 8.1, 14.9}) {
      const OrientationChoice c = choose_orientation(turn(deg, oblique), Orientation::Auto);
      INFO(deg);
      CHECK(c.used == Orientation::Identity);
      CHECK(c.rotation == Eigen::Matrix3d::Identity());
      CHECK(c.measured_degrees == Approx(deg).margin(1e-9));
      CHECK(c.used_degrees == 0.0);
    }
  }
  SECTION("Z-up vs Y-up and facing the other way snap exactly") {
    const Eigen::Matrix3d zup = turn(90, Eigen::Vector3d::UnitX());
    const Eigen::Matrix3d back = turn(180, Eigen::Vector3d::UnitY());
    for (const Eigen::Matrix3d& A : {zup, back, Eigen::Matrix3d(zup * back)}) {
      for (double deg : {0.0, 5.0, 10.0}) {
        const OrientationChoice c = choose_orientation(A * turn(deg, oblique), Orientation::Auto);
        CHECK(c.used == Orientation::Snapped);
        CHECK((c.rotation - A).cwiseAbs().maxCoeff() < 1e-12);
        CHECK(c.snap_degrees == Approx(deg).margin(1e-4));  // acos near 1
      }
    }
  }
  SECTION("an odd angle is fitted, as measured") {
    const Eigen::Matrix3d R = turn(25, oblique);
    const OrientationChoice c = choose_orientation(R, Orientation::Auto);
    CHECK(c.used == Orientation::Fitted);
    CHECK((c.rotation - R).norm() < 1e-12);
    CHECK(c.used_degrees == Approx(25).epsilon(1e-9));
  }
  SECTION("overrides, and a scaled measurement") {
    const Eigen::Matrix3d R = turn(8.1, oblique);
    CHECK(choose_orientation(3.0 * R, Orientation::Fitted).rotation.isApprox(R, 1e-12));
    CHECK(choose_orientation(turn(90, Eigen::Vector3d::UnitX()), Orientation::Identity).rotation ==
          Eigen::Matrix3d::Identity());
    CHECK(choose_orientation(R, Orientation::Auto, 5.0, 5.0).used == Orientation::Fitted);
  }
  SECTION("names") {
    CHECK(parse_orientation("fitted") == Orientation::Fitted);
    CHECK(std::string(orientation_name(Orientation::Snapped)) == "snapped");
    CHECK_THROWS_AS(parse_orientation("sideways"), UsageError);
  }
  CHECK(nearest_axis_rotation(turn(80, Eigen::Vector3d::UnitZ())).isApprox(turn(90, Eigen::Vector3d::UnitZ()), 1e-12));
}

TEST_CASE("a Z-up copy of a mesh receives the motion in its own frame; the measured rotation decides",
          "[transfer][orientation]") {
  std::mt19937 rng(5);
  const TriMesh source = icosphere(3);
  const Eigen::Matrix3d A = turn(90, Eigen::Vector3d::UnitX());
  const TriMesh target{(100.0 * source.V) * A.transpose(), source.F};
  const Points frame = smooth_deform(source.V, 0.6, rng);
  const Points expect = (100.0 * frame) * A.transpose();
  const Correspondence pairs = identity_correspondence(source, target);
  // Measured a few degrees off (as markers on different shapes are): snapped to A, exact.
  TransferOptions options;
  options.measured_rotation = A * turn(6, Eigen::Vector3d(1, 1, 0));
  const DeformationTransfer dt(source, target, pairs, options);
  CHECK(dt.stats().orientation.used == Orientation::Snapped);
  CHECK((dt.solve(frame) - expect).cwiseAbs().maxCoeff() < 1e-9 * bbox_diagonal(target.V));
  // The same measurement, fitted as it is: off by the 6 degrees.
  options.orientation = Orientation::Fitted;
  const DeformationTransfer fitted(source, target, pairs, options);
  CHECK(fitted.stats().orientation.used_degrees == Approx(rotation_degrees(*options.measured_rotation)));
  CHECK((fitted.solve(frame) - expect).cwiseAbs().maxCoeff() > 1e-4 * bbox_diagonal(target.V));
  // Paper-literal (identity): the motion stays in the source's axes.
  options.orientation = Orientation::Identity;
  const DeformationTransfer literal(source, target, pairs, options);
  CHECK(literal.stats().displacement_map.isApprox(100.0 * Eigen::Matrix3d::Identity(), 1e-9));
  CHECK((literal.solve(frame) - expect).cwiseAbs().maxCoeff() > 1e-3 * bbox_diagonal(target.V));
}
