// COLLADA through the Assimp reader, and the FBX reader's error paths, on
// small files written here.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>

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
