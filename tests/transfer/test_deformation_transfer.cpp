#include <catch2/catch.hpp>

#include <cstdio>
#include <numeric>
#include <random>
#include <string>

#include <Eigen/Dense>

#include "dtx/correspond.h"
#include "dtx/error.h"
#include "dtx/markers.h"
#include "dtx/read.h"
#include "dtx/transfer.h"
#include "transfer/meshes.h"

using namespace dtx;
using namespace dtx::test;

namespace {

Eigen::MatrixX3d centroids(const Points& V, const Triangles& F) {
  return face_centroids(TriMesh{V, F});
}

// Pair-weighted mean displacement of the target triangles' centroids.
Eigen::RowVector3d mean_centroid_shift(const Points& rest, const Points& posed, const Triangles& F,
                                       const std::vector<int>& tris) {
  const Eigen::MatrixX3d d = centroids(posed, F) - centroids(rest, F);
  Eigen::RowVector3d sum = Eigen::RowVector3d::Zero();
  for (int t : tris) sum += d.row(t);
  return sum / double(tris.size());
}

// Independent implementation of the paper's full system (eq. 5/9 with the
// fourth vertices of the target triangles as unknowns), dense, with vertex
// `fixed` held at `fixed_position`.
Points full_system_solve(const TriMesh& source, const Points& source_frame, const TriMesh& target,
                         const Correspondence& pairs, int fixed, const Eigen::RowVector3d& fixed_position) {
  auto frame = [](const Points& X, const Eigen::Vector3i& f) {
    const Eigen::Vector3d v1 = X.row(f[0]), v2 = X.row(f[1]), v3 = X.row(f[2]);
    const Eigen::Vector3d n = (v2 - v1).cross(v3 - v1);
    const Eigen::Vector3d v4 = v1 + n / std::sqrt(n.norm());  // eq. 1
    Eigen::Matrix3d V;
    V << v2 - v1, v3 - v1, v4 - v1;
    return V;
  };
  const int n = int(target.V.rows()), m = int(target.F.rows()), N = n + m;
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(N, N), b = Eigen::MatrixXd::Zero(N, 3);
  for (const auto& pr : pairs) {
    const Eigen::Vector3i fs = source.F.row(pr.source).transpose(), ft = target.F.row(pr.target).transpose();
    const Eigen::Matrix3d S = frame(source_frame, fs) * frame(source.V, fs).inverse();  // eq. 3-4
    const Eigen::Matrix3d W = frame(target.V, ft).inverse();
    // T = sum_j x_j a_j' with a = (-(w1+w2+w3), w1, w2, w3), w_i the rows of W.
    Eigen::Matrix<double, 3, 4> A;
    A.col(0) = -(W.row(0) + W.row(1) + W.row(2)).transpose();
    A.col(1) = W.row(0).transpose();
    A.col(2) = W.row(1).transpose();
    A.col(3) = W.row(2).transpose();
    const int idx[4] = {ft[0], ft[1], ft[2], n + pr.target};
    for (int i = 0; i < 4; ++i) {
      for (int j = 0; j < 4; ++j) M(idx[i], idx[j]) += A.col(i).dot(A.col(j));
      b.row(idx[i]) += (S * A.col(i)).transpose();  // row r: A' S(r,:)'
    }
  }
  std::vector<int> keep;
  for (int i = 0; i < N; ++i)
    if (i != fixed) keep.push_back(i);
  Eigen::MatrixXd Mff(keep.size(), keep.size()), bf(keep.size(), 3);
  for (std::size_t i = 0; i < keep.size(); ++i) {
    for (std::size_t j = 0; j < keep.size(); ++j) Mff(i, j) = M(keep[i], keep[j]);
    bf.row(i) = b.row(keep[i]) - M(keep[i], fixed) * fixed_position;
  }
  const Eigen::MatrixXd y = Mff.ldlt().solve(bf);
  Points X(n, 3);
  X.row(fixed) = fixed_position;
  for (std::size_t i = 0; i < keep.size(); ++i)
    if (keep[i] < n) X.row(keep[i]) = y.row(i);
  return X;
}

std::string horse_path(int i) {
  char name[64];
  std::snprintf(name, sizeof name, "/sumner/horse-poses/horse-%02d.obj", i);
  return std::string(DTX_TEST_DATA) + name;
}

}  // namespace

