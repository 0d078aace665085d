// The real glTF sample assets in tests/data (DTX_TEST_DATA), with facts taken from
// their JSON (accessor counts, min/max, skins, animation samplers).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <thread>

#include "dtx/error.h"
#include "dtx/read.h"
#include "read/gltf_builder.h"
#include "gltf/gltf_document.h"

namespace {

std::string gltf(const std::string& rel) { return std::string(DTX_TEST_DATA) + "/gltf/" + rel; }

using Attrs = std::vector<std::string>;

void check_primitive(const dtx::Primitive& p, long nv, long nf, const Attrs& attrs, std::size_t targets) {
  CHECK(p.position.rows() == nv);
  CHECK(p.triangles.rows() == nf);
  CHECK(p.attributes == attrs);
  CHECK(p.targets.size() == targets);
  REQUIRE(p.triangles.size() > 0);
  CHECK(p.triangles.minCoeff() >= 0);
  CHECK(p.triangles.maxCoeff() < nv);
  if (p.normal.size()) CHECK(p.normal.rows() == nv);
  if (p.joints.size()) {
    CHECK(p.joints.rows() == nv);
    CHECK(p.weights.rows() == nv);
    CHECK(((p.weights.rowwise().sum().array() - 1.0).abs() < 1e-12).all());
  }
}

std::size_t count_warnings(const dtx::Diagnostics& d, const std::string& s) {
  auto w = d.warnings();
  return std::size_t(std::count_if(w.begin(), w.end(), [&](const std::string& m) { return m.find(s) != std::string::npos; }));
}

}  // namespace

TEST_CASE("gltf: AnimatedMorphCube", "[read][gltf]") {
  dtx::Diagnostics diag;
  dtx::Asset a = dtx::read_asset(gltf("AnimatedMorphCube/AnimatedMorphCube.gltf"), diag);
  CHECK(a.format == "gltf");
  REQUIRE(a.meshes.size() == 1);
  REQUIRE(a.meshes[0].primitives.size() == 1);
  const dtx::Primitive& p = a.meshes[0].primitives[0];
  check_primitive(p, 24, 12, {"NORMAL", "POSITION", "TANGENT"}, 2);
  CHECK(p.tangent.rows() == 24);
  CHECK(a.meshes[0].weights == std::vector<double>{0.0, 0.0});
  CHECK(p.targets[0].position.rows() == 24);
  CHECK(p.targets[0].normal.rows() == 24);
  CHECK(p.targets[0].tangent.rows() == 24);
  // accessor 4 (target 0 POSITION) max y 0.01893253
  CHECK(p.targets[0].position.col(1).maxCoeff() == Approx(0.01893253).epsilon(1e-6));
  CHECK(p.targets[1].position.col(1).maxCoeff() == Approx(0.0198908355).epsilon(1e-6));
  REQUIRE(a.nodes.size() == 1);
  CHECK(a.nodes[0].scale.isApprox(Eigen::Vector3d(100, 100, 100)));
  CHECK(a.nodes[0].rotation.coeffs().isApprox(Eigen::Vector4d(0.0, 0.7071067, -0.7071068, 0.0)));
  REQUIRE(a.animations.size() == 1);
  const dtx::Animation& an = a.animations[0];
  CHECK(an.name == "Square");
  REQUIRE(an.channels.size() == 1);
  CHECK(an.channels[0].path == dtx::AnimPath::Weights);
  CHECK(an.channels[0].input.size() == 127);
  CHECK(an.channels[0].output.rows() == 127);
  CHECK(an.channels[0].output.cols() == 2);
  CHECK(an.end() == Approx(4.19999743));
  CHECK(an.start() == 0.0);
  CHECK(a.document != nullptr);
  CHECK(diag.warnings().empty());
}

TEST_CASE("gltf: SparseMorphCube (sparse morph target, targetNames)", "[read][gltf]") {
  dtx::Diagnostics diag;
  dtx::Asset a = dtx::read_asset(gltf("SparseMorphCube/singleBlendshapeCube_sparse.glb"), diag);
  CHECK(a.format == "glb");
  const dtx::Primitive& p = a.meshes.at(0).primitives.at(0);
  check_primitive(p, 24, 12, {"NORMAL", "POSITION", "TEXCOORD_0"}, 1);
  CHECK(a.meshes[0].target_names == std::vector<std::string>{"blendShape1.pCube2"});
  CHECK(p.targets[0].name == "blendShape1.pCube2");
  // 12 of 24 displacements are set by the sparse accessor; min 0, max x 0.015.
  const Eigen::MatrixX3d& d = p.targets[0].position;
  CHECK(d.col(0).maxCoeff() == Approx(0.015).epsilon(1e-6));
  CHECK(d.minCoeff() == 0.0);
  CHECK(d.col(1).cwiseAbs().maxCoeff() == 0.0);
  CHECK((d.rowwise().norm().array() > 0).count() <= 12);
  CHECK((d.rowwise().norm().array() > 0).count() >= 1);
  REQUIRE(a.nodes.size() == 2);
  CHECK(a.roots == std::vector<int>{0});
  CHECK(a.nodes[1].parent == 0);
  REQUIRE(a.animations.size() == 1);
  CHECK(a.animations[0].channels.at(0).input.size() == 1);
  CHECK(a.animations[0].channels[0].output.cols() == 1);
}

