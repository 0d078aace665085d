// Sampling rules on small Assets built in code, each value derived by hand.
#include <catch2/catch.hpp>

#include <cmath>

#include "dtx/error.h"
#include "dtx/sample.h"
#include "sample/channel.h"

using Eigen::Quaterniond;
using Eigen::RowVector3d;
using Eigen::Vector3d;

namespace {

// One triangle (0,0,0) (1,0,0) (0,1,0), optionally with morph targets.
dtx::Primitive triangle() {
  dtx::Primitive p;
  p.position.resize(3, 3);
  p.position << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  p.triangles.resize(1, 3);
  p.triangles << 0, 1, 2;
  return p;
}

dtx::MorphTarget target(RowVector3d d0, RowVector3d d1, RowVector3d d2) {
  dtx::MorphTarget t;
  t.position.resize(3, 3);
  t.position << d0, d1, d2;
  return t;
}

// Asset: node 0 holds mesh 0 (one triangle with two morph targets).
dtx::Asset morph_asset() {
  dtx::Asset a;
  dtx::Primitive p = triangle();
  p.targets.push_back(target({0, 0, 1}, {0, 0, 0}, {0, 0, 0}));  // lifts vertex 0
  p.targets.push_back(target({0, 0, 0}, {1, 0, 0}, {0, 0, 0}));  // stretches vertex 1
  a.meshes.push_back({"m", {p}, {}, {}});
  dtx::Node n;
  n.mesh = 0;
  a.nodes.push_back(n);
  a.roots = {0};
  return a;
}

dtx::Channel channel(int node, dtx::AnimPath path, dtx::Interpolation interp, std::vector<double> in,
                     Eigen::MatrixXd out) {
  dtx::Channel c;
  c.node = node;
  c.path = path;
  c.interpolation = interp;
  c.input = std::move(in);
  c.output = std::move(out);
  return c;
}

Eigen::MatrixXd rows(std::initializer_list<std::initializer_list<double>> r) {
  Eigen::MatrixXd m(static_cast<Eigen::Index>(r.size()), static_cast<Eigen::Index>(r.begin()->size()));
  int i = 0;
  for (const auto& row : r) {
    int j = 0;
    for (double v : row) m(i, j++) = v;
    ++i;
  }
  return m;
}

dtx::Clip sample_one(const dtx::Asset& a, const dtx::SceneMesh& s, double fps = 0) {
  dtx::Diagnostics diag;
  dtx::SampleOptions o;
  o.fps = fps;
  auto clips = dtx::sample_animations(a, s, {0}, o, diag);
  REQUIRE(clips.size() == 1);
  return clips[0];
}

constexpr double kEps = 1e-12;

}  // namespace

TEST_CASE("scene_mesh places instances under full node hierarchies (TRS and matrix)") {
  dtx::Asset a;
  a.meshes.push_back({"tri", {triangle(), triangle()}, {}, {}});
  dtx::Node root, child, other;
  root.name = "root";
  root.translation = Vector3d(10, 0, 0);
  root.rotation = Quaterniond(Eigen::AngleAxisd(M_PI / 2, Vector3d::UnitZ()));
  root.children = {1};
  child.name = "child";
  child.parent = 0;
  child.mesh = 0;
  child.scale = Vector3d(2, 2, 2);
  other.name = "other";
  other.mesh = 0;
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m(1, 3) = 5;  // translate +5 y
  other.matrix = m;
  a.nodes = {root, child, other};
  a.roots = {0, 2};

  const dtx::SceneMesh s = dtx::scene_mesh(a);
  REQUIRE(s.instances.size() == 4);  // 2 nodes x 2 primitives
  REQUIRE(s.mesh.V.rows() == 12);
  REQUIRE(s.mesh.F.rows() == 4);
  CHECK(s.instances[0].node == 1);
  CHECK(s.instances[1].primitive == 1);
  CHECK(s.instances[2].node == 2);
  CHECK(s.instances[3].first_vertex == 9);
  CHECK(s.instances[3].first_triangle == 3);
  // child: scale 2 then rotate 90 deg about z then +10 x: (1,0,0) -> (2,0,0) -> (0,2,0) -> (10,2,0)
  CHECK((s.mesh.V.row(1) - RowVector3d(10, 2, 0)).norm() < kEps);
  CHECK((s.mesh.V.row(2) - RowVector3d(8, 0, 0)).norm() < kEps);
  CHECK((s.mesh.V.row(7) - RowVector3d(1, 5, 0)).norm() < kEps);
  CHECK(s.mesh.F.row(3) == Eigen::RowVector3i(9, 10, 11));

  dtx::MeshSelection sel;
  sel.nodes = {"other"};
  CHECK(dtx::scene_mesh(a, sel).instances.size() == 2);
  sel.nodes = {"1"};
  CHECK(dtx::scene_mesh(a, sel).instances.front().node == 1);
  sel.nodes = {"root"};  // no mesh of its own
  CHECK_THROWS_AS(dtx::scene_mesh(a, sel), dtx::UsageError);
  sel.nodes = {"nope"};
  CHECK_THROWS_WITH(dtx::scene_mesh(a, sel), Catch::Contains("nope"));
}

