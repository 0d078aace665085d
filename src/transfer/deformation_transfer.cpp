#include "dtx/transfer.h"

#include <dlfcn.h>

#include <algorithm>
#include <atomic>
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
#include "dtx/union_find.h"

namespace dtx {
namespace {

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

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

//! Eq. 1 and the frame V = [v2-v1, v3-v1, v4-v1] of eq. 3. Never inlined so
//! that the rest frame stored at construction and a frame computed from the
//! same positions later are bitwise equal (the rest pose then yields an
//! exactly zero right-hand side). A zero-area deformed triangle gets e4 = 0,
//! the limit of n/sqrt(|n|).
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

//! 4*sqrt(3)*area / (sum of squared edge lengths): 1 equilateral, 0 degenerate.
double triangle_quality(const Points& X, int a, int b, int c) {
  if (a == b || b == c || a == c) return 0.0;
  const Eigen::Vector3d p = X.row(a), q = X.row(b), r = X.row(c);
  const double l2 = (q - p).squaredNorm() + (r - q).squaredNorm() + (p - r).squaredNorm();
  if (!(l2 > 0) || !std::isfinite(l2)) return 0.0;
  return 2.0 * std::sqrt(3.0) * (q - p).cross(r - p).norm() / l2;
}

using detail::UnionFind;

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

template <typename Fn>
void parallel_for(int count, int threads, Fn&& fn) {
  threads = std::max(1, std::min(threads, count));
  if (threads == 1) {
    for (int i = 0; i < count; ++i) fn(i);
    return;
  }
  std::atomic<int> next{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  std::vector<std::thread> pool;
  pool.reserve(static_cast<std::size_t>(threads));
  for (int w = 0; w < threads; ++w)
    pool.emplace_back([&] {
      for (int i; (i = next.fetch_add(1)) < count;) {
        try {
          fn(i);
        } catch (...) {
          std::lock_guard lock(error_mutex);
          if (!error) error = std::current_exception();
        }
      }
    });
  for (auto& t : pool) t.join();
  if (error) std::rethrow_exception(error);
}

}  // namespace

struct DeformationTransfer::Impl {
  TransferOptions options;
  TransferStats stats;

  Points source_rest;
  RowPoints source_rest_rows;  // row-major copy: the per-frame loops read whole vertices
  RowTriangles source_F;
  Points target_rest;
  RowTriangles target_F;

  // Source triangles referenced by a kept pair: rest frame V and V^-1 (eq. 3-4).
  std::vector<Eigen::Matrix3d> source_frame, source_frame_inv;  // indexed by source triangle (inverse: build only)

  // Energy triangles (non-degenerate target triangles with >= 1 usable pair).
  std::vector<int> energy_tri;             // target triangle index
  std::vector<Eigen::Matrix3d> energy_D;   // rows: D for v1, v2, v3 (reduced eq. 5); build only
  std::vector<int> pair_start, pair_src;   // CSR: source triangles of each energy triangle
  Eigen::Matrix3d gradient_rotation = Eigen::Matrix3d::Identity();
  bool rotate_gradients = false;
  std::vector<Eigen::Matrix3d> pair_Q;     // D_t V_s^-T: the pair's right-hand side is Q (V~ - V)'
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
  Factor llt;
  std::mutex solve_mutex;  // guards the CHOLMOD workspaces and the solve timings
  cholmod_dense *X_ws = nullptr, *Y_ws = nullptr, *E_ws = nullptr;

