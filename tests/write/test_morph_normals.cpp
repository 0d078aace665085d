#include <catch2/catch.hpp>

#include <cmath>

#include "write/morph_normals.h"

using namespace dtx;

namespace {
// unit cube split per face (24 vertices, flat-shaded), like glTF exporters write it
void flat_cube(TriMesh& m, Eigen::MatrixX3d& N) {
  m.V.resize(24, 3);
  m.F.resize(12, 3);
  N.resize(24, 3);
  int v = 0, f = 0;
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side) {
      const int u = (axis + 1) % 3, w = (axis + 2) % 3;
      const double s = side ? 1.0 : -1.0;
      const double uv[4][2] = {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}};
      for (int k = 0; k < 4; ++k) {
        Eigen::RowVector3d p = Eigen::RowVector3d::Zero();
        p(axis) = s;
        p(u) = uv[k][0];
        p(w) = uv[k][1] * s;  // keeps counter-clockwise order seen from outside
        m.V.row(v + k) = p;
        Eigen::RowVector3d n = Eigen::RowVector3d::Zero();
        n(axis) = s;
        N.row(v + k) = n;
      }
      m.F.row(f++) << v, v + 1, v + 2;
      m.F.row(f++) << v, v + 2, v + 3;
      v += 4;
    }
}
}  // namespace

TEST_CASE("weld_by_position merges equal positions only", "[write][normals]") {
  Points V(4, 3);
  V << 0, 0, 0, 1, 0, 0, 0, 0, 1e-9, 1, 0, 1e-3;
  const std::vector<int> w = weld_by_position(V, 1e-6);
  CHECK(w == std::vector<int>{0, 1, 0, 3});
}

TEST_CASE("NormalRotator: a rigid rotation turns every normal by it", "[write][normals]") {
  TriMesh m;
  Eigen::MatrixX3d N;
  flat_cube(m, N);
  const NormalRotator rot(m, N, 1e-6);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Points P = (m.V * R.transpose()).rowwise() + Eigen::RowVector3d(3, -1, 2);
  const auto q = rot.rotations(P);
  for (int v = 0; v < 24; ++v) CHECK((q[v].toRotationMatrix() - R).cwiseAbs().maxCoeff() < 1e-9);
}

TEST_CASE("NormalRotator: flat faces stay flat, each copy keeps its own face", "[write][normals]") {
  TriMesh m;
  Eigen::MatrixX3d N;
  flat_cube(m, N);
  const NormalRotator rot(m, N, 1e-6);
  // shear + non-uniform stretch: faces stay planar
  Eigen::Matrix3d A;
  A << 1.0, 0.4, 0.0, 0.0, 1.5, 0.2, 0.1, 0.0, 0.8;
  const Points P = m.V * A.transpose();
  const auto q = rot.rotations(P);
  for (int v = 0; v < 24; ++v) {
    const int f = (v / 4) * 2;  // first triangle of v's face
    const Eigen::Vector3d a = P.row(m.F(f, 0)), b = P.row(m.F(f, 1)), c = P.row(m.F(f, 2));
    const Eigen::Vector3d face = (b - a).cross(c - a).normalized();
    CHECK((q[v] * N.row(v).transpose() - face).norm() < 1e-9);
  }
}

TEST_CASE("NormalRotator: smooth normals across a seam turn together", "[write][normals]") {
  // a bent strip of 2 x 6 quads, vertices split along the middle column (a UV seam)
  const int n = 6;
  std::vector<Eigen::RowVector3d> pts;
  for (int j = 0; j <= 1; ++j)
    for (int i = 0; i <= n; ++i) pts.push_back({double(i), double(j), 0.1 * (i - 3) * (i - 3)});
  TriMesh m;
  m.V.resize(pts.size() + 2, 3);
  for (std::size_t i = 0; i < pts.size(); ++i) m.V.row(i) = pts[i];
  m.V.row(pts.size()) = pts[3];        // seam copies of (3,0) and (3,1)
  m.V.row(pts.size() + 1) = pts[n + 4];
  const int s0 = int(pts.size()), s1 = s0 + 1;
  m.F.resize(2 * n, 3);
  for (int i = 0; i < n; ++i) {
    int a = i, b = i + 1, c = i + n + 1, d = i + n + 2;
    if (i >= 3) {  // right half uses the seam copies of column 3
      if (a == 3) a = s0;
      if (c == n + 4) c = s1;
    }
    m.F.row(2 * i) << a, b, d;
    m.F.row(2 * i + 1) << a, d, c;
  }
  Eigen::MatrixX3d N = vertex_normals(TriMesh{m.V, m.F});
  // a smooth normal on both seam copies: the average of both sides
  const Eigen::RowVector3d seam = Eigen::RowVector3d(0, 0, 1);
  N.row(3) = N.row(s0) = seam;
  const NormalRotator rot(m, N, 1e-6);
  Points P = m.V;
  for (Eigen::Index v = 0; v < P.rows(); ++v) P(v, 2) += 0.3 * std::sin(P(v, 0));
  const auto q = rot.rotations(P);
  CHECK((q[3] * N.row(3).transpose() - q[s0] * N.row(s0).transpose()).norm() < 1e-12);
}
