// FBX through Assimp against the exporting tools' own frames
// (tests/data/fbx/README.md): every row of that table either matches its
// reference OBJ within 1e-4 of the bounding-box diagonal, or is refused with
// the reason (and listed as a known gap in docs/reading.md).
//
// How frames are compared: the OBJs are welded (one vertex per position),
// dtx's posed mesh is not (FBX polygon-vertex split). After converting dtx's
// positions back by the file's declared units and axes, every OBJ vertex must
// have a dtx vertex within the tolerance and every dtx vertex an OBJ vertex,
// and dtx's positions welded at 1e-6 of the diagonal must number exactly the
// OBJ's vertices: the same point set, so the same posed surface.
#include <catch2/catch.hpp>

#include <cmath>
#include <string>
#include <vector>

#include "dtx/error.h"
#include "dtx/read.h"
#include "dtx/sample.h"
#include "read/expect_error.h"

namespace {

std::string fbx(const std::string& name) { return std::string(DTX_TEST_DATA) + "/fbx/" + name; }
// tests/data/fbx_derived: the same files as FBX ASCII, and one declared Z up (its README.md)
std::string derived(const std::string& name) { return std::string(DTX_TEST_DATA) + "/fbx_derived/" + name; }

struct Frame {
  double time;  // seconds into the clip
  std::string obj;
};

struct Row {
  std::string file;  // under tests/data/fbx, or a full path
  std::string clip;
  double unit_metres;  // declared (GlobalSettings UnitScaleFactor / 100)
  std::string up;      // declared UpAxis
  std::vector<Frame> frames;
  std::string front = "+Z";  // declared FrontAxis
};

// Max distance from each point of A to its nearest point of B.
double one_sided(const dtx::Points& A, const dtx::Points& B) {
  double worst = 0;
  for (Eigen::Index i = 0; i < A.rows(); ++i) {
    double best = INFINITY;
    for (Eigen::Index j = 0; j < B.rows(); ++j) best = std::min(best, (A.row(i) - B.row(j)).squaredNorm());
    worst = std::max(worst, std::sqrt(best));
  }
  return worst;
}

long distinct(const dtx::Points& V, double tol) {
  std::vector<Eigen::RowVector3d> kept;
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    bool seen = false;
    for (const auto& k : kept) seen = seen || (V.row(i) - k).norm() <= tol;
    if (!seen) kept.push_back(V.row(i));
  }
  return long(kept.size());
}

void check_row(const Row& row) {
  INFO(row.file << " clip '" << row.clip << "'");
  dtx::Diagnostics diag;
  const dtx::Asset asset = dtx::read_asset(row.file.find('/') == std::string::npos ? fbx(row.file) : row.file, diag);
  CHECK(asset.format == "fbx");
  CHECK(asset.declared_unit_metres == Approx(row.unit_metres));
  REQUIRE(asset.declared_up_axis == row.up);
  REQUIRE(asset.declared_front_axis == row.front);
  // back to the file's axes: glTF's (right, up, front) are the file's
  // (up x front, up, front), so file = P^T gltf with those as P's rows
  auto axis = [](const std::string& a) {
    Eigen::Vector3d v = Eigen::Vector3d::Zero();
    v(a[1] - 'X') = a[0] == '-' ? -1.0 : 1.0;
    return v;
  };
  Eigen::Matrix3d P;
  P.row(1) = axis(row.up).transpose();
  P.row(2) = axis(row.front).transpose();
  P.row(0) = axis(row.up).cross(axis(row.front)).transpose();
  int clip = -1;
  for (std::size_t a = 0; a < asset.animations.size(); ++a)
    if (asset.animations[a].name == row.clip) clip = int(a);
  REQUIRE(clip >= 0);
  const dtx::SceneMesh scene = dtx::scene_mesh(asset);
  dtx::SampleOptions so;
  so.fps = 0;  // at the keyframes: these exporters bake one key per frame
  const std::vector<dtx::Clip> clips = dtx::sample_animations(asset, scene, {clip}, so, diag);
  REQUIRE(clips.size() == 1);
  for (const Frame& f : row.frames) {
    INFO("t = " << f.time << " s, reference " << f.obj);
    int k = -1;
    for (std::size_t i = 0; i < clips[0].times.size(); ++i)
      if (std::abs(clips[0].times[i] - f.time) < 1e-6) k = int(i);
    REQUIRE(k >= 0);
    const dtx::Points posed = clips[0].frames[std::size_t(k)] * P / row.unit_metres;  // rows: (P^T x)^T
    const dtx::TriMesh ref = dtx::read_mesh(fbx(f.obj), diag);
    const double tol = 1e-4 * dtx::bbox_diagonal(ref.V);
    const double to_ref = one_sided(ref.V, posed), to_dtx = one_sided(posed, ref.V);
    INFO("OBJ->dtx " << to_ref / dtx::bbox_diagonal(ref.V) << ", dtx->OBJ " << to_dtx / dtx::bbox_diagonal(ref.V)
                     << " of the diagonal");
    CHECK(to_ref <= tol);
    CHECK(to_dtx <= tol);
    CHECK(distinct(posed, 1e-6 * dtx::bbox_diagonal(ref.V)) == ref.V.rows());
  }
}

}  // namespace

