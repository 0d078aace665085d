#include "basis.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <Eigen/SVD>

namespace dtx {

namespace {

// errors[j]: worst vertex distance between D and U.leftCols(j+1) * C.leftCols(j+1)^T,
// exact for every size that meets tol; for a size that fails, the worst found
// until it failed (a lower bound above tol): its later frames are not checked.
// One pass over the frames: each frame's residual stays in cache while the
// ranks are subtracted one by one.
std::vector<double> scan_errors(const Eigen::MatrixXd& D, const Eigen::MatrixXd& U, const Eigen::MatrixXd& C,
                                double tol) {
  const Eigen::Index F = D.cols(), n = D.rows(), r = U.cols();
  const double tol2 = tol * tol;
  std::vector<double> worst(std::size_t(r), 0.0);
  std::vector<char> failed(std::size_t(r), 0);
  Eigen::Index live = r;
  Eigen::VectorXd res(n);
  for (Eigen::Index f = 0; f < F && live > 0; ++f) {
    res = D.col(f);
    for (Eigen::Index j = 0; j < r; ++j) {
      res.noalias() -= C(f, j) * U.col(j);
      if (failed[std::size_t(j)]) continue;
      double w = 0;
      const double* p = res.data();
      for (Eigen::Index v = 0; v + 2 < n; v += 3) w = std::max(w, p[v] * p[v] + p[v + 1] * p[v + 1] + p[v + 2] * p[v + 2]);
      worst[std::size_t(j)] = std::max(worst[std::size_t(j)], w);
      if (w > tol2) {
        failed[std::size_t(j)] = 1;
        --live;
      }
    }
  }
  for (double& w : worst) w = std::sqrt(w);
  return worst;
}

// Orthonormal columns spanning Y with the span of Q removed (two passes of
// Gram-Schmidt against Q, then a thin QR); columns that vanish are dropped.
Eigen::MatrixXd orthonormal_complement(const Eigen::MatrixXd& Q, Eigen::MatrixXd Y) {
  for (int pass = 0; pass < 2 && Q.cols() > 0; ++pass) Y.noalias() -= Q * (Q.transpose() * Y);
  if (Y.cols() == 0) return Y;
  const double scale = Y.colwise().norm().maxCoeff();
  if (!(scale > 0)) return Eigen::MatrixXd(Y.rows(), 0);
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(Y);
  qr.setThreshold(1e-10);
  const Eigen::Index r = qr.rank();
  Eigen::MatrixXd out = qr.householderQ() * Eigen::MatrixXd::Identity(Y.rows(), r);
  for (int pass = 0; pass < 2 && Q.cols() > 0; ++pass) out.noalias() -= Q * (Q.transpose() * out);
  Eigen::HouseholderQR<Eigen::MatrixXd> again(out);
  return again.householderQ() * Eigen::MatrixXd::Identity(Y.rows(), r);
}

}  // namespace

DeltaBasis fit_basis(const Eigen::MatrixXd& D, double max_error) {
  const Eigen::Index F = D.cols(), n = D.rows();
  DeltaBasis out;
  if (F == 0) return out;
  const Eigen::Index full = std::min(n, F);
  // Randomized range finder (Halko, Martinsson & Tropp 2011, alg. 4.4 with
  // one power iteration), grown a block at a time: the candidate sizes are
  // scanned exactly on every frame after each block.
  std::mt19937 rng(12345);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd Q(n, 0), U, C;
  Eigen::Index rank = 0;
  std::vector<double> errors;
  Eigen::Index block = 16;
  for (;;) {
    const Eigen::Index b = std::min(block, full - Q.cols());
    bool exhausted = b <= 0;
    if (!exhausted) {
      Eigen::MatrixXd omega(F, b);
      for (Eigen::Index i = 0; i < omega.size(); ++i) omega.data()[i] = normal(rng);
      Eigen::MatrixXd Y = orthonormal_complement(Q, D * omega);
      Y = orthonormal_complement(Q, D * (D.transpose() * Y));
      if (Y.cols() == 0) exhausted = true;
      Eigen::MatrixXd grown(n, Q.cols() + Y.cols());
      grown << Q, Y;
      Q = std::move(grown);
    }
    if (Q.cols() == 0) {  // D is zero: one zero vector reproduces it
      out.vectors.setZero(n, 1);
      out.coefficients.setZero(F, 1);
      out.errors = {0.0};
      return out;
    }
    // SVD of the small projection B = Q^T D
    const Eigen::MatrixXd B = Q.transpose() * D;
    Eigen::BDCSVD<Eigen::MatrixXd> svd(B, Eigen::ComputeThinU);
    const Eigen::VectorXd& s = svd.singularValues();
    rank = 0;
    while (rank < s.size() && s(rank) > 0 && s(rank) > s(0) * 1e-12) ++rank;
    rank = std::max<Eigen::Index>(rank, 1);
    U = Q * svd.matrixU().leftCols(rank);
    C = D.transpose() * U;  // exact projection of every frame onto span U
    errors = scan_errors(D, U, C, max_error);
    const auto hit = std::find_if(errors.begin(), errors.end(), [&](double e) { return e <= max_error; });
    // the top singular vectors are accurate only with some oversampling
    // behind them: accept a size in the first half of the block, otherwise grow
    const Eigen::Index k = Eigen::Index(hit - errors.begin());
    const bool settled = exhausted || rank < Q.cols() || Q.cols() >= full;
    if (hit != errors.end() && (settled || k + 8 <= Q.cols())) {
      rank = k + 1;
      break;
    }
    if (settled) break;
    block = std::max<Eigen::Index>(16, Q.cols());  // double the size
  }
  errors.resize(std::size_t(rank));
  out.errors = errors;
  out.error = errors.back();
  out.vectors = U.leftCols(rank);
  out.coefficients = C.leftCols(rank);
  for (Eigen::Index j = 0; j < rank; ++j) {
    const double m = out.coefficients.col(j).cwiseAbs().maxCoeff();
    if (m > 0) {
      out.coefficients.col(j) /= m;
      out.vectors.col(j) *= m;
    }
  }
  return out;
}

DeltaBasis fit_basis_gram(const Eigen::MatrixXd& D, double max_error) {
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
