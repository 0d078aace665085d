#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <unordered_map>

#include "dtx/error.h"
#include "dtx/prepare.h"
#include "finite_bbox.h"

namespace dtx {

namespace {

bool finite_row(const Points& V, Eigen::Index i) {
  return std::isfinite(V(i, 0)) && std::isfinite(V(i, 1)) && std::isfinite(V(i, 2));
}

// Welded index of every vertex, merging exactly equal positions (sort, O(n log n)).
std::vector<int> weld_exact(const Points& V) {
  const int n = static_cast<int>(V.rows());
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  auto less = [&](int a, int b) {
    for (int k = 0; k < 3; ++k)
      if (V(a, k) != V(b, k)) return V(a, k) < V(b, k);
    return a < b;
  };
  std::vector<int> finite;
  finite.reserve(n);
  for (int i = 0; i < n; ++i)
    if (finite_row(V, i)) finite.push_back(i);
  std::sort(finite.begin(), finite.end(), less);
  std::vector<int> rep(n);
  std::iota(rep.begin(), rep.end(), 0);
  for (std::size_t s = 0; s < finite.size();) {
    std::size_t e = s + 1;
    while (e < finite.size() && V.row(finite[e]) == V.row(finite[s])) ++e;
    for (std::size_t k = s; k < e; ++k) rep[finite[k]] = finite[s];  // smallest index of the run
    s = e;
  }
  return rep;
}

// Merges each vertex into the earliest representative within tol (uniform grid
// of cell size 4*tol: a query ball touches at most 8 cells, usually 1-3).
std::vector<int> weld_grid(const Points& V, double tol) {
  const int n = static_cast<int>(V.rows());
  std::vector<int> rep(n);
  std::iota(rep.begin(), rep.end(), 0);
  if (n == 0) return rep;
  Eigen::RowVector3d lo = Eigen::RowVector3d::Constant(std::numeric_limits<double>::infinity());
  for (int i = 0; i < n; ++i)
    if (finite_row(V, i)) lo = lo.cwiseMin(V.row(i));
  const double h = 4 * tol;
  auto key = [](std::int64_t x, std::int64_t y, std::int64_t z) {
    // 21 bits per axis are plenty for distinct keys at sane tolerances; beyond
    // that the hash only collides, which costs time, never correctness.
    std::uint64_t k = static_cast<std::uint64_t>(x) * 0x9E3779B97F4A7C15ull;
    k ^= static_cast<std::uint64_t>(y) * 0xC2B2AE3D27D4EB4Full + (k << 6) + (k >> 2);
    k ^= static_cast<std::uint64_t>(z) * 0x165667B19E3779F9ull + (k << 6) + (k >> 2);
    return k;
  };
  std::unordered_map<std::uint64_t, int> head;  // cell key -> last representative inserted
  head.reserve(static_cast<std::size_t>(n) * 2);
  std::vector<int> next(n, -1);  // chain of representatives sharing a cell key
  const double tol2 = tol * tol;
  for (int i = 0; i < n; ++i) {
    if (!finite_row(V, i)) continue;
    const Eigen::RowVector3d p = V.row(i) - lo;
    std::int64_t c[3];
    int lo_off[3], hi_off[3];
    for (int k = 0; k < 3; ++k) {
      const double f = p[k] / h;
      c[k] = static_cast<std::int64_t>(std::floor(f));
      const double r = p[k] - static_cast<double>(c[k]) * h;  // offset inside the cell
      lo_off[k] = r < tol ? -1 : 0;
      hi_off[k] = h - r < tol ? 1 : 0;
    }
    int best = -1;
    for (int dx = lo_off[0]; dx <= hi_off[0]; ++dx)
      for (int dy = lo_off[1]; dy <= hi_off[1]; ++dy)
        for (int dz = lo_off[2]; dz <= hi_off[2]; ++dz) {
          auto it = head.find(key(c[0] + dx, c[1] + dy, c[2] + dz));
          if (it == head.end()) continue;
          for (int j = it->second; j >= 0; j = next[j])
            if ((V.row(j) - V.row(i)).squaredNorm() <= tol2 && (best < 0 || j < best)) best = j;
        }
    if (best >= 0) {
      rep[i] = best;
    } else {
      auto [it, inserted] = head.try_emplace(key(c[0], c[1], c[2]), i);
      if (!inserted) {
        next[i] = it->second;
        it->second = i;
      }
    }
  }
  return rep;
}

}  // namespace

WeldedMesh weld(const TriMesh& mesh, double relative_tolerance) {
  const Points& V = mesh.V;
  const double diag = finite_bbox_diagonal(V);
  const double tol = relative_tolerance * diag;
  // Grid coordinates must fit an int64; a tolerance that fine is exact equality anyway.
  const bool grid = tol > 0 && std::isfinite(tol) && diag / tol < 1e15;
  const std::vector<int> rep = grid ? weld_grid(V, tol) : weld_exact(V);

  WeldedMesh out;
  const int n = static_cast<int>(V.rows());
  out.to_welded.assign(n, -1);
  for (int i = 0; i < n; ++i) {
    if (rep[i] == i) {
      out.to_welded[i] = static_cast<int>(out.to_original.size());
      out.to_original.push_back(i);
    } else {
      out.to_welded[i] = out.to_welded[rep[i]];  // rep[i] < i, already numbered
    }
  }
  out.mesh.V.resize(static_cast<Eigen::Index>(out.to_original.size()), 3);
  for (std::size_t w = 0; w < out.to_original.size(); ++w) out.mesh.V.row(w) = V.row(out.to_original[w]);
  out.mesh.F.resize(mesh.F.rows(), 3);
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int v = mesh.F(f, k);
      // Out-of-range indices stay invalid (analyze reports them) instead of aliasing a vertex.
      out.mesh.F(f, k) = (v >= 0 && v < n) ? out.to_welded[v] : -1;
    }
  return out;
}

Points unweld(const WeldedMesh& welded, const Points& welded_positions) {
  if (welded_positions.rows() != static_cast<Eigen::Index>(welded.to_original.size()))
    throw UsageError("unweld: " + std::to_string(welded_positions.rows()) + " positions given for " +
                     std::to_string(welded.to_original.size()) + " welded vertices");
  Points out(static_cast<Eigen::Index>(welded.to_welded.size()), 3);
  for (std::size_t i = 0; i < welded.to_welded.size(); ++i) out.row(i) = welded_positions.row(welded.to_welded[i]);
  return out;
}

Points weld_positions(const WeldedMesh& welded, const Points& original_positions) {
  if (original_positions.rows() != static_cast<Eigen::Index>(welded.to_welded.size()))
    throw UsageError("weld_positions: " + std::to_string(original_positions.rows()) + " positions given for " +
                     std::to_string(welded.to_welded.size()) + " original vertices");
  Points out(static_cast<Eigen::Index>(welded.to_original.size()), 3);
  for (std::size_t w = 0; w < welded.to_original.size(); ++w) out.row(w) = original_positions.row(welded.to_original[w]);
  return out;
}

}  // namespace dtx
