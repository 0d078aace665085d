#include "dtx/transfer.h"

#include <dlfcn.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <mutex>
#include <numeric>
#include <string>
#include <thread>

#include <Eigen/CholmodSupport>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <Eigen/Sparse>

#include "dtx/error.h"
#include "dtx/parallel.h"
#include "transfer_impl.h"

namespace dtx {

namespace detail {

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// Never inlined: see transfer_impl.h.
[[gnu::noinline]] Eigen::Matrix3d triangle_frame(const RowPoints& X, int a, int b, int c) {
  const Eigen::Vector3d v1 = X.row(a).transpose();
  const Eigen::Vector3d e1 = X.row(b).transpose() - v1;
  const Eigen::Vector3d e2 = X.row(c).transpose() - v1;
  const Eigen::Vector3d n = e1.cross(e2);
  const double len = n.norm();
  Eigen::Matrix3d V;
  V.col(0) = e1;
  V.col(1) = e2;
  V.col(2) = len > 0 ? Eigen::Vector3d(n / std::sqrt(len)) : Eigen::Vector3d::Zero();
  return V;
}

double triangle_quality(const Points& X, int a, int b, int c) {
  if (a == b || b == c || a == c) return 0.0;
  const Eigen::Vector3d p = X.row(a), q = X.row(b), r = X.row(c);
  const double l2 = (q - p).squaredNorm() + (r - q).squaredNorm() + (p - r).squaredNorm();
  if (!(l2 > 0) || !std::isfinite(l2)) return 0.0;
  return 2.0 * std::sqrt(3.0) * (q - p).cross(r - p).norm() / l2;
}

}  // namespace detail

namespace {

using detail::BlasThreads;
using detail::Clock;
using detail::RowPoints;
using detail::seconds_since;
using detail::triangle_frame;


void check_mesh(const TriMesh& mesh, const char* which) {
  const std::string where = std::string("DeformationTransfer: ") + which + " mesh: ";
  if (!mesh.V.allFinite()) throw InputError(where + "vertex positions are not finite");
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      if (mesh.F(f, k) < 0 || mesh.F(f, k) >= mesh.V.rows())
        throw InputError(where + "triangle " + std::to_string(f) + " references vertex " +
                         std::to_string(mesh.F(f, k)) + " (mesh has " + std::to_string(mesh.V.rows()) +
                         " vertices)");
}



}  // namespace

void DeformationTransfer::Impl::assemble_rhs(const Points& frame, RhsScratch& scratch, double* B, Eigen::Index ldb,
                                             Eigen::MatrixX3d& piece_delta, Eigen::Vector3d& global_delta) const {
  const int ne = static_cast<int>(energy_tri.size());
  RowPoints& X = scratch.X;
  RowPoints& acc = scratch.acc;
  X = frame;
  acc.setZero(target_rest.rows(), 3);
  auto source_delta = [&](int s) -> Eigen::Matrix3d {
    return triangle_frame(X, source_F(s, 0), source_F(s, 1), source_F(s, 2)) - source_frame[s];
  };
  std::vector<Eigen::Matrix3d>& delta = scratch.source_delta;
  if (shared_source_frames) {
    delta.resize(source_frame.size());
    for (const int s : used_source) delta[s] = source_delta(s);
  }
  for (int e = 0; e < ne; ++e) {
    // Rows k_t D_t (S_t - I)' of the gradient of k_t |U_t' D_t - (S_t - I) P_t|^2,
    // with S_p - I = (V~ - V) V^-1 (eq. 3-4): exactly zero where the source
    // frame equals the rest pose.
    Eigen::Matrix3d R = Eigen::Matrix3d::Zero();
    for (int p = pair_start[e]; p < pair_start[e + 1]; ++p) {
      const int s = pair_src[p];
      if (shared_source_frames)
        R.noalias() += pair_Q[p] * delta[s].transpose();
      else
        R.noalias() += pair_Q[p] * source_delta(s).transpose();
    }
    const int t = energy_tri[e];
    for (int j = 0; j < 3; ++j) acc.row(target_F(t, j)) += R.row(j);
  }
  if (rotate_gradients) acc = acc * gradient_rotation.transpose();
  const Eigen::Index nt = target_rest.rows();
  for (Eigen::Index v = 0; v < nt; ++v)
    if (const int r = free_index[v]; r >= 0) B[r] = acc(v, 0), B[r + ldb] = acc(v, 1), B[r + 2 * ldb] = acc(v, 2);

  piece_delta.setZero(pieces, 3);
  for (const SourceWeight& w : source_weights)
    piece_delta.row(w.piece) += w.weight * (X.row(w.vertex) - source_rest_rows.row(w.vertex));
  global_delta = piece_delta.colwise().sum().transpose() / static_cast<double>(stats.pairs_used);
  for (int p = 0; p < pieces; ++p) piece_delta.row(p) /= piece_weight[p];

  if (K_fc.cols() > 0 && stats.unknowns > 0) {
    Eigen::MatrixX3d Uc = Eigen::MatrixX3d::Zero(K_fc.cols(), 3);
    bool any = false;
    for (Eigen::Index i = 0; i < K_fc.cols(); ++i)
      if (fixed_pin_source[i] >= 0) {
        const int sv = fixed_pin_source[i];
        Uc.row(i) = (L * (X.row(sv) - source_rest_rows.row(sv)).transpose()).transpose();
        any = any || !Uc.row(i).isZero(0);
      }
    if (any) {
      Eigen::Map<Eigen::MatrixX3d, 0, Eigen::OuterStride<>> Bm(B, stats.unknowns, 3, Eigen::OuterStride<>(ldb));
      Bm.noalias() -= K_fc * Uc;
    }
  }
}

void DeformationTransfer::Impl::finish(const Points& frame, const double* X, Eigen::Index ldx,
                                         const Eigen::MatrixX3d& piece_delta, const Eigen::Vector3d& global_delta,
                                         RowPoints& U, Points& out) const {
  const int nt = static_cast<int>(target_rest.rows());
  U.resize(nt, 3);
  double* u = U.data();
  for (int v = 0; v < nt; ++v) {
    double* uv = u + 3 * v;
    if (const Eigen::Index r = free_index[v]; r >= 0) {
      uv[0] = X[r], uv[1] = X[r + ldx], uv[2] = X[r + 2 * ldx];
    } else if (fixed_index[v] >= 0 && fixed_pin_source[fixed_index[v]] >= 0) {
      const int sv = fixed_pin_source[fixed_index[v]];
      Eigen::Map<Eigen::Vector3d> pinned(uv);
      pinned = L * (frame.row(sv) - source_rest_rows.row(sv)).transpose();
    } else {
      uv[0] = uv[1] = uv[2] = 0.0;
    }
  }
  // Anchoring: each unpinned piece is translated so that the pair-weighted
  // mean of its triangle centroids moves by the mapped mean displacement of
  // the corresponding source triangles.
  std::vector<double> achieved(3 * static_cast<std::size_t>(pieces), 0.0), shift(achieved.size(), 0.0);
  for (int v = 0; v < nt; ++v)
    if (const int p = vertex_piece[v]; p >= 0)
      for (int k = 0; k < 3; ++k) achieved[3 * p + k] += vertex_weight[v] * u[3 * v + k];
  for (int p = 0; p < pieces; ++p)
    if (!piece_pinned[p]) {
      const Eigen::Vector3d target_shift = L * piece_delta.row(p).transpose();
      for (int k = 0; k < 3; ++k) shift[3 * p + k] = target_shift[k] - achieved[3 * p + k] / piece_weight[p];
    }
  std::vector<double> comp_mean(3 * static_cast<std::size_t>(comps), 0.0);
  for (int v = 0; v < nt; ++v)
    if (const int p = vertex_piece[v]; p >= 0) {
      const int c = vertex_comp[v];
      for (int k = 0; k < 3; ++k) {
        u[3 * v + k] += shift[3 * p + k];
        comp_mean[3 * c + k] += vertex_weight[v] * u[3 * v + k];
      }
    }
  // Loose vertices follow their component's mean motion, or the mapped mean
  // source translation where the component has no energy triangle at all.
  if (stats.loose_vertices > 0 || !loose_pins.empty()) {
    const Eigen::Vector3d global_shift = L * global_delta;
    for (int c = 0; c < comps; ++c)
      for (int k = 0; k < 3; ++k)
        comp_mean[3 * c + k] = comp_weight[c] > 0 ? comp_mean[3 * c + k] / comp_weight[c] : global_shift[k];
    for (int v = 0; v < nt; ++v)
      if (vertex_piece[v] < 0)
        for (int k = 0; k < 3; ++k) u[3 * v + k] = vertex_comp[v] >= 0 ? comp_mean[3 * vertex_comp[v] + k] : global_shift[k];
    for (const auto& [tv, sv] : loose_pins)
      U.row(tv) = (L * (frame.row(sv) - source_rest_rows.row(sv)).transpose()).transpose();
  }
  out.resize(nt, 3);  // no reallocation where the caller's buffer already has this shape
  const double* rest = target_rest.data();
  double* o = out.data();
  for (int k = 0; k < 3; ++k)
    for (int v = 0; v < nt; ++v) o[k * nt + v] = rest[k * nt + v] + u[3 * v + k];
}

DeformationTransfer::DeformationTransfer(const TriMesh& source_rest, const TriMesh& target_rest,
                                         const Correspondence& correspondence, const TransferOptions& options,
                                         Diagnostics* diag)
    : impl_(std::make_unique<Impl>()) {
  check_mesh(source_rest, "source");
  check_mesh(target_rest, "target");
  if (!(options.degenerate_quality >= 0 && options.degenerate_quality < 1))
    throw UsageError("DeformationTransfer: degenerate_quality must be in [0, 1), got " +
                     std::to_string(options.degenerate_quality));
  if (options.block_frames < 1)
    throw UsageError("DeformationTransfer: block_frames must be at least 1, got " + std::to_string(options.block_frames));
  if (options.displacement_map && !options.displacement_map->allFinite())
    throw UsageError("DeformationTransfer: displacement_map is not finite");
  if (options.measured_rotation && !options.measured_rotation->allFinite())
    throw UsageError("DeformationTransfer: measured_rotation is not finite");
  if (!(options.identity_degrees >= 0 && options.snap_degrees >= 0))
    throw UsageError("DeformationTransfer: identity_degrees and snap_degrees must be >= 0");
  impl_->options = options;
  impl_->source_rest = source_rest.V;
  impl_->source_rest_rows = source_rest.V;
  impl_->source_F = source_rest.F;
  impl_->target_rest = target_rest.V;
  impl_->target_F = target_rest.F;
  impl_->build(correspondence, diag);
}

DeformationTransfer::~DeformationTransfer() = default;
DeformationTransfer::DeformationTransfer(DeformationTransfer&&) noexcept = default;
DeformationTransfer& DeformationTransfer::operator=(DeformationTransfer&&) noexcept = default;

const TransferStats& DeformationTransfer::stats() const { return impl_->stats; }

int DeformationTransfer::block_frames() const {
  const Impl& m = *impl_;
  // B, CHOLMOD's solution and its workspace each take this much per frame.
  const std::size_t frame_bytes = std::max<std::size_t>(1, std::size_t(m.stats.unknowns) * 3 * sizeof(double));
  return static_cast<int>(
      std::clamp<std::size_t>(m.options.max_block_bytes / frame_bytes, 1, std::size_t(m.options.block_frames)));
}

Points DeformationTransfer::solve(const Points& source_frame) const {
  return solve(std::vector<Points>{source_frame}).front();
}

std::vector<Points> DeformationTransfer::solve(const std::vector<Points>& source_frames, Diagnostics* diag) const {
  std::vector<Points> out;
  solve(source_frames, out, diag);
  return out;
}

void DeformationTransfer::solve(const std::vector<Points>& source_frames, std::vector<Points>& out,
                                Diagnostics* diag) const {
  if (&out == &source_frames)
    throw UsageError("DeformationTransfer::solve: the output vector must not be the input frames");
  const Impl& m = *impl_;
  for (std::size_t i = 0; i < source_frames.size(); ++i) {
    if (source_frames[i].rows() != m.source_rest.rows())
      throw InputError("DeformationTransfer::solve: frame " + std::to_string(i) + " has " +
                       std::to_string(source_frames[i].rows()) + " vertices, the source rest mesh " +
                       std::to_string(m.source_rest.rows()));
    if (!source_frames[i].allFinite())
      throw InputError("DeformationTransfer::solve: frame " + std::to_string(i) + " has non-finite positions");
  }
  std::lock_guard lock(impl_->solve_mutex);
  const BlasThreads blas(m.options.solve_blas_threads);
  const int total = static_cast<int>(source_frames.size());
  const int threads = detail::default_threads(m.options.threads);
  const Eigen::Index nf = m.stats.unknowns;
  const int block = block_frames();
  out.resize(source_frames.size());
  Impl& w = *impl_;
  cholmod_common& cm = w.llt.cholmod();
  const int workers = std::min(threads, block);
  std::vector<Impl::RhsScratch> scratch(static_cast<std::size_t>(workers));
  Eigen::MatrixXd B;
  for (int first = 0; first < total; first += block) {
    Diagnostics::check_interrupt();
    const int count = std::min(block, total - first);
    auto t0 = Clock::now();
    B.resize(std::max<Eigen::Index>(nf, 1), 3 * count);
    std::vector<Eigen::MatrixX3d> piece_delta(static_cast<std::size_t>(count));
    std::vector<Eigen::Vector3d> global_delta(static_cast<std::size_t>(count));
    // Frames are spread over the workers in contiguous runs; each worker
    // reuses its own scratch buffers.
    detail::parallel_for_each(workers, workers, [&](int k) {
      for (int j = k * count / workers; j < (k + 1) * count / workers; ++j) {
        m.assemble_rhs(source_frames[first + j], scratch[k], B.data() + 3 * j * B.rows(), B.rows(), piece_delta[j],
                       global_delta[j]);
      }
    });
    auto t1 = Clock::now();
    w.stats.rhs_seconds += std::chrono::duration<double>(t1 - t0).count();
    const double* X = nullptr;
    Eigen::Index ldx = 0;
    if (nf > 0) {
      // K was factored once; all frames of the block in one back-substitution.
      cholmod_dense b{};
      b.nrow = static_cast<size_t>(nf);
      b.ncol = static_cast<size_t>(3 * count);
      b.nzmax = b.nrow * b.ncol;
      b.d = b.nrow;
      b.x = B.data();
      b.xtype = CHOLMOD_REAL;
      b.dtype = CHOLMOD_DOUBLE;
      const int ok = cholmod_solve2(CHOLMOD_A, w.llt.factor(), &b, nullptr, &w.X_ws, nullptr, &w.Y_ws, &w.E_ws, &cm);
      if (!ok || cm.status < CHOLMOD_OK || !w.X_ws)
        throw SolverError("DeformationTransfer::solve: CHOLMOD back-substitution failed for frames " +
                          std::to_string(first) + ".." + std::to_string(first + count - 1) + " (CHOLMOD status " +
                          std::to_string(cm.status) + "); lower block_frames or max_block_bytes if memory is short");
      X = static_cast<const double*>(w.X_ws->x);
      ldx = static_cast<Eigen::Index>(w.X_ws->d);
    }
    auto t2 = Clock::now();
    w.stats.backsub_seconds += std::chrono::duration<double>(t2 - t1).count();
    detail::parallel_for_each(workers, workers, [&](int k) {
      for (int j = k * count / workers; j < (k + 1) * count / workers; ++j)
        m.finish(source_frames[first + j], X ? X + 3 * j * ldx : nullptr, ldx, piece_delta[j], global_delta[j],
                 scratch[k].acc, out[first + j]);
    });
    for (int j = 0; j < count; ++j)
      if (!out[first + j].allFinite())
        throw SolverError("DeformationTransfer::solve: frame " + std::to_string(first + j) +
                          " gave non-finite positions (ill-conditioned target); raise degenerate_quality");
    w.stats.finish_seconds += seconds_since(t2);
    w.stats.frames_solved += count;
    if (diag) diag->progress("transfer", first + count, total);
  }
}

}  // namespace dtx
