// COLLADA motion through the Assimp reader, on hand-written files whose motion
// is known analytically (tests/data/collada, its README.md): a keyed node
// (translate + rotate) and a two-joint skin with a bind shape matrix, both
// declared in centimetres, Z up. dtx's frames, at the keys and between them,
// must equal the analytic positions converted to metres, +Y up.
#include <catch2/catch.hpp>

#include <cmath>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "dtx/read.h"
#include "dtx/sample.h"

namespace {

std::string dae(const std::string& name) { return std::string(DTX_TEST_DATA) + "/collada/" + name; }

using Affine = Eigen::Affine3d;

Affine translate(double x, double y, double z) { return Affine(Eigen::Translation3d(x, y, z)); }
Affine rotate_z(double degrees) { return Affine(Eigen::AngleAxisd(degrees * M_PI / 180, Eigen::Vector3d::UnitZ())); }

// centimetres, Z up -> metres, Y up: (x, y, z) -> (x, z, -y) / 100
Eigen::RowVector3d to_gltf(const Eigen::Vector3d& p) { return Eigen::RowVector3d(p.x(), p.z(), -p.y()) / 100; }

// Linear interpolation of keyed values (COLLADA LINEAR), held past the ends.
template <class T>
T keyed(const std::vector<double>& times, const std::vector<T>& values, double t) {
  if (t <= times.front()) return values.front();
  for (std::size_t k = 1; k < times.size(); ++k)
    if (t <= times[k]) {
      const double u = (t - times[k - 1]) / (times[k] - times[k - 1]);
      return values[k - 1] + u * (values[k] - values[k - 1]);
    }
  return values.back();
}

double diagonal(const std::vector<Eigen::RowVector3d>& P) {
  Eigen::RowVector3d lo = P[0], hi = P[0];
  for (const auto& p : P) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  return (hi - lo).norm();
}

// Assimp gives a vertex per triangle corner: for each of dtx's vertices, the
// file's vertex at that rest position (each within tol of exactly one).
std::vector<int> file_vertex_of(const dtx::Points& rest, const std::vector<Eigen::RowVector3d>& file_rest, double tol) {
  std::vector<int> of(std::size_t(rest.rows()), -1);
  std::vector<int> uses(file_rest.size(), 0);
  for (Eigen::Index v = 0; v < rest.rows(); ++v) {
    for (std::size_t i = 0; i < file_rest.size(); ++i)
      if ((rest.row(v) - file_rest[i]).norm() <= tol) {
        REQUIRE(of[std::size_t(v)] == -1);
        of[std::size_t(v)] = int(i);
        ++uses[i];
      }
    INFO("dtx vertex " << v << " at " << rest.row(v));
    REQUIRE(of[std::size_t(v)] >= 0);
  }
  for (int u : uses) CHECK(u > 0);  // every file vertex is in dtx's mesh
  return of;
}

}  // namespace

TEST_CASE("collada: a keyed node (translate, rotate) in centimetres, Z up, equals its analytic motion", "[read][collada]") {
  dtx::Diagnostics diag;
  const dtx::Asset a = dtx::read_asset(dae("node_anim_cm_zup.dae"), diag);
  CHECK(a.format == "dae");
  CHECK(a.declared_unit_metres == Approx(0.01));
  CHECK(a.declared_up_axis == "+Z");
  CHECK(a.declared_front_axis == "-Y");
  REQUIRE(a.animations.size() == 1);
  const std::vector<Eigen::Vector3d> tet = {{0, 0, 0}, {100, 0, 0}, {0, 200, 0}, {0, 0, 300}};
  const std::vector<double> loc_t = {0, 1, 2}, rot_t = {0, 2};
  const std::vector<Eigen::Vector3d> loc = {{0, 0, 0}, {100, 0, 50}, {100, 200, 50}};
  const std::vector<double> rot = {0, 90};
  auto analytic = [&](double t) {
    const Eigen::Vector3d l = keyed(loc_t, loc, t);
    const Affine M = translate(l.x(), l.y(), l.z()) * rotate_z(keyed(rot_t, rot, t));
    std::vector<Eigen::RowVector3d> out;
    for (const auto& p : tet) out.push_back(to_gltf(M * p));
    return out;
  };
  const std::vector<Eigen::RowVector3d> rest = analytic(0);
  const double tol = 1e-6 * diagonal(rest);
  const dtx::SceneMesh scene = dtx::scene_mesh(a);
  const std::vector<int> of = file_vertex_of(scene.mesh.V, rest, tol);

  dtx::SampleOptions so;
  so.fps = 4;  // keys at 0, 1, 2 s and three times between each pair
  const std::vector<dtx::Clip> clips = dtx::sample_animations(a, scene, {0}, so, diag);
  REQUIRE(clips.size() == 1);
  REQUIRE(clips[0].times.size() == 9);
  CHECK(clips[0].times.back() == Approx(2.0));
  for (std::size_t k = 0; k < clips[0].times.size(); ++k) {
    const double t = clips[0].times[k];
    const std::vector<Eigen::RowVector3d> want = analytic(t);
    double worst = 0;
    for (Eigen::Index v = 0; v < scene.mesh.V.rows(); ++v)
      worst = std::max(worst, (clips[0].frames[k].row(v) - want[std::size_t(of[std::size_t(v)])]).norm());
    INFO("t = " << t);
    CHECK(worst <= tol);
  }
}

