#pragma once
// Internal: a low-rank basis for a sequence of frame deltas (truncated SVD).

#include <vector>

#include <Eigen/Core>

namespace dtx {

struct DeltaBasis {
  Eigen::MatrixXd vectors;       //!< 3V by k: basis deltas (x0 y0 z0 x1 ...)
  Eigen::MatrixXd coefficients;  //!< F by k: frame f = vectors * coefficients.row(f)^T
  double error = 0;              //!< worst vertex distance between a frame and its reconstruction
  std::vector<double> errors;    //!< error of each size tried, 1..k
};

//! The smallest truncated SVD of D (3V by F, one frame's deltas per column)
//! whose worst per-vertex reconstruction error is at most max_error (absolute), or the full rank,
//! at least one vector. Computed from the eigen-decomposition of the F by F
//! Gram matrix D^T D; columns scaled so each coefficient column peaks at 1.
DeltaBasis fit_basis(const Eigen::MatrixXd& D, double max_error);

}  // namespace dtx