TEST_CASE("rest pose has morph weights zero, nodes at their static state") {
  dtx::Asset a = morph_asset();
  a.meshes[0].weights = {1, 1};
  a.nodes[0].translation = Vector3d(0, 0, 3);
  const dtx::SceneMesh s = dtx::scene_mesh(a);
  CHECK((s.mesh.V.row(0) - RowVector3d(0, 0, 3)).norm() < kEps);
  CHECK((s.mesh.V.row(1) - RowVector3d(1, 0, 3)).norm() < kEps);

  // pose_with_weights: base + sum w * target, then the node transform.
  const dtx::Points p = dtx::pose_with_weights(a, s, {{0, {0.5, 2}}});
  CHECK((p.row(0) - RowVector3d(0, 0, 3.5)).norm() < kEps);
  CHECK((p.row(1) - RowVector3d(3, 0, 3)).norm() < kEps);
  CHECK(dtx::pose_with_weights(a, s, {}) == s.mesh.V);
}

TEST_CASE("LINEAR, STEP and CUBICSPLINE morph weights, node.weights overriding mesh.weights") {
  dtx::Asset a = morph_asset();
  const dtx::SceneMesh s = dtx::scene_mesh(a);

  SECTION("LINEAR at and between keys, clamped outside") {
    a.animations.push_back({"w", {channel(0, dtx::AnimPath::Weights, dtx::Interpolation::Linear, {1, 3},
                                          rows({{0, 1}, {1, 0}}))}});
    const dtx::Clip c = sample_one(a, s, 2);  // 2 fps: 1, 1.5, 2, 2.5, 3
    REQUIRE(c.times == std::vector<double>{1, 1.5, 2, 2.5, 3});
    for (std::size_t f = 0; f < c.times.size(); ++f) {
      const double w0 = (c.times[f] - 1) / 2, w1 = 1 - w0;
      CHECK(std::abs(c.frames[f](0, 2) - w0) < kEps);
      CHECK(std::abs(c.frames[f](1, 0) - (1 + w1)) < kEps);
    }
    // Keys are 1..3; the clip starts at its first key, so clamping needs a second channel.
    a.animations[0].channels.push_back(
        channel(0, dtx::AnimPath::Translation, dtx::Interpolation::Step, {0, 4}, rows({{0, 0, 0}, {0, 0, 0}})));
    const dtx::Clip k = sample_one(a, s);
    REQUIRE(k.times == std::vector<double>{0, 1, 3, 4});
    CHECK(std::abs(k.frames[0](0, 2) - 0) < kEps);  // before the first key: value of the first key
    CHECK(std::abs(k.frames[0](1, 0) - 2) < kEps);
    CHECK(std::abs(k.frames[3](0, 2) - 1) < kEps);  // after the last key: value of the last key
    CHECK(std::abs(k.frames[3](1, 0) - 1) < kEps);
  }

  SECTION("STEP holds the earlier key until the next one") {
    a.animations.push_back({"w", {channel(0, dtx::AnimPath::Weights, dtx::Interpolation::Step, {0, 1, 2},
                                          rows({{0.25, 0}, {0.75, 0}, {1, 0}}))}});
    const dtx::Clip c = sample_one(a, s, 4);
    REQUIRE(c.times.size() == 9);
    const double want[9] = {0.25, 0.25, 0.25, 0.25, 0.75, 0.75, 0.75, 0.75, 1};
    for (int f = 0; f < 9; ++f) CHECK(std::abs(c.frames[f](0, 2) - want[f]) < kEps);
  }

  SECTION("CUBICSPLINE follows the glTF Hermite form with interval-scaled tangents") {
    // keys t=0 (v=0, out-tangent 2) and t=2 (in-tangent -1, v=1): p(s) = h00*0 + h10*2*2 + h01*1 + h11*2*(-1)
    a.animations.push_back(
        {"w", {channel(0, dtx::AnimPath::Weights, dtx::Interpolation::CubicSpline, {0, 2},
                       rows({{9, 0}, {0, 0}, {2, 0}, {-1, 0}, {1, 0}, {9, 0}}))}});
    const dtx::Clip c = sample_one(a, s, 2);
    REQUIRE(c.times.size() == 5);
    for (std::size_t f = 0; f < c.times.size(); ++f) {
      const double u = c.times[f] / 2, u2 = u * u, u3 = u2 * u;
      const double want = (u3 - 2 * u2 + u) * 4 + (-2 * u3 + 3 * u2) * 1 + (u3 - u2) * -2;
      CHECK(std::abs(c.frames[f](0, 2) - want) < kEps);
    }
    CHECK(std::abs(c.frames[2](0, 2) - 1.25) < kEps);  // u = 1/2 by hand: 0.125*2*2 + 0.5*1 + (-0.125)*2*(-1)
  }

  SECTION("node.weights override mesh.weights when no weights channel runs") {
    a.meshes[0].weights = {1, 0};
    a.animations.push_back({"t", {channel(0, dtx::AnimPath::Translation, dtx::Interpolation::Linear, {0, 1},
                                          rows({{0, 0, 0}, {1, 0, 0}}))}});
    dtx::Clip c = sample_one(a, s);
    CHECK(std::abs(c.frames[0](0, 2) - 1) < kEps);  // mesh.weights
    a.nodes[0].weights = {0, 0.5};
    c = sample_one(a, s);
    CHECK(std::abs(c.frames[0](0, 2)) < kEps);  // node.weights wins
    CHECK(std::abs(c.frames[1](1, 0) - 2.5) < kEps);  // 1 + 0.5 stretch + 1 translation
  }
}

