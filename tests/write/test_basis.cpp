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

namespace {
double worst_vertex_error(const Eigen::MatrixXd& D, const DeltaBasis& b) {
  const Eigen::MatrixXd R = D - b.vectors * b.coefficients.transpose();
  double worst = 0;
  for (Eigen::Index v = 0; v < R.rows(); v += 3)
    for (Eigen::Index f = 0; f < R.cols(); ++f) worst = std::max(worst, R.block(v, f, 3, 1).norm());
  return worst;
}
}  // namespace

TEST_CASE("fit_basis: a rank spanning several blocks is found exactly", "[write][basis]") {
  // 300 frames of 500 vertices spanned by 37 deltas (more than two growth blocks)
  const int V = 500, F = 300, r = 37;
  const Eigen::MatrixXd D = Eigen::MatrixXd::Random(3 * V, r) * Eigen::MatrixXd::Random(F, r).transpose();
  const DeltaBasis b = fit_basis(D, 1e-8);
  CHECK(b.vectors.cols() == r);
  CHECK(worst_vertex_error(D, b) <= 1e-8);
  CHECK(worst_vertex_error(D, b) == Approx(b.error).margin(1e-12));
}

TEST_CASE("fit_basis: no more vectors than the full Gram eigen-decomposition", "[write][basis]") {
  // smooth motion (decaying spectrum) plus a little noise
  const int V = 400, F = 250;
  Eigen::MatrixXd D(3 * V, F);
  for (int f = 0; f < F; ++f)
    for (int v = 0; v < V; ++v)
      for (int c = 0; c < 3; ++c)
        D(3 * v + c, f) = std::sin(0.02 * f * (c + 1) + 0.01 * v) + 0.3 * std::sin(0.11 * f + 0.07 * v * (c + 1)) +
                          0.05 * std::cos(0.37 * f * v / V);
  D += 1e-5 * Eigen::MatrixXd::Random(3 * V, F);
  for (double e : {1e-1, 1e-2, 1e-3, 1e-4}) {
    INFO("max_error " << e);
    const DeltaBasis fast = fit_basis(D, e), gram = fit_basis_gram(D, e);
    CHECK(fast.vectors.cols() <= gram.vectors.cols());
    const double worst = worst_vertex_error(D, fast);
    CHECK(worst <= e);
    CHECK(worst == Approx(fast.error).margin(1e-12));
    REQUIRE(fast.errors.size() == std::size_t(fast.vectors.cols()));
    CHECK(fast.errors.back() == fast.error);
    // every smaller size was tried and fails
    for (std::size_t j = 0; j + 1 < fast.errors.size(); ++j) CHECK(fast.errors[j] > e);
  }
}

TEST_CASE("fit_basis: incompressible frames give the full rank and its exact error", "[write][basis]") {
  const Eigen::MatrixXd D = Eigen::MatrixXd::Random(3 * 60, 45);
  const DeltaBasis b = fit_basis(D, 1e-12);
  CHECK(b.vectors.cols() == 45);
  CHECK(worst_vertex_error(D, b) == Approx(b.error).margin(1e-12));
  CHECK(b.error < 1e-10);
}
