// Sampling the Khronos sample assets: values derived by hand from the spec,
// and skinned poses cross-checked against three.js.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include <nlohmann/json.hpp>

#include "dtx/prepare.h"
#include "dtx/read.h"
#include "dtx/sample.h"

using Eigen::RowVector3d;

namespace {

const std::string kGltf = std::string(DTX_TEST_DATA) + "/gltf/";

dtx::Asset load(const std::string& rel) {
  dtx::Diagnostics diag;
  return dtx::read_asset(kGltf + rel, diag);
}

dtx::Clip sample(const dtx::Asset& a, const dtx::SceneMesh& s, double fps = 0, int animation = 0) {
  dtx::Diagnostics diag;
  dtx::SampleOptions o;
  o.fps = fps;
  auto clips = dtx::sample_animations(a, s, {animation}, o, diag);
  REQUIRE(clips.size() == 1);
  return clips[0];
}

int frame_at(const dtx::Clip& c, double t) {
  for (std::size_t f = 0; f < c.times.size(); ++f)
    if (std::abs(c.times[f] - t) < 1e-6) return static_cast<int>(f);
  FAIL("no sample at t = " << t);
  return -1;
}

// Runs a command, returns its stdout; exit status in *status.
std::string run(const std::string& cmd, int* status) {
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) {
    *status = -1;
    return out;
  }
  char buf[1 << 16];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  *status = pclose(p);
  return out;
}

// Runs tests/js/skin_reference.mjs on file at the given times; returns its
// JSON. Fails (not skips) when node or three.js is missing.
nlohmann::json three_reference(const std::string& file, int animation, const std::vector<double>& times) {
  const std::string script = std::string(DTX_SOURCE_DIR) + "/tests/js/skin_reference.mjs";
  int status = 0;
  if (run("node --version 2>/dev/null", &status).empty() || status != 0)
    FAIL("node (Node.js) is not installed: the three.js cross-check needs it");
  if (!std::filesystem::exists(std::string(DTX_SOURCE_DIR) + "/tests/js/node_modules/three"))
    FAIL("three.js is missing: run `npm install` in " << DTX_SOURCE_DIR << "/tests/js");
  std::ostringstream cmd;
  cmd.precision(17);
  cmd << "node '" << script << "' '" << file << "' " << animation;
  for (double t : times) cmd << ' ' << t;
  const std::string out = run(cmd.str(), &status);
  INFO(cmd.str());
  REQUIRE(status == 0);
  nlohmann::json j = nlohmann::json::parse(out);
  REQUIRE(j["frames"].size() == times.size());
  return j;
}

// Largest distance between our frame and three's flat x,y,z list.
double three_difference(const dtx::Points& mine, const nlohmann::json& flat) {
  REQUIRE(flat.size() == static_cast<std::size_t>(3 * mine.rows()));
  double worst = 0;
  for (Eigen::Index v = 0; v < mine.rows(); ++v) {
    const RowVector3d theirs(flat[3 * v].get<double>(), flat[3 * v + 1].get<double>(), flat[3 * v + 2].get<double>());
    worst = std::max(worst, (mine.row(v) - theirs).norm());
  }
  return worst;
}

// Nearest vertex of B for each vertex of A (brute force).
std::vector<Eigen::Index> nearest(const dtx::Points& A, const dtx::Points& B) {
  std::vector<Eigen::Index> out(A.rows());
  for (Eigen::Index i = 0; i < A.rows(); ++i) {
    double best = INFINITY;
    for (Eigen::Index j = 0; j < B.rows(); ++j)
      if (const double d = (B.row(j) - A.row(i)).squaredNorm(); d < best) best = d, out[i] = j;
  }
  return out;
}

// Largest distance between A's vertices and B's vertices matched by map.
double matched_distance(const dtx::Points& A, const dtx::Points& B, const std::vector<Eigen::Index>& map) {
  double worst = 0;
  for (Eigen::Index i = 0; i < A.rows(); ++i) worst = std::max(worst, (A.row(i) - B.row(map[i])).norm());
  return worst;
}

}  // namespace

