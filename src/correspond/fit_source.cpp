#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <atomic>
#include <chrono>
#include <cmath>
#include <numeric>
#include <string>

#include <Eigen/CholmodSupport>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <Eigen/Sparse>

#include "triangle_search.h"
#include "dtx/correspond.h"
#include "dtx/error.h"
#include "dtx/parallel.h"

namespace dtx {

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

int find_root(std::vector<int>& parent, int v) {
  while (parent[v] != v) v = parent[v] = parent[parent[v]];
  return v;
}

}  // namespace

MarkerSimilarity marker_similarity(const TriMesh& source, const TriMesh& target, const std::vector<Marker>& markers) {
  const int k_markers = static_cast<int>(markers.size());
  if (k_markers < 3)
    throw CorrespondenceError("fit_source: " + std::to_string(k_markers) +
                              " markers; the similarity pre-alignment needs at least 3 non-collinear ones");
  Eigen::Matrix3Xd ms(3, k_markers), mt(3, k_markers);
  for (int i = 0; i < k_markers; ++i) {
    const Marker& mk = markers[i];
    if (mk.source < 0 || mk.source >= source.V.rows() || mk.target < 0 || mk.target >= target.V.rows())
      throw CorrespondenceError("fit_source: marker " + std::to_string(i) + " (" + std::to_string(mk.source) + ", " +
                                std::to_string(mk.target) + ") is out of range");
    ms.col(i) = source.V.row(mk.source).transpose();
    mt.col(i) = target.V.row(mk.target).transpose();
  }
  const Eigen::Matrix4d sim = Eigen::umeyama(ms, mt, true);
  MarkerSimilarity out;
  out.linear = sim.topLeftCorner<3, 3>();
  out.scale = std::cbrt(out.linear.determinant());
  if (!std::isfinite(out.scale) || !(out.scale > 0) || !sim.allFinite())
    throw CorrespondenceError("fit_source: the markers do not determine a similarity (collinear or coincident markers)");
  out.rotation = out.linear / out.scale;
  out.translation = sim.block<3, 1>(0, 3);
  return out;
}

