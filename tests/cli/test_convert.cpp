// `dtx convert` and FBX through the CLI: every FBX of tests/data/fbx
// converted (validator clean) or refused with its reason and exit code; the
// converted Maya sausage replayed by three.js against Maya's own frames; blend
// shapes as named morph targets (targets mode); an FBX source retargeted onto
// a glTF and onto an OBJ target.

#include <cmath>

#include "common/cli_test.h"
#include "dtx/read.h"
#include "dtx/sample.h"
#include "write/js_tools.h"

namespace {

std::string fbx(const std::string& name) { return std::string(DTX_TEST_DATA) + "/fbx/" + name; }

dtx::Points frame_points(const nlohmann::json& flat) {
  dtx::Points P(Eigen::Index(flat.size() / 3), 3);
  for (Eigen::Index i = 0; i < P.rows(); ++i)
    for (int k = 0; k < 3; ++k) P(i, k) = flat[std::size_t(3 * i + k)].get<double>();
  return P;
}

// Symmetric nearest-point distance between two point sets.
double point_set_distance(const dtx::Points& A, const dtx::Points& B) {
  auto one = [](const dtx::Points& X, const dtx::Points& Y) {
    double worst = 0;
    for (Eigen::Index i = 0; i < X.rows(); ++i) {
      double best = INFINITY;
      for (Eigen::Index j = 0; j < Y.rows(); ++j) best = std::min(best, (X.row(i) - Y.row(j)).squaredNorm());
      worst = std::max(worst, std::sqrt(best));
    }
    return worst;
  };
  return std::max(one(A, B), one(B, A));
}

}  // namespace

TEST_CASE("convert: every readable FBX of the table gives a validator-clean GLB", "[cli][fbx]") {
  const fs::path dir = dtx::test::fresh_dir("convert-fbx");
  for (const char* f : {"blender_279_sausage_7400_binary.fbx", "maya_game_sausage_7500_binary_wiggle.fbx",
                        "maya_game_sausage_7500_binary_combined.fbx", "blender440_shape_weight_anim_7400_binary.fbx",
                        "../fbx_derived/blender440_shape_weight_anim_7400_ascii.fbx",
                        "../fbx_derived/maya_game_sausage_7500_wiggle_ascii.fbx",
                        "../fbx_derived/blender_279_sausage_zup_binary.fbx"}) {
    const std::string out = (dir / (fs::path(f).filename().string() + ".glb")).string();
    const auto r = run(dtx_exe() + " -q convert " + quote(fbx(f)) + " -o " + quote(out));
    INFO(f << ": " << r.err);
    REQUIRE(r.code == 0);
    dtx::test::require_valid(out);
  }
}

TEST_CASE("convert: refused FBX files exit 4 with the reason and leave no output", "[cli][fbx]") {
  const fs::path dir = dtx::test::fresh_dir("convert-refused");
  const std::vector<std::pair<std::string, std::string>> refused = {
      {"max7_skin_5000_binary.fbx", "FBX version 5000; Assimp 5.2 reads FBX 7100"},
      {"max7_blend_cube_5000_binary.fbx", "FBX version 5000"},
      {"maya_blend_inbetween_7500_binary.fbx", "in-between blend shapes"}};
  for (const auto& [f, why] : refused) {
    const std::string out = (dir / (f + ".glb")).string();
    const auto r = run(dtx_exe() + " -q convert " + quote(fbx(f)) + " -o " + quote(out));
    INFO(r.err);
    CHECK(r.code == 4);
    CHECK(r.err.find(why) != std::string::npos);
    CHECK(!fs::exists(out));
  }
  // A file Assimp itself rejects: an input error naming the file.
  const std::string bad = (dir / "broken.fbx").string();
  { std::ofstream(bad) << "; FBX 7.4.0 project file\nthis is not FBX\n"; }
  const auto r = run(dtx_exe() + " -q convert " + quote(bad) + " -o " + quote((dir / "b.glb").string()));
  CHECK(r.code == 3);
  CHECK(r.err.find(bad + ": ") != std::string::npos);
}