TEST_CASE("simple_skin: vertices derived by hand from the glTF JSON") {
  // From simple_skin.gltf: vertices (x, y) = (0|1, 0, 0.5, 1, 1.5, 2); every
  // vertex uses joints 0 (node 1) and 1 (node 2) with weights (1-y/2, y/2);
  // node 1 translates (0, 1, 0), node 2 is its child; both inverse bind
  // matrices translate (-0.5, -1, 0); node 2 rotates about z: keys every 0.5 s,
  // (0,0,0.707,0.707) at t = 1 and 1.5 (90 deg), (0,0,-0.707,0.707) at t = 4
  // and 4.5 (-90 deg), (0,0,0.383,0.924) at t = 0.5.
  // Joint 0 matrix: T(0,1,0) T(-0.5,-1,0) = T(-0.5,0,0).
  // Joint 1 matrix: T(0,1,0) R T(-0.5,-1,0).
  const dtx::Asset a = load("SimpleSkin/simple_skin.gltf");
  const dtx::SceneMesh s = dtx::scene_mesh(a);
  REQUIRE(s.mesh.V.rows() == 10);
  REQUIRE(s.mesh.F.rows() == 8);
  REQUIRE(s.instances.size() == 1);
  CHECK(s.instances[0].skinned);
  // Rest: the joints at their static state (node 2 unrotated), so joint 0 and
  // joint 1 both map (x, y) to (x - 0.5, y): what a viewer shows, not the
  // stored (bind-space) positions.
  CHECK((s.mesh.V.row(9) - RowVector3d(0.5, 2, 0)).norm() < 1e-12);
  REQUIRE(s.rest_transform.size() == 10);
  CHECK((s.rest_transform[9].col(3) - Eigen::Vector3d(-0.5, 0, 0)).norm() < 1e-12);

  auto skinned = [](double x, double y, double angle) -> RowVector3d {
    const double w1 = y / 2, w0 = 1 - w1;
    const double px = x - 0.5, py = y - 1;  // after the inverse bind matrix
    const RowVector3d j0(px, py + 1, 0);
    const RowVector3d j1(std::cos(angle) * px - std::sin(angle) * py,
                         std::sin(angle) * px + std::cos(angle) * py + 1, 0);
    return w0 * j0 + w1 * j1;
  };

  const dtx::Clip keys = sample(a, s);
  REQUIRE(keys.times.size() == 12);
  for (int v = 0; v < 10; ++v) CHECK((s.mesh.V.row(v) - skinned(v % 2, 0.5 * (v / 2), 0)).norm() < 1e-9);
  CHECK(keys.times.back() == 5.5);
  const int t1 = frame_at(keys, 1.0), t4 = frame_at(keys, 4.0);
  // Hard-coded by hand (90 deg: (x,y) -> (-y,x); -90 deg: (x,y) -> (y,-x)):
  CHECK((keys.frames[t1].row(0) - RowVector3d(-0.5, 0, 0)).norm() < 1e-9);
  CHECK((keys.frames[t1].row(4) - RowVector3d(-0.25, 0.75, 0)).norm() < 1e-9);
  CHECK((keys.frames[t1].row(2) - RowVector3d(-0.25, 0.5, 0)).norm() < 1e-9);
  CHECK((keys.frames[t1].row(9) - RowVector3d(-1, 1.5, 0)).norm() < 1e-9);
  CHECK((keys.frames[t4].row(4) - RowVector3d(-0.25, 1.25, 0)).norm() < 1e-9);
  CHECK((keys.frames[t4].row(2) - RowVector3d(-0.5, 0.75, 0)).norm() < 1e-9);
  CHECK((keys.frames[t4].row(9) - RowVector3d(1, 0.5, 0)).norm() < 1e-9);
  // Every vertex at t = 0, 1, 4 with the small formula above.
  for (auto [f, angle] : {std::pair{frame_at(keys, 0.0), 0.0}, {t1, M_PI / 2}, {t4, -M_PI / 2}})
    for (int v = 0; v < 10; ++v)
      CHECK((keys.frames[f].row(v) - skinned(v % 2, 0.5 * (v / 2), angle)).norm() < 1e-6);

  // Between keys: slerp about one axis is linear in the angle; t = 0.25 is half
  // way to the key at 0.5 (angle 2 atan2(0.383, 0.924), stored as floats).
  const dtx::Clip uniform = sample(a, s, 4);
  REQUIRE(uniform.times.size() == 23);
  const double a05 = 2 * std::atan2(static_cast<double>(0.383f), static_cast<double>(0.924f));
  for (int v = 0; v < 10; ++v)
    CHECK((uniform.frames[1].row(v) - skinned(v % 2, 0.5 * (v / 2), a05 / 2)).norm() < 1e-6);
}

