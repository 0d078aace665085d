#include <algorithm>
#include <chrono>
#include <cmath>
#include <vector>

#include "triangle_search.h"
#include "dtx/correspond.h"
#include "dtx/error.h"
#include "dtx/parallel.h"

namespace dtx {

namespace {

// Distances of the given rows of P to the surface of `to`, in that order.
std::vector<double> closest_distances(const Points& P, const std::vector<int>& rows, const detail::SurfaceLocator& to,
                                      int threads) {
  std::vector<double> d(rows.size());
  detail::parallel_for(static_cast<int>(rows.size()), threads, [&](int begin, int end) {
    int hint = -1;  // neighbouring rows tend to hit neighbouring triangles
    for (int i = begin; i < end; ++i) {
      const auto hit = to.closest(P.row(rows[i]).transpose(), hint);
      hint = hit.triangle;
      d[i] = hit.distance;
    }
  });
  return d;
}

// Distances of the vertices of `from` that belong to a triangle to the surface
// of `to`, sorted.
std::vector<double> vertex_distances(const TriMesh& from, const detail::SurfaceLocator& to, int threads) {
  std::vector<char> used(static_cast<std::size_t>(from.V.rows()), 0);
  for (Eigen::Index f = 0; f < from.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int v = from.F(f, k);
      if (v >= 0 && v < from.V.rows()) used[static_cast<std::size_t>(v)] = 1;
    }
  std::vector<int> list;
  for (int v = 0; v < static_cast<int>(used.size()); ++v)
    if (used[static_cast<std::size_t>(v)]) list.push_back(v);
  std::vector<double> d = closest_distances(from.V, list, to, threads);
  std::sort(d.begin(), d.end());
  return d;
}

OverlapSide summarize(const std::vector<double>& d, double unit) {
  OverlapSide s;
  if (d.empty()) return s;
  double sum = 0;
  for (double x : d) sum += x;
  s.mean = sum / static_cast<double>(d.size()) / unit;
  s.p90 = d[static_cast<std::size_t>(0.9 * static_cast<double>(d.size() - 1))] / unit;
  s.max = d.back() / unit;
  return s;
}

}  // namespace

Overlap measure_overlap(const TriMesh& source, const TriMesh& target, int threads) {
  const auto t0 = std::chrono::steady_clock::now();
  if (source.F.rows() == 0) throw CorrespondenceError("measure_overlap: the source mesh has no triangles");
  if (target.F.rows() == 0) throw CorrespondenceError("measure_overlap: the target mesh has no triangles");
  if (!source.V.allFinite() || !target.V.allFinite())
    throw InputError("measure_overlap: non-finite vertex positions");
  const double unit = bbox_diagonal(target.V);
  if (!(unit > 0)) throw CorrespondenceError("measure_overlap: the target mesh has zero extent");
  Overlap o;
  o.diagonal_ratio = bbox_diagonal(source.V) / unit;

  // Bounding boxes; an extent below 1e-3 of the diagonal (a flat mesh) is
  // widened to that about its centre, so a plane still has a volume.
  const double floor = 1e-3 * unit;
  auto box = [floor](const Points& V) {
    Eigen::RowVector3d lo = V.colwise().minCoeff(), hi = V.colwise().maxCoeff();
    for (int k = 0; k < 3; ++k)
      if (hi[k] - lo[k] < floor) {
        const double c = 0.5 * (lo[k] + hi[k]);
        lo[k] = c - 0.5 * floor;
        hi[k] = c + 0.5 * floor;
      }
    return std::pair{lo, hi};
  };
  const auto [smin, smax] = box(source.V);
  const auto [tmin, tmax] = box(target.V);
  double vs = 1, vt = 1, vi = 1;
  for (int k = 0; k < 3; ++k) {
    vs *= smax[k] - smin[k];
    vt *= tmax[k] - tmin[k];
    vi *= std::max(0.0, std::min(smax[k], tmax[k]) - std::max(smin[k], tmin[k]));
  }
  o.bbox_iou = vi / (vs + vt - vi);

  const detail::SurfaceLocator on_target(target), on_source(source);
  o.source_to_target = summarize(vertex_distances(source, on_target, threads), unit);
  o.target_to_source = summarize(vertex_distances(target, on_source, threads), unit);
  o.surface_distance = std::max(o.source_to_target.mean, o.target_to_source.mean);
  o.overlaps = o.bbox_iou >= kOverlapMinIoU && o.surface_distance <= kOverlapMaxDistance;
  o.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return o;
}

std::vector<double> surface_distances(const Points& points, const TriMesh& mesh, int threads) {
  if (mesh.F.rows() == 0) throw CorrespondenceError("surface_distances: the mesh has no triangles");
  std::vector<int> rows(static_cast<std::size_t>(points.rows()));
  for (int i = 0; i < static_cast<int>(rows.size()); ++i) rows[i] = i;
  return closest_distances(points, rows, detail::SurfaceLocator(mesh), threads);
}

}  // namespace dtx
