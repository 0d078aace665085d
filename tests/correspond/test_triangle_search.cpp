#include <random>

#include <catch2/catch.hpp>

#include "correspond/triangle_search.h"
#include "fixtures.h"

using namespace dtx;

namespace {

// Brute force reference: closest point over all (facing) triangles.
double brute(const TriMesh& m, const Eigen::MatrixX3d& N, const Eigen::Vector3d& p, const Eigen::Vector3d* normal) {
  double best = std::numeric_limits<double>::infinity();
  for (int f = 0; f < m.F.rows(); ++f) {
    if (N.row(f).squaredNorm() == 0) continue;
    if (normal && !(N.row(f).dot(*normal) > 0)) continue;
    const Eigen::Vector3d x = detail::closest_point_on_triangle(p, m.V.row(m.F(f, 0)), m.V.row(m.F(f, 1)),
                                                                m.V.row(m.F(f, 2)));
    best = std::min(best, (x - p).norm());
  }
  return best;
}

}  // namespace

TEST_CASE("closest_point_on_triangle: regions and interior", "[correspond][search]") {
  const Eigen::Vector3d a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  CHECK((detail::closest_point_on_triangle({0.2, 0.2, 5}, a, b, c) - Eigen::Vector3d(0.2, 0.2, 0)).norm() < 1e-15);
  CHECK((detail::closest_point_on_triangle({-1, -1, 0}, a, b, c) - a).norm() < 1e-15);
  CHECK((detail::closest_point_on_triangle({3, -1, 0}, a, b, c) - b).norm() < 1e-15);
  CHECK((detail::closest_point_on_triangle({0.5, -2, 1}, a, b, c) - Eigen::Vector3d(0.5, 0, 0)).norm() < 1e-15);
  CHECK((detail::closest_point_on_triangle({1, 1, 0}, a, b, c) - Eigen::Vector3d(0.5, 0.5, 0)).norm() < 1e-15);
  // Degenerate (collinear) triangle still gives a point on it.
  const Eigen::Vector3d q = detail::closest_point_on_triangle({0.5, 1, 0}, a, b, Eigen::Vector3d(2, 0, 0));
  CHECK(std::abs(q.y()) < 1e-15);
}

TEST_CASE("SurfaceLocator is exact: matches brute force, with and without the normal filter", "[correspond][search]") {
  TriMesh m = test::icosphere(3);
  // Uneven triangle sizes: stretch one side so the radius buckets differ.
  for (int i = 0; i < m.V.rows(); ++i)
    if (m.V(i, 0) > 0.3) m.V(i, 0) = 0.3 + 4 * (m.V(i, 0) - 0.3);
  const detail::SurfaceLocator loc(m);
  CHECK(loc.buckets() >= 2);
  const Eigen::MatrixX3d N = face_normals(m);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-2.5, 2.5);
  for (int i = 0; i < 400; ++i) {
    const Eigen::Vector3d p(u(rng), u(rng) * 0.6, u(rng) * 0.6);
    const Eigen::Vector3d n = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    const auto hit = loc.closest(p);
    REQUIRE(hit.triangle >= 0);
    CHECK(hit.distance == Approx(brute(m, N, p, nullptr)).margin(1e-12));
    CHECK((hit.point - p).norm() == Approx(hit.distance).margin(1e-12));
    const auto hf = loc.closest_facing(p, n);
    REQUIRE(hf.triangle >= 0);
    CHECK(N.row(hf.triangle).dot(n) > 0);
    CHECK(hf.distance == Approx(brute(m, N, p, &n)).margin(1e-12));
  }
}

TEST_CASE("PointTree radius and nearest queries", "[correspond][search]") {
  Eigen::MatrixX3d P(1000, 3);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0, 1);
  for (int i = 0; i < P.rows(); ++i) P.row(i) << u(rng), u(rng), u(rng);
  const detail::PointTree tree(P);
  const Eigen::Vector3d q(0.5, 0.5, 0.5);
  int count = 0;
  tree.within(q, 0.2, [&](int i, double d2) {
    CHECK((P.row(i).transpose() - q).squaredNorm() == Approx(d2));
    ++count;
  });
  int brute_count = 0;
  Eigen::Index best = 0;
  for (int i = 0; i < P.rows(); ++i) brute_count += (P.row(i).transpose() - q).norm() <= 0.2;
  (P.rowwise() - q.transpose()).rowwise().squaredNorm().minCoeff(&best);
  CHECK(count == brute_count);
  CHECK(tree.nearest(q) == best);
}

TEST_CASE("SurfaceLocator: a hint never changes the answer", "[correspond][search]") {
  const TriMesh m = test::icosphere(3);
  const detail::SurfaceLocator loc(m);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.5, 1.5);
  std::uniform_int_distribution<int> tri(0, static_cast<int>(m.F.rows()) - 1);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d p(u(rng), u(rng), u(rng)), n = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    const int hint = tri(rng);
    CHECK(loc.closest(p, hint).distance == Approx(loc.closest(p).distance).margin(1e-14));
    CHECK(loc.closest_facing(p, n, hint).distance == Approx(loc.closest_facing(p, n).distance).margin(1e-14));
    CHECK(loc.closest_facing(p, n, hint).triangle >= 0);
  }
}