TEST_CASE("AnimatedMorphCube: each key pose is base + sum of weight times target") {
  const dtx::Asset a = load("AnimatedMorphCube/AnimatedMorphCube.gltf");
  const dtx::SceneMesh s = dtx::scene_mesh(a);
  REQUIRE(a.animations.size() == 1);
  const dtx::Channel& ch = a.animations[0].channels.at(0);
  REQUIRE(ch.path == dtx::AnimPath::Weights);
  REQUIRE(ch.interpolation == dtx::Interpolation::Linear);
  REQUIRE(ch.input.size() == 127);
  REQUIRE(ch.output.cols() == 2);
  const dtx::Primitive& p = a.meshes[0].primitives[0];
  REQUIRE(p.targets.size() == 2);

  // Node: rotation (0, 0.7071067, -0.7071068, 0) (unit up to float rounding; dtx normalizes), scale 100.
  const dtx::Node& n = a.nodes[0];
  const Eigen::Affine3d node = Eigen::Affine3d(n.rotation.normalized()) * Eigen::Scaling(100.0);
  CHECK((s.mesh.V.row(0).transpose() - node * p.position.row(0).transpose()).norm() < 1e-9);

  const dtx::Clip c = sample(a, s);
  REQUIRE(c.times.size() == 127);
  double worst = 0;
  for (std::size_t k = 0; k < c.times.size(); ++k) {
    CHECK(c.times[k] == ch.input[k]);
    const dtx::Points local = p.position + ch.output(k, 0) * p.targets[0].position + ch.output(k, 1) * p.targets[1].position;
    for (Eigen::Index v = 0; v < local.rows(); ++v)
      worst = std::max(worst, (c.frames[k].row(v).transpose() - node * local.row(v).transpose()).norm());
  }
  CHECK(worst < 1e-9);
  // The morph is actually exercised: the largest weight is 1 at some key.
  CHECK(ch.output.maxCoeff() > 0.99);

  // pose_with_weights for each target alone: base + target.
  for (int t = 0; t < 2; ++t) {
    std::vector<double> w(2, 0.0);
    w[t] = 1;
    const dtx::Points pose = dtx::pose_with_weights(a, s, {{0, w}});
    for (Eigen::Index v = 0; v < pose.rows(); ++v)
      CHECK((pose.row(v).transpose() - node * (p.position.row(v) + p.targets[t].position.row(v)).transpose()).norm() <
            1e-9);
  }
}

TEST_CASE("AnimatedMorphCube: morph poses between keys agree with three.js") {
  const dtx::Asset a = load("AnimatedMorphCube/AnimatedMorphCube.gltf");
  const dtx::SceneMesh s = dtx::scene_mesh(a);
  const dtx::Clip c = sample(a, s, 13);  // 13 fps: between the 30 fps keys
  std::vector<double> times;
  std::vector<std::size_t> frames;
  for (std::size_t f = 0; f < c.times.size(); f += 5) times.push_back(c.times[f]), frames.push_back(f);
  const nlohmann::json j = three_reference(kGltf + "AnimatedMorphCube/AnimatedMorphCube.gltf", 0, times);
  REQUIRE(j["meshes"].size() == 1);
  const double diag = dtx::bbox_diagonal(s.mesh.V);
  double moved = 0;
  for (std::size_t k = 0; k < frames.size(); ++k) {
    const double worst = three_difference(c.frames[frames[k]], j["frames"][k]);
    INFO("t = " << times[k] << ": largest difference " << worst / diag << " of the bbox diagonal");
    CHECK(worst < 1e-5 * diag);
    moved = std::max(moved, (c.frames[frames[k]] - s.mesh.V).rowwise().norm().maxCoeff());
  }
  CHECK(moved > 0.1 * diag);
}