TEST_CASE("convert: the Maya sausage played by three.js matches Maya's own frames", "[cli][fbx]") {
  const fs::path dir = dtx::test::fresh_dir("convert-maya");
  const std::string out = (dir / "wiggle.glb").string();
  const auto r = run(dtx_exe() + " -q convert " + quote(fbx("maya_game_sausage_7500_binary_wiggle.fbx")) + " -o " + quote(out));
  INFO(r.err);
  REQUIRE(r.code == 0);
  const nlohmann::json played = dtx::test::morph_check(out, 0, {10 / 24.0, 18 / 24.0});
  dtx::Diagnostics diag;
  int i = 0;
  for (const char* obj : {"maya_game_sausage_wiggle_10.obj", "maya_game_sausage_wiggle_18.obj"}) {
    // three.js world positions are metres; the file declares centimetres, +Y up
    const dtx::Points P = frame_points(played["frames"][std::size_t(i++)]) / 0.01;
    const dtx::TriMesh ref = dtx::read_mesh(fbx(obj), diag);
    INFO(obj);
    CHECK(point_set_distance(P, ref.V) <= 1e-4 * dtx::bbox_diagonal(ref.V));
  }
}

TEST_CASE("convert --mode targets: blend-shape channels become named morph targets, replayed by three.js", "[cli][fbx]") {
  const fs::path dir = dtx::test::fresh_dir("convert-targets");
  const std::string src = fbx("blender440_shape_weight_anim_7400_binary.fbx");
  const std::string out = (dir / "targets.glb").string();
  const auto r = run(dtx_exe() + " -q convert " + quote(src) + " --mode targets -o " + quote(out));
  INFO(r.err);
  REQUIRE(r.code == 0);
  dtx::test::require_valid(out);
  dtx::Diagnostics diag;
  const dtx::Asset written = dtx::read_asset(out, diag);
  REQUIRE(written.meshes.size() == 1);
  CHECK(written.meshes[0].target_names == std::vector<std::string>{"Key", "Side"});
  REQUIRE(written.animations.size() == 1);
  CHECK(written.animations[0].name == "Cube|Action");
  // three.js's playback equals Blender's own frames (the table's OBJs; the
  // file declares metres, +Y up) and dtx's reading of the FBX at those times
  const std::vector<double> times = {5 / 24.0, 15 / 24.0, 25 / 24.0};
  const std::vector<std::string> objs = {"blender440_shape_weight_anim_5.obj", "blender440_shape_weight_anim_15.obj",
                                         "blender440_shape_weight_anim_25.obj"};
  const nlohmann::json played = dtx::test::morph_check(out, 0, times);
  const dtx::Asset a = dtx::read_asset(src, diag);
  const dtx::SceneMesh scene = dtx::scene_mesh(a);
  const std::vector<dtx::Clip> clips = dtx::sample_animations(a, scene, {0}, {}, diag);
  for (std::size_t t = 0; t < times.size(); ++t) {
    INFO(objs[t]);
    std::size_t k = 0;
    while (k < clips[0].times.size() && std::abs(clips[0].times[k] - times[t]) > 1e-6) ++k;
    REQUIRE(k < clips[0].times.size());
    const dtx::Points P = frame_points(played["frames"][t]);
    const dtx::TriMesh ref = dtx::read_mesh(fbx(objs[t]), diag);
    CHECK(point_set_distance(P, ref.V) <= 1e-4 * dtx::bbox_diagonal(ref.V));
    CHECK(point_set_distance(P, clips[0].frames[k]) <= 1e-5 * dtx::bbox_diagonal(clips[0].frames[k]));
  }
}

