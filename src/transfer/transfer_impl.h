#pragma once
// Stage-internal: the state of a DeformationTransfer and the named steps that
// build it (src/transfer/build.cpp) and solve with it
// (src/transfer/deformation_transfer.cpp). See docs/transfer.md.

#include <dlfcn.h>

#include <chrono>
#include <mutex>
#include <utility>
#include <vector>

#include <Eigen/CholmodSupport>
#include <Eigen/Sparse>

#include "dtx/transfer.h"

namespace dtx::detail {

using Clock = std::chrono::steady_clock;
using SpMat = Eigen::SparseMatrix<double>;
using RowPoints = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using RowTriangles = Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>;

// Eigen's wrapper with the factor exposed, for cholmod_solve2 (which reuses
// its solution and workspace buffers across back-substitutions).
class Factor : public Eigen::CholmodSupernodalLLT<SpMat> {
 public:
  cholmod_factor* factor() { return m_cholmodFactor; }
};

double seconds_since(Clock::time_point t0);

//! Eq. 1 and the frame V = [v2-v1, v3-v1, v4-v1] of eq. 3. Never inlined so
//! that the rest frame stored at construction and a frame computed from the
//! same positions later are bitwise equal (the rest pose then yields an
//! exactly zero right-hand side). A zero-area deformed triangle gets e4 = 0,
//! the limit of n/sqrt(|n|).
Eigen::Matrix3d triangle_frame(const RowPoints& X, int a, int b, int c);

//! 4*sqrt(3)*area / (sum of squared edge lengths): 1 equilateral, 0 degenerate.
double triangle_quality(const Points& X, int a, int b, int c);

// Sets OpenBLAS's thread count for a scope and restores it after. OpenBLAS
// is reached through CHOLMOD's BLAS; its functions are looked up at run time
// so that another BLAS (without them) still links and runs.
class BlasThreads {
 public:
  explicit BlasThreads(int n) {
    using SetFn = void (*)(int);
    using GetFn = int (*)();
    set_ = reinterpret_cast<SetFn>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"));
    auto get = reinterpret_cast<GetFn>(dlsym(RTLD_DEFAULT, "openblas_get_num_threads"));
    if (n <= 0 || !set_ || !get) return;
    previous_ = get();
    if (previous_ != n) set_(n);
    else previous_ = 0;
  }
  ~BlasThreads() {
    if (previous_ > 0) set_(previous_);
  }
  BlasThreads(const BlasThreads&) = delete;
  BlasThreads& operator=(const BlasThreads&) = delete;

 private:
  void (*set_)(int) = nullptr;
  int previous_ = 0;
};
//! Scratch of the build steps, dropped once the engine is built.
struct BuildScratch {
  std::vector<char> target_ok;          // target triangle is not degenerate
  std::vector<signed char> source_ok;   // -1 not looked at, 0 degenerate, 1 usable
  std::vector<Eigen::Matrix3d> source_frame_inv;  // V^-1 of usable source triangles (eq. 4)
  std::vector<Eigen::Matrix3d> energy_D;  // rows: D for v1, v2, v3 (reduced eq. 5)
  std::vector<int> pin_of;              // source vertex pinned to each target vertex, -1 if none
};

}  // namespace dtx::detail

namespace dtx {

struct DeformationTransfer::Impl {
  using RowPoints = detail::RowPoints;
  using RowTriangles = detail::RowTriangles;
  using SpMat = detail::SpMat;

  TransferOptions options;
  TransferStats stats;

  Points source_rest;
  RowPoints source_rest_rows;  // row-major copy: the per-frame loops read whole vertices
  RowTriangles source_F;
  Points target_rest;
  RowTriangles target_F;

  // Source triangles referenced by a kept pair: rest frame V (eq. 3).
  std::vector<Eigen::Matrix3d> source_frame;  // indexed by source triangle