TEST_CASE("rotation LINEAR slerps along the shorter arc") {
  const Quaterniond q0 = Quaterniond::Identity();
  const Quaterniond q1(Eigen::AngleAxisd(M_PI / 2, Vector3d::UnitZ()));
  Eigen::MatrixXd out(2, 4);
  out.row(0) << q0.x(), q0.y(), q0.z(), q0.w();
  out.row(1) << -q1.x(), -q1.y(), -q1.z(), -q1.w();  // same rotation, opposite hemisphere
  const dtx::Channel c = channel(0, dtx::AnimPath::Rotation, dtx::Interpolation::Linear, {0, 1}, out);
  REQUIRE(dtx::channel_problem(c).empty());
  for (double t : {0.25, 0.5, 0.75}) {
    const Eigen::VectorXd v = dtx::evaluate_channel(c, t);
    const Quaterniond q(v[3], v[0], v[1], v[2]);
    CHECK(std::abs(q.norm() - 1) < kEps);
    const Vector3d x = q * Vector3d::UnitX();
    CHECK((x - Vector3d(std::cos(t * M_PI / 2), std::sin(t * M_PI / 2), 0)).norm() < 1e-12);
  }
  // Through the whole pipeline on a node.
  dtx::Asset a = morph_asset();
  a.animations.push_back({"r", {c}});
  const dtx::SceneMesh s = dtx::scene_mesh(a);
  const dtx::Clip clip = sample_one(a, s, 4);
  CHECK((clip.frames[2].row(1) - RowVector3d(std::sqrt(0.5), std::sqrt(0.5), 0)).norm() < 1e-12);
}

TEST_CASE("CUBICSPLINE rotation is normalized after interpolation") {
  const Quaterniond q1(Eigen::AngleAxisd(M_PI / 2, Vector3d::UnitZ()));
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(6, 4);
  out.row(1) << 0, 0, 0, 1;
  out.row(4) << q1.x(), q1.y(), q1.z(), q1.w();
  const dtx::Channel c = channel(0, dtx::AnimPath::Rotation, dtx::Interpolation::CubicSpline, {0, 1}, out);
  const Eigen::VectorXd v = dtx::evaluate_channel(c, 0.5);
  // zero tangents: (q0 + q1) / 2 normalized, i.e. 45 degrees about z
  const Quaterniond want(Eigen::AngleAxisd(M_PI / 4, Vector3d::UnitZ()));
  CHECK(std::abs(v.norm() - 1) < kEps);
  CHECK(std::abs(std::abs(Quaterniond(v[3], v[0], v[1], v[2]).dot(want)) - 1) < 1e-12);
}

