// The writer takes every geometric quantity from the Asset (decoded once by
// the reader) and the document only for what the Asset does not hold: edits
// to the Asset's decoded data must show in the output, and a Draco target is
// written from the Asset without being decoded again.
#include <catch2/catch.hpp>

#include <string>

#include "dtx/read.h"
#include "dtx/sample.h"
#include "dtx/write.h"
#include "gltf/gltf_document.h"
#include "js_tools.h"

using namespace dtx;

namespace {

std::string data(const std::string& rel) { return std::string(DTX_TEST_DATA) + "/gltf/" + rel; }

const VertexAttribute& attribute(const Primitive& p, const std::string& name) {
  for (const VertexAttribute& a : p.other_attributes)
    if (a.name == name) return a;
  FAIL("no attribute " << name);
  throw;
}

// One target per selected mesh: the rest pose (all-zero deltas).
OutputContent rest_target(const SceneMesh& scene) {
  OutputContent c;
  c.targets.push_back({"rest", scene.mesh.V});
  return c;
}

}  // namespace

TEST_CASE("write: the output carries the Asset's edited positions, UVs and inverse bind matrices", "[write][asset]") {
  Diagnostics diag;
  Asset asset = read_asset(data("CesiumMan/CesiumMan.glb"), diag);
  REQUIRE(asset.document != nullptr);
  Primitive& prim = asset.meshes.at(0).primitives.at(0);
  // edit the decoded data only (the document still holds the file's values)
  prim.position.col(0).array() += 0.125;
  VertexAttribute& uv = const_cast<VertexAttribute&>(attribute(prim, "TEXCOORD_0"));
  uv.values.col(0).setConstant(0.25);
  uv.values.col(1).setConstant(0.75);
  asset.skins.at(0).inverse_bind_matrices.at(3)(0, 3) += 0.5;
  const Eigen::Matrix4d ibm3 = asset.skins[0].inverse_bind_matrices[3];
  const SceneMesh scene = scene_mesh(asset);

  WriteOptions opt;
  opt.mode = WriteOptions::Mode::Targets;
  opt.keep_target_rig = true;  // the base POSITION is then the stored one, as edited
  const std::string file = test::out_dir() + "/asset_edited.glb";
  write_gltf(file, asset, scene, rest_target(scene), opt, diag);
  test::require_valid(file);

  Diagnostics rd;
  const Asset back = read_asset(file, rd);
  const Primitive& q = back.meshes.at(0).primitives.at(0);
  REQUIRE(q.position.rows() == prim.position.rows());
  CHECK((q.position - prim.position).cwiseAbs().maxCoeff() < 1e-6);
  const VertexAttribute& quv = attribute(q, "TEXCOORD_0");
  CHECK((quv.values.col(0).array() - 0.25).abs().maxCoeff() < 1e-7);
  CHECK((quv.values.col(1).array() - 0.75).abs().maxCoeff() < 1e-7);
  REQUIRE(back.skins.size() == 1);
  CHECK(back.skins[0].inverse_bind_matrices.at(3).isApprox(ibm3, 1e-6));
}

TEST_CASE("write: a Draco target is written from the Asset, without decoding the document again", "[write][asset][draco]") {
  Diagnostics diag;
  Asset asset = read_asset(data("BoxDraco/Box_Draco.glb"), diag);
  REQUIRE(asset.meshes.at(0).primitives.at(0).draco);
  // The reader left the document as parsed: the primitive is still compressed.
  const auto& doc_prim = asset.document->model.meshes.at(0).primitives.at(0);
  CHECK(doc_prim.extensions.count("KHR_draco_mesh_compression") == 1);
  Primitive& prim = asset.meshes[0].primitives[0];
  prim.position *= 2.0;  // an edit the compressed bytes know nothing of
  const SceneMesh scene = scene_mesh(asset);

  OutputContent content;
  content.clips.push_back({"grow", {0.0, 1.0}, {scene.mesh.V, Points(1.5 * scene.mesh.V)}});
  const std::string file = test::out_dir() + "/box_draco_from_asset.glb";
  Diagnostics wd;
  write_gltf(file, asset, scene, content, {}, wd);
  test::require_valid(file);

  Diagnostics rd;
  const Asset back = read_asset(file, rd);
  CHECK(back.extensions_used.empty());
  const Primitive& q = back.meshes.at(0).primitives.at(0);
  CHECK_FALSE(q.draco);
  REQUIRE(q.position.rows() == prim.position.rows());
  CHECK((q.position - prim.position).cwiseAbs().maxCoeff() < 1e-6);
  CHECK(q.triangles == prim.triangles);
  CHECK((q.normal - prim.normal).cwiseAbs().maxCoeff() < 1e-6);
  REQUIRE(q.targets.size() == 2);
}

TEST_CASE("write: a target Asset without a document (as an FBX or OBJ reader makes it)", "[write][asset]") {
  // two triangles, one node under a translated parent, UVs: written from the Asset alone
  Asset asset;
  asset.path = "synthetic";
  asset.format = "obj";
  Primitive p;
  p.position.resize(4, 3);
  p.position << 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0;
  p.triangles.resize(2, 3);
  p.triangles << 0, 1, 2, 0, 2, 3;
  p.attributes = {"POSITION", "TEXCOORD_0"};
  VertexAttribute uv;
  uv.name = "TEXCOORD_0";
  uv.values = p.position.leftCols(2);
  p.other_attributes.push_back(uv);
  Mesh m;
  m.name = "quad";
  m.primitives.push_back(p);
  asset.meshes.push_back(m);
  Node parent, child;
  parent.name = "parent";
  parent.translation = Eigen::Vector3d(0, 0, 2);
  parent.children = {1};
  child.name = "quad";
  child.parent = 0;
  child.mesh = 0;
  asset.nodes = {parent, child};
  asset.roots = {0};
  const SceneMesh scene = scene_mesh(asset);
  CHECK(scene.mesh.V(0, 2) == 2.0);

  OutputContent content;
  Points lifted = scene.mesh.V;
  lifted.col(2).array() += 1.0;
  content.clips.push_back({"lift", {0.0, 1.0}, {scene.mesh.V, lifted}});
  const std::string file = test::out_dir() + "/no_document.glb";
  Diagnostics diag;
  write_gltf(file, asset, scene, content, {}, diag);
  test::require_valid(file);

  Diagnostics rd;
  const Asset back = read_asset(file, rd);
  REQUIRE(back.nodes.size() == 2);
  CHECK(back.nodes[0].translation.isApprox(Eigen::Vector3d(0, 0, 2)));
  const Primitive& q = back.meshes.at(back.nodes[1].mesh).primitives.at(0);
  CHECK(q.position == p.position);
  CHECK(attribute(q, "TEXCOORD_0").values == uv.values);
  CHECK(q.normal.rows() == 4);  // area-weighted normals added for static formats
  REQUIRE(q.targets.size() == 2);
  CHECK(q.targets[1].position.col(2).isApproxToConstant(1.0));  // the parent has no rotation or scale
}
