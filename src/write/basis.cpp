#include "basis.h"

#include <algorithm>
#include <cmath>
#include <future>
#include <random>

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <Eigen/SVD>

namespace dtx {

namespace {

// Worst vertex distance between frame f of D and its projection on the first
// j columns of U, for the sizes j = 1, 2, ... in turn until one meets tol;
// returns the error of each size tried: exact for the last one when it meets
// tol, otherwise (a failing size) the worst found until it failed, a lower
// bound above tol. Frames are visited in decreasing order of their residual
// norm |d_f|^2 - |c_f|^2 (U orthonormal), which bounds every vertex of the
// frame: a failing size usually fails in its first block, and a passing one
// stops as soon as no remaining frame can exceed the worst vertex found. Each
// block of frames is reconstructed with one matrix product.
std::vector<double> scan_errors(const DeltaColumns& D, const Eigen::VectorXd& norm2, const Eigen::MatrixXd& U,
                                const Eigen::MatrixXd& C, double tol) {
  constexpr Eigen::Index kBlock = 32;
  const Eigen::Index F = D.cols(), n = D.rows(), r = U.cols();
  const double tol2 = tol * tol;
  std::vector<double> errors;
  Eigen::VectorXd res2 = norm2;
  std::vector<Eigen::Index> order(static_cast<std::size_t>(F));
  Eigen::MatrixXd Dblk(n, kBlock), Cblk(kBlock, r), R(n, kBlock);
  for (Eigen::Index j = 1; j <= r; ++j) {
    res2 -= C.col(j - 1).cwiseAbs2();
    for (Eigen::Index f = 0; f < F; ++f) order[std::size_t(f)] = f;
    std::sort(order.begin(), order.end(), [&](Eigen::Index a, Eigen::Index b) { return res2(a) > res2(b); });
    // the subtraction loses about 1e-16 |d_f|^2: bound above it
    auto bound2 = [&](Eigen::Index f) { return std::max(res2(f), 0.0) + 1e-12 * norm2(f) + 1e-300; };
    double worst2 = 0;
    bool failed = false;
    for (Eigen::Index at = 0; at < F && !failed; at += kBlock) {
      if (bound2(order[std::size_t(at)]) <= worst2) break;  // no later frame can be worse
      const Eigen::Index m = std::min(kBlock, F - at);
      for (Eigen::Index i = 0; i < m; ++i) {
        const Eigen::Index f = order[std::size_t(at + i)];
        D.read(f, Dblk.middleCols(i, 1));
        Cblk.row(i).head(j) = C.row(f).head(j);
      }
      R.leftCols(m) = Dblk.leftCols(m);
      R.leftCols(m).noalias() -= U.leftCols(j) * Cblk.topLeftCorner(m, j).transpose();
      for (Eigen::Index i = 0; i < m; ++i) {
        const double* p = R.col(i).data();
        double w = 0;
        for (Eigen::Index v = 0; v + 2 < n; v += 3) w = std::max(w, p[v] * p[v] + p[v + 1] * p[v + 1] + p[v + 2] * p[v + 2]);
        worst2 = std::max(worst2, w);
      }
      failed = worst2 > tol2;
    }
    errors.push_back(std::sqrt(worst2));
    if (!failed) break;
  }
  return errors;
}

// Calls fn(first, chunk) for D's columns kBasisChunk at a time, in order:
// every pass sums in the same order whatever block sizes wrote the frames.
// The next chunk is read (for a long clip: from the spill file, and converted
// to deltas) on another thread while fn multiplies this one; the products
// themselves, and so the sums, are those of one thread.
template <class Fn>
void for_chunks(const DeltaColumns& D, Fn&& fn) {
  const Eigen::Index cols = D.cols();
  if (cols == 0) return;
  Eigen::MatrixXd chunk[2];
  auto read = [&](Eigen::Index at, int slot) {
    chunk[slot].resize(D.rows(), std::min(kBasisChunk, cols - at));
    D.read(at, chunk[slot]);
  };
  read(0, 0);
  for (Eigen::Index at = 0, slot = 0; at < cols; at += kBasisChunk, slot ^= 1) {
    std::future<void> next;
    if (at + kBasisChunk < cols) next = std::async(std::launch::async, read, at + kBasisChunk, int(slot ^ 1));
    fn(at, chunk[slot]);
    if (next.valid()) next.get();
  }
}

Eigen::VectorXd column_norms2(const DeltaColumns& D) {
  Eigen::VectorXd out(D.cols());
  for_chunks(D, [&](Eigen::Index at, const auto& c) { out.segment(at, c.cols()) = c.colwise().squaredNorm().transpose(); });
  return out;
}

// D X: the chunks' products summed in order
Eigen::MatrixXd times(const DeltaColumns& D, const Eigen::MatrixXd& X) {
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(D.rows(), X.cols());
  for_chunks(D, [&](Eigen::Index at, const auto& c) { out.noalias() += c * X.middleRows(at, c.cols()); });
  return out;
}

// D^T Y
Eigen::MatrixXd transpose_times(const DeltaColumns& D, const Eigen::MatrixXd& Y) {
  Eigen::MatrixXd out(D.cols(), Y.cols());
  for_chunks(D, [&](Eigen::Index at, const auto& c) { out.middleRows(at, c.cols()).noalias() = c.transpose() * Y; });
  return out;
}

// D D^T Y in one pass (each chunk's D_c^T Y is all its product needs)
Eigen::MatrixXd gram_times(const DeltaColumns& D, const Eigen::MatrixXd& Y) {
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(D.rows(), Y.cols()), t;
  for_chunks(D, [&](Eigen::Index, const auto& c) {
    t.noalias() = c.transpose() * Y;
    out.noalias() += c * t;
  });
  return out;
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

DeltaBasis fit_basis(const Eigen::MatrixXd& D, double max_error) { return fit_basis(MatrixColumns(D), max_error); }

DeltaBasis fit_basis(const DeltaColumns& D, double max_error) {
  const Eigen::Index F = D.cols(), n = D.rows();
  DeltaBasis out;
  if (F == 0) return out;
  const Eigen::Index full = std::min(n, F);
  // Randomized range finder (Halko, Martinsson & Tropp 2011, alg. 4.4 with
  // one power iteration), grown a block at a time: the candidate sizes are
  // scanned exactly on every frame after each block. D^T Q is kept as Q
  // grows, so the projection B = Q^T D and the coefficients cost no pass over D.
  std::mt19937 rng(12345);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd Q(n, 0), DtQ(F, 0), U, C;
  Eigen::Index rank = 0;
  std::vector<double> errors;
  Eigen::Index want = std::min<Eigen::Index>(full, 32);
  const Eigen::VectorXd norm2 = column_norms2(D);
  for (;;) {
    const Eigen::Index b = want - Q.cols();
    bool exhausted = b <= 0;
    if (!exhausted) {
      Eigen::MatrixXd omega(F, b);
      for (Eigen::Index i = 0; i < omega.size(); ++i) omega.data()[i] = normal(rng);
      Eigen::MatrixXd Y = orthonormal_complement(Q, times(D, omega));
      Y = orthonormal_complement(Q, gram_times(D, Y));
      if (Y.cols() == 0) exhausted = true;
      Eigen::MatrixXd grown(n, Q.cols() + Y.cols()), grown_t(F, Q.cols() + Y.cols());
      grown << Q, Y;
      grown_t << DtQ, transpose_times(D, Y);
      Q = std::move(grown);
      DtQ = std::move(grown_t);
    }
    if (Q.cols() == 0) {  // D is zero: one zero vector reproduces it
      out.vectors.setZero(n, 1);
      out.coefficients.setZero(F, 1);
      out.errors = {0.0};
      return out;
    }
    // SVD of the small projection B = Q^T D, as the thin SVD of the tall
    // B^T = D^T Q (its V is B's U): the wide B's own SVD allocated F x F
    // (800 MB at 10 000 frames)
    Eigen::BDCSVD<Eigen::MatrixXd> svd(DtQ, Eigen::ComputeThinV);
    const Eigen::VectorXd& s = svd.singularValues();
    rank = 0;
    while (rank < s.size() && s(rank) > 0 && s(rank) > s(0) * 1e-12) ++rank;
    rank = std::max<Eigen::Index>(rank, 1);
    U = Q * svd.matrixV().leftCols(rank);
    C = DtQ * svd.matrixV().leftCols(rank);  // = D^T U, the exact projection of every frame onto span U
    errors = scan_errors(D, norm2, U, C, max_error);
    const bool hit = errors.back() <= max_error;
    // the top singular vectors are accurate only with some oversampling
    // behind them: accept a size at least 8 columns short of Q, otherwise grow
    const Eigen::Index k = Eigen::Index(errors.size());
    const bool settled = exhausted || rank < Q.cols() || Q.cols() >= full;
    if (hit && (settled || k + 8 <= Q.cols())) {
      rank = k;
      break;
    }
    if (settled) break;
    // a size found: grow to 16 columns beyond it; none yet: double
    want = std::min(full, hit ? k + 16 : 2 * Q.cols());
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
