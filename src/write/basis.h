#pragma once
// Internal: a low-rank basis for a sequence of frame deltas (truncated SVD).

#include <vector>

#include <Eigen/Core>

namespace dtx {

struct DeltaBasis {
  Eigen::MatrixXd vectors;       //!< 3V by k: basis deltas (x0 y0 z0 x1 ...)
  Eigen::MatrixXd coefficients;  //!< F by k: frame f = vectors * coefficients.row(f)^T
  double error = 0;              //!< worst vertex distance between a frame and its reconstruction
  std::vector<double> errors;    //!< error of each size 1..k: exact where it meets max_error, else a lower bound above it
};

//! The smallest truncated SVD of D (3V by F, one frame's deltas per column)
//! whose worst per-vertex reconstruction error is at most max_error (absolute), or the full rank,
//! at least one vector. A randomized range finder grown a block at a time;
//! every candidate size is checked exactly on every frame (error, errors).
//! Columns scaled so each coefficient column peaks at 1.
DeltaBasis fit_basis(const Eigen::MatrixXd& D, double max_error);

//! The same from the full eigen-decomposition of the F by F Gram matrix D^T D
//! (the earlier method, O(F^3)): kept as the reference for tests and bench_basis.
DeltaBasis fit_basis_gram(const Eigen::MatrixXd& D, double max_error);

}  // namespace dtx
