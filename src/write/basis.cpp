#include "basis.h"

#include <Eigen/Eigenvalues>

namespace dtx {


DeltaBasis fit_basis(const Eigen::MatrixXd& D, double max_error) {
  const Eigen::Index F = D.cols();
  DeltaBasis out;
  if (F == 0) return out;
  const Eigen::MatrixXd G = D.transpose() * D;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(G);
  // descending order
  const Eigen::VectorXd lambda = eig.eigenvalues().reverse();
  const Eigen::MatrixXd V = eig.eigenvectors().rowwise().reverse();
  const double top = std::max(lambda(0), 0.0);
  Eigen::Index rank = 0;
  while (rank < F && lambda(rank) > top * 1e-24 && lambda(rank) > 0) ++rank;
  rank = std::max<Eigen::Index>(rank, 1);

  // smallest k in [1, rank] meeting the bound: the per-vertex error is not
  // monotonic in k, so scan, updating the residual one rank at a time
  Eigen::MatrixXd R = D;
  Eigen::Index hi = rank;
  double hi_error = 0;
  for (Eigen::Index k = 1; k <= rank; ++k) {
    R.noalias() -= (D * V.col(k - 1)) * V.col(k - 1).transpose();
    double worst = 0;
    for (Eigen::Index v = 0; v < R.rows(); v += 3)
      for (Eigen::Index f = 0; f < F; ++f) worst = std::max(worst, R.block(v, f, 3, 1).squaredNorm());
    hi_error = std::sqrt(worst);
    out.errors.push_back(hi_error);
    if (hi_error <= max_error) {
      hi = k;
      break;
    }
  }
  const Eigen::Index k = hi;
  const Eigen::MatrixXd W = V.leftCols(k);
  out.vectors = D * W;       // U * Sigma
  out.coefficients = W;      // frame f = (D W) W^T e_f
  out.error = hi_error;
  for (Eigen::Index j = 0; j < k; ++j) {
    double m = out.coefficients.col(j).cwiseAbs().maxCoeff();
    if (m > 0) {
      out.coefficients.col(j) /= m;
      out.vectors.col(j) *= m;
    }
  }
  return out;
}

}  // namespace dtx