TEST_CASE("CesiumMan: skinned poses agree with three.js") {
  const std::string glb = kGltf + "CesiumMan/CesiumMan.glb";
  const dtx::Asset a = load("CesiumMan/CesiumMan.glb");
  const dtx::SceneMesh s = dtx::scene_mesh(a);
  REQUIRE(s.mesh.V.rows() == 3273);
  const dtx::Clip keys = sample(a, s);
  const dtx::Clip uniform = sample(a, s, 7);  // mostly between keys
  REQUIRE(keys.times.size() > 10);

  std::vector<std::pair<double, const dtx::Points*>> checks;
  for (std::size_t f : {std::size_t{0}, std::size_t{5}, keys.times.size() / 2, keys.times.size() - 1})
    checks.emplace_back(keys.times[f], &keys.frames[f]);
  for (std::size_t f = 1; f < uniform.times.size(); f += 3) checks.emplace_back(uniform.times[f], &uniform.frames[f]);

  std::vector<double> times;
  for (const auto& c : checks) times.push_back(c.first);
  const nlohmann::json j = three_reference(glb, 0, times);
  REQUIRE(j["meshes"].size() == 1);
  REQUIRE(j["meshes"][0]["skinned"].get<bool>());

  const double diag = dtx::bbox_diagonal(s.mesh.V);
  for (std::size_t c = 0; c < checks.size(); ++c) {
    const double worst = three_difference(*checks[c].second, j["frames"][c]);
    INFO("t = " << checks[c].first << ": largest difference " << worst / diag << " of the bbox diagonal");
    CHECK(worst < 1e-5 * diag);
  }
  // The animation really moves the mesh (the comparison is not trivially at rest).
  CHECK((keys.frames[keys.times.size() / 2] - s.mesh.V).rowwise().norm().maxCoeff() > 0.05 * diag);
}

TEST_CASE("Draco-compressed CesiumMan agrees with the uncompressed one after welding") {
  const dtx::Asset plain = load("CesiumMan/CesiumMan.glb");
  const dtx::Asset draco = load("CesiumMan/CesiumMan_draco.glb");
  REQUIRE(draco.meshes.at(0).primitives.at(0).draco);
  const dtx::SceneMesh sp = dtx::scene_mesh(plain), sd = dtx::scene_mesh(draco);
  const dtx::WeldedMesh wp = dtx::weld(sp.mesh), wd = dtx::weld(sd.mesh);
  const double diag = dtx::bbox_diagonal(wp.mesh.V);

  // Positions quantized by Draco on a grid over the largest bbox extent.
  const double extent = (wp.mesh.V.colwise().maxCoeff() - wp.mesh.V.colwise().minCoeff()).maxCoeff();
  const double step = extent / ((1 << 11) - 1);  // draco_transcoder default: 11 position bits
  // Rounding to the grid moves a vertex by at most half a step per axis; 2% slack for float storage.
  const double tol = 1.02 * 0.5 * std::sqrt(3.0) * step;
  INFO("weld: plain " << wp.mesh.V.rows() << " vertices, draco " << wd.mesh.V.rows());
  CHECK(wp.mesh.V.rows() == wd.mesh.V.rows());
  CHECK(wp.mesh.F.rows() == wd.mesh.F.rows());
  const auto p_to_d = nearest(wp.mesh.V, wd.mesh.V), d_to_p = nearest(wd.mesh.V, wp.mesh.V);
  const double d_pd = matched_distance(wp.mesh.V, wd.mesh.V, p_to_d);
  const double d_dp = matched_distance(wd.mesh.V, wp.mesh.V, d_to_p);
  INFO("nearest-vertex distances: " << d_pd / step << " and " << d_dp / step << " quantization steps");
  CHECK(d_pd < tol);
  CHECK(d_dp < tol);
  CHECK((wp.mesh.V.colwise().minCoeff() - wd.mesh.V.colwise().minCoeff()).norm() < tol);
  CHECK((wp.mesh.V.colwise().maxCoeff() - wd.mesh.V.colwise().maxCoeff()).norm() < tol);
  CHECK(dtx::analyze(wd.mesh).components == dtx::analyze(wp.mesh).components);
  // Nearest vertices are a one-to-one match: quantization never swaps neighbours here.
  std::vector<char> hit(wd.mesh.V.rows(), 0);
  for (Eigen::Index j : p_to_d) hit[j] = 1;
  CHECK(std::count(hit.begin(), hit.end(), 1) == wd.mesh.V.rows());

  // Posed, through the rest-pose match: positions and skin weights are both
  // quantized, so allow what a few position steps amount to after skinning.
  const dtx::Clip cp = sample(plain, sp), cd = sample(draco, sd);
  REQUIRE(cp.times == cd.times);
  double worst = 0;
  for (std::size_t f = 0; f < cp.times.size(); ++f) {
    const dtx::Points pp = dtx::weld_positions(wp, cp.frames[f]), pd = dtx::weld_positions(wd, cd.frames[f]);
    worst = std::max(worst, matched_distance(pp, pd, p_to_d));
  }
  INFO("posed: largest matched difference " << worst / step << " quantization steps");
  CHECK(worst < 4 * step);
}