TEST_CASE("identity_correspondence pairs equal layouts and refuses others", "[transfer]") {
  const TriMesh a = grid(3, 2), b = grid(3, 2);
  const Correspondence c = identity_correspondence(a, b);
  REQUIRE(c.size() == std::size_t(a.F.rows()));
  for (std::size_t i = 0; i < c.size(); ++i) CHECK(c[i] == TrianglePair{int(i), int(i)});
  TriMesh d = b;
  std::swap(d.F(1, 0), d.F(1, 1));
  CHECK_THROWS_AS(identity_correspondence(a, d), CorrespondenceError);
  CHECK_THROWS_AS(identity_correspondence(a, grid(3, 3)), CorrespondenceError);
}

TEST_CASE("reduced system equals the paper's full system with fourth vertices", "[transfer]") {
  std::mt19937 rng(7);
  const TriMesh source = grid(6, 7, 0.2);
  TriMesh target = icosphere(1);
  std::normal_distribution<double> noise(0, 0.05);
  for (Eigen::Index i = 0; i < target.V.rows(); ++i) target.V.row(i) += Eigen::RowVector3d(noise(rng), noise(rng), noise(rng));
  target.V *= 1.7;
  // Many-to-many: every target triangle gets 1-3 random source triangles.
  Correspondence pairs;
  std::uniform_int_distribution<int> pick(0, int(source.F.rows()) - 1), many(1, 3);
  for (int t = 0; t < target.F.rows(); ++t)
    for (int k = many(rng); k > 0; --k) pairs.push_back({pick(rng), t});
  const Points frame = smooth_deform(source.V, 0.8, rng, 0.02);

  TransferOptions paper;
  paper.orientation = Orientation::Identity;  // eq. 5 exactly as written
  const DeformationTransfer dt(source, target, pairs, paper);
  const Points X = dt.solve(frame);
  const Points Y = full_system_solve(source, frame, target, pairs, 5, X.row(5));
  const double scale = bbox_diagonal(target.V);
  CHECK(max_row_distance(X, Y) < 1e-9 * scale);
  // The deformation is far from rigid, so the comparison is not vacuous.
  CHECK(rigid_residual(target.V, X) > 1e-2 * scale);
}

TEST_CASE("the rest pose reproduces the rest target exactly", "[transfer]") {
  const TriMesh source = grid(9, 5), target = grid(9, 5);
  TriMesh other = target;
  std::mt19937 rng(1);
  other.V = smooth_deform(target.V, 0.4, rng) * 3.0;
  for (const TriMesh& t : {target, other}) {
    const DeformationTransfer dt(source, t, identity_correspondence(source, t));
    const Points X = dt.solve(source.V);
    CHECK((X - t.V).cwiseAbs().maxCoeff() == 0.0);
  }
}

TEST_CASE("a rigid motion of the source moves a different target rigidly", "[transfer]") {
  std::mt19937 rng(3);
  const TriMesh source = icosphere(3);
  // Target: the source bent, scaled and rotated (a different shape, same layout).
  TriMesh target = source;
  const Eigen::Matrix3d Q = random_rotation(rng);
  target.V = (smooth_deform(source.V, 0.5, rng) * 2.5) * Q.transpose();
  target.V.rowwise() += Eigen::RowVector3d(4, -2, 1);
  const Correspondence pairs = identity_correspondence(source, target);
  TransferOptions world;
  world.orientation = Orientation::Identity;  // gradients in world axes (eq. 5 as written)
  const DeformationTransfer dt(source, target, pairs, world);
  const Eigen::Matrix3d L = dt.stats().displacement_map;
  const double scale = bbox_diagonal(target.V);

  const Eigen::Matrix3d R = random_rotation(rng);
  const Eigen::RowVector3d t(0.3, -1.2, 0.7);
  const Points frame = (source.V * R.transpose()).rowwise() + t;
  const Points X = dt.solve(frame);
  Eigen::Matrix3d fitted;
  CHECK(rigid_residual(target.V, X, &fitted) < 1e-9 * scale);
  CHECK((fitted - R).norm() < 1e-9);  // gradients are transferred as they are (eq. 5)
  std::vector<int> all(source.F.rows());
  std::iota(all.begin(), all.end(), 0);
  const Eigen::RowVector3d src_shift = mean_centroid_shift(source.V, frame, source.F, all);
  const Eigen::RowVector3d tgt_shift = mean_centroid_shift(target.V, X, target.F, all);
  CHECK((tgt_shift - src_shift * L.transpose()).norm() < 1e-9 * scale);

  SECTION("a pure translation moves the target by the mapped translation") {
    const Points moved = source.V.rowwise() + t;
    const Points Y = dt.solve(moved);
    const Eigen::RowVector3d expect = t * L.transpose();
    CHECK(((Y - target.V).rowwise() - expect).cwiseAbs().maxCoeff() < 1e-12 * scale);
    // Displacements are mapped in the frame of the gradients: world axes here,
    // the fitted rotation when the target's orientation is taken into account.
    CHECK((L - 2.5 * Eigen::Matrix3d::Identity()).norm() < 0.2);
    TransferOptions fitted;
    fitted.orientation = Orientation::Fitted;
    CHECK((DeformationTransfer(source, target, pairs, fitted).stats().displacement_map - 2.5 * Q).norm() < 0.2);
  }
}

