// dtx markers check: each marker's residual after the similarity
// pre-alignment, outliers, duplicates and near-duplicates (docs/markers.md).

#include <algorithm>
#include <cmath>
#include <map>

#include "markers_internal.h"
#include "dtx/correspond.h"
#include "dtx/error.h"

namespace dtx {

namespace {

double diagonal(const Points& V) {
  if (V.rows() == 0) return 0;
  return (V.colwise().maxCoeff() - V.colwise().minCoeff()).norm();
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  const std::size_t h = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + h, v.end());
  const double hi = v[h];
  if (v.size() % 2) return hi;
  return 0.5 * (hi + *std::max_element(v.begin(), v.begin() + h));
}

}  // namespace

int MarkerCheck::flagged() const {
  return static_cast<int>(std::count_if(entries.begin(), entries.end(), [](const MarkerCheckEntry& e) { return e.flagged(); }));
}

MarkerCheck check_markers(const MarkerFile& file, const WeldedMesh& source, const WeldedMesh& target,
                          const MarkerCheckOptions& options) {
  const std::string name = file.path.empty() ? std::string("markers") : file.path;
  if (!(options.outlier_factor > 0) || !(options.near_fraction >= 0))
    throw UsageError("markers check: the outlier factor must be > 0 and the near-duplicate fraction >= 0");
  MarkerCheck out;
  out.source_diagonal = diagonal(source.mesh.V);
  out.target_diagonal = diagonal(target.mesh.V);
  if (!(out.target_diagonal > 0) || !(out.source_diagonal > 0))
    throw CorrespondenceError(name + ": the source or target mesh has zero extent");

  std::map<int, int> by_source, by_target;  // welded vertex -> first marker using it
  for (std::size_t i = 0; i < file.markers.size(); ++i) {
    const MarkerSpec& m = file.markers[i];
    MarkerCheckEntry e;
    e.index = static_cast<int>(i);
    e.name = m.name;
    const std::string where = name + ": marker " + std::to_string(i) + (m.name.empty() ? "" : " ('" + m.name + "')");
    e.source_vertex = detail::resolve_marker_point(m.source, source, where, "source");
    e.target_vertex = detail::resolve_marker_point(m.target, target, where, "target");
    e.source_position = source.mesh.V.row(e.source_vertex).transpose();
    e.target_position = target.mesh.V.row(e.target_vertex).transpose();
    auto s = by_source.find(e.source_vertex);
    if (s != by_source.end()) {
      const MarkerCheckEntry& first = out.entries[s->second];
      if (first.target_vertex == e.target_vertex)
        e.duplicate_of = first.index;
      else
        e.conflict_with = first.index;
    } else {
      by_source.emplace(e.source_vertex, e.index);
      out.fit_markers.push_back({e.source_vertex, e.target_vertex});
      auto t = by_target.find(e.target_vertex);
      if (t != by_target.end())
        e.shares_target_with = t->second;
      else
        by_target.emplace(e.target_vertex, e.index);
    }
    out.entries.push_back(std::move(e));
  }
  out.distinct = static_cast<int>(out.fit_markers.size());
  if (out.distinct < 3)
    throw CorrespondenceError(name + ": " + std::to_string(out.distinct) +
                              " distinct markers; the similarity pre-alignment needs at least 3 non-collinear ones");

  // Near-duplicates: both ends within near_fraction of each mesh's diagonal
  // of an earlier marker's (that is not already an exact duplicate of it).
  const double ns = options.near_fraction * out.source_diagonal, nt = options.near_fraction * out.target_diagonal;
  for (std::size_t i = 0; i < out.entries.size(); ++i) {
    MarkerCheckEntry& e = out.entries[i];
    if (e.duplicate_of >= 0 || e.conflict_with >= 0) continue;
    for (std::size_t j = 0; j < i; ++j) {
      const MarkerCheckEntry& f = out.entries[j];
      if (f.duplicate_of >= 0 || f.conflict_with >= 0) continue;
      if ((e.source_position - f.source_position).norm() <= ns && (e.target_position - f.target_position).norm() <= nt) {
        e.near_duplicate_of = f.index;
        break;
      }
    }
  }

  MarkerSimilarity sim;
  try {
    sim = marker_similarity(source.mesh, target.mesh, out.fit_markers);
  } catch (const CorrespondenceError& err) {
    throw CorrespondenceError(name + ": " + err.what());
  }
  out.scale = sim.scale;
  out.rotation = sim.rotation;
  out.translation = sim.translation;
  std::vector<double> residuals;
  double sum2 = 0;
  for (MarkerCheckEntry& e : out.entries) {
    e.residual = (sim.linear * e.source_position + sim.translation - e.target_position).norm() / out.target_diagonal;
    if (e.duplicate_of >= 0) continue;  // counted once
    residuals.push_back(e.residual);
    sum2 += e.residual * e.residual;
    out.max_residual = std::max(out.max_residual, e.residual);
  }
  out.median_residual = median(residuals);
  out.rms_residual = std::sqrt(sum2 / static_cast<double>(residuals.size()));
  out.outlier_limit = options.outlier_factor * out.median_residual;
  for (MarkerCheckEntry& e : out.entries) {
    e.outlier = e.duplicate_of < 0 && e.residual > out.outlier_limit;
    out.outliers += e.outlier;
    out.duplicates += e.duplicate_of >= 0;
    out.conflicts += e.conflict_with >= 0;
    out.shared_targets += e.shares_target_with >= 0;
    out.near_duplicates += e.near_duplicate_of >= 0;
  }
  return out;
}

}  // namespace dtx
