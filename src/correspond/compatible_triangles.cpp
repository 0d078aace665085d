#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <set>

#include "triangle_search.h"
#include "dtx/correspond.h"
#include "dtx/error.h"
#include "dtx/parallel.h"

namespace dtx {

namespace {

using Clock = std::chrono::steady_clock;

bool has_normal(const Eigen::MatrixX3d& N, int f) { return N(f, 0) != 0 || N(f, 1) != 0 || N(f, 2) != 0; }

// For each triangle of `from`, the triangles of `to` (centroid tree) within
// radius whose normal is within 90 degrees. With `fallback`, a triangle with
// none gets its nearest compatible one (counted in *fallbacks); without, it
// is counted in *unmatched. Emits (from, to) index pairs.
std::vector<std::pair<int, int>> match(const Eigen::MatrixX3d& from_c, const Eigen::MatrixX3d& from_n,
                                       const detail::PointTree& to_tree, const Eigen::MatrixX3d& to_n,
                                       double radius, bool fallback, int threads, int* unmatched, int* fallbacks) {
  const int nf = static_cast<int>(from_c.rows());
  std::vector<std::vector<std::pair<int, int>>> parts(std::max(1, threads));
  std::atomic<int> n_unmatched{0}, n_fallback{0};
  std::atomic<int> part_id{0};
  detail::parallel_for(nf, threads, [&](int begin, int end) {
    auto& out = parts[part_id++];
    int um = 0, fb = 0;
    for (int f = begin; f < end; ++f) {
      if (!has_normal(from_n, f)) continue;
      const Eigen::Vector3d q = from_c.row(f).transpose(), nq = from_n.row(f).transpose();
      bool any = false;
      to_tree.within(q, radius, [&](int g, double) {
        if (to_n.row(g).dot(nq) > 0) {
          out.emplace_back(f, g);
          any = true;
        }
      });
      if (any) continue;
      if (!fallback) {
        ++um;
        continue;
      }
      // Nearest compatible triangle: bounded search that shrinks to the best.
      int best = -1;
      double best_d2 = std::numeric_limits<double>::max();
      to_tree.search(
          q, [&] { return best_d2; },
          [&](int g, double d2) {
            if (d2 < best_d2 && to_n.row(g).dot(nq) > 0) {
              best_d2 = d2;
              best = g;
            }
          });
      if (best >= 0) {
        out.emplace_back(f, best);
        ++fb;
      } else {
        ++um;
      }
    }
    n_unmatched += um;
    n_fallback += fb;
  });
  std::vector<std::pair<int, int>> all;
  std::size_t total = 0;
  for (const auto& p : parts) total += p.size();
  all.reserve(total);
  for (auto& p : parts) all.insert(all.end(), p.begin(), p.end());
  if (unmatched) *unmatched = n_unmatched;
  if (fallbacks) *fallbacks = n_fallback;
  return all;
}

}  // namespace

double mean_edge_length(const TriMesh& mesh) {
  double sum = 0;
  long count = 0;
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = mesh.F(f, k), b = mesh.F(f, (k + 1) % 3);
      if (a < 0 || b < 0 || a >= mesh.V.rows() || b >= mesh.V.rows()) continue;
      sum += (mesh.V.row(a) - mesh.V.row(b)).norm();
      ++count;
    }
  return count ? sum / static_cast<double>(count) : 0.0;
}

Correspondence compatible_triangles(const TriMesh& fitted_source, const TriMesh& target, double threshold,
                                    int threads, CorrespondReport* report) {
  const auto t0 = Clock::now();
  if (!(threshold > 0) || !std::isfinite(threshold))
    throw UsageError("compatible_triangles: the threshold must be a positive number, got " + std::to_string(threshold));
  const Eigen::MatrixX3d sc = face_centroids(fitted_source), sn = face_normals(fitted_source);
  const Eigen::MatrixX3d tc = face_centroids(target), tn = face_normals(target);
  const detail::PointTree stree(sc), ttree(tc);
  int source_unmatched = 0, target_fallback = 0, target_unmatched = 0;
  // Source -> target: every compatible target triangle within the threshold.
  std::vector<std::pair<int, int>> st = match(sc, sn, ttree, tn, threshold, false, threads, &source_unmatched, nullptr);
  // Target -> source, with fallback so no target triangle is left without a source.
  std::vector<std::pair<int, int>> ts = match(tc, tn, stree, sn, threshold, true, threads, &target_unmatched, &target_fallback);
  Correspondence pairs;
  pairs.reserve(st.size() + ts.size());
  for (const auto& [s, t] : st) pairs.push_back({s, t});
  for (const auto& [t, s] : ts) pairs.push_back({s, t});
  std::sort(pairs.begin(), pairs.end(), [](const TrianglePair& a, const TrianglePair& b) {
    return a.source != b.source ? a.source < b.source : a.target < b.target;
  });
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  if (report) {
    report->pairs = static_cast<long>(pairs.size());
    report->source_unmatched = source_unmatched;
    report->target_fallback = target_fallback;
    report->threshold = threshold;
    report->compatible_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  }
  return pairs;
}

CorrespondResult correspond(const TriMesh& source, const TriMesh& target, const std::vector<Marker>& markers,
                            const CorrespondOptions& options, Diagnostics* diag) {
  const auto t0 = Clock::now();
  CorrespondResult result;
  result.fitted = fit_source(source, target, markers, options, &result.report, diag);
  Diagnostics::check_interrupt();
  const double edge = mean_edge_length(target);
  if (!(edge > 0)) throw CorrespondenceError("correspond: the target mesh has no edges of nonzero length");
  result.pairs = compatible_triangles(TriMesh{result.fitted, source.F}, target, options.threshold * edge,
                                      options.threads, &result.report);
  result.report.total_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  return result;
}

}  // namespace dtx