TEST_CASE("a reused factorization equals a fresh solve", "[transfer]") {
  std::mt19937 rng(11);
  const TriMesh mesh = grid(12, 10);
  const Points f1 = smooth_deform(mesh.V, 0.6, rng, 0.01), f2 = smooth_deform(mesh.V, -0.9, rng, 0.01);
  const Correspondence pairs = identity_correspondence(mesh, mesh);
  const DeformationTransfer dt(mesh, mesh, pairs);
  const Points a = dt.solve(f1);
  const Points b = dt.solve(f2);
  const Points a_again = dt.solve(f1);
  const Points fresh = DeformationTransfer(mesh, mesh, pairs).solve(f1);
  CHECK((a - a_again).cwiseAbs().maxCoeff() == 0.0);
  std::vector<Points> reused = {Points::Zero(mesh.V.rows(), 3), Points()};
  const double* storage = reused[0].data();
  dt.solve({f1, f2}, reused);
  CHECK(reused[0].data() == storage);  // written in place
  CHECK((reused[0] - a).cwiseAbs().maxCoeff() <= 1e-14);  // a block of 2 frames vs single-frame solves
  CHECK((reused[1] - b).cwiseAbs().maxCoeff() <= 1e-14);
  CHECK((a - fresh).cwiseAbs().maxCoeff() <= 1e-14);
  CHECK(max_row_distance(a, b) > 0.01);
}

TEST_CASE("block multi-frame solving equals frame-by-frame solving", "[transfer]") {
  std::mt19937 rng(5);
  const TriMesh mesh = icosphere(2);
  std::vector<Points> frames;
  for (int i = 0; i < 40; ++i) frames.push_back(smooth_deform(mesh.V, 0.05 * i - 1.0, rng, 0.01));
  TransferOptions block, single;
  block.block_frames = 32;
  block.threads = 2;
  single.block_frames = 1;
  single.threads = 1;
  const Correspondence pairs = identity_correspondence(mesh, mesh);
  const auto A = DeformationTransfer(mesh, mesh, pairs, block).solve(frames);
  const auto B = DeformationTransfer(mesh, mesh, pairs, single).solve(frames);
  REQUIRE(A.size() == frames.size());
  for (std::size_t i = 0; i < frames.size(); ++i) {
    CHECK(max_row_distance(A[i], B[i]) < 1e-12);
    CHECK(max_row_distance(A[i], frames[i]) < 1e-9);  // self-transfer reproduces each frame
  }
}

