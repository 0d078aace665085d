// End-to-end: dtx retarget on real assets, outputs checked by the Khronos
// validator, by three.js (GLTFLoader + AnimationMixer) and by dtx's reader.

#include "common/cli_test.h"
#include "dtx/read.h"
#include "dtx/sample.h"
#include "write/js_tools.h"

namespace {

// Sampled world-space poses of every clip of a file, concatenated.
std::vector<dtx::Points> poses(const std::string& file, std::vector<double>* times = nullptr) {
  dtx::Diagnostics diag;
  const dtx::Asset a = dtx::read_asset(file, diag);
  const dtx::SceneMesh scene = dtx::scene_mesh(a);
  std::vector<int> all;
  for (int i = 0; i < static_cast<int>(a.animations.size()); ++i) all.push_back(i);
  std::vector<dtx::Points> out;
  for (dtx::Clip& c : dtx::sample_animations(a, scene, all, {}, diag))
    for (std::size_t k = 0; k < c.frames.size(); ++k) {
      out.push_back(c.frames[k]);
      if (times) times->push_back(c.times[k]);
    }
  return out;
}

double worst(const dtx::Points& a, const dtx::Points& b) {
  REQUIRE(a.rows() == b.rows());
  return (a - b).rowwise().norm().maxCoeff();
}

}  // namespace

TEST_CASE("horse to camel from OBJ: valid GLB whose animation replays the transferred frames in three.js") {
  const fs::path dir = dtx::test::fresh_dir("e2e-camel");
  const std::string out = (dir / "camel.glb").string(), rep = (dir / "r.json").string();
  const auto r = run(dtx_exe() + " -q retarget " + quote(kData + "/sumner/horse-reference.obj") + " " +
                     quote(kData + "/sumner/camel-reference.obj") + " --source-frames" + dtx::test::horse_pose_args() +
                     " --markers " + quote(kData + "/sumner/horse-camel.cons") + " -o " + quote(out) +
                     " --frames-obj " + quote((dir / "frames").string()) + " --report " + quote(rep));
  INFO(r.err);
  REQUIRE(r.code == 0);
  dtx::test::require_valid(out);
  const json report = json::parse(dtx::read_file(rep));
  CHECK(report["counts"]["fit_mean_distance"].get<double>() <= 0.005);
  CHECK(report["counts"]["unmatched_target_triangles"] == 0);
  // no more folded triangles on the camel than the horse's own poses have
  CHECK(report["counts"]["target_flipped_triangles_max"].get<double>() <=
        report["counts"]["source_flipped_triangles_max"].get<double>());

  dtx::Diagnostics diag;
  std::vector<dtx::Points> frames;
  for (int i = 0; i < 10; ++i) {
    char name[64];
    std::snprintf(name, sizeof name, "frame_%04d.obj", i);
    frames.push_back(dtx::read_mesh((dir / "frames" / name).string(), diag).V);
  }
  const double diagonal = dtx::bbox_diagonal(frames[0]);
  const std::vector<double> times = {0.0, 1.0 / 30, 4.0 / 30, 9.0 / 30};
  const json three = dtx::test::morph_check(out, 0, times);
  for (std::size_t k = 0; k < times.size(); ++k) {
    const auto& flat = three["frames"][k];
    const int f = static_cast<int>(std::lround(times[k] * 30));
    REQUIRE(flat.size() == static_cast<std::size_t>(3 * frames[f].rows()));
    double err = 0;
    for (Eigen::Index v = 0; v < frames[f].rows(); ++v)
      for (int c = 0; c < 3; ++c) err = std::max(err, std::abs(flat[3 * v + c].get<double>() - frames[f](v, c)));
    CHECK(err <= 1e-5 * diagonal);
  }
}

TEST_CASE("CesiumMan self-transfer in frames mode reproduces its skinned poses (plain and Draco)") {
  for (const char* file : {"CesiumMan.glb", "CesiumMan_draco.glb"}) {
    const fs::path dir = dtx::test::fresh_dir("e2e-cesium");
    const std::string src = kData + "/gltf/CesiumMan/" + file, out = (dir / "man.glb").string();
    const auto r = run(dtx_exe() + " -q retarget " + quote(src) + " " + quote(src) + " -o " + quote(out));
    INFO(file << ": " << r.err);
    REQUIRE(r.code == 0);
    dtx::test::require_valid(out);
    std::vector<double> ts, to;
    const std::vector<dtx::Points> a = poses(src, &ts), b = poses(out, &to);
    REQUIRE(a.size() == b.size());
    REQUIRE(a.size() > 10);
    const double diagonal = dtx::bbox_diagonal(a[0]);
    double err = 0;
    for (std::size_t k = 0; k < a.size(); ++k) {
      CHECK(to[k] == Approx(ts[k]).margin(1e-6));
      err = std::max(err, worst(a[k], b[k]));
    }
    INFO(file << " worst vertex / diagonal: " << err / diagonal);
    CHECK(err <= 1e-4 * diagonal);
  }
}

TEST_CASE("AnimatedMorphCube self-transfer in targets mode reproduces its targets and keeps its animation") {
  const fs::path dir = dtx::test::fresh_dir("e2e-morph");
  const std::string src = kData + "/gltf/AnimatedMorphCube/AnimatedMorphCube.gltf", out = (dir / "cube.gltf").string();
  const auto r = run(dtx_exe() + " -q retarget " + quote(src) + " " + quote(src) + " -o " + quote(out));
  INFO(r.err);
  REQUIRE(r.code == 0);
  dtx::test::require_valid(out);
  dtx::Diagnostics diag;
  const dtx::Asset a = dtx::read_asset(src, diag), b = dtx::read_asset(out, diag);
  const dtx::SceneMesh sa = dtx::scene_mesh(a), sb = dtx::scene_mesh(b);
  const double diagonal = dtx::bbox_diagonal(sa.mesh.V);
  const int mesh_a = sa.instances[0].mesh, mesh_b = sb.instances[0].mesh;
  const std::size_t n = a.meshes[mesh_a].primitives[0].targets.size();
  REQUIRE(b.meshes[mesh_b].primitives[0].targets.size() == n);
  for (std::size_t k = 0; k < n; ++k) {
    std::vector<double> w(n, 0.0);
    w[k] = 1;
    const dtx::Points pa = dtx::pose_with_weights(a, sa, {{mesh_a, w}}), pb = dtx::pose_with_weights(b, sb, {{mesh_b, w}});
    CHECK(worst(pa, pb) <= 1e-5 * diagonal);
  }
  REQUIRE(b.animations.size() == a.animations.size());
  const auto& ca = a.animations[0].channels[0];
  const auto& cb = b.animations[0].channels[0];
  CHECK(ca.input == cb.input);
  CHECK(ca.interpolation == cb.interpolation);
  CHECK((ca.output - cb.output).cwiseAbs().maxCoeff() < 1e-6);
  // and the sampled animation (frame by frame) agrees
  const auto fa = poses(src), fb = poses(out);
  REQUIRE(fa.size() == fb.size());
  for (std::size_t k = 0; k < fa.size(); ++k) CHECK(worst(fa[k], fb[k]) <= 1e-5 * diagonal);
}
