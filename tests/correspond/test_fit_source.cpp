#include <catch2/catch.hpp>

#include "dtx/correspond.h"
#include "dtx/error.h"
#include "fixtures.h"

using namespace dtx;

namespace {

Eigen::Matrix3d rotation(double angle, Eigen::Vector3d axis) {
  return Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
}

std::vector<Marker> identity_markers(std::vector<int> vs) {
  std::vector<Marker> m;
  for (int v : vs) m.push_back({v, v});
  return m;
}

}  // namespace

TEST_CASE("fit_source recovers a scaled, rotated, translated copy of the source", "[correspond][fit]") {
  const TriMesh src = test::icosphere(2);
  for (double scale : {1e-3, 1.0, 250.0}) {
    TriMesh tgt = src;
    tgt.V = test::similarity(src.V, scale, rotation(1.1, {1, 2, 3}), Eigen::Vector3d(5, -2, 0.5) * scale);
    CorrespondReport rep;
    const Points X = fit_source(src, tgt, identity_markers({0, 5, 17, 40, 99}), {}, &rep);
    const double diag = bbox_diagonal(tgt.V);
    CHECK((X - tgt.V).rowwise().norm().maxCoeff() < 1e-8 * diag);
    CHECK(rep.prealign_scale == Approx(scale).epsilon(1e-9));
    CHECK(rep.mean_distance < 1e-9);
    CHECK(rep.flipped_triangles == 0);
    CHECK(rep.steps.size() == 5);
    CHECK(rep.steps[0].w_closest == 0);
    CHECK(rep.steps.back().w_closest == 5000);
  }
}

TEST_CASE("fit_source pulls the source onto a differently shaped target", "[correspond][fit]") {
  const TriMesh src = test::icosphere(3);
  TriMesh tgt = test::icosphere(2);  // other connectivity
  for (int i = 0; i < tgt.V.rows(); ++i) tgt.V.row(i) = Eigen::RowVector3d(1.5 * tgt.V(i, 0), tgt.V(i, 1), 0.7 * tgt.V(i, 2));
  // Markers at the 12 icosahedron corners (same index in both subdivisions).
  std::vector<Marker> markers;
  for (int v = 0; v < 12; ++v) markers.push_back({v, v});
  CorrespondReport rep;
  const Points X = fit_source(src, tgt, markers, {}, &rep);
  for (const Marker& m : markers) CHECK((X.row(m.source) - tgt.V.row(m.target)).norm() == 0);  // hard constraints
  CHECK(rep.mean_distance < 0.005);
  CHECK(rep.max_distance < 0.02);
  CHECK(rep.flipped_triangles == 0);
  for (const FitStep& s : rep.steps)
    if (s.w_closest > 0) CHECK(s.constrained_vertices == src.V.rows() - 12);
}

TEST_CASE("fit_source: a component without markers still solves, with a warning", "[correspond][fit]") {
  const TriMesh one = test::icosphere(1);
  TriMesh two;
  two.V.resize(2 * one.V.rows(), 3);
  two.F.resize(2 * one.F.rows(), 3);
  two.V << one.V, (one.V.rowwise() + Eigen::RowVector3d(3, 0, 0));
  two.F << one.F, (one.F.array() + static_cast<int>(one.V.rows())).matrix();
  Diagnostics diag;
  CorrespondReport rep;
  const Points X = fit_source(two, two, identity_markers({0, 3, 7, 11}), {}, &rep, &diag);
  CHECK((X - two.V).rowwise().norm().maxCoeff() < 1e-6);
  REQUIRE(diag.warnings().size() == 1);
  CHECK(diag.warnings()[0].find("without markers") != std::string::npos);
}

TEST_CASE("fit_source refuses unusable markers", "[correspond][fit]") {
  const TriMesh m = test::icosphere(1);
  CHECK_THROWS_AS(fit_source(m, m, identity_markers({0, 1}), {}), CorrespondenceError);
  CHECK_THROWS_AS(fit_source(m, m, {{0, 0}, {1, 1}, {2, 2}, {1, 3}}, {}), CorrespondenceError);
  CHECK_THROWS_AS(fit_source(m, m, {{0, 0}, {1, 1}, {2, 1000}}, {}), CorrespondenceError);
}

TEST_CASE("fit_source: the result does not depend on the thread count", "[correspond][fit]") {
  const TriMesh src = test::icosphere(3);
  TriMesh tgt = test::icosphere(2);
  tgt.V.col(1) *= 0.6;
  std::vector<Marker> markers;
  for (int v = 0; v < 12; ++v) markers.push_back({v, v});
  CorrespondOptions one, two;
  one.threads = 1;
  two.threads = 2;
  CorrespondReport r1, r2;
  const Points a = fit_source(src, tgt, markers, one, &r1), b = fit_source(src, tgt, markers, two, &r2);
  CHECK(a == b);
  CHECK(r1.flipped_triangles == r2.flipped_triangles);
  CHECK(r1.mean_distance == r2.mean_distance);
}

TEST_CASE("fit_source refuses non-finite input", "[correspond][fit]") {
  TriMesh m = test::icosphere(1);
  TriMesh bad = m;
  bad.V(4, 2) = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_AS(fit_source(bad, m, identity_markers({0, 5, 9}), {}), InputError);
  CHECK_THROWS_AS(fit_source(m, bad, identity_markers({0, 5, 9}), {}), InputError);
}

TEST_CASE("fit_source refuses negative or non-finite weights", "[correspond][fit]") {
  const TriMesh m = test::icosphere(1);
  CorrespondOptions o;
  o.w_closest = {1, -2};
  CHECK_THROWS_AS(fit_source(m, m, identity_markers({0, 5, 9}), o), UsageError);
  o = {};
  o.w_smooth = 0;
  o.w_identity = 0;
  CHECK_THROWS_AS(fit_source(m, m, identity_markers({0, 5, 9}), o), UsageError);
  o = {};
  o.w_identity = std::numeric_limits<double>::infinity();
  CHECK_THROWS_AS(fit_source(m, m, identity_markers({0, 5, 9}), o), UsageError);
}
