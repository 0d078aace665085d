// measure_overlap and the markerless fit (docs/correspondence.md, "Without markers").
#include <catch2/catch.hpp>

#include "dtx/correspond.h"
#include "dtx/error.h"
#include "fixtures.h"

using namespace dtx;

TEST_CASE("measure_overlap: a mesh overlaps itself and a finer copy, not a moved or bigger copy", "[correspond][overlap]") {
  const TriMesh coarse = test::icosphere(3), fine = test::icosphere(4);
  const Overlap self = measure_overlap(coarse, coarse);
  CHECK(self.bbox_iou == Approx(1.0));
  CHECK(self.surface_distance == Approx(0.0).margin(1e-12));
  CHECK(self.source_to_target.max == Approx(0.0).margin(1e-12));
  CHECK(self.overlaps);

  // The finer sphere's new vertices bulge out of the coarse facets (by about
  // 0.2 % of the radius), so the distances are small but not zero.
  const Overlap refined = measure_overlap(fine, coarse);
  CHECK(refined.source_to_target.mean > 0);
  CHECK(refined.target_to_source.mean == Approx(0.0).margin(1e-12));  // coarse vertices lie on the fine sphere
  CHECK(refined.overlaps);

  TriMesh moved = coarse;
  moved.V.col(0).array() += 0.05 * bbox_diagonal(coarse.V);  // 5 % of the diagonal
  const Overlap m = measure_overlap(moved, coarse);
  CHECK(m.bbox_iou < kOverlapMinIoU);
  CHECK(m.surface_distance > kOverlapMaxDistance);
  CHECK(!m.overlaps);

  TriMesh bigger = coarse;
  bigger.V *= 1.1;
  const Overlap b = measure_overlap(bigger, coarse);
  CHECK(b.diagonal_ratio == Approx(1.1));
  CHECK(!b.overlaps);

  // A flat mesh still has a bounding-box volume to compare.
  TriMesh flat = coarse;
  flat.V.col(2).setZero();
  const Overlap f = measure_overlap(flat, flat);
  CHECK(f.bbox_iou == Approx(1.0));
  CHECK(f.overlaps);

  TriMesh empty;
  CHECK_THROWS_AS(measure_overlap(empty, coarse), CorrespondenceError);
}

TEST_CASE("fit_source without markers: phase 2 only, from the source as it is", "[correspond][overlap]") {
  const TriMesh src = test::icosphere(2);
  CorrespondReport rep;
  // Onto itself: every term of eq. 14 is zero at the start, so nothing moves.
  const Points X = fit_source(src, src, {}, {}, &rep);
  CHECK((X - src.V).cwiseAbs().maxCoeff() < 1e-9);
  CHECK(rep.markers == 0);
  CHECK(rep.prealign_scale == 1);
  REQUIRE(rep.steps.size() == 4);  // no phase 1
  CHECK(rep.steps.front().w_closest == 1);

  // Onto a finer sphere 2 % larger: the fit lands on its surface.
  TriMesh tgt = test::icosphere(3);
  tgt.V *= 1.02;
  const CorrespondResult r = correspond(src, tgt, {}, {});
  CHECK(r.report.mean_distance < 1e-3);
  CHECK(r.report.flipped_triangles == 0);
  CHECK((r.fitted.rowwise().norm().array() - 1.02).abs().maxCoeff() < 0.01);

  // One or two markers are still refused (the similarity needs three).
  CHECK_THROWS_AS(fit_source(src, tgt, {{0, 0}}, {}), CorrespondenceError);
  CorrespondOptions none;
  none.w_closest.clear();
  CHECK_THROWS_AS(fit_source(src, tgt, {}, none), UsageError);
}