TEST_CASE("fbx ground truth: Blender 2.79 skinned sausage, three takes", "[read][fbx]") {
  for (const Row& row : std::vector<Row>{
           {"blender_279_sausage_7400_binary.fbx", "Skeleton|Base", 1.0, "+Y", {{0.0, "blender_279_sausage_base_0.obj"}}},
           {"blender_279_sausage_7400_binary.fbx", "Skeleton|Spin", 1.0, "+Y", {{15 / 24.0, "blender_279_sausage_spin_15.obj"}}},
           {"blender_279_sausage_7400_binary.fbx", "Skeleton|Wiggle", 1.0, "+Y", {{19 / 24.0, "blender_279_sausage_wiggle_20.obj"}}},
       })
    check_row(row);
}

TEST_CASE("fbx ground truth: Maya skinned sausage, one take and three takes", "[read][fbx]") {
  check_row({"maya_game_sausage_7500_binary_wiggle.fbx", "wiggle", 0.01, "+Y",
             {{10 / 24.0, "maya_game_sausage_wiggle_10.obj"}, {18 / 24.0, "maya_game_sausage_wiggle_18.obj"}}});
  // The table gives file times (spin 27/24 and 35/24, deform 48/24 and 55/24);
  // Assimp starts every take at 0, so they are read relative to the take's
  // first frame (spin at frame 20, deform at frame 40: the OBJs' names).
  check_row({"maya_game_sausage_7500_binary_combined.fbx", "wiggle", 0.01, "+Y",
             {{10 / 24.0, "maya_game_sausage_wiggle_10.obj"}, {18 / 24.0, "maya_game_sausage_wiggle_18.obj"}}});
  check_row({"maya_game_sausage_7500_binary_combined.fbx", "spin", 0.01, "+Y",
             {{27 / 24.0, "maya_game_sausage_spin_7.obj"}, {35 / 24.0, "maya_game_sausage_spin_15.obj"}}});
}

TEST_CASE("fbx ground truth: Maya 'deform' take (segment scale compensation) is refused", "[read][fbx]") {
  // deform scales joint1 and joint2, whose children have InheritType Rrs;
  // Assimp composes them as ordinary children, so the clip is skipped with the
  // reason and the other takes are kept.
  dtx::Diagnostics diag;
  const dtx::Asset a = dtx::read_asset(fbx("maya_game_sausage_7500_binary_combined.fbx"), diag);
  std::vector<std::string> names;
  for (const dtx::Animation& an : a.animations) names.push_back(an.name);
  CHECK(names == std::vector<std::string>{"wiggle", "spin"});
  bool warned = false;
  for (const std::string& w : diag.warnings())
    warned = warned || (w.find("animation 2 'deform' skipped") != std::string::npos &&
                        w.find("node 'joint1', whose child 'joint2' does not inherit that scale (FBX InheritType Rrs") !=
                            std::string::npos);
  CHECK(warned);
}

// Blender writes each shape key's vertex-group weights as the channel's
// FullWeights (one per shape index: "Key" 0/100/25/75 %, "Side" 50/100/50/100
// %), which Assimp 5.2 ignores; dtx re-reads those shapes from the file.
TEST_CASE("fbx ground truth: Blender 4.4 blend-shape weight animation (per-vertex FullWeights)", "[read][fbx]") {
  check_row({"blender440_shape_weight_anim_7400_binary.fbx", "Cube|Action", 1.0, "+Y",
             {{5 / 24.0, "blender440_shape_weight_anim_5.obj"},
              {15 / 24.0, "blender440_shape_weight_anim_15.obj"},
              {25 / 24.0, "blender440_shape_weight_anim_25.obj"}}});
}

