// COLLADA through the Assimp reader, and the FBX reader's error paths, on
// small files written here.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <set>

#include "dtx/error.h"
#include "dtx/read.h"
#include "dtx/sample.h"
#include "read/expect_error.h"

namespace fs = std::filesystem;

namespace {

std::string write_temp(const std::string& name, const std::string& text) {
  const fs::path p = fs::temp_directory_path() / ("dtx-fbx-" + std::to_string(::getpid()) + "-" + name);
  std::ofstream(p, std::ios::binary) << text;
  return p.string();
}

// One triangle, in centimetres, Z up: (0,0,0), (100,0,0), (0,0,200).
const char* kDae = R"(<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="centimeter" meter="0.01"/><up_axis>Z_UP</up_axis></asset>
  <library_geometries>
    <geometry id="tri" name="tri"><mesh>
      <source id="tri-pos"><float_array id="tri-pos-array" count="9">0 0 0 100 0 0 0 0 200</float_array>
        <technique_common><accessor source="#tri-pos-array" count="3" stride="3">
          <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
        </accessor></technique_common></source>
      <vertices id="tri-vtx"><input semantic="POSITION" source="#tri-pos"/></vertices>
      <triangles count="1"><input semantic="VERTEX" source="#tri-vtx" offset="0"/><p>0 1 2</p></triangles>
    </mesh></geometry>
  </library_geometries>
  <library_visual_scenes><visual_scene id="Scene" name="Scene">
    <node id="n" name="n"><instance_geometry url="#tri"/></node>
  </visual_scene></library_visual_scenes>
  <scene><instance_visual_scene url="#Scene"/></scene>
</COLLADA>
)";

}  // namespace

TEST_CASE("collada: declared centimetres and Z up come out as metres, +Y up", "[read][fbx][collada]") {
  const std::string path = write_temp("tri.dae", kDae);
  dtx::Diagnostics diag;
  const dtx::Asset a = dtx::read_asset(path, diag);
  CHECK(a.format == "dae");
  CHECK(a.declared_unit_metres == Approx(0.01));
  CHECK(a.declared_up_axis == "+Z");
  const dtx::SceneMesh scene = dtx::scene_mesh(a);
  REQUIRE(scene.mesh.V.rows() == 3);
  // Z up to Y up: (x, y, z) -> (x, z, -y); 100 cm = 1 m
  std::vector<Eigen::RowVector3d> want = {{0, 0, 0}, {1, 0, 0}, {0, 2, 0}};
  for (const auto& w : want) {
    double best = 1e30;
    for (Eigen::Index i = 0; i < 3; ++i) best = std::min(best, (scene.mesh.V.row(i) - w).norm());
    CHECK(best < 1e-6);  // Assimp computes in single precision
  }
  fs::remove(path);
}

TEST_CASE("fbx: a file Assimp rejects is an input error with the path and Assimp's message", "[read][fbx]") {
  dtx::Diagnostics diag;
  const std::string bad = write_temp("bad.fbx", "; FBX 7.4.0 project file\nnot really FBX {\n");
  dtx_test::require_throws_with<dtx::InputError>([&] { dtx::read_asset(bad, diag); }, bad + ": ");
  const std::string trunc = write_temp("trunc.fbx", std::string("Kaydara FBX Binary  \0\x1a\0\xe8\x1c\0\0", 27));
  dtx_test::require_throws_with<dtx::InputError>([&] { dtx::read_asset(trunc, diag); }, trunc + ": ");
  dtx_test::require_throws_with<dtx::InputError>([&] { dtx::read_asset("/nonexistent/x.fbx", diag); },
                                                 "/nonexistent/x.fbx: cannot open file");
  dtx_test::require_throws_with<dtx::UnsupportedError>([&] { dtx::read_mesh(bad, diag); }, "use read_asset");
  fs::remove(bad);
  fs::remove(trunc);
}

namespace {

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  REQUIRE(at != std::string::npos);
  return text.replace(at, from.size(), to);
}

const std::string kSideWeights = "FullWeights: *4 {\n\t\t\ta: 50,100,50,100\n\t\t}";

}  // namespace

TEST_CASE("fbx: FullWeights of 100 leave Assimp's shape; others Assimp would ignore are refused", "[read][fbx]") {
  const std::string ascii = slurp(std::string(DTX_TEST_DATA) + "/fbx_derived/blender440_shape_weight_anim_7400_ascii.fbx");
  dtx::Diagnostics diag;
  {  // all 100: the file's delta as it is (2 along file +X on the shape's four control points)
    const std::string f = write_temp("full.fbx", replaced(ascii, kSideWeights, "FullWeights: *4 {\n\t\t\ta: 100,100,100,100\n\t\t}"));
    const dtx::Asset a = dtx::read_asset(f, diag);
    REQUIRE(a.meshes.size() == 1);
    const dtx::MorphTarget& side = a.meshes[0].primitives[0].targets[1];
    CHECK(a.meshes[0].target_names[1] == "Side");
    long moved = 0;
    for (Eigen::Index v = 0; v < side.position.rows(); ++v)
      if (side.position.row(v).norm() > 0) {
        ++moved;
        CHECK(side.position.row(v).isApprox(Eigen::RowVector3d(2, 0, 0), 1e-9));
      }
    CHECK(moved == 12);  // 4 control points, 3 polygon corners each
    fs::remove(f);
  }
  {  // Blender's per-vertex weights: 50 % and 100 % of the delta
    const dtx::Asset a = dtx::read_asset(std::string(DTX_TEST_DATA) + "/fbx_derived/blender440_shape_weight_anim_7400_ascii.fbx", diag);
    const dtx::MorphTarget& side = a.meshes[0].primitives[0].targets[1];
    std::set<double> lengths;
    for (Eigen::Index v = 0; v < side.position.rows(); ++v)
      if (side.position.row(v).norm() > 0) lengths.insert(std::round(side.position.row(v).norm() * 1e9) / 1e9);
    CHECK(lengths == std::set<double>{1.0, 2.0});
  }
  {  // one full weight for a single shape (the FBX SDK's in-between form): refused
    const std::string f = write_temp("sdk.fbx", replaced(ascii, kSideWeights, "FullWeights: *1 {\n\t\t\ta: 50\n\t\t}"));
    dtx_test::require_throws_with<dtx::UnsupportedError>(
        [&] { dtx::read_asset(f, diag); },
        f + ": node 'Cube' mesh 'Cube.001': blend-shape channel 'Side' has 1 FullWeights for a shape of 4 vertices");
    fs::remove(f);
  }
}
