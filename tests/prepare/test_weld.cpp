#include <catch2/catch.hpp>

#include <chrono>
#include <random>

#include "dtx/error.h"
#include "dtx/prepare.h"

namespace {

// A unit cube split at every face (24 vertices, 12 triangles) as glTF exports
// it with per-face normals.
dtx::TriMesh split_cube() {
  dtx::TriMesh m;
  m.V.resize(24, 3);
  m.F.resize(12, 3);
  const int faces[6][4] = {{0, 1, 3, 2}, {4, 6, 7, 5}, {0, 4, 5, 1}, {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 5, 7, 3}};
  for (int f = 0; f < 6; ++f) {
    for (int k = 0; k < 4; ++k) {
      const int c = faces[f][k];
      m.V.row(4 * f + k) << (c & 1), (c >> 1) & 1, (c >> 2) & 1;
    }
    m.F.row(2 * f) << 4 * f, 4 * f + 1, 4 * f + 2;
    m.F.row(2 * f + 1) << 4 * f, 4 * f + 2, 4 * f + 3;
  }
  return m;
}

}  // namespace

TEST_CASE("weld merges a seam-split cube into 8 closed-manifold vertices") {
  const dtx::TriMesh cube = split_cube();
  const dtx::WeldedMesh w = dtx::weld(cube);
  REQUIRE(w.mesh.V.rows() == 8);
  REQUIRE(w.mesh.F.rows() == 12);
  REQUIRE(w.to_welded.size() == 24);
  REQUIRE(w.to_original.size() == 8);
  for (int i = 0; i < 24; ++i) {
    CHECK(w.mesh.V.row(w.to_welded[i]) == cube.V.row(i));
    CHECK(w.to_original[w.to_welded[i]] <= i);  // first original vertex
  }
  for (int f = 0; f < 12; ++f)
    for (int k = 0; k < 3; ++k) CHECK(w.mesh.F(f, k) == w.to_welded[cube.F(f, k)]);
  const dtx::MeshReport before = dtx::analyze(cube), after = dtx::analyze(w.mesh);
  CHECK(before.components == 6);
  CHECK(before.boundary_edges == 24);
  CHECK(after.components == 1);
  CHECK(after.boundary_edges == 0);
  CHECK(after.non_manifold_edges == 0);
  CHECK(after.edges == 18);
  CHECK(after.vertices - after.edges + after.triangles == 2);  // sphere
}

TEST_CASE("weld then unweld round-trips exactly") {
  const dtx::TriMesh cube = split_cube();
  const dtx::WeldedMesh w = dtx::weld(cube);
  CHECK(dtx::unweld(w, w.mesh.V) == cube.V);
  CHECK(dtx::weld_positions(w, cube.V) == w.mesh.V);
  const dtx::Points moved = Eigen::MatrixX3d::Random(8, 3);
  CHECK(dtx::weld_positions(w, dtx::unweld(w, moved)) == moved);
  CHECK_THROWS_AS(dtx::unweld(w, cube.V), dtx::UsageError);
  CHECK_THROWS_AS(dtx::weld_positions(w, moved), dtx::UsageError);
}

TEST_CASE("weld tolerance is relative to the bounding-box diagonal") {
  for (double scale : {1e-6, 1.0, 1e6}) {
    dtx::TriMesh m;
    m.V.resize(4, 3);
    m.V << 0, 0, 0, 1, 0, 0, 0, 1, 0, 1e-8, 0, 0;  // vertex 3 is 1e-8 diag-units from vertex 0
    m.V *= scale;
    m.F.resize(2, 3);
    m.F << 0, 1, 2, 3, 2, 1;
    const dtx::WeldedMesh loose = dtx::weld(m, 1e-6);
    CHECK(loose.mesh.V.rows() == 3);
    CHECK(loose.to_welded[3] == 0);
    CHECK(loose.mesh.F.row(1) == Eigen::RowVector3i(0, 2, 1));
    const dtx::WeldedMesh tight = dtx::weld(m, 1e-10);
    CHECK(tight.mesh.V.rows() == 4);
    const dtx::WeldedMesh exact = dtx::weld(m, 0);
    CHECK(exact.mesh.V.rows() == 4);
  }
}

TEST_CASE("weld merges across grid cell borders and never merges non-finite positions") {
  // Pairs straddling many possible cell borders: each pair is 0.5 tol apart.
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0, 1);
  const int pairs = 2000;
  dtx::TriMesh m;
  m.V.resize(2 * pairs + 2, 3);
  const double tol = 1e-4 * std::sqrt(3.0);  // relative 1e-4 of the unit cube's diagonal
  for (int p = 0; p < pairs; ++p) {
    Eigen::RowVector3d a(u(rng), u(rng), u(rng)), d(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5);
    m.V.row(2 * p) = a;
    m.V.row(2 * p + 1) = a + 0.5 * tol * d.normalized();
  }
  m.V.row(2 * pairs) << 0, 0, 0;
  m.V.row(2 * pairs + 1) << 1, 1, 1;  // fixes the bbox: diagonal sqrt(3)
  m.V(0, 0) = m.V(1, 0) = std::numeric_limits<double>::quiet_NaN();
  const dtx::WeldedMesh w = dtx::weld(m, 1e-4);
  CHECK(w.to_welded[0] != w.to_welded[1]);
  int merged = 0;
  for (int p = 1; p < pairs; ++p) merged += w.to_welded[2 * p] == w.to_welded[2 * p + 1];
  // Random points may also fall within tol of another pair; the pairs themselves always merge.
  CHECK(merged == pairs - 1);
}

TEST_CASE("weld keeps invalid indices invalid instead of aliasing a vertex") {
  dtx::TriMesh m;
  m.V.resize(3, 3);
  m.V << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  m.F.resize(1, 3);
  m.F << 0, 1, 7;
  const dtx::WeldedMesh w = dtx::weld(m);
  CHECK(w.mesh.F(0, 2) == -1);
  CHECK(dtx::analyze(w.mesh).invalid_triangles == 1);
}

TEST_CASE("weld of a 50K-vertex split grid restores its connectivity") {
  // A 100 x 125 grid of quads split into 4 vertices each (50K vertices).
  // (Timing: bench/bench_prepare.)
  const int nx = 100, ny = 125;
  dtx::TriMesh m;
  m.V.resize(4 * nx * ny, 3);
  m.F.resize(2 * nx * ny, 3);
  for (int y = 0, q = 0; y < ny; ++y)
    for (int x = 0; x < nx; ++x, ++q) {
      for (int k = 0; k < 4; ++k) {
        const int gx = x + (k & 1), gy = y + (k >> 1);
        m.V.row(4 * q + k) << gx, gy, 0.01 * ((gx * 7 + gy * 3) % 5);
      }
      m.F.row(2 * q) << 4 * q, 4 * q + 1, 4 * q + 3;
      m.F.row(2 * q + 1) << 4 * q, 4 * q + 3, 4 * q + 2;
    }
  const dtx::WeldedMesh w = dtx::weld(m);
  CHECK(w.mesh.V.rows() == (nx + 1) * (ny + 1));
  const dtx::MeshReport r = dtx::analyze(w.mesh);
  CHECK(r.components == 1);
  CHECK(r.boundary_edges == 2 * (nx + ny));
}
