#include "markerless.h"

#include <cstdio>

#include "dtx/error.h"

namespace dtx::detail {

namespace {

std::string fraction(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", x);
  return buf;
}

std::string how_to_make_markers(const RetargetSettings& s) {
  return "give --markers FILE: `dtx markers auto " + s.source + " " + s.target +
         " -o markers.json` pairs the skeletons' joints when both are skinned; otherwise pick pairs of the same body "
         "points by hand in the browser with `dtx markers edit " + s.source + " " + s.target +
         " -o markers.json` (docs/markers.md) and check them with `dtx markers check`";
}

}  // namespace

bool markerless(const RetargetSettings& s, const Side& source, const Side& target) {
  if (s.markers == kAutoMarkers) return true;
  if (!s.markers.empty() || !s.correspondence.empty()) return false;
  const TriMesh& a = source.welded.mesh;
  const TriMesh& b = target.welded.mesh;
  return !(a.V.rows() == b.V.rows() && a.F.rows() == b.F.rows() && a.F == b.F);
}

Overlap require_overlap(const RetargetSettings& s, const Side& source, const Side& target, RunReport& report) {
  const Overlap o = measure_overlap(source.welded.mesh, target.welded.mesh);
  report.counts["overlap_bbox_iou"] = o.bbox_iou;
  report.counts["overlap_surface_distance"] = o.surface_distance;
  report.counts["overlap_source_to_target_max"] = o.source_to_target.max;
  report.counts["overlap_target_to_source_max"] = o.target_to_source.max;
  report.counts["markers"] = 0;
  report.choices["markers"] = "none: the rest meshes overlap";
  report.time("overlap", o.seconds);
  if (!o.overlaps)
    throw CorrespondenceError(
        s.source + ": " + describe_selection(source) + "; " + s.target + ": " + describe_selection(target) +
        ": different topologies" +
        (s.markers == kAutoMarkers ? std::string() : std::string(" and no --markers")) +
        ", and the rest meshes do not overlap (bounding-box IoU " + fraction(o.bbox_iou) + ", mean surface distance " +
        fraction(o.surface_distance) + " of the target's diagonal; without markers dtx needs IoU >= " +
        fraction(kOverlapMinIoU) + " and distance <= " + fraction(kOverlapMaxDistance) + "): " +
        how_to_make_markers(s) + ", or --correspondence FILE");
  return o;
}

void require_markerless_fit(const RetargetSettings& s, const CorrespondReport& fit) {
  const double limit = s.max_fit_distance >= 0 ? s.max_fit_distance : kWarnFitDistance;
  if (fit.mean_distance > limit)
    throw QualityError(s.source + " -> " + s.target + ": the fit without markers is poor (mean distance " +
                       fraction(fit.mean_distance) + " of the target's diagonal, above " + fraction(limit) +
                       ") although the rest meshes overlap: " + how_to_make_markers(s));
}

}  // namespace dtx::detail
