// Building a DeformationTransfer: the named steps of Impl::build
// (declared in transfer_impl.h), in the order build runs them.

#include <algorithm>
#include <cmath>
#include <string>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <Eigen/SVD>

#include "dtx/union_find.h"
#include "dtx/error.h"
#include "transfer_impl.h"

namespace dtx {

using detail::BlasThreads;
using detail::BuildScratch;
using detail::Clock;
using detail::seconds_since;
using detail::triangle_frame;
using detail::triangle_quality;
using detail::UnionFind;

void DeformationTransfer::Impl::build(const Correspondence& correspondence, Diagnostics* diag) {
  const auto t0 = Clock::now();
  stats.source_vertices = static_cast<int>(source_rest.rows());
  stats.source_triangles = static_cast<int>(source_F.rows());
  stats.target_vertices = static_cast<int>(target_rest.rows());
  stats.target_triangles = static_cast<int>(target_F.rows());
  stats.pairs = static_cast<long>(correspondence.size());
  BuildScratch scratch;
  select_pairs(correspondence, scratch);
  target_operators(scratch);
  choose_frame(diag);
  fold_pair_matrices(scratch);
  find_pieces();
  place_pins_and_anchors(scratch);
  const SpMat K_ff = assemble_matrix(scratch);
  stats.build_seconds = seconds_since(t0);
  warn_dropped(diag);
  factor(K_ff);
}

void DeformationTransfer::Impl::select_pairs(const Correspondence& correspondence, BuildScratch& b) {
  const int fs = static_cast<int>(source_F.rows()), ft = static_cast<int>(target_F.rows());
  const double q_min = options.degenerate_quality;
  std::vector<char>& target_ok = b.target_ok;
  std::vector<signed char>& source_ok = b.source_ok;
  std::vector<Eigen::Matrix3d>& source_frame_inv = b.source_frame_inv;
  // Degenerate triangles (relative shape measure, so independent of scale).
  target_ok.assign(static_cast<std::size_t>(ft), 0);
  for (int t = 0; t < ft; ++t)
    target_ok[t] = triangle_quality(target_rest, target_F(t, 0), target_F(t, 1), target_F(t, 2)) >= q_min;
  source_ok.assign(static_cast<std::size_t>(fs), -1);  // -1: not yet looked at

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
  used_source = pair_src;
  std::sort(used_source.begin(), used_source.end());
  used_source.erase(std::unique(used_source.begin(), used_source.end()), used_source.end());
  // Measured on horse -> camel (13 pairs per source triangle): 4x less
  // right-hand-side time; with one pair per triangle the per-pair form saves
  // the extra buffer.
  shared_source_frames = pair_src.size() > used_source.size() + used_source.size() / 4;
  if (ne == 0)
    throw CorrespondenceError("DeformationTransfer: no usable correspondence pair (" +
                              std::to_string(correspondence.size()) + " given; " +
                              std::to_string(stats.degenerate_source_triangles) + " degenerate source and " +
                              std::to_string(stats.degenerate_target_triangles) +
                              " degenerate target triangles); give a correspondence covering the target");
}

void DeformationTransfer::Impl::target_operators(BuildScratch& b) const {
  const int ne = static_cast<int>(energy_tri.size());
  std::vector<Eigen::Matrix3d>& energy_D = b.energy_D;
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
}

void DeformationTransfer::Impl::choose_frame(Diagnostics* diag) {
  // The similarity fitted to paired rest centroids (Umeyama): its scale maps
  // displacements, and its rotation is the measured rotation where the
  // caller gives none (no markers).
  const int ne = static_cast<int>(energy_tri.size());
  const bool need_fit = !options.displacement_map || !options.measured_rotation;
  Eigen::Matrix3d sR = Eigen::Matrix3d::Identity();
  double scale = 1.0;
  if (need_fit && stats.pairs_used >= 3) {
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
    const Eigen::Matrix3d fit = T.topLeftCorner<3, 3>();
    if (fit.allFinite() && fit.determinant() > 0) {
      sR = fit;
      scale = std::cbrt(fit.determinant());
    } else if (diag && !options.displacement_map) {
      diag->warn("DeformationTransfer: paired centroids do not fix a similarity; source displacements are used unscaled");
    }
  }
  // The gradient rotation R (S' = R S R^T) turns source gradients into the
  // target's frame: the identity, an axis-aligned rotation or the measured one
  // (choose_orientation). Folded into pair_Q (D R V^-T) and a final R^T on the
  // right-hand side.
  const Eigen::Matrix3d measured = options.measured_rotation ? *options.measured_rotation
                                   : options.displacement_map ? *options.displacement_map
                                                              : Eigen::Matrix3d(sR / scale);
  stats.orientation = choose_orientation(measured, options.orientation, options.identity_degrees, options.snap_degrees);
  gradient_rotation = stats.orientation.rotation;
  rotate_gradients = !gradient_rotation.isIdentity(0);
  // Displacements (anchors, pins) are mapped in the same frame as gradients.
  L = options.displacement_map ? *options.displacement_map : Eigen::Matrix3d(scale * gradient_rotation);
  stats.displacement_map = L;
}

void DeformationTransfer::Impl::fold_pair_matrices(BuildScratch& b) {
  const int ne = static_cast<int>(energy_tri.size());
  pair_Q.resize(pair_src.size());
  for (int e = 0; e < ne; ++e)
    for (int p = pair_start[e]; p < pair_start[e + 1]; ++p)
      pair_Q[p] = b.energy_D[e] * gradient_rotation * b.source_frame_inv[pair_src[p]].transpose();
  b.source_frame_inv = {};  // folded into pair_Q
}

void DeformationTransfer::Impl::find_pieces() {
  const int nt = static_cast<int>(target_rest.rows()), ft = static_cast<int>(target_F.rows());
  const int ne = static_cast<int>(energy_tri.size());
  std::vector<char> energy_of(static_cast<std::size_t>(ft), 0);
  for (int e = 0; e < ne; ++e) energy_of[energy_tri[e]] = 1;
  // Pieces of the energy (triangles sharing a vertex) and mesh components.
  UnionFind uf_energy(nt), uf_mesh(nt);
  std::vector<char> in_energy(static_cast<std::size_t>(nt), 0), referenced(static_cast<std::size_t>(nt), 0);
  for (int t = 0; t < ft; ++t) {
    const int a = target_F(t, 0), b = target_F(t, 1), c = target_F(t, 2);
    uf_mesh.unite(a, b), uf_mesh.unite(a, c);
    referenced[a] = referenced[b] = referenced[c] = 1;
    if (energy_of[t]) {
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
}

void DeformationTransfer::Impl::place_pins_and_anchors(BuildScratch& b) {
  const int ns = static_cast<int>(source_rest.rows()), nt = static_cast<int>(target_rest.rows());
  const int ne = static_cast<int>(energy_tri.size());
  // Pins (the paper's vertex constraints), then one anchor per unpinned piece.
  fixed_index.assign(static_cast<std::size_t>(nt), -1);
  piece_pinned.assign(static_cast<std::size_t>(pieces), 0);
  std::vector<int>& pin_of = b.pin_of;
  pin_of.assign(static_cast<std::size_t>(nt), -1);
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
}

DeformationTransfer::Impl::SpMat DeformationTransfer::Impl::assemble_matrix(BuildScratch& b) {
  const int ne = static_cast<int>(energy_tri.size());
  const int nf = stats.unknowns;
  // K = sum_t k_t D_t D_t' (same matrix for x, y and z), split into the free
  // block (factored) and the free-by-fixed block (moved to the right-hand side).
  std::vector<Eigen::Triplet<double>> tff, tfc;
  tff.reserve(static_cast<std::size_t>(ne) * 9);
  for (int e = 0; e < ne; ++e) {
    const int t = energy_tri[e];
    const double k = pair_start[e + 1] - pair_start[e];
    const Eigen::Matrix3d KD = k * b.energy_D[e] * b.energy_D[e].transpose();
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
  b.energy_D = {};  // folded into pair_Q and K
  SpMat K_ff(nf, nf);
  K_ff.setFromTriplets(tff.begin(), tff.end());
  tff = {};
  K_fc.resize(nf, static_cast<Eigen::Index>(fixed_vertex.size()));
  K_fc.setFromTriplets(tfc.begin(), tfc.end());
  stats.matrix_nonzeros = K_ff.nonZeros();
  return K_ff;
}

void DeformationTransfer::Impl::warn_dropped(Diagnostics* diag) const {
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
}

void DeformationTransfer::Impl::factor(const SpMat& K_ff) {
  const int nf = stats.unknowns;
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

}  // namespace dtx