TEST_CASE("gltf: SimpleSparseAccessor decodes sparse base positions", "[read][gltf][sparse]") {
  dtx::Diagnostics diag;
  dtx::Asset a = dtx::read_asset(gltf("SimpleSparseAccessor/SimpleSparseAccessor.gltf"), diag);
  const dtx::Primitive& p = a.meshes.at(0).primitives.at(0);
  check_primitive(p, 14, 12, {"POSITION"}, 0);
  // Base: a 7x2 grid (x = 0..6, y = 0/1); sparse indices 8, 10, 12 move to (1,2), (3,3), (5,4).
  for (int i = 0; i < 14; ++i) {
    Eigen::RowVector3d expected(i % 7, i / 7, 0);
    if (i == 8) expected << 1, 2, 0;
    if (i == 10) expected << 3, 3, 0;
    if (i == 12) expected << 5, 4, 0;
    INFO("vertex " << i);
    CHECK(p.position.row(i) == expected);
  }
}

TEST_CASE("gltf: SimpleSkin (embedded buffers, 2 joints, rotation animation)", "[read][gltf][skin]") {
  dtx::Diagnostics diag;
  dtx::Asset a = dtx::read_asset(gltf("SimpleSkin/simple_skin.gltf"), diag);
  const dtx::Primitive& p = a.meshes.at(0).primitives.at(0);
  check_primitive(p, 10, 8, {"JOINTS_0", "POSITION", "WEIGHTS_0"}, 0);
  CHECK(p.joints.cols() == 4);
  REQUIRE(a.skins.size() == 1);
  CHECK(a.skins[0].joints == std::vector<int>{1, 2});
  REQUIRE(a.skins[0].inverse_bind_matrices.size() == 2);
  Eigen::Matrix4d ibm = Eigen::Matrix4d::Identity();
  ibm(0, 3) = -0.5;
  ibm(1, 3) = -1.0;
  CHECK(a.skins[0].inverse_bind_matrices[0].isApprox(ibm));
  REQUIRE(a.nodes.size() == 3);
  CHECK(a.nodes[0].skin == 0);
  CHECK(a.nodes[2].parent == 1);
  CHECK(a.nodes[1].translation == Eigen::Vector3d(0, 1, 0));
  CHECK(a.roots == std::vector<int>{0});
  REQUIRE(a.animations.size() == 1);
  const dtx::Channel& c = a.animations[0].channels.at(0);
  CHECK(c.node == 2);
  CHECK(c.path == dtx::AnimPath::Rotation);
  CHECK(c.input.size() == 12);
  CHECK(c.output.rows() == 12);
  CHECK(c.output.cols() == 4);
  CHECK(a.animations[0].end() == Approx(5.5));
  CHECK(diag.warnings().empty());
}

