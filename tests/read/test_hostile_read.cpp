// Hostile inputs of issue 13 that the read stage refuses or reads correctly:
// ASCII PLY words that are not numbers, OBJ byte order marks and junk after
// numbers, primitive mode -1, NaN normals, deep node chains, and the memory
// budget over vertices x instances x targets.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>

#include "dtx/error.h"
#include "dtx/read.h"
#include "read/expect_error.h"
#include "read/gltf_builder.h"

using dtx_test::GltfBuilder;
using dtx_test::require_throws_with;
using nlohmann::json;

namespace {

constexpr int kUShort = 5123, kFloat = 5126;
const std::string kHostile = std::string(DTX_TEST_DATA) + "/hostile/";

GltfBuilder triangle(json* prim_out = nullptr) {
  GltfBuilder b;
  const int pos = b.data(std::vector<float>{0, 0, 0, 1, 0, 0, 0, 1, 0}, kFloat, 3, "VEC3");
  const int idx = b.data(std::vector<std::uint16_t>{0, 1, 2}, kUShort, 3, "SCALAR");
  json prim = {{"attributes", {{"POSITION", pos}}}, {"indices", idx}};
  if (prim_out) *prim_out = prim;
  return b;
}

}  // namespace

TEST_CASE("hostile PLY: a word that is not a number in an ASCII vertex list is an input error", "[read][hostile]") {
  dtx::Diagnostics diag;
  for (const char* f : {"ply-nan.ply", "ply-inf.ply", "ply-abc.ply"}) {
    INFO(f);
    require_throws_with<dtx::InputError>([&] { dtx::read_mesh(kHostile + f, diag); }, "line 11");
  }
  require_throws_with<dtx::InputError>([&] { dtx::read_mesh(kHostile + "ply-abc.ply", diag); }, "'abc' is not a number");
  require_throws_with<dtx::InputError>([&] { dtx::read_mesh(kHostile + "ply-face-count-word.ply", diag); },
                                       "is not an integer");
}

TEST_CASE("hostile PLY: dtx's ASCII reader keeps the file's vertices and order", "[read][hostile]") {
  dtx::Diagnostics diag;
  const dtx::TriMesh m = dtx::read_mesh(kHostile + "ply-ascii-ok.ply", diag);
  REQUIRE(m.V.rows() == 5);
  REQUIRE(m.F.rows() == 3);
  CHECK(m.V.row(4) == Eigen::RowVector3d(2, 2, 0.5));
  CHECK(m.F.row(0) == Eigen::RowVector3i(0, 1, 2));
  CHECK(m.F.row(1) == Eigen::RowVector3i(0, 2, 3));
  CHECK(m.F.row(2) == Eigen::RowVector3i(1, 4, 2));
}

TEST_CASE("hostile OBJ: a byte order mark keeps the first vertex; junk after a number is refused", "[read][hostile]") {
  dtx::Diagnostics diag;
  const dtx::TriMesh bom = dtx::read_mesh(kHostile + "obj-bom.obj", diag);
  REQUIRE(bom.V.rows() == 4);
  CHECK(bom.F.row(1) == Eigen::RowVector3i(0, 2, 3));
  require_throws_with<dtx::InputError>([&] { dtx::read_mesh(kHostile + "obj-vertex-junk.obj", diag); },
                                       "line 3: vertex 2 has a malformed coordinate");
  require_throws_with<dtx::InputError>([&] { dtx::read_mesh(kHostile + "obj-face-junk.obj", diag); }, "line 5");
  const dtx::TriMesh ok = dtx::read_mesh(kHostile + "obj-extensions-ok.obj", diag);
  CHECK(ok.V.rows() == 3);
  CHECK(ok.F.rows() == 2);
  // OFF: the same rule
  const std::string off = dtx_test::write_text("junk.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0,75\n3 0 1 2\n");
  require_throws_with<dtx::InputError>([&] { dtx::read_mesh(off, diag); }, "malformed coordinate");
}

TEST_CASE("hostile glTF: primitive mode -1 and NaN normals are refused", "[read][hostile]") {
  dtx::Diagnostics diag;
  json prim;
  GltfBuilder b = triangle(&prim);
  prim["mode"] = -1;
  b.mesh({prim});
  require_throws_with<dtx::InputError>([&] { dtx::read_asset(b.write("mode-minus-one.gltf"), diag); },
                                       "primitive mode -1");
  GltfBuilder n = triangle(&prim);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  prim["attributes"]["NORMAL"] = n.data(std::vector<float>{0, 0, 1, nan, 0, 1, 0, 0, 1}, kFloat, 3, "VEC3");
  n.mesh({prim});
  require_throws_with<dtx::InputError>([&] { dtx::read_asset(n.write("nan-normal.gltf"), diag); },
                                       "NORMAL of vertex 1 is not finite");
}