TEST_CASE("degenerate triangles and several components stay finite and anchored", "[transfer]") {
  // Component 0: grid with a repeated-index triangle, a zero-area triangle on
  // an extra vertex (only in degenerate triangles) and a sliver.
  TriMesh a = grid(6, 6);
  const int n0 = int(a.V.rows());
  a.V.conservativeResize(n0 + 2, 3);
  a.V.row(n0) = (a.V.row(0) + a.V.row(1)) / 2;                                      // on edge 0-1
  a.V.row(n0 + 1) = (a.V.row(5) + a.V.row(6)) / 2 + Eigen::RowVector3d(0, 0, 1e-9);  // sliver apex
  const int f0 = int(a.F.rows());
  a.F.conservativeResize(f0 + 3, 3);
  a.F.row(f0) << 0, 0, 7;
  a.F.row(f0 + 1) << 0, 1, n0;
  a.F.row(f0 + 2) << 5, 6, n0 + 1;
  TriMesh b = icosphere(1);
  b.V.rowwise() += Eigen::RowVector3d(3, 0, 0);
  TriMesh c = grid(2, 2);
  c.V.rowwise() += Eigen::RowVector3d(0, 3, 0);
  TriMesh mesh = join(join(a, b), c);
  mesh.V.conservativeResize(mesh.V.rows() + 1, 3);  // unreferenced vertex
  mesh.V.row(mesh.V.rows() - 1) << 9, 9, 9;
  const int fa = int(a.F.rows()), fb = int(b.F.rows()), fc = int(c.F.rows());

  // Identity pairs except component c (unmatched: moves rigidly).
  Correspondence pairs;
  for (int f = 0; f < fa + fb; ++f) pairs.push_back({f, f});
  Diagnostics diag;
  const DeformationTransfer dt(mesh, mesh, pairs, {}, &diag);
  const TransferStats& s = dt.stats();
  CHECK(s.degenerate_target_triangles == 3);
  CHECK(s.degenerate_source_triangles == 3);
  CHECK(s.unmatched_target_triangles == fc);
  CHECK(s.energy_components == 2);
  CHECK(s.anchored_components == 2);
  CHECK(s.rigid_components == 1);
  CHECK(s.loose_vertices == 2 + int(c.V.rows()) + 1);
  CHECK(s.pairs_used == fa + fb - 3);
  CHECK(!diag.warnings().empty());

  std::mt19937 rng(9);
  Points frame = smooth_deform(mesh.V, 0.7, rng, 0.01);
  frame.row(7) = frame.row(8) = frame.row(14);  // a source triangle collapses to a point in this frame
  const Points X = dt.solve(frame);
  REQUIRE(X.allFinite());
  CHECK((dt.solve(mesh.V) - mesh.V).cwiseAbs().maxCoeff() == 0.0);

  const Eigen::Matrix3d L = dt.stats().displacement_map;
  std::vector<int> tris_a, tris_b;
  for (int f = 0; f < fa - 3; ++f) tris_a.push_back(f);
  for (int f = fa; f < fa + fb; ++f) tris_b.push_back(f);
  for (const auto* tris : {&tris_a, &tris_b}) {
    const Eigen::RowVector3d src = mean_centroid_shift(mesh.V, frame, mesh.F, *tris);
    const Eigen::RowVector3d tgt = mean_centroid_shift(mesh.V, X, mesh.F, *tris);
    CHECK((tgt - src * L.transpose()).norm() < 1e-12);
  }
  // Component c and the unreferenced vertex move by the mapped mean source translation.
  std::vector<int> matched;
  for (int f = 0; f < fa + fb; ++f)
    if (f < fa - 3 || f >= fa) matched.push_back(f);
  const Eigen::RowVector3d global = mean_centroid_shift(mesh.V, frame, mesh.F, matched) * L.transpose();
  for (Eigen::Index v = a.V.rows() + b.V.rows(); v < mesh.V.rows(); ++v)
    CHECK((X.row(v) - mesh.V.row(v) - global).norm() < 1e-12);
}

TEST_CASE("pins are honoured exactly and replace the anchor", "[transfer]") {
  std::mt19937 rng(13);
  const TriMesh source = grid(10, 8);
  TriMesh target = source;
  target.V = smooth_deform(source.V, 0.3, rng) * 1.5;
  TransferOptions options;
  options.pins = {{0, 0}, {98, 98}, {40, 41}, {3, 3}};
  const DeformationTransfer dt(source, target, identity_correspondence(source, target), options);
  CHECK(dt.stats().pins == 4);
  CHECK(dt.stats().pinned_components == 1);
  CHECK(dt.stats().anchored_components == 0);
  CHECK(dt.stats().unknowns == int(target.V.rows()) - 4);
  const Eigen::Matrix3d L = dt.stats().displacement_map;
  const Points frame = smooth_deform(source.V, -0.8, rng, 0.01);
  const Points X = dt.solve(frame);
  for (const auto& pin : options.pins) {
    const Eigen::RowVector3d expect =
        target.V.row(pin.target) + (L * (frame.row(pin.source) - source.V.row(pin.source)).transpose()).transpose();
    CHECK((X.row(pin.target) - expect).norm() == 0.0);
  }
  CHECK((dt.solve(source.V) - target.V).cwiseAbs().maxCoeff() == 0.0);

  SECTION("conflicting or out-of-range pins are refused") {
    TransferOptions bad;
    bad.pins = {{1, 2}, {3, 2}};
    CHECK_THROWS_AS(DeformationTransfer(source, target, identity_correspondence(source, target), bad),
                    CorrespondenceError);
    bad.pins = {{1, 100000}};
    CHECK_THROWS_AS(DeformationTransfer(source, target, identity_correspondence(source, target), bad),
                    CorrespondenceError);
  }
}

