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

//! The columns of D (3V by F, frame f's deltas x0 y0 z0 x1 ... in column f),
//! read a block at a time: the frames of a long clip need not be in memory.
class DeltaColumns {
 public:
  virtual ~DeltaColumns() = default;
  virtual Eigen::Index rows() const = 0;
  virtual Eigen::Index cols() const = 0;
  //! Columns [first, first + out.cols()) into out (rows() by that many).
  virtual void read(Eigen::Index first, Eigen::Ref<Eigen::MatrixXd> out) const = 0;
};

//! A DeltaColumns over a matrix in memory.
class MatrixColumns : public DeltaColumns {
 public:
  explicit MatrixColumns(const Eigen::MatrixXd& D) : D_(D) {}
  Eigen::Index rows() const override { return D_.rows(); }
  Eigen::Index cols() const override { return D_.cols(); }
  void read(Eigen::Index first, Eigen::Ref<Eigen::MatrixXd> out) const override {
    out = D_.middleCols(first, out.cols());
  }

 private:
  const Eigen::MatrixXd& D_;
};

//! The smallest truncated SVD of D (3V by F, one frame's deltas per column)
//! whose worst per-vertex reconstruction error is at most max_error (absolute), or the full rank,
//! at least one vector. A randomized range finder grown a block at a time;
//! every candidate size is checked exactly on every frame (error, errors).
//! Columns scaled so each coefficient column peaks at 1.
//! D is read in blocks of kBasisChunk columns, the same whoever wrote the
//! frames and in what blocks, so the result does not depend on them; its
//! memory is a few 3V by k and F by k matrices, not 3V by F.
DeltaBasis fit_basis(const DeltaColumns& D, double max_error);
DeltaBasis fit_basis(const Eigen::MatrixXd& D, double max_error);

//! Columns of D read per pass of fit_basis.
constexpr Eigen::Index kBasisChunk = 64;

//! The same from the full eigen-decomposition of the F by F Gram matrix D^T D
//! (the earlier method, O(F^3)): kept as the reference for tests and bench_basis.
DeltaBasis fit_basis_gram(const Eigen::MatrixXd& D, double max_error);

}  // namespace dtx
