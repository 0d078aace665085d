#include <catch2/catch.hpp>

#include <Eigen/Geometry>

#include "dtx/prepare.h"

namespace {

dtx::TriMesh make(std::initializer_list<std::array<double, 3>> V, std::initializer_list<std::array<int, 3>> F) {
  dtx::TriMesh m;
  m.V.resize(static_cast<Eigen::Index>(V.size()), 3);
  m.F.resize(static_cast<Eigen::Index>(F.size()), 3);
  int i = 0;
  for (const auto& v : V) m.V.row(i++) << v[0], v[1], v[2];
  i = 0;
  for (const auto& f : F) m.F.row(i++) << f[0], f[1], f[2];
  return m;
}

// Closed tetrahedron, outward-facing.
dtx::TriMesh tetra() {
  return make({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}}, {{0, 2, 1}, {0, 1, 3}, {1, 2, 3}, {0, 3, 2}});
}

}  // namespace

TEST_CASE("analyze: a closed tetrahedron has no defects") {
  const dtx::MeshReport r = dtx::analyze(tetra());
  CHECK(r.vertices == 4);
  CHECK(r.triangles == 4);
  CHECK(r.components == 1);
  CHECK(r.edges == 6);
  CHECK(r.degenerate_triangles == 0);
  CHECK(r.duplicate_triangles == 0);
  CHECK(r.non_manifold_edges == 0);
  CHECK(r.boundary_edges == 0);
  CHECK(r.unreferenced_vertices == 0);
  CHECK(r.invalid_triangles == 0);
}

TEST_CASE("analyze: an open triangle fan has boundary edges only") {
  const dtx::MeshReport r = dtx::analyze(make({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {-1, 0, 0}}, {{0, 1, 2}, {0, 2, 3}}));
  CHECK(r.edges == 5);
  CHECK(r.boundary_edges == 4);
  CHECK(r.non_manifold_edges == 0);
}

TEST_CASE("analyze counts each kind of defect") {
  dtx::TriMesh m = tetra();
  // add: a fin on edge 0-1 (non-manifold), a duplicate (reversed) of face 0,
  // a repeated-index face, a zero-area face, an out-of-range face, an unused
  // vertex, and a separate triangle.
  m.V.conservativeResize(10, 3);
  m.V.row(4) << 0.5, -1, 0;   // fin apex
  m.V.row(5) << 2, 2, 2;      // unreferenced
  m.V.row(6) << 0.5, 0.5, 0;  // on segment 1-2: zero-area with 1, 2
  m.V.row(7) << 5, 5, 5;
  m.V.row(8) << 6, 5, 5;
  m.V.row(9) << 5, 6, 5;
  m.F.conservativeResize(10, 3);
  m.F.row(4) << 0, 1, 4;   // third triangle on edge 0-1
  m.F.row(5) << 0, 1, 2;   // face 0 reversed: duplicate
  m.F.row(6) << 3, 3, 1;   // repeated index
  m.F.row(7) << 1, 2, 6;   // zero area
  m.F.row(8) << 0, 1, 42;  // invalid
  m.F.row(9) << 7, 8, 9;   // second component
  const dtx::MeshReport r = dtx::analyze(m);
  CHECK(r.vertices == 10);
  CHECK(r.triangles == 10);
  CHECK(r.invalid_triangles == 1);
  CHECK(r.degenerate_triangles == 3);  // repeated, zero-area, invalid
  CHECK(r.duplicate_triangles == 1);
  CHECK(r.unreferenced_vertices == 1);
  // Components: tetra+fin+zero-area face, the far triangle, the invalid face.
  CHECK(r.components == 3);
  // Edge 0-1 carries faces 0, 1, 4, 5; edge 0-2 and 1-2 carry 0, 5 and others.
  CHECK(r.non_manifold_edges == 3);  // 0-1 (4 faces), 0-2 (3), 1-2 (4: faces 0, 2, 5, 7)
  // Boundary: fin edges 0-4, 1-4; zero-area face edges 2-6, 1-6; far triangle's 3.
  CHECK(r.boundary_edges == 7);
}

TEST_CASE("triangle_components numbers components in order of first appearance") {
  const dtx::TriMesh m =
      make({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {5, 0, 0}, {6, 0, 0}, {5, 1, 0}, {1, 1, 0}},
           {{3, 4, 5}, {0, 1, 2}, {9, 9, 9}, {1, 6, 2}});
  int count = 0;
  const std::vector<int> c = dtx::triangle_components(m, &count);
  CHECK(count == 3);
  CHECK(c == std::vector<int>{0, 1, 2, 1});
}

TEST_CASE("analyze never fails on empty or NaN meshes") {
  CHECK(dtx::analyze(dtx::TriMesh{}).components == 0);
  dtx::TriMesh m = tetra();
  m.V(0, 0) = std::numeric_limits<double>::quiet_NaN();
  const dtx::MeshReport r = dtx::analyze(m);
  CHECK(r.triangles == 4);
  CHECK(r.degenerate_triangles == 3);  // the three faces using vertex 0
  const dtx::WeldedMesh w = dtx::weld(m);
  CHECK(w.mesh.V.rows() == 4);
}

TEST_CASE("flipped_triangles counts folds, not rigid motion") {
  // a 3x3-vertex grid (8 triangles)
  dtx::TriMesh m;
  m.V.resize(9, 3);
  for (int i = 0; i < 9; ++i) m.V.row(i) << i % 3, i / 3, 0;
  m.F.resize(8, 3);
  for (int y = 0, t = 0; y < 2; ++y)
    for (int x = 0; x < 2; ++x) {
      const int a = 3 * y + x;
      m.F.row(t++) << a, a + 1, a + 4;
      m.F.row(t++) << a, a + 4, a + 3;
    }
  CHECK(dtx::flipped_triangles(m, m.V) == 0);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(2.5, Eigen::Vector3d(1, 0.3, 0).normalized()).toRotationMatrix();
  CHECK(dtx::flipped_triangles(m, m.V * R.transpose()) == 0);  // rotated by 143 degrees: no fold
  dtx::Points spike = m.V;
  spike(0, 0) = 2.5;  // corner vertex dragged across the grid: its triangles turn over
  spike(0, 1) = 2.5;
  CHECK(dtx::flipped_triangles(m, spike) >= 1);
  // one counter for many poses gives the same counts
  const dtx::FoldCounter folds(m);
  CHECK(folds.count(m.V) == 0);
  CHECK(folds.count(m.V * R.transpose()) == 0);
  CHECK(folds.count(spike) == dtx::flipped_triangles(m, spike));
  CHECK(folds.count(m.V) == 0);
}
