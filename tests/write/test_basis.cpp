#include <catch2/catch.hpp>

#include <cmath>

#include "write/basis.h"

using namespace dtx;

TEST_CASE("fit_basis: low-rank frames need only their rank", "[write][basis]") {
  // 40 frames of 200 vertices spanned by 3 deltas
  const int V = 200, F = 40;
  Eigen::MatrixXd B = Eigen::MatrixXd::Random(3 * V, 3);
  Eigen::MatrixXd C = Eigen::MatrixXd::Random(F, 3);
  const Eigen::MatrixXd D = B * C.transpose();
  const DeltaBasis b = fit_basis(D, 1e-9);
  REQUIRE(b.vectors.cols() == 3);
  CHECK(b.error <= 1e-9);
  CHECK((b.vectors * b.coefficients.transpose() - D).cwiseAbs().maxCoeff() < 1e-9);
  for (Eigen::Index j = 0; j < b.coefficients.cols(); ++j)
    CHECK(b.coefficients.col(j).cwiseAbs().maxCoeff() == Approx(1.0));
}

TEST_CASE("fit_basis: the error bound holds for every vertex and shrinks with the size", "[write][basis]") {
  const int V = 150, F = 30;
  Eigen::MatrixXd D(3 * V, F);
  for (int f = 0; f < F; ++f)
    for (int v = 0; v < V; ++v)
      for (int c = 0; c < 3; ++c) D(3 * v + c, f) = std::sin(0.3 * f * (c + 1) + 0.05 * v) * std::exp(-0.1 * c * f);
  D += 1e-3 * Eigen::MatrixXd::Random(3 * V, F);
  int last = 0;
  for (double e : {1.0, 0.1, 0.01, 1e-4}) {
    const DeltaBasis b = fit_basis(D, e);
    const Eigen::MatrixXd R = D - b.vectors * b.coefficients.transpose();
    double worst = 0;
    for (int v = 0; v < V; ++v)
      for (int f = 0; f < F; ++f) worst = std::max(worst, R.block(3 * v, f, 3, 1).norm());
    INFO("max_error " << e);
    CHECK(worst <= e * (1 + 1e-9));
    CHECK(worst == Approx(b.error).margin(1e-12));
    last = int(b.vectors.cols());
    if (b.vectors.cols() < F) {
      // the smallest size: with a hair less tolerance it needs more vectors
      const DeltaBasis tighter = fit_basis(D, worst * (1 - 1e-9));
      CHECK(tighter.vectors.cols() > b.vectors.cols());
    }
  }
  CHECK(last == F);  // noise needs the full rank at 1e-4
}

TEST_CASE("fit_basis: all-zero frames still give one vector", "[write][basis]") {
  const DeltaBasis b = fit_basis(Eigen::MatrixXd::Zero(30, 5), 1e-3);
  CHECK(b.vectors.cols() == 1);
  CHECK(b.error == 0);
}