TEST_CASE("fbx: Blender 4.4 blend-shape channels become named morph targets with a weights channel", "[read][fbx]") {
  dtx::Diagnostics diag;
  const dtx::Asset a = dtx::read_asset(fbx("blender440_shape_weight_anim_7400_binary.fbx"), diag);
  REQUIRE(a.meshes.size() == 1);
  CHECK(a.meshes[0].target_names == std::vector<std::string>{"Key", "Side"});
  REQUIRE(a.animations.size() == 1);
  int weights = 0;
  for (const dtx::Channel& c : a.animations[0].channels)
    if (c.path == dtx::AnimPath::Weights) {
      ++weights;
      CHECK(c.output.cols() == 2);
      CHECK(c.input.size() == 30);  // one key per frame, 0..29
      CHECK(c.output.row(29).isApprox(Eigen::RowVector2d(1.0, 1.0), 1e-6));
    }
  CHECK(weights == 1);
}

TEST_CASE("fbx ground truth: refused rows say which feature and why", "[read][fbx]") {
  dtx::Diagnostics diag;
  // Maya in-between blend shapes: Assimp 5.2 gives the in-between shapes
  // without their full weights (and keys them by channel, not by shape).
  dtx_test::require_throws_with<dtx::UnsupportedError>(
      [&] { dtx::read_asset(fbx("maya_blend_inbetween_7500_binary.fbx"), diag); },
      "blend-shape channel 'KeyBlend.LiftTop' has 2 shapes (in-between blend shapes)");
  dtx_test::require_throws_with<dtx::UnsupportedError>(
      [&] { dtx::read_asset(fbx("maya_blend_inbetween_7500_binary.fbx"), diag); }, "node 'pCube1'");
  // 3ds Max 7 files are FBX 5000, which Assimp 5.2 does not read.
  for (const char* f : {"max7_blend_cube_5000_binary.fbx", "max7_skin_5000_binary.fbx"})
    dtx_test::require_throws_with<dtx::UnsupportedError>([&] { dtx::read_asset(fbx(f), diag); },
                                                          std::string(f) + ": FBX version 5000");
}

TEST_CASE("fbx ground truth: ASCII FBX reads as its binary original (skin, centimetres, blend shapes)", "[read][fbx]") {
  check_row({derived("maya_game_sausage_7500_wiggle_ascii.fbx"), "wiggle", 0.01, "+Y",
             {{10 / 24.0, "maya_game_sausage_wiggle_10.obj"}, {18 / 24.0, "maya_game_sausage_wiggle_18.obj"}}});
  check_row({derived("blender440_shape_weight_anim_7400_ascii.fbx"), "Cube|Action", 1.0, "+Y",
             {{5 / 24.0, "blender440_shape_weight_anim_5.obj"},
              {15 / 24.0, "blender440_shape_weight_anim_15.obj"},
              {25 / 24.0, "blender440_shape_weight_anim_25.obj"}}});
}

TEST_CASE("fbx ground truth: a Z-up FBX comes out +Y up, as the file declares", "[read][fbx]") {
  // The Blender 2.79 sausage declaring Z up, front -Y (Blender's own axes):
  // dtx's frames, turned back by that declaration, are still Blender's.
  check_row({derived("blender_279_sausage_zup_binary.fbx"), "Skeleton|Spin", 1.0, "+Z",
             {{15 / 24.0, "blender_279_sausage_spin_15.obj"}}, "-Y"});
  // and the same vertices as the Y-up original, with the file's +Z as glTF's
  // +Y and the file's -Y as glTF's +Z
  dtx::Diagnostics diag;
  const dtx::Asset yup = dtx::read_asset(fbx("blender_279_sausage_7400_binary.fbx"), diag);
  const dtx::Asset zup = dtx::read_asset(derived("blender_279_sausage_zup_binary.fbx"), diag);
  const dtx::SceneMesh a = dtx::scene_mesh(yup), b = dtx::scene_mesh(zup);
  REQUIRE(a.mesh.V.rows() == b.mesh.V.rows());
  const double tol = 1e-9 * dtx::bbox_diagonal(a.mesh.V);
  CHECK((b.mesh.V.col(0) - a.mesh.V.col(0)).cwiseAbs().maxCoeff() <= tol);
  CHECK((b.mesh.V.col(1) - a.mesh.V.col(2)).cwiseAbs().maxCoeff() <= tol);
  CHECK((b.mesh.V.col(2) + a.mesh.V.col(1)).cwiseAbs().maxCoeff() <= tol);
}