TEST_CASE("gltf: CesiumMan in all three forms", "[read][gltf][skin][draco]") {
  const Attrs attrs = {"JOINTS_0", "NORMAL", "POSITION", "TEXCOORD_0", "WEIGHTS_0"};
  for (const char* name : {"CesiumMan/CesiumMan.gltf", "CesiumMan/CesiumMan.glb", "CesiumMan/CesiumMan_draco.glb"}) {
    INFO(name);
    dtx::Diagnostics diag;
    dtx::Asset a = dtx::read_asset(gltf(name), diag);
    const bool draco = std::string(name).find("draco") != std::string::npos;
    const dtx::Primitive& p = a.meshes.at(0).primitives.at(0);
    check_primitive(p, draco ? 3572 : 3273, 4672, attrs, 0);
    CHECK(p.draco == draco);
    CHECK(p.joints.cols() == 4);
    CHECK(p.joints.maxCoeff() <= 18);
    CHECK(a.meshes[0].name == "Cesium_Man");
    CHECK(a.nodes.size() == 22);
    REQUIRE(a.skins.size() == 1);
    CHECK(a.skins[0].joints.size() == 19);
    CHECK(a.skins[0].skeleton == 2);
    REQUIRE(a.animations.size() == 1);
    CHECK(a.animations[0].channels.size() == 57);
    CHECK(a.animations[0].end() == Approx(2.0));
    for (const dtx::Channel& c : a.animations[0].channels) CHECK(c.input.size() == 49);
    CHECK(a.roots.size() == 1);
    CHECK(a.nodes[std::size_t(a.roots[0])].matrix.has_value());
    // The sample's weights are not normalized: one warning for the primitive.
    CHECK(count_warnings(diag, "did not sum to 1") == 1);
    CHECK(diag.warnings().size() == 1);
    if (!draco) CHECK(count_warnings(diag, "210 of 3273 vertices") == 1);
    // POSITION accessor min/max from the file.
    CHECK(p.position.col(2).maxCoeff() == Approx(1.5065499544143677).epsilon(1e-6));
    // The document is kept as parsed (Draco still compressed): only the Asset is decoded.
    const auto& model = a.document->model;
    CHECK(model.extensionsUsed == a.extensions_used);
    CHECK(model.extensionsRequired.empty() == !draco);
    CHECK(model.images.size() == 1);
    if (std::string(name).find(".gltf") != std::string::npos) {
      CHECK(model.images[0].uri == "CesiumMan.jpg");
    } else {
      CHECK(model.images[0].bufferView == (draco ? 60 : 8));
      CHECK(model.images[0].mimeType == "image/jpeg");
    }
    CHECK(!a.document->base_dir.empty());
  }
}

TEST_CASE("gltf: Draco CesiumMan matches the uncompressed one within quantization", "[read][gltf][draco]") {
  dtx::Diagnostics diag;
  dtx::Asset plain = dtx::read_asset(gltf("CesiumMan/CesiumMan.glb"), diag);
  dtx::Asset draco = dtx::read_asset(gltf("CesiumMan/CesiumMan_draco.glb"), diag);
  const Eigen::MatrixX3d& P = plain.meshes[0].primitives[0].position;
  const Eigen::MatrixX3d& D = draco.meshes[0].primitives[0].position;
  const double extent = (P.colwise().maxCoeff() - P.colwise().minCoeff()).maxCoeff();
  // draco_transcoder's default 11-bit position quantization: a step of extent/2047.
  const double tol = 2.0 * extent / 2047.0;
  CHECK((P.colwise().minCoeff() - D.colwise().minCoeff()).cwiseAbs().maxCoeff() < tol);
  CHECK((P.colwise().maxCoeff() - D.colwise().maxCoeff()).cwiseAbs().maxCoeff() < tol);
  // Every decoded vertex lies near some original vertex (the encoder split seams, it did not move points).
  double worst = 0;
  for (Eigen::Index i = 0; i < D.rows(); i += 7) {
    const double d = (P.rowwise() - D.row(i)).rowwise().squaredNorm().minCoeff();
    worst = std::max(worst, std::sqrt(d));
  }
  CHECK(worst < tol);
  // The same skeleton (the transcoder renumbered the nodes, not the joints' order).
  REQUIRE(draco.skins[0].joints.size() == plain.skins[0].joints.size());
  for (std::size_t j = 0; j < plain.skins[0].joints.size(); ++j)
    CHECK(draco.skins[0].inverse_bind_matrices[j].isApprox(plain.skins[0].inverse_bind_matrices[j], 1e-6));
  // Normals decoded: unit length within Draco's normal quantization.
  const Eigen::MatrixX3d& N = draco.meshes[0].primitives[0].normal;
  CHECK((N.rowwise().norm().array() - 1.0).abs().maxCoeff() < 0.01);
}

TEST_CASE("gltf: Box_Draco", "[read][gltf][draco]") {
  dtx::Diagnostics diag;
  dtx::Asset a = dtx::read_asset(gltf("BoxDraco/Box_Draco.glb"), diag);
  const dtx::Primitive& p = a.meshes.at(0).primitives.at(0);
  check_primitive(p, 24, 12, {"NORMAL", "POSITION"}, 0);
  CHECK(p.draco);
  CHECK(p.position.colwise().minCoeff().isApprox(Eigen::RowVector3d(-0.5, -0.5, -0.5), 1e-3));
  CHECK(p.position.colwise().maxCoeff().isApprox(Eigen::RowVector3d(0.5, 0.5, 0.5), 1e-3));
  CHECK(a.extensions_used == std::vector<std::string>{"KHR_draco_mesh_compression"});
  REQUIRE(a.nodes.size() == 2);
  CHECK(a.nodes[0].matrix.has_value());
  // Stored column-major [1,0,0,0, 0,0,-1,0, 0,1,0,0, 0,0,0,1]: column 1 is (0,0,-1).
  CHECK((*a.nodes[0].matrix)(2, 1) == -1.0);
  CHECK((*a.nodes[0].matrix)(1, 2) == 1.0);
  CHECK(a.nodes[1].parent == 0);
  CHECK(diag.warnings().empty());
  // The document is left as parsed: the primitive still compressed, nothing
  // decoded written back into it (the Asset holds the decoded data).
  const auto& model = a.document->model;
  CHECK(model.extensionsUsed == std::vector<std::string>{"KHR_draco_mesh_compression"});
  const auto& prim = model.meshes[0].primitives[0];
  CHECK(prim.extensions.count("KHR_draco_mesh_compression") == 1);
  for (const auto& [name, acc] : prim.attributes) CHECK(model.accessors[std::size_t(acc)].bufferView < 0);
  CHECK(p.formats.at("POSITION").component == dtx::ComponentType::Float);
  CHECK(p.formats.at("NORMAL").component == dtx::ComponentType::Float);
  CHECK(p.other_attributes.empty());
}