  // Energy triangles (non-degenerate target triangles with >= 1 usable pair).
  std::vector<int> energy_tri;             // target triangle index
  std::vector<int> pair_start, pair_src;   // CSR: source triangles of each energy triangle
  Eigen::Matrix3d gradient_rotation = Eigen::Matrix3d::Identity();
  bool rotate_gradients = false;
  std::vector<Eigen::Matrix3d> pair_Q;     // D_t R V_s^-T: the pair's right-hand side is Q (V~ - V)'
  // Distinct source triangles of the pairs. When the fit pairs one source
  // triangle with several target triangles (horse -> camel: 225 k pairs of
  // 17 k source triangles), each frame's V~ - V is computed once per source
  // triangle, not once per pair.
  std::vector<int> used_source;
  bool shared_source_frames = false;
  struct SourceWeight {
    int vertex, piece;
    double weight;  // pairs of the piece whose source triangle has this vertex, / 3
  };
  std::vector<SourceWeight> source_weights;  // mean source centroid displacement per piece
  std::vector<int> energy_piece;           // piece of each energy triangle

  // Vertices.
  std::vector<int> free_index;   // row in the factored system, -1 if fixed or not in the energy
  std::vector<int> fixed_index;  // column of K_fc, -1 if not fixed
  std::vector<int> fixed_vertex; // fixed vertices, in column order
  std::vector<int> fixed_pin_source;  // source vertex of each fixed vertex (-1: anchor, displacement 0)
  std::vector<int> vertex_piece; // energy piece of each target vertex, -1 if loose
  std::vector<int> vertex_comp;  // mesh component, -1 if unreferenced
  std::vector<double> vertex_weight;  // sum over energy triangles at v of k_t / 3
  std::vector<std::pair<int, int>> loose_pins;  // (target vertex, source vertex) for pins outside the energy

  int pieces = 0, comps = 0;
  std::vector<char> piece_pinned;
  std::vector<double> piece_weight;  // sum of k_t
  std::vector<double> comp_weight;   // sum of k_t over energy triangles of the component

  Eigen::Matrix3d L = Eigen::Matrix3d::Identity();  // source -> target displacement map
  SpMat K_fc;
  detail::Factor llt;
  std::mutex solve_mutex;  // guards the CHOLMOD workspaces and the solve timings
  cholmod_dense *X_ws = nullptr, *Y_ws = nullptr, *E_ws = nullptr;

  ~Impl() {
    cholmod_common& c = llt.cholmod();
    if (X_ws) cholmod_free_dense(&X_ws, &c);
    if (Y_ws) cholmod_free_dense(&Y_ws, &c);
    if (E_ws) cholmod_free_dense(&E_ws, &c);
  }

  //! The build, in order (src/transfer/build.cpp).
  void build(const Correspondence& correspondence, Diagnostics* diag);
  //! Degenerate triangles; usable pairs grouped by target triangle (CSR
  //! energy_tri / pair_start / pair_src); source rest frames and inverses.
  void select_pairs(const Correspondence& correspondence, detail::BuildScratch& b);
  //! Reduced eq. 5: D_t of every energy triangle.
  void target_operators(detail::BuildScratch& b) const;
  //! Displacement map L and gradient rotation R (orientation choice).
  void choose_frame(Diagnostics* diag);
  //! Q_p = D_t R V_s^-T for every pair.
  void fold_pair_matrices(detail::BuildScratch& b);
  //! Connected pieces of the energy and mesh components, their weights and
  //! the per-piece source centroid weights.
  void find_pieces();
  //! Pins, one anchor per unpinned piece, free-vertex numbering.
  void place_pins_and_anchors(detail::BuildScratch& b);
  //! K = sum_t k_t D_t D_t', split into K_ff (returned) and K_fc.
  SpMat assemble_matrix(detail::BuildScratch& b);
  //! Warnings for dropped, unmatched, rigid and loose parts.
  void warn_dropped(Diagnostics* diag) const;
  //! CHOLMOD factorization of K_ff.
  void factor(const SpMat& K_ff);

  //! Per-worker buffers of assemble_rhs, reused from frame to frame.
  struct RhsScratch {
    RowPoints X, acc;
    std::vector<Eigen::Matrix3d> source_delta;  // V~ - V per source triangle (shared_source_frames)
  };
  void assemble_rhs(const Points& frame, RhsScratch& scratch, double* B, Eigen::Index ldb,
                    Eigen::MatrixX3d& piece_delta, Eigen::Vector3d& global_delta) const;
  void finish(const Points& frame, const double* X, Eigen::Index ldx, const Eigen::MatrixX3d& piece_delta,
              const Eigen::Vector3d& global_delta, RowPoints& U, Points& out) const;
};

}  // namespace dtx