TEST_CASE("retarget --keep-target-rig onto an FBX target keeps its skin; three.js matches Maya's frames", "[cli][fbx]") {
  const fs::path dir = dtx::test::fresh_dir("keep-rig-fbx");
  const std::string src = fbx("maya_game_sausage_7500_binary_wiggle.fbx");
  const std::string out = (dir / "rig.glb").string();
  const auto r = run(dtx_exe() + " -q retarget " + quote(src) + " " + quote(src) + " --keep-target-rig -o " + quote(out));
  INFO(r.err);
  REQUIRE(r.code == 0);
  dtx::test::require_valid(out);
  dtx::Diagnostics diag;
  const dtx::Asset written = dtx::read_asset(out, diag);
  REQUIRE(written.skins.size() == 1);
  CHECK(written.skins[0].joints.size() == 3);
  // the joints stay at bind pose; the morph targets carry the motion
  const nlohmann::json played = dtx::test::morph_check(out, 0, {10 / 24.0, 18 / 24.0});
  REQUIRE(played["meshes"].size() == 1);
  CHECK(played["meshes"][0]["skinned"] == true);
  int i = 0;
  for (const char* obj : {"maya_game_sausage_wiggle_10.obj", "maya_game_sausage_wiggle_18.obj"}) {
    const dtx::Points P = frame_points(played["frames"][std::size_t(i++)]) / 0.01;  // declared centimetres
    const dtx::TriMesh ref = dtx::read_mesh(fbx(obj), diag);
    INFO(obj);
    CHECK(point_set_distance(P, ref.V) <= 1e-4 * dtx::bbox_diagonal(ref.V));
  }
}

TEST_CASE("retarget: an FBX source onto a glTF target and onto an OBJ target", "[cli][fbx]") {
  const fs::path dir = dtx::test::fresh_dir("retarget-fbx");
  const std::string src = fbx("maya_game_sausage_7500_binary_wiggle.fbx");
  const std::string glb = (dir / "target.glb").string(), frames = (dir / "frames").string();
  auto r = run(dtx_exe() + " -q convert " + quote(src) + " -o " + quote(glb) + " --frames-obj " + quote(frames));
  INFO(r.err);
  REQUIRE(r.code == 0);
  const std::string onto_glb = (dir / "onto_glb.glb").string(), onto_obj = (dir / "onto_obj.glb").string();
  r = run(dtx_exe() + " -q retarget " + quote(src) + " " + quote(glb) + " -o " + quote(onto_glb));
  INFO(r.err);
  REQUIRE(r.code == 0);
  dtx::test::require_valid(onto_glb);
  r = run(dtx_exe() + " -q retarget " + quote(src) + " " + quote(frames + "/frame_0000.obj") + " -o " + quote(onto_obj));
  INFO(r.err);
  REQUIRE(r.code == 0);
  dtx::test::require_valid(onto_obj);
}

TEST_CASE("inspect: FBX shows meshes, skins, clips and the declared units and axes", "[cli][fbx]") {
  const auto r = run(dtx_exe() + " inspect " + quote(fbx("maya_game_sausage_7500_binary_combined.fbx")));
  INFO(r.err);
  REQUIRE(r.code == 0);
  CHECK(r.out.find("declared: 1 unit = 0.01 m, up +Y, front +Z") != std::string::npos);
  CHECK(r.out.find("skin 0 'pCube1 skin': 3 joints") != std::string::npos);
  CHECK(r.out.find("animation 1 'spin': 0.833333 s") != std::string::npos);
  const auto j = run(dtx_exe() + " inspect --json " + quote(fbx("blender_279_sausage_7400_binary.fbx")));
  REQUIRE(j.code == 0);
  const nlohmann::json js = nlohmann::json::parse(j.out);
  CHECK(js["format"] == "fbx");
  CHECK(js["declaredUnitMetres"].get<double>() == Approx(1.0));
  CHECK(js["declaredUpAxis"] == "+Y");
  CHECK(js["animations"].size() == 3);
}