Points fit_source(const TriMesh& source, const TriMesh& target, const std::vector<Marker>& markers,
                  const CorrespondOptions& options, CorrespondReport* report, Diagnostics* diag) {
  CorrespondReport local;
  CorrespondReport& rep = report ? *report : local;
  const auto t_begin = Clock::now();
  const int n = static_cast<int>(source.V.rows());
  const int m = static_cast<int>(source.F.rows());
  if (n == 0 || m == 0) throw CorrespondenceError("fit_source: the source mesh has no triangles");
  if (target.F.rows() == 0) throw CorrespondenceError("fit_source: the target mesh has no triangles");

  auto bad_weight = [](double w) { return !std::isfinite(w) || w < 0; };
  if (bad_weight(options.w_smooth) || bad_weight(options.w_identity) || !(options.w_smooth + options.w_identity > 0) ||
      std::any_of(options.w_closest.begin(), options.w_closest.end(), bad_weight))
    throw UsageError("fit_source: the weights must be finite and >= 0, and w_smooth + w_identity > 0");
  if (!source.V.allFinite()) throw InputError("fit_source: the source mesh has non-finite vertex positions");
  if (!target.V.allFinite()) throw InputError("fit_source: the target mesh has non-finite vertex positions");

  // --- markers: validate, then similarity pre-alignment (Umeyama) ---------
  std::vector<int> fixed_target(n, -1);
  for (std::size_t i = 0; i < markers.size(); ++i) {
    const Marker& mk = markers[i];
    if (mk.source < 0 || mk.source >= n || mk.target < 0 || mk.target >= target.V.rows())
      throw CorrespondenceError("fit_source: marker " + std::to_string(i) + " (" + std::to_string(mk.source) + ", " +
                                std::to_string(mk.target) + ") is out of range");
    if (fixed_target[mk.source] >= 0 && fixed_target[mk.source] != mk.target)
      throw CorrespondenceError("fit_source: source vertex " + std::to_string(mk.source) +
                                " is paired with two different target vertices");
    fixed_target[mk.source] = mk.target;
  }
  // No markers: the meshes overlap (measure_overlap); the fit starts from the
  // source where it is (no pre-alignment) and runs phase 2 only.
  const bool markerless = markers.empty();
  const int k_markers = static_cast<int>(markers.size());
  if (k_markers < 3 && !markerless)
    throw CorrespondenceError("fit_source: " + std::to_string(k_markers) +
                              " markers; the similarity pre-alignment needs at least 3 non-collinear ones");
  if (markerless && options.w_closest.empty())
    throw UsageError("fit_source: a fit without markers needs at least one phase-2 step (w_closest)");
  const MarkerSimilarity ms = markerless ? MarkerSimilarity{} : marker_similarity(source, target, markers);
  const double scale = ms.scale;
  const Eigen::Matrix3d sR = ms.linear;
  const Eigen::Vector3d shift = ms.translation;
  rep.markers = k_markers;
  rep.prealign_scale = scale;

  // Work in the target's frame scaled to a unit bounding-box diagonal, so that
  // the weights of eq. 14 (E_C is a squared length, E_S and E_I are not) mean
  // the same for meshes in any unit.
  const double unit = bbox_diagonal(target.V);
  if (!(unit > 0) || !std::isfinite(unit)) throw CorrespondenceError("fit_source: the target mesh has zero extent");
  const Eigen::RowVector3d origin = 0.5 * (target.V.colwise().minCoeff() + target.V.colwise().maxCoeff());
  TriMesh tgt{(target.V.rowwise() - origin) / unit, target.F};
  Points Y0(n, 3);
  for (int v = 0; v < n; ++v)
    Y0.row(v) = ((sR * source.V.row(v).transpose() + shift).transpose() - origin) / unit;
  rep.prealign_seconds = seconds_since(t_begin);

  // --- unknowns: free vertices, then one fourth vertex per valid triangle --
  const auto t_setup = Clock::now();
  std::vector<char> valid(m, 0);
  std::vector<Eigen::Matrix<double, 3, 4>> G(m);  // T_i row r = sum_a G(r, a) x_a (eqs. 3-4)
  for (int f = 0; f < m; ++f) {
    const int a = source.F(f, 0), b = source.F(f, 1), c = source.F(f, 2);
    if (a < 0 || b < 0 || c < 0 || a >= n || b >= n || c >= n || a == b || b == c || a == c) continue;
    const Eigen::Vector3d e1 = (Y0.row(b) - Y0.row(a)).transpose(), e2 = (Y0.row(c) - Y0.row(a)).transpose();
    const Eigen::Vector3d nrm = e1.cross(e2);
    const double len = nrm.norm();
    if (!(len > 1e-14)) continue;
    Eigen::Matrix3d Vm;
    Vm << e1, e2, nrm / std::sqrt(len);  // eq. 1: v4 = v1 + (v2-v1)x(v3-v1) / sqrt(|...|)
    const Eigen::Matrix3d Vi = Vm.inverse();
    if (!Vi.allFinite()) continue;
    const Eigen::Matrix3d Vt = Vi.transpose();
    G[f].col(1) = Vt.col(0);
    G[f].col(2) = Vt.col(1);
    G[f].col(3) = Vt.col(2);
    G[f].col(0) = -(Vt.col(0) + Vt.col(1) + Vt.col(2));
    valid[f] = 1;
  }
  std::vector<char> used(n, 0);
  for (int f = 0; f < m; ++f)
    if (valid[f])
      for (int k = 0; k < 3; ++k) used[source.F(f, k)] = 1;

  // Column of each vertex: >= 0 free unknown, <= -2 fixed (marker), -1 unused.
  std::vector<int> col(n, -1), fixed_list;
  int nfree_v = 0;
  for (int v = 0; v < n; ++v) {
    if (fixed_target[v] >= 0) {
      col[v] = -2 - static_cast<int>(fixed_list.size());
      fixed_list.push_back(v);
    } else if (used[v]) {
      col[v] = nfree_v++;
    }
  }
  std::vector<int> fourth(m, -1);
  int nfree = nfree_v;
  for (int f = 0; f < m; ++f)
    if (valid[f]) fourth[f] = nfree++;
  const int nfixed = static_cast<int>(fixed_list.size());

  // Components with no marker have a free translation in phase 1; a tiny
  // anchor to the pre-aligned position removes it without biasing the fit.
  std::vector<int> parent(n);
  std::iota(parent.begin(), parent.end(), 0);
  for (int f = 0; f < m; ++f)
    if (valid[f]) {
      const int r0 = find_root(parent, source.F(f, 0));
      for (int k = 1; k < 3; ++k) parent[find_root(parent, source.F(f, k))] = r0;
    }
  std::vector<char> anchored_root(n, 0);
  for (int v : fixed_list) anchored_root[find_root(parent, v)] = 1;
  std::vector<int> anchor_vertices;
  for (int v = 0; v < n; ++v)
    if (col[v] >= 0 && !anchored_root[find_root(parent, v)]) anchor_vertices.push_back(v);
  if (!anchor_vertices.empty() && diag && !markerless)
    diag->warn("fit_source: " + std::to_string(anchor_vertices.size()) +
               " source vertices lie in connected components without markers; they follow the closest points only");

  // Adjacent triangle pairs: valid triangles sharing an edge.
  std::vector<std::pair<unsigned long long, int>> edges;
  edges.reserve(3 * static_cast<std::size_t>(m));
  for (int f = 0; f < m; ++f) {
    if (!valid[f]) continue;
    for (int k = 0; k < 3; ++k) {
      const unsigned a = source.F(f, k), b = source.F(f, (k + 1) % 3);
      const unsigned long long key = (static_cast<unsigned long long>(std::min(a, b)) << 32) | std::max(a, b);
      edges.emplace_back(key, f);
    }
  }
  std::sort(edges.begin(), edges.end());
  std::vector<std::pair<int, int>> adjacent;
  for (std::size_t i = 0; i + 1 < edges.size(); ++i)
    if (edges[i].first == edges[i + 1].first && edges[i].second != edges[i + 1].second)
      adjacent.emplace_back(edges[i].second, edges[i + 1].second);

  // --- normal equations of eqs. 11 (E_S) and 12 (E_I) -----------------
  // Same matrix for x, y and z. Assembled block by block (lower triangle
  // only, as CHOLMOD reads it): each term touches at most 8 unknowns, and the
  // marker columns go straight to the right-hand side (hard constraints).
  using SpMat = Eigen::SparseMatrix<double>;
  const int nvalid = nfree - nfree_v;
  Eigen::MatrixX3d Xfixed(nfixed, 3);
  for (int i = 0; i < nfixed; ++i) Xfixed.row(i) = tgt.V.row(fixed_target[fixed_list[i]]);
  std::vector<Eigen::Triplet<double>> trip;
  trip.reserve(21 * adjacent.size() + 10 * static_cast<std::size_t>(nvalid) + anchor_vertices.size());
  Eigen::MatrixX3d rhs0 = Eigen::MatrixX3d::Zero(nfree, 3);
  struct Slot {
    int col;  // >= 0 free, <= -2 fixed
    Eigen::Vector3d g;  // coefficient in rows rr = 0..2 of the term
  };
  Slot slots[8];
  int ns = 0;
  auto add_slot = [&](int c, const Eigen::Vector3d& g) {
    if (c == -1) return;
    for (int i = 0; i < ns; ++i)
      if (slots[i].col == c) {
        slots[i].g += g;
        return;
      }
    slots[ns++] = {c, g};
  };
  auto slot_col = [&](int f, int a) { return a < 3 ? col[source.F(f, a)] : fourth[f]; };
  auto emit = [&](double w) {  // w * sum_rr (g_rr . x)^2, lower triangle + fixed columns to rhs
    for (int i = 0; i < ns; ++i) {
      const int ci = slots[i].col;
      if (ci < 0) continue;
      for (int j = 0; j < ns; ++j) {
        const int cj = slots[j].col;
        const double kij = w * slots[i].g.dot(slots[j].g);
        if (cj >= 0) {
          if (ci >= cj) trip.emplace_back(ci, cj, kij);
        } else {
          rhs0.row(ci) -= kij * Xfixed.row(-2 - cj);
        }
      }
    }
  };
  for (const auto& [fi, fj] : adjacent) {  // eq. 11: ||T_i - T_j||^2
    ns = 0;
    for (int a = 0; a < 4; ++a) add_slot(slot_col(fi, a), G[fi].col(a));
    for (int a = 0; a < 4; ++a) add_slot(slot_col(fj, a), -G[fj].col(a));
    emit(options.w_smooth);
  }
  for (int f = 0; f < m; ++f) {  // eq. 12: ||T_i - I||^2
    if (!valid[f]) continue;
    ns = 0;
    for (int a = 0; a < 4; ++a) add_slot(slot_col(f, a), G[f].col(a));
    emit(options.w_identity);
    for (int i = 0; i < ns; ++i)
      if (slots[i].col >= 0) rhs0.row(slots[i].col) += options.w_identity * slots[i].g.transpose();
  }
  constexpr double w_anchor = 1e-6;
  for (int v : anchor_vertices) {
    trip.emplace_back(col[v], col[v], w_anchor);
    rhs0.row(col[v]) += w_anchor * Y0.row(v);
  }
  SpMat K(nfree, nfree);
  K.setFromTriplets(trip.begin(), trip.end());
  K.makeCompressed();
  trip.clear();
  trip.shrink_to_fit();
  // Positions of the diagonal entries of the free vertices, for eq. 13.
  std::vector<int> diag_at(nfree_v, -1);
  for (int c = 0; c < nfree_v; ++c)
    for (int p = K.outerIndexPtr()[c]; p < K.outerIndexPtr()[c + 1]; ++p)
      if (K.innerIndexPtr()[p] == c) {
        diag_at[c] = p;
        break;
      }
  for (int c = 0; c < nfree_v; ++c)
    if (diag_at[c] < 0) throw SolverError("fit_source: internal error: missing diagonal entry in the normal matrix");

  // Simplicial rather than supernodal: measured 2x faster on this system
  // (25K unknowns, few dense fronts), see docs/correspondence.md.
  Eigen::CholmodSimplicialLLT<SpMat, Eigen::Lower> solver;
  solver.analyzePattern(K);
  if (solver.info() != Eigen::Success) throw SolverError("fit_source: CHOLMOD symbolic analysis failed");
  rep.setup_seconds = seconds_since(t_setup);

  // --- phase 1 (w_C = 0) and phase 2 (w_C rising), eq. 14 ---------------
  detail::SurfaceLocator locator(tgt);
  Points Y = Y0;
  for (int i = 0; i < nfixed; ++i) Y.row(fixed_list[i]) = Xfixed.row(i);
  std::vector<double> schedule;
  if (!markerless) schedule.push_back(0.0);  // phase 1: markers only
  schedule.insert(schedule.end(), options.w_closest.begin(), options.w_closest.end());
  std::vector<int> free_vertices;
  for (int v = 0; v < n; ++v)
    if (col[v] >= 0) free_vertices.push_back(v);
  Eigen::MatrixX3d closest(nfree_v, 3);
  std::vector<char> has_closest(nfree_v, 0);
  std::vector<int> last_triangle(nfree_v, -1);  // previous step's answer: a tight starting bound
  rep.steps.clear();
  for (std::size_t step = 0; step < schedule.size(); ++step) {
    Diagnostics::check_interrupt();
    if (diag) diag->progress("fit", static_cast<long>(step), static_cast<long>(schedule.size()));
    const double wc = schedule[step];
    FitStep fs;
    fs.w_closest = wc;
    SpMat M = K;
    Eigen::MatrixX3d rhs = rhs0;
    if (wc > 0) {
      // eq. 13: closest valid point on the target surface for each free vertex
      const auto t_cp = Clock::now();
      const Eigen::MatrixX3d N = vertex_normals(TriMesh{Y, source.F});
      detail::parallel_for(static_cast<int>(free_vertices.size()), options.threads, [&](int begin, int end) {
        for (int i = begin; i < end; ++i) {
          const int v = free_vertices[i], c = col[v];
          const Eigen::Vector3d nv = N.row(v).transpose();
          has_closest[c] = 0;
          if (nv.squaredNorm() == 0) continue;
          const auto hit = locator.closest_facing(Y.row(v).transpose(), nv, last_triangle[c]);
          if (hit.triangle < 0) continue;
          last_triangle[c] = hit.triangle;
          closest.row(c) = hit.point.transpose();
          has_closest[c] = 1;
        }
      });
      fs.closest_seconds = seconds_since(t_cp);
      for (int c = 0; c < nfree_v; ++c)
        if (has_closest[c]) {
          M.valuePtr()[diag_at[c]] += wc;
          rhs.row(c) += wc * closest.row(c);
          ++fs.constrained_vertices;
        }
    }
    const auto t_solve = Clock::now();
    solver.factorize(M);
    if (solver.info() != Eigen::Success)
      throw SolverError("fit_source: CHOLMOD factorization failed at step " + std::to_string(step) +
                        " (w_C = " + std::to_string(wc) + ")");
    const Eigen::MatrixXd sol = solver.solve(rhs);
    if (solver.info() != Eigen::Success || !sol.allFinite())
      throw SolverError("fit_source: CHOLMOD solve failed at step " + std::to_string(step));
    for (int v : free_vertices) Y.row(v) = sol.row(col[v]);
    fs.solve_seconds = seconds_since(t_solve);
    rep.steps.push_back(fs);
  }

  // --- quality: distance of the fitted source to the target surface ------
  const auto t_dist = Clock::now();
  std::vector<double> dist(free_vertices.size() + fixed_list.size(), 0.0);
  std::vector<int> eval = free_vertices;
  eval.insert(eval.end(), fixed_list.begin(), fixed_list.end());
  detail::parallel_for(static_cast<int>(eval.size()), options.threads, [&](int begin, int end) {
    for (int i = begin; i < end; ++i) {
      const int c = col[eval[i]];
      dist[i] = locator.closest(Y.row(eval[i]).transpose(), c >= 0 ? last_triangle[c] : -1).distance;
    }
  });
  double sum = 0, mx = 0;
  for (double d : dist) {
    sum += d;
    mx = std::max(mx, d);
  }
  rep.mean_distance = dist.empty() ? 0 : sum / static_cast<double>(dist.size());  // unit = target bbox diagonal
  rep.max_distance = mx;
  const TriMesh fitted_n{Y, source.F};
  const Eigen::MatrixX3d FN = face_normals(fitted_n), FC = face_centroids(fitted_n);
  std::vector<int> valid_list;
  for (int f = 0; f < m; ++f)
    if (valid[f]) valid_list.push_back(f);
  std::atomic<int> flipped_count{0};
  detail::parallel_for(static_cast<int>(valid_list.size()), options.threads, [&](int begin, int end) {
    int count = 0;
    for (int i = begin; i < end; ++i) {
      const int f = valid_list[i];
      const int c = col[source.F(f, 0)];
      const auto hit = locator.closest(FC.row(f).transpose(), c >= 0 ? last_triangle[c] : -1);
      if (hit.triangle >= 0 && FN.row(f).dot(locator.normals().row(hit.triangle)) < 0) ++count;
    }
    flipped_count += count;
  });
  rep.flipped_triangles = flipped_count;
  rep.distance_seconds = seconds_since(t_dist);

  Points X = (Y * unit).rowwise() + origin;
  for (int v : fixed_list) X.row(v) = target.V.row(fixed_target[v]);  // exact, not through the unit scaling
  rep.total_seconds = seconds_since(t_begin);
  return X;
}

}  // namespace dtx