TEST_CASE("collada: a two-joint skin (bind shape, inverse binds, split weights) equals hand-computed linear blend skinning",
          "[read][collada]") {
  dtx::Diagnostics diag;
  const dtx::Asset a = dtx::read_asset(dae("skin_two_joints_cm_zup.dae"), diag);
  CHECK(a.declared_unit_metres == Approx(0.01));
  CHECK(a.declared_up_axis == "+Z");
  REQUIRE(a.skins.size() == 1);
  REQUIRE(a.skins[0].joints.size() == 2);
  REQUIRE(a.animations.size() == 1);
  // the file: positions, bind shape matrix, inverse bind matrices, weights (j0, j1)
  std::vector<Eigen::Vector3d> bar;
  for (double x : {0.0, 100.0, 200.0})
    for (const Eigen::Vector2d& yz : {Eigen::Vector2d(-10, 0), Eigen::Vector2d(10, 0), Eigen::Vector2d(0, 20)})
      bar.emplace_back(x, yz.x(), yz.y());
  const std::vector<Eigen::Vector2d> w = {{1, 0},    {1, 0},   {1, 0},   {0.5, 0.5}, {0.7, 0.3},
                                          {0.25, 0.75}, {0, 1}, {0, 1}, {0.2, 0.8}};
  const Affine bind_shape = translate(0, 0, 5);
  const Affine ibm0 = Affine::Identity(), ibm1 = translate(-100, 0, 0);
  const std::vector<double> j0_t = {0, 2}, j1_t = {0, 1, 2};
  const std::vector<Eigen::Vector3d> j0_loc = {{0, 0, 0}, {0, 50, 0}};
  const std::vector<double> j1_angle = {0, 90, 30};
  auto analytic = [&](double t) {
    const Eigen::Vector3d l = keyed(j0_t, j0_loc, t);
    const Affine J0 = translate(l.x(), l.y(), l.z());
    const Affine J1 = J0 * translate(100, 0, 0) * rotate_z(keyed(j1_t, j1_angle, t));
    const Affine S0 = J0 * ibm0 * bind_shape, S1 = J1 * ibm1 * bind_shape;
    std::vector<Eigen::RowVector3d> out;
    for (std::size_t i = 0; i < bar.size(); ++i) out.push_back(to_gltf(w[i](0) * (S0 * bar[i]) + w[i](1) * (S1 * bar[i])));
    return out;
  };
  const std::vector<Eigen::RowVector3d> rest = analytic(0);
  // the rest pose is the bind shape: the bar raised 5 cm along file Z (glTF +Y)
  CHECK((rest[8] - to_gltf(Eigen::Vector3d(200, 0, 25))).norm() < 1e-12);
  const double tol = 1e-6 * diagonal(rest);
  const dtx::SceneMesh scene = dtx::scene_mesh(a);
  const std::vector<int> of = file_vertex_of(scene.mesh.V, rest, tol);

  dtx::SampleOptions so;
  so.fps = 4;
  const std::vector<dtx::Clip> clips = dtx::sample_animations(a, scene, {0}, so, diag);
  REQUIRE(clips.size() == 1);
  REQUIRE(clips[0].times.size() == 9);
  for (std::size_t k = 0; k < clips[0].times.size(); ++k) {
    const double t = clips[0].times[k];
    const std::vector<Eigen::RowVector3d> want = analytic(t);
    double worst = 0;
    for (Eigen::Index v = 0; v < scene.mesh.V.rows(); ++v)
      worst = std::max(worst, (clips[0].frames[k].row(v) - want[std::size_t(of[std::size_t(v)])]).norm());
    INFO("t = " << t);
    CHECK(worst <= tol);
  }
  // the motion is not trivially small: the tip (j1 only) turns 90 degrees by t = 1
  const std::vector<Eigen::RowVector3d> at1 = analytic(1);
  CHECK((at1[6] - rest[6]).norm() > 1.0);
}