  ~Impl() {
    cholmod_common& c = llt.cholmod();
    if (X_ws) cholmod_free_dense(&X_ws, &c);
    if (Y_ws) cholmod_free_dense(&Y_ws, &c);
    if (E_ws) cholmod_free_dense(&E_ws, &c);
  }
  void build(const Correspondence& correspondence, Diagnostics* diag);
  void assemble_rhs(const Points& frame, RowPoints& X, RowPoints& acc, double* B, Eigen::Index ldb,
                    Eigen::MatrixX3d& piece_delta, Eigen::Vector3d& global_delta) const;
  void finish(const Points& frame, const double* X, Eigen::Index ldx, const Eigen::MatrixX3d& piece_delta,
              const Eigen::Vector3d& global_delta, RowPoints& U, Points& out) const;
};

void DeformationTransfer::Impl::build(const Correspondence& correspondence, Diagnostics* diag) {
  const auto t0 = Clock::now();
  const int ns = static_cast<int>(source_rest.rows()), fs = static_cast<int>(source_F.rows());
  const int nt = static_cast<int>(target_rest.rows()), ft = static_cast<int>(target_F.rows());
  stats.source_vertices = ns;
  stats.source_triangles = fs;
  stats.target_vertices = nt;
  stats.target_triangles = ft;
  stats.pairs = static_cast<long>(correspondence.size());
  const double q_min = options.degenerate_quality;

  // Degenerate triangles (relative shape measure, so independent of scale).
  std::vector<char> target_ok(static_cast<std::size_t>(ft));
  for (int t = 0; t < ft; ++t)
    target_ok[t] = triangle_quality(target_rest, target_F(t, 0), target_F(t, 1), target_F(t, 2)) >= q_min;
  std::vector<signed char> source_ok(static_cast<std::size_t>(fs), -1);  // -1: not yet looked at

  source_frame.resize(static_cast<std::size_t>(fs));
  source_frame_inv.resize(static_cast<std::size_t>(fs));
  auto source_usable = [&](int s) {
    if (source_ok[s] < 0) {
      bool ok = triangle_quality(source_rest, source_F(s, 0), source_F(s, 1), source_F(s, 2)) >= q_min;
      if (ok) {
        source_frame[s] = triangle_frame(source_rest_rows, source_F(s, 0), source_F(s, 1), source_F(s, 2));
        source_frame_inv[s] = source_frame[s].inverse();  // eq. 4: V^-1 precomputed once
        ok = source_frame_inv[s].allFinite();
      }
      source_ok[s] = ok ? 1 : 0;
    }
    return source_ok[s] == 1;
  };

  // Usable pairs grouped by target triangle.
  std::vector<int> count(static_cast<std::size_t>(ft), 0);
  for (std::size_t p = 0; p < correspondence.size(); ++p) {
    const auto& pr = correspondence[p];
    if (pr.source < 0 || pr.source >= fs || pr.target < 0 || pr.target >= ft)
      throw CorrespondenceError("DeformationTransfer: correspondence pair " + std::to_string(p) + " (" +
                                std::to_string(pr.source) + ", " + std::to_string(pr.target) +
                                ") is out of range (source has " + std::to_string(fs) +
                                " triangles, target " + std::to_string(ft) + ")");
    const bool source_good = source_usable(pr.source);
    if (target_ok[pr.target] && source_good) ++count[pr.target];
  }
  {
    std::vector<char> seen(static_cast<std::size_t>(fs), 0);
    for (const auto& pr : correspondence) {
      if (!seen[pr.source] && source_ok[pr.source] == 0) ++stats.degenerate_source_triangles;
      seen[pr.source] = 1;
    }
    for (int t = 0; t < ft; ++t) {
      if (!target_ok[t]) ++stats.degenerate_target_triangles;
      else if (count[t] == 0) ++stats.unmatched_target_triangles;
    }
  }

  std::vector<int> energy_of(static_cast<std::size_t>(ft), -1);
  for (int t = 0; t < ft; ++t)
    if (count[t] > 0) {
      energy_of[t] = static_cast<int>(energy_tri.size());
      energy_tri.push_back(t);
    }
  const int ne = static_cast<int>(energy_tri.size());
  pair_start.assign(static_cast<std::size_t>(ne) + 1, 0);
  for (int e = 0; e < ne; ++e) pair_start[e + 1] = pair_start[e] + count[energy_tri[e]];
  pair_src.resize(static_cast<std::size_t>(pair_start[ne]));
  {
    std::vector<int> fill(pair_start.begin(), pair_start.end() - 1);
    for (const auto& pr : correspondence)
      if (energy_of[pr.target] >= 0 && source_ok[pr.source] == 1) pair_src[fill[energy_of[pr.target]]++] = pr.source;
  }
  stats.pairs_used = pair_start[ne];
  if (ne == 0)
    throw CorrespondenceError("DeformationTransfer: no usable correspondence pair (" +
                              std::to_string(correspondence.size()) + " given; " +
                              std::to_string(stats.degenerate_source_triangles) + " degenerate source and " +
                              std::to_string(stats.degenerate_target_triangles) +
                              " degenerate target triangles); give a correspondence covering the target");

  // Reduced eq. 5: for each energy triangle D = [-(g1+g2); g1; g2] with
  // G = [w1'; w2'] P, P = I - w3 w3'/|w3|^2, w_i the rows of W = V^-1.
  energy_D.resize(static_cast<std::size_t>(ne));
  const RowPoints target_rows = target_rest;
  for (int e = 0; e < ne; ++e) {
    const int t = energy_tri[e];
    const Eigen::Matrix3d W = triangle_frame(target_rows, target_F(t, 0), target_F(t, 1), target_F(t, 2)).inverse();
    const Eigen::RowVector3d w3 = W.row(2);
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - w3.transpose() * w3 / w3.squaredNorm();
    const Eigen::RowVector3d g1 = W.row(0) * P, g2 = W.row(1) * P;
    energy_D[e].row(0) = -(g1 + g2);
    energy_D[e].row(1) = g1;
    energy_D[e].row(2) = g2;
  }
  // Source -> target displacement map: scale * rotation of the similarity
  // fitted to paired rest centroids (Umeyama), used for anchors and pins.
  if (options.displacement_map) {
    L = *options.displacement_map;
  } else if (stats.pairs_used >= 3) {
    Eigen::Matrix3Xd src(3, stats.pairs_used), dst(3, stats.pairs_used);
    Eigen::Index col = 0;
    for (int e = 0; e < ne; ++e) {
      const int t = energy_tri[e];
      const Eigen::Vector3d ct =
          (target_rest.row(target_F(t, 0)) + target_rest.row(target_F(t, 1)) + target_rest.row(target_F(t, 2))).transpose() / 3.0;
      for (int p = pair_start[e]; p < pair_start[e + 1]; ++p, ++col) {
        const int s = pair_src[p];
        src.col(col) =
            (source_rest.row(source_F(s, 0)) + source_rest.row(source_F(s, 1)) + source_rest.row(source_F(s, 2))).transpose() / 3.0;
        dst.col(col) = ct;
      }
    }
    const Eigen::Matrix4d T = Eigen::umeyama(src, dst, true);
    const Eigen::Matrix3d sR = T.topLeftCorner<3, 3>();
    if (sR.allFinite() && sR.determinant() > 0) L = sR;
    else if (diag) diag->warn("DeformationTransfer: paired centroids do not fix a similarity; source displacements are used unscaled");
  }
  stats.displacement_map = L;
  // The rotation part of L turns source gradients into the target's frame
  // (S' = R S R^T), so a target posed in another orientation than its source
  // receives the motion in its own frame. Folded into pair_Q (R V^-T) and a
  // final R^T on the right-hand side; the identity for aligned meshes.
  {
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(L, Eigen::ComputeFullU | Eigen::ComputeFullV);
    gradient_rotation = svd.matrixU() * svd.matrixV().transpose();
    if (gradient_rotation.determinant() < 0 || !gradient_rotation.allFinite()) gradient_rotation.setIdentity();
    if (gradient_rotation.isIdentity(1e-12)) gradient_rotation.setIdentity();
    if (!options.rotate_gradients) gradient_rotation.setIdentity();
    rotate_gradients = !gradient_rotation.isIdentity(0);
  }
  pair_Q.resize(pair_src.size());
  for (int e = 0; e < ne; ++e)
    for (int p = pair_start[e]; p < pair_start[e + 1]; ++p)
      pair_Q[p] = energy_D[e] * gradient_rotation * source_frame_inv[pair_src[p]].transpose();
  source_frame_inv = {};  // folded into pair_Q

  // Pieces of the energy (triangles sharing a vertex) and mesh components.
  UnionFind uf_energy(nt), uf_mesh(nt);
  std::vector<char> in_energy(static_cast<std::size_t>(nt), 0), referenced(static_cast<std::size_t>(nt), 0);
  for (int t = 0; t < ft; ++t) {
    const int a = target_F(t, 0), b = target_F(t, 1), c = target_F(t, 2);
    uf_mesh.unite(a, b), uf_mesh.unite(a, c);
    referenced[a] = referenced[b] = referenced[c] = 1;
    if (energy_of[t] >= 0) {
      uf_energy.unite(a, b), uf_energy.unite(a, c);
      in_energy[a] = in_energy[b] = in_energy[c] = 1;
    }
  }
  vertex_piece.assign(static_cast<std::size_t>(nt), -1);
  vertex_comp.assign(static_cast<std::size_t>(nt), -1);
  {
    std::vector<int> piece_of_root(static_cast<std::size_t>(nt), -1), comp_of_root(static_cast<std::size_t>(nt), -1);
    for (int t = 0; t < ft; ++t)
      for (int k = 0; k < 3; ++k) {
        const int v = target_F(t, k);
        int& c = comp_of_root[uf_mesh.find(v)];
        if (c < 0) c = comps++;
        vertex_comp[v] = c;
        if (in_energy[v]) {
          int& p = piece_of_root[uf_energy.find(v)];
          if (p < 0) p = pieces++;
          vertex_piece[v] = p;
        }
      }
  }
  energy_piece.resize(static_cast<std::size_t>(ne));
  for (int e = 0; e < ne; ++e) energy_piece[e] = vertex_piece[target_F(energy_tri[e], 0)];
  stats.energy_components = pieces;
  {
    // Sum over a piece's pairs of the source centroid displacement, as
    // weights on source vertices (one entry per (vertex, piece)).
    std::vector<std::pair<long, double>> w;  // (vertex * pieces + piece, 1/3)
    w.reserve(pair_src.size() * 3);
    for (int e = 0; e < ne; ++e)
      for (int p = pair_start[e]; p < pair_start[e + 1]; ++p)
        for (int k = 0; k < 3; ++k)
          w.emplace_back(long(source_F(pair_src[p], k)) * pieces + energy_piece[e], 1.0 / 3.0);
    std::sort(w.begin(), w.end());
    for (std::size_t i = 0; i < w.size();) {
      std::size_t j = i;
      double sum = 0;
      for (; j < w.size() && w[j].first == w[i].first; ++j) sum += w[j].second;
      source_weights.push_back({int(w[i].first / pieces), int(w[i].first % pieces), sum});
      i = j;
    }
  }

  vertex_weight.assign(static_cast<std::size_t>(nt), 0.0);
  piece_weight.assign(static_cast<std::size_t>(pieces), 0.0);
  comp_weight.assign(static_cast<std::size_t>(comps), 0.0);
  for (int e = 0; e < ne; ++e) {
    const double k = pair_start[e + 1] - pair_start[e];
    for (int j = 0; j < 3; ++j) vertex_weight[target_F(energy_tri[e], j)] += k / 3.0;
    piece_weight[energy_piece[e]] += k;
    comp_weight[vertex_comp[target_F(energy_tri[e], 0)]] += k;
  }
  {
    std::vector<char> comp_has_energy(static_cast<std::size_t>(comps), 0);
    for (int v = 0; v < nt; ++v)
      if (vertex_piece[v] >= 0) comp_has_energy[vertex_comp[v]] = 1;
    stats.rigid_components = static_cast<int>(std::count(comp_has_energy.begin(), comp_has_energy.end(), 0));
  }

  // Pins (the paper's vertex constraints), then one anchor per unpinned piece.
  fixed_index.assign(static_cast<std::size_t>(nt), -1);
  piece_pinned.assign(static_cast<std::size_t>(pieces), 0);
  std::vector<int> pin_of(static_cast<std::size_t>(nt), -1);
  for (std::size_t i = 0; i < options.pins.size(); ++i) {
    const VertexPin& pin = options.pins[i];
    if (pin.source < 0 || pin.source >= ns || pin.target < 0 || pin.target >= nt)
      throw CorrespondenceError("DeformationTransfer: pin " + std::to_string(i) + " (" +
                                std::to_string(pin.source) + ", " + std::to_string(pin.target) +
                                ") is out of range (source has " + std::to_string(ns) +
                                " vertices, target " + std::to_string(nt) + ")");
    if (pin_of[pin.target] >= 0 && pin_of[pin.target] != pin.source)
      throw CorrespondenceError("DeformationTransfer: target vertex " + std::to_string(pin.target) +
                                " is pinned to source vertices " + std::to_string(pin_of[pin.target]) +
                                " and " + std::to_string(pin.source) + "; keep one pin per target vertex");
    if (pin_of[pin.target] >= 0) continue;
    pin_of[pin.target] = pin.source;
    ++stats.pins;
    if (vertex_piece[pin.target] < 0) {
      loose_pins.emplace_back(pin.target, pin.source);
      continue;
    }
    piece_pinned[vertex_piece[pin.target]] = 1;
    fixed_index[pin.target] = static_cast<int>(fixed_vertex.size());
    fixed_vertex.push_back(pin.target);
    fixed_pin_source.push_back(pin.source);
  }
  {
    std::vector<char> anchored(static_cast<std::size_t>(pieces), 0);
    for (int e = 0; e < ne; ++e) {
      const int p = energy_piece[e];
      if (piece_pinned[p] || anchored[p]) continue;
      anchored[p] = 1;
      const int v = target_F(energy_tri[e], 0);
      fixed_index[v] = static_cast<int>(fixed_vertex.size());
      fixed_vertex.push_back(v);
      fixed_pin_source.push_back(-1);
    }
    stats.pinned_components = static_cast<int>(std::count(piece_pinned.begin(), piece_pinned.end(), 1));
    stats.anchored_components = pieces - stats.pinned_components;
  }
  free_index.assign(static_cast<std::size_t>(nt), -1);
  int nf = 0;
  for (int v = 0; v < nt; ++v) {
    if (vertex_piece[v] >= 0 && fixed_index[v] < 0) free_index[v] = nf++;
    else if (vertex_piece[v] < 0 && pin_of[v] < 0) ++stats.loose_vertices;
  }
  stats.unknowns = nf;


  // K = sum_t k_t D_t D_t' (same matrix for x, y and z), split into the free
  // block (factored) and the free-by-fixed block (moved to the right-hand side).
  std::vector<Eigen::Triplet<double>> tff, tfc;
  tff.reserve(static_cast<std::size_t>(ne) * 9);
  for (int e = 0; e < ne; ++e) {
    const int t = energy_tri[e];
    const double k = pair_start[e + 1] - pair_start[e];
    const Eigen::Matrix3d KD = k * energy_D[e] * energy_D[e].transpose();
    for (int a = 0; a < 3; ++a) {
      const int ra = free_index[target_F(t, a)];
      if (ra < 0) continue;
      for (int b = 0; b < 3; ++b) {
        const int vb = target_F(t, b);
        if (free_index[vb] >= 0) tff.emplace_back(ra, free_index[vb], KD(a, b));
        else tfc.emplace_back(ra, fixed_index[vb], KD(a, b));
      }
    }
  }
  energy_D = {};  // folded into pair_Q and K
  SpMat K_ff(nf, nf);
  K_ff.setFromTriplets(tff.begin(), tff.end());
  tff = {};
  K_fc.resize(nf, static_cast<Eigen::Index>(fixed_vertex.size()));
  K_fc.setFromTriplets(tfc.begin(), tfc.end());
  stats.matrix_nonzeros = K_ff.nonZeros();
  stats.build_seconds = seconds_since(t0);

  if (diag) {
    if (stats.degenerate_target_triangles)
      diag->warn("DeformationTransfer: " + std::to_string(stats.degenerate_target_triangles) +
                 " degenerate target triangles dropped from the energy");
    if (stats.degenerate_source_triangles)
      diag->warn("DeformationTransfer: " + std::to_string(stats.degenerate_source_triangles) +
                 " degenerate source triangles: their pairs are dropped");
    if (stats.unmatched_target_triangles)
      diag->warn("DeformationTransfer: " + std::to_string(stats.unmatched_target_triangles) +
                 " target triangles have no usable pair; their vertices follow their neighbours");
    if (stats.rigid_components)
      diag->warn("DeformationTransfer: " + std::to_string(stats.rigid_components) +
                 " target components have no matched triangle and only translate");
    if (stats.loose_vertices)
      diag->warn("DeformationTransfer: " + std::to_string(stats.loose_vertices) +
                 " target vertices are in no matched triangle and follow their component's translation");
  }

  if (nf == 0) return;
  const auto t1 = Clock::now();
  const BlasThreads blas(options.blas_threads);
  llt.compute(K_ff);
  if (llt.info() != Eigen::Success)
    throw SolverError("DeformationTransfer: CHOLMOD factorization of the " + std::to_string(nf) + "x" +
                      std::to_string(nf) +
                      " target matrix failed (not positive definite or out of memory); raise "
                      "degenerate_quality to drop more badly shaped triangles, or check the target mesh");
  stats.factor_seconds = seconds_since(t1);
  stats.factor_nonzeros = static_cast<long>(llt.cholmod().lnz);
}

void DeformationTransfer::Impl::assemble_rhs(const Points& frame, RowPoints& X, RowPoints& acc, double* B,
                                             Eigen::Index ldb, Eigen::MatrixX3d& piece_delta,
                                             Eigen::Vector3d& global_delta) const {
  const int ne = static_cast<int>(energy_tri.size());
  X = frame;
  acc.setZero(target_rest.rows(), 3);
  for (int e = 0; e < ne; ++e) {
    // Rows k_t D_t (S_t - I)' of the gradient of k_t |U_t' D_t - (S_t - I) P_t|^2,
    // with S_p - I = (V~ - V) V^-1 (eq. 3-4): exactly zero where the source
    // frame equals the rest pose.
    Eigen::Matrix3d R = Eigen::Matrix3d::Zero();
    for (int p = pair_start[e]; p < pair_start[e + 1]; ++p) {
      const int s = pair_src[p];
      R.noalias() += pair_Q[p] * (triangle_frame(X, source_F(s, 0), source_F(s, 1), source_F(s, 2)) - source_frame[s]).transpose();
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
  const int threads = m.options.threads > 0 ? m.options.threads
                                            : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const Eigen::Index nf = m.stats.unknowns;
  // B, CHOLMOD's solution and its workspace each take this much per frame.
  const std::size_t frame_bytes = std::max<std::size_t>(1, std::size_t(nf) * 3 * sizeof(double));
  const int block = static_cast<int>(std::clamp<std::size_t>(m.options.max_block_bytes / frame_bytes, 1,
                                                              std::size_t(m.options.block_frames)));
  out.resize(source_frames.size());
  Impl& w = *impl_;
  cholmod_common& cm = w.llt.cholmod();
  const int workers = std::min(threads, block);
  std::vector<RowPoints> scratch_X(static_cast<std::size_t>(workers)), scratch_acc(static_cast<std::size_t>(workers));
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
    parallel_for(workers, workers, [&](int k) {
      for (int j = k * count / workers; j < (k + 1) * count / workers; ++j) {
        m.assemble_rhs(source_frames[first + j], scratch_X[k], scratch_acc[k], B.data() + 3 * j * B.rows(), B.rows(),
                       piece_delta[j], global_delta[j]);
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
    parallel_for(workers, workers, [&](int k) {
      for (int j = k * count / workers; j < (k + 1) * count / workers; ++j)
        m.finish(source_frames[first + j], X ? X + 3 * j * ldx : nullptr, ldx, piece_delta[j], global_delta[j],
                 scratch_acc[k], out[first + j]);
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