TEST_CASE("gltf: the document, untouched by the reader, round-trips through tinygltf's writer", "[read][gltf][draco]") {
  for (const char* name : {"CesiumMan/CesiumMan_draco.glb", "BoxDraco/Box_Draco.glb"}) {
    INFO(name);
    dtx::Diagnostics diag;
    dtx::Asset a = dtx::read_asset(gltf(name), diag);
    tinygltf::Model model = a.document->model;
    tinygltf::TinyGLTF writer;
    const std::string out = dtx_test::temp_dir() + "/roundtrip_" + std::filesystem::path(name).filename().string();
    REQUIRE(writer.WriteGltfSceneToFile(&model, out, false, true, false, true));
    dtx::Asset b = dtx::read_asset(out, diag);
    const dtx::Primitive& p = a.meshes[0].primitives[0];
    const dtx::Primitive& q = b.meshes[0].primitives[0];
    CHECK(q.draco);
    CHECK(q.position == p.position);
    CHECK(q.triangles == p.triangles);
    CHECK(q.normal == p.normal);
    CHECK(q.attributes == p.attributes);
    CHECK(b.nodes.size() == a.nodes.size());
  }
}

TEST_CASE("gltf: every glTF and Sumner file in tests/data reads", "[read][gltf]") {
  // Only the folders checked in detail above: tests/data also holds inputs that are meant to fail.
  namespace fs = std::filesystem;
  for (const auto& [folder, expected] : {std::pair<std::string, std::size_t>{"gltf", 9}, {"sumner", 13}}) {
    std::size_t files = 0;
    for (const auto& e : fs::recursive_directory_iterator(std::string(DTX_TEST_DATA) + "/" + folder)) {
      const std::string ext = e.path().extension().string();
      if (ext != ".gltf" && ext != ".glb" && ext != ".obj") continue;
      INFO(e.path().string());
      dtx::Diagnostics diag;
      dtx::Asset a = dtx::read_asset(e.path().string(), diag);
      CHECK_FALSE(a.meshes.empty());
      CHECK_FALSE(a.roots.empty());
      ++files;
    }
    INFO(folder);
    // gltf: 8 glTF/GLB files and CesiumMan's remesh (OBJ); sumner: the horse, its ten poses, the camel
    // and the decimated horse
    CHECK(files == expected);
  }
}

TEST_CASE("read: concurrent reads give the same results as sequential ones", "[read][threads]") {
  const std::vector<std::string> files = {gltf("CesiumMan/CesiumMan_draco.glb"), gltf("SimpleSkin/simple_skin.gltf"),
                                          std::string(DTX_TEST_DATA) + "/sumner/horse-reference.obj",
                                          dtx_test::write_text("threads.ply",
                                                               "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                                                               "property float y\nproperty float z\nelement face 1\n"
                                                               "property list uchar int vertex_indices\nend_header\n"
                                                               "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")};
  std::vector<Eigen::MatrixX3d> expected;
  for (const std::string& f : files) {
    dtx::Diagnostics diag;
    expected.push_back(dtx::read_asset(f, diag).meshes.at(0).primitives.at(0).position);
  }
  std::vector<std::thread> threads;
  std::vector<int> mismatches(8, 0);
  for (int t = 0; t < 8; ++t)
    threads.emplace_back([&, t] {
      for (int r = 0; r < 3; ++r)
        for (std::size_t i = 0; i < files.size(); ++i) {
          dtx::Diagnostics diag;
          if (dtx::read_asset(files[(i + std::size_t(t)) % files.size()], diag).meshes.at(0).primitives.at(0).position !=
              expected[(i + std::size_t(t)) % files.size()])
            ++mismatches[std::size_t(t)];
        }
    });
  for (auto& th : threads) th.join();
  for (int m : mismatches) CHECK(m == 0);
}