TEST_CASE("rigid animation of an unskinned mesh follows its animated parent") {
  dtx::Asset a = morph_asset();
  dtx::Node parent;
  parent.children = {0};
  a.nodes.push_back(parent);
  a.nodes[0].parent = 1;
  a.nodes[0].translation = Vector3d(1, 0, 0);
  a.roots = {1};
  a.animations.push_back({"spin", {channel(1, dtx::AnimPath::Rotation, dtx::Interpolation::Step, {0, 1},
                                           rows({{0, 0, 0, 1}, {0, 0, 1, 0}}))}});  // 180 deg about z at t=1
  a.animations.push_back({"lift", {channel(1, dtx::AnimPath::Scale, dtx::Interpolation::Linear, {0, 2},
                                           rows({{1, 1, 1}, {3, 3, 3}}))}});
  const dtx::SceneMesh s = dtx::scene_mesh(a);
  dtx::Diagnostics diag;
  const auto clips = dtx::sample_animations(a, s, {0, 1}, {}, diag);
  REQUIRE(clips.size() == 2);
  CHECK(clips[0].name == "spin");
  CHECK(clips[1].animation == 1);
  // spin at t=1: vertex 1 local (1,0,0) + (1,0,0) -> (2,0,0) -> rotated (-2,0,0); scale untouched
  CHECK((clips[0].frames[1].row(1) - RowVector3d(-2, 0, 0)).norm() < 1e-12);
  // lift at t=2: rotation untouched by the other clip, scale 3: (6,0,0)
  CHECK((clips[1].frames[1].row(1) - RowVector3d(6, 0, 0)).norm() < 1e-12);
  CHECK_THROWS_AS(dtx::sample_animations(a, s, {2}, {}, diag), dtx::UsageError);
}

TEST_CASE("linear blend skinning: morph first then skin, several joint sets, node transform ignored") {
  dtx::Asset a = morph_asset();
  dtx::Primitive& p = a.meshes[0].primitives[0];
  // JOINTS_0 / JOINTS_1 side by side: vertex 0 is split 0.5/0.5 across the two sets.
  p.joints = Eigen::MatrixXi::Zero(3, 8);
  p.weights = Eigen::MatrixXd::Zero(3, 8);
  p.joints(0, 0) = 0, p.weights(0, 0) = 0.5;
  p.joints(0, 4) = 1, p.weights(0, 4) = 0.5;
  p.joints(1, 0) = 1, p.weights(1, 0) = 1;
  p.joints(2, 1) = 1, p.weights(2, 1) = 2;  // not normalized: renormalized to 1
  a.nodes[0].skin = 0;
  a.nodes[0].translation = Vector3d(100, 100, 100);  // ignored for the skinned mesh
  dtx::Node j0, j1;
  j0.translation = Vector3d(0, 0, 0);
  j1.translation = Vector3d(1, 0, 0);
  a.nodes.push_back(j0);
  a.nodes.push_back(j1);
  a.roots = {0, 1, 2};
  dtx::Skin skin;
  skin.joints = {1, 2};
  Eigen::Matrix4d ibm1 = Eigen::Matrix4d::Identity();
  ibm1(0, 3) = -1;  // bind pose of joint 1 at x = 1
  skin.inverse_bind_matrices = {Eigen::Matrix4d::Identity(), ibm1};
  a.skins.push_back(skin);
  a.meshes[0].weights = {1, 0};  // lifts vertex 0 by 1 during animation
  // Joint 1 (node 2) turns 90 deg about z at t=1.
  const Quaterniond r(Eigen::AngleAxisd(M_PI / 2, Vector3d::UnitZ()));
  a.animations.push_back({"bend", {channel(2, dtx::AnimPath::Rotation, dtx::Interpolation::Linear, {0, 1},
                                           rows({{0, 0, 0, 1}, {r.x(), r.y(), r.z(), r.w()}}))}});

  const dtx::SceneMesh s = dtx::scene_mesh(a);
  REQUIRE(s.instances[0].skinned);
  CHECK(s.mesh.V.row(1) == RowVector3d(1, 0, 0));  // joints at rest = at bind here: as stored
  // Rest transforms: joint 0 and joint 1 are identities at rest (vertex 0 half on each).
  REQUIRE(s.rest_transform.size() == 3);
  for (const auto& m : s.rest_transform) CHECK((m - Eigen::Matrix<double, 3, 4>::Identity()).norm() < 1e-12);

  const dtx::Clip c = sample_one(a, s);
  // t=0: joints at bind pose, so only the morph shows.
  CHECK((c.frames[0].row(0) - RowVector3d(0, 0, 1)).norm() < 1e-12);
  CHECK((c.frames[0].row(1) - RowVector3d(1, 0, 0)).norm() < 1e-12);
  // t=1: joint 1 matrix = T(1,0,0) R(90) T(-1,0,0)
  auto j1m = [&](Vector3d v) -> Vector3d { return Vector3d(1, 0, 0) + r * (v - Vector3d(1, 0, 0)); };
  const Vector3d v0 = 0.5 * Vector3d(0, 0, 1) + 0.5 * j1m(Vector3d(0, 0, 1));
  CHECK((c.frames[1].row(0).transpose() - v0).norm() < 1e-12);
  CHECK((c.frames[1].row(1).transpose() - j1m(Vector3d(1, 0, 0))).norm() < 1e-12);
  CHECK((c.frames[1].row(2).transpose() - j1m(Vector3d(0, 1, 0))).norm() < 1e-12);

  // Without inverse bind matrices (identity) joint 1's world matrix applies directly.
  a.skins[0].inverse_bind_matrices.clear();
  const dtx::Clip no_ibm = sample_one(a, s);
  CHECK((no_ibm.frames[1].row(1).transpose() - (Vector3d(1, 0, 0) + r * Vector3d(1, 0, 0))).norm() < 1e-12);

  // Animating the skinned node itself changes nothing (glTF ignores its transform).
  a.animations[0].channels.push_back(channel(0, dtx::AnimPath::Translation, dtx::Interpolation::Linear, {0, 1},
                                             rows({{5, 5, 5}, {9, 9, 9}})));
  const dtx::Clip moved = sample_one(a, s);
  CHECK(moved.frames[1] == no_ibm.frames[1]);

  // A joint index outside the skin is an input error, not a crash.
  p.joints(1, 0) = 5;
  CHECK_THROWS_AS(dtx::sample_animations(a, s, {0}, {}, *std::make_unique<dtx::Diagnostics>()), dtx::InputError);
}