TEST_CASE("self-transfer holds at large and small scales", "[transfer]") {
  std::mt19937 rng(17);
  for (double scale : {1e8, 1e-6}) {
    TriMesh mesh = icosphere(2);
    mesh.V *= scale;
    const Points frame = smooth_deform(mesh.V / scale, 0.9, rng, 0.01) * scale;
    const DeformationTransfer dt(mesh, mesh, identity_correspondence(mesh, mesh));
    CHECK(dt.stats().degenerate_target_triangles == 0);
    CHECK(max_row_distance(dt.solve(frame), frame) < 1e-9 * bbox_diagonal(mesh.V));
    CHECK((dt.solve(mesh.V) - mesh.V).cwiseAbs().maxCoeff() == 0.0);
  }
}

TEST_CASE("bad inputs are refused with typed errors", "[transfer]") {
  const TriMesh mesh = grid(3, 3);
  CHECK_THROWS_AS(DeformationTransfer(mesh, mesh, {{0, 999}}), CorrespondenceError);
  CHECK_THROWS_AS(DeformationTransfer(mesh, mesh, {}), CorrespondenceError);
  const DeformationTransfer dt(mesh, mesh, identity_correspondence(mesh, mesh));
  CHECK_THROWS_AS(dt.solve(Points::Zero(3, 3)), InputError);
  Points nan_frame = mesh.V;
  nan_frame(2, 1) = std::nan("");
  CHECK_THROWS_AS(dt.solve(nan_frame), InputError);
}

TEST_CASE("self-transfer of the ten horse poses reproduces every pose", "[transfer][data]") {
  Diagnostics diag;
  const TriMesh horse = read_mesh(std::string(DTX_TEST_DATA) + "/sumner/horse-reference.obj", diag);
  std::vector<Points> poses;
  for (int i = 1; i <= 10; ++i) poses.push_back(read_mesh(horse_path(i), diag).V);
  const DeformationTransfer dt(horse, horse, identity_correspondence(horse, horse));
  const auto out = dt.solve(poses);
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const double err = max_row_distance(out[i], poses[i]) / bbox_diagonal(poses[i]);
    INFO("pose " << i + 1 << " worst vertex error / bbox diagonal " << err);
    CHECK(err < 1e-4);
  }
  CHECK((dt.solve(horse.V) - horse.V).cwiseAbs().maxCoeff() == 0.0);
}

TEST_CASE("horse poses move a scaled, rotated horse rigidly and consistently", "[transfer][data]") {
  Diagnostics diag;
  const TriMesh horse = read_mesh(std::string(DTX_TEST_DATA) + "/sumner/horse-reference.obj", diag);
  std::mt19937 rng(23);
  const Eigen::Matrix3d Q = random_rotation(rng), R = random_rotation(rng);
  TriMesh target = horse;
  target.V = (horse.V * 0.5) * Q.transpose();
  const DeformationTransfer dt(horse, target, identity_correspondence(horse, target));
  CHECK((dt.stats().displacement_map - 0.5 * Q).norm() < 1e-9);
  const Points moved = (horse.V * R.transpose()).rowwise() + Eigen::RowVector3d(0.1, 0.2, -0.3);
  const Points X = dt.solve(moved);
  CHECK(rigid_residual(target.V, X) < 1e-7 * bbox_diagonal(target.V));
  // A real pose: the target is no longer rigid but stays finite and anchored.
  const Points pose = read_mesh(horse_path(3), diag).V;
  const Points Y = dt.solve(pose);
  REQUIRE(Y.allFinite());
  std::vector<int> all(horse.F.rows());
  std::iota(all.begin(), all.end(), 0);
  const Eigen::RowVector3d src = mean_centroid_shift(horse.V, pose, horse.F, all);
  const Eigen::RowVector3d tgt = mean_centroid_shift(target.V, Y, target.F, all);
  CHECK((tgt - src * dt.stats().displacement_map.transpose()).norm() < 1e-9 * bbox_diagonal(target.V));
}

