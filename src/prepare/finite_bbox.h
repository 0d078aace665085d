#pragma once
// Internal: bounding-box diagonal over the finite vertices only, so one NaN
// vertex does not disable tolerances for the whole mesh.

#include <cmath>

#include "dtx/mesh.h"

namespace dtx {

inline double finite_bbox_diagonal(const Points& V) {
  Eigen::RowVector3d lo = Eigen::RowVector3d::Constant(INFINITY), hi = -lo;
  bool any = false;
  for (Eigen::Index i = 0; i < V.rows(); ++i)
    if (V.row(i).allFinite()) {
      lo = lo.cwiseMin(V.row(i));
      hi = hi.cwiseMax(V.row(i));
      any = true;
    }
  return any ? (hi - lo).norm() : 0.0;
}

}  // namespace dtx