TEST_CASE("malformed channels are skipped with a warning") {
  dtx::Asset a = morph_asset();
  a.animations.push_back({"bad", {channel(7, dtx::AnimPath::Translation, dtx::Interpolation::Linear, {0, 1},
                                          rows({{0, 0, 0}, {1, 0, 0}})),
                                  channel(0, dtx::AnimPath::Translation, dtx::Interpolation::Linear, {1, 0},
                                          rows({{0, 0, 0}, {1, 0, 0}})),
                                  channel(0, dtx::AnimPath::Translation, dtx::Interpolation::CubicSpline, {0, 1},
                                          rows({{0, 0, 0}, {1, 0, 0}}))}});
  const dtx::SceneMesh s = dtx::scene_mesh(a);
  dtx::Diagnostics diag;
  const auto clips = dtx::sample_animations(a, s, {0}, {}, diag);
  CHECK(diag.warnings().size() == 4);  // three channels, then "no usable channels"
  REQUIRE(clips[0].frames.size() == 1);
  CHECK(clips[0].frames[0] == s.mesh.V);
}

TEST_CASE("fps sampling runs from start to end inclusive") {
  dtx::Asset a = morph_asset();
  a.animations.push_back({"w", {channel(0, dtx::AnimPath::Weights, dtx::Interpolation::Linear, {0.1, 1.2},
                                        rows({{0, 0}, {1, 0}}))}});
  const dtx::SceneMesh s = dtx::scene_mesh(a);
  const dtx::Clip c = sample_one(a, s, 4);
  REQUIRE(c.times.size() == 6);  // 0.1 0.35 0.6 0.85 1.1 1.2
  CHECK(c.times.front() == 0.1);
  CHECK(c.times.back() == 1.2);
  CHECK(std::abs(c.times[4] - 1.1) < 1e-12);
  CHECK(std::abs(c.frames[5](0, 2) - 1) < kEps);
  dtx::Diagnostics diag;
  dtx::SampleOptions bad;
  bad.fps = -1;
  CHECK_THROWS_AS(dtx::sample_animations(a, s, {0}, bad, diag), dtx::UsageError);
}