TEST_CASE("horse poses transfer to the camel through the real correspondence", "[transfer][data]") {
  Diagnostics diag;
  const std::string dir = std::string(DTX_TEST_DATA) + "/sumner/";
  const TriMesh horse = read_mesh(dir + "horse-reference.obj", diag);
  const TriMesh camel = read_mesh(dir + "camel-reference.obj", diag);
  std::vector<Marker> markers;
  for (const MarkerSpec& m : read_markers(dir + "horse-camel.cons").markers)
    markers.push_back({m.source.vertex, m.target.vertex});
  const CorrespondResult corr = correspond(horse, camel, markers);
  TransferOptions options;
  for (const Marker& m : markers) options.pins.push_back({m.source, m.target});
  for (bool pinned : {false, true}) {
    const DeformationTransfer dt(horse, camel, corr.pairs, pinned ? options : TransferOptions{});
    const TransferStats& s = dt.stats();
    CHECK(s.pairs_used == long(corr.pairs.size()));
    CHECK(s.unmatched_target_triangles == 0);
    CHECK(s.rigid_components == 0);
    CHECK(s.anchored_components == (pinned ? 0 : s.energy_components));
    CHECK((dt.solve(horse.V) - camel.V).cwiseAbs().maxCoeff() == 0.0);
    const double diag_camel = bbox_diagonal(camel.V);
    for (int i = 1; i <= 10; ++i) {
      const Points pose = read_mesh(horse_path(i), diag).V;
      const Points X = dt.solve(pose);
      REQUIRE(X.allFinite());
      INFO("pose " << i << (pinned ? " (pinned)" : ""));
      // Posed, not exploded: the camel moves like the horse does, in size.
      const double horse_motion = (pose - horse.V).rowwise().norm().maxCoeff() / bbox_diagonal(horse.V);
      const double camel_motion = (X - camel.V).rowwise().norm().maxCoeff() / diag_camel;
      CHECK(camel_motion > 0.2 * horse_motion);
      CHECK(camel_motion < 5.0 * horse_motion);
      CHECK(bbox_diagonal(X) / diag_camel > 0.7);
      CHECK(bbox_diagonal(X) / diag_camel < 1.4);
      if (pinned)
        for (const Marker& m : markers) {
          const Eigen::RowVector3d expect =
              camel.V.row(m.target) + (s.displacement_map * (pose.row(m.source) - horse.V.row(m.source)).transpose()).transpose();
          CHECK((X.row(m.target) - expect).norm() == 0.0);
        }
    }
  }
}

TEST_CASE("a target in another orientation and unit receives the motion in its own frame") {
  // Self-transfer onto a copy of the horse that is rotated, scaled and moved:
  // each transferred pose must be the same similarity applied to the source pose.
  dtx::Diagnostics diag;
  const std::string dir = std::string(DTX_TEST_DATA) + "/sumner/";
  const dtx::TriMesh src = dtx::read_mesh(dir + "horse-reference.obj", diag);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(1.1, Eigen::Vector3d(1, 2, 0.5).normalized()).toRotationMatrix();
  const double scale = 2.5;
  const Eigen::RowVector3d t(3, -1, 7);
  auto similar = [&](const dtx::Points& P) -> dtx::Points {
    return ((scale * R * P.transpose()).transpose()).rowwise() + t;
  };
  dtx::TriMesh tgt{similar(src.V), src.F};
  const dtx::DeformationTransfer dt(src, tgt, dtx::identity_correspondence(src, tgt));
  CHECK(dt.stats().displacement_map.isApprox(scale * R, 1e-9));
  const dtx::Points pose = dtx::read_mesh(dir + "horse-poses/horse-03.obj", diag).V;
  const dtx::Points out = dt.solve(pose);
  const double err = (out - similar(pose)).rowwise().norm().maxCoeff();
  CHECK(err <= 1e-4 * dtx::bbox_diagonal(tgt.V));
}
