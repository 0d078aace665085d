#include <set>

#include <catch2/catch.hpp>

#include "dtx/correspond.h"
#include "dtx/error.h"
#include "fixtures.h"

using namespace dtx;

TEST_CASE("compatible_triangles of a mesh with itself contains every identity pair", "[correspond][compatible]") {
  const TriMesh m = test::icosphere(2);
  CorrespondReport rep;
  const Correspondence c = compatible_triangles(m, m, 0.5 * mean_edge_length(m), 2, &rep);
  std::set<std::pair<int, int>> set;
  for (const auto& p : c) set.insert({p.source, p.target});
  CHECK(set.size() == c.size());  // no duplicates
  CHECK(std::is_sorted(c.begin(), c.end(), [](const TrianglePair& a, const TrianglePair& b) {
    return a.source != b.source ? a.source < b.source : a.target < b.target;
  }));
  for (int f = 0; f < m.F.rows(); ++f) CHECK(set.count({f, f}) == 1);
  CHECK(rep.pairs == static_cast<long>(c.size()));
  CHECK(rep.source_unmatched == 0);
  CHECK(rep.target_fallback == 0);
}

TEST_CASE("compatible_triangles: normals within 90 degrees, no target triangle left out",
          "[correspond][compatible]") {
  const TriMesh m = test::icosphere(2);
  TriMesh flipped = m;  // same surface, every normal reversed
  flipped.F.col(1).swap(flipped.F.col(2));
  CorrespondReport rep;
  const Correspondence none = compatible_triangles(m, flipped, 0.5 * mean_edge_length(m), 2, &rep);
  // Within the threshold nothing is compatible; every target triangle takes its
  // nearest compatible source triangle (on the far side of the sphere).
  CHECK(rep.source_unmatched == m.F.rows());
  CHECK(rep.target_fallback == m.F.rows());
  const Eigen::MatrixX3d ns = face_normals(m), nt = face_normals(flipped);
  std::set<int> targets;
  for (const auto& p : none) {
    CHECK(ns.row(p.source).dot(nt.row(p.target)) > 0);
    targets.insert(p.target);
  }
  CHECK(static_cast<int>(targets.size()) == m.F.rows());

  // Larger threshold: more pairs, all within it.
  const double thr = 3 * mean_edge_length(m);
  const Correspondence many = compatible_triangles(m, m, thr, 1);
  const Eigen::MatrixX3d cs = face_centroids(m);
  for (const auto& p : many) CHECK((cs.row(p.source) - cs.row(p.target)).norm() <= thr + 1e-12);
  CHECK(many.size() > static_cast<std::size_t>(3 * m.F.rows()));
  CHECK(many == compatible_triangles(m, m, thr, 2));  // thread count does not change the result
  CHECK_THROWS_AS(compatible_triangles(m, m, 0.0), UsageError);
}

TEST_CASE("correspond: fit then match, report filled", "[correspond][compatible]") {
  const TriMesh src = test::icosphere(3);
  TriMesh tgt = test::icosphere(2);
  tgt.V *= 10.0;  // other unit
  std::vector<Marker> markers;
  for (int v = 0; v < 12; ++v) markers.push_back({v, v});
  const CorrespondResult r = correspond(src, tgt, markers);
  CHECK(r.fitted.rows() == src.V.rows());
  CHECK(r.report.prealign_scale == Approx(10).epsilon(1e-6));
  CHECK(r.report.threshold == Approx(mean_edge_length(tgt)));
  CHECK(r.report.pairs == static_cast<long>(r.pairs.size()));
  std::set<int> targets;
  for (const auto& p : r.pairs) targets.insert(p.target);
  CHECK(static_cast<int>(targets.size()) == tgt.F.rows());
  CHECK(r.report.total_seconds > 0);
}