TEST_CASE("hostile glTF: a 200 000-node chain is read (cycle check linear), a cycle at its end is found",
          "[read][hostile]") {
  constexpr int kNodes = 200'000;  // quadratic check: 107 s; linear: well under a second
  json prim;
  GltfBuilder b = triangle(&prim);
  b.mesh({prim});  // node 0 holds the mesh, root of the scene
  for (int i = 1; i < kNodes; ++i) b.j["nodes"].push_back({{"children", json::array()}});
  for (int i = 0; i + 1 < kNodes; ++i) b.j["nodes"][std::size_t(i)]["children"] = json::array({i + 1});
  dtx::Diagnostics diag;
  const dtx::Asset a = dtx::read_asset(b.write("deep-chain.gltf"), diag);
  CHECK(a.nodes.size() == std::size_t(kNodes));
  CHECK(a.nodes.back().parent == kNodes - 2);
  // close the chain into a loop below a fresh root: every node has one parent, the loop none reaches a root
  GltfBuilder c = triangle(&prim);
  c.mesh({prim});
  for (int i = 1; i < 1000; ++i) c.j["nodes"].push_back({{"children", json::array({i == 999 ? 1 : i + 1})}});
  require_throws_with<dtx::InputError>([&] { dtx::read_asset(c.write("loop.gltf"), diag); },
                                       "is part of a cycle in the node hierarchy");
}

TEST_CASE("hostile glTF: the memory budget counts vertices x instances x morph targets before decoding",
          "[read][hostile][memory]") {
  // 400 morph targets sharing one accessor of 1 000 vertices: a small file, 400x the decoded data.
  json prim;
  GltfBuilder b;
  std::vector<float> pos(2997, 0.f);  // 999 vertices: whole triangles when not indexed
  for (std::size_t i = 0; i < pos.size(); ++i) pos[i] = float(i % 97);
  const int p = b.data(pos, kFloat, 999, "VEC3");
  prim = {{"attributes", {{"POSITION", p}}}, {"targets", json::array()}};
  for (int t = 0; t < 400; ++t) prim["targets"].push_back({{"POSITION", p}});
  b.mesh({prim});
  const std::string shared_targets = b.write("400-targets.gltf");
  dtx::Diagnostics diag;
  dtx::ReadOptions small;
  small.max_memory = 16.0 * 1024 * 1024;  // the estimate: 999 x 401 x 24 B x 4 = 38 MB
  require_throws_with<dtx::ResourceError>([&] { dtx::read_asset(shared_targets, diag, small); }, "400-targets.gltf");
  require_throws_with<dtx::ResourceError>([&] { dtx::read_asset(shared_targets, diag, small); }, "above the memory budget of 16 MiB");
  try {
    dtx::read_asset(shared_targets, diag, small);
  } catch (const dtx::Error& e) {
    CHECK(int(e.kind()) == 10);  // the resource exit code, not 1 (internal) nor 3
  }
  dtx::ReadOptions roomy;
  roomy.max_memory = 64.0 * 1024 * 1024;
  CHECK_NOTHROW(dtx::read_asset(shared_targets, diag, roomy));

  // Many nodes instancing one mesh (the 250 000 x 408 vertices, ~102 M triangles): refused by
  // the default budget. Here 25 000 nodes x 4 080 vertices, the same product in a tenth of the JSON.
  GltfBuilder inst;
  std::vector<float> grid;
  std::vector<std::uint16_t> tri;
  for (int i = 0; i < 4080; ++i) grid.insert(grid.end(), {float(i % 17), float(i / 17), 0.f});
  for (int i = 0; i + 2 < 4080; ++i) tri.insert(tri.end(), {std::uint16_t(i), std::uint16_t(i + 1), std::uint16_t(i + 2)});
  const int gp = inst.data(grid, kFloat, 4080, "VEC3");
  const int gi = inst.data(tri, kUShort, tri.size(), "SCALAR");
  inst.mesh({{{"attributes", {{"POSITION", gp}}}, {"indices", gi}}});
  for (int i = 1; i < 25'000; ++i) {
    inst.j["nodes"].push_back({{"mesh", 0}});
    inst.j["scenes"][0]["nodes"].push_back(i);
  }
  require_throws_with<dtx::ResourceError>([&] { dtx::read_asset(inst.write("many-instances.gltf"), diag); },
                                          "vertices x instances x morph targets");
}
