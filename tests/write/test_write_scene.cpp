// Scene-structure cases no sample asset has: one mesh with several
// primitives (one of them lines) placed by three nodes under a scaled and
// rotated parent, a node with children, and a node left out of the selection.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <filesystem>

#include "dtx/read.h"
#include "dtx/sample.h"
#include "dtx/write.h"
#include "js_tools.h"
#include "gltf/tinygltf.h"

using namespace dtx;

namespace {

int add_data(tinygltf::Model& m, const void* p, std::size_t n, int target) {
  auto& b = m.buffers[0].data;
  while (b.size() % 4) b.push_back(0);
  tinygltf::BufferView bv;
  bv.buffer = 0;
  bv.byteOffset = b.size();
  bv.byteLength = n;
  bv.target = target;
  b.insert(b.end(), static_cast<const unsigned char*>(p), static_cast<const unsigned char*>(p) + n);
  m.bufferViews.push_back(bv);
  return int(m.bufferViews.size()) - 1;
}

int add_accessor(tinygltf::Model& m, const std::vector<float>& v, int type, int comps, bool minmax) {
  tinygltf::Accessor a;
  a.bufferView = add_data(m, v.data(), v.size() * 4, TINYGLTF_TARGET_ARRAY_BUFFER);
  a.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
  a.type = type;
  a.count = v.size() / comps;
  if (minmax) {
    a.minValues.assign(comps, 1e30);
    a.maxValues.assign(comps, -1e30);
    for (std::size_t i = 0; i < v.size(); ++i) {
      a.minValues[i % comps] = std::min(a.minValues[i % comps], double(v[i]));
      a.maxValues[i % comps] = std::max(a.maxValues[i % comps], double(v[i]));
    }
  }
  m.accessors.push_back(a);
  return int(m.accessors.size()) - 1;
}

tinygltf::Primitive grid(tinygltf::Model& m, int n, float x0, int material) {
  std::vector<float> pos, nrm, uv;
  std::vector<uint16_t> idx;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      pos.insert(pos.end(), {x0 + float(i) / n, float(j) / n, 0.f});
      nrm.insert(nrm.end(), {0.f, 0.f, 1.f});
      uv.insert(uv.end(), {float(i) / n, float(j) / n});
    }
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const uint16_t a = uint16_t(j * (n + 1) + i), b = uint16_t(a + 1), c = uint16_t(a + n + 1), d = uint16_t(c + 1);
      idx.insert(idx.end(), {a, b, d, a, d, c});
    }
  tinygltf::Primitive p;
  p.mode = TINYGLTF_MODE_TRIANGLES;
  p.material = material;
  p.attributes["POSITION"] = add_accessor(m, pos, TINYGLTF_TYPE_VEC3, 3, true);
  p.attributes["NORMAL"] = add_accessor(m, nrm, TINYGLTF_TYPE_VEC3, 3, false);
  p.attributes["TEXCOORD_0"] = add_accessor(m, uv, TINYGLTF_TYPE_VEC2, 2, false);
  tinygltf::Accessor a;
  a.bufferView = add_data(m, idx.data(), idx.size() * 2, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
  a.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT;
  a.type = TINYGLTF_TYPE_SCALAR;
  a.count = idx.size();
  m.accessors.push_back(a);
  p.indices = int(m.accessors.size()) - 1;
  return p;
}

std::string make_scene() {
  tinygltf::Model m;
  m.asset.version = "2.0";
  m.buffers.resize(1);
  for (int k = 0; k < 2; ++k) {
    tinygltf::Material mat;
    mat.name = "mat" + std::to_string(k);
    mat.pbrMetallicRoughness.baseColorFactor = {1.0, k ? 0.2 : 1.0, 0.2, 1.0};
    m.materials.push_back(mat);
  }
  tinygltf::Mesh mesh;
  mesh.name = "sheet";
  mesh.primitives.push_back(grid(m, 6, 0.f, 0));
  mesh.primitives.push_back(grid(m, 4, 1.5f, 1));
  tinygltf::Primitive lines;
  lines.mode = TINYGLTF_MODE_LINE;
  lines.attributes["POSITION"] = add_accessor(m, {0.f, 0.f, 0.f, 0.f, 1.f, 0.f}, TINYGLTF_TYPE_VEC3, 3, true);
  mesh.primitives.push_back(lines);
  m.meshes.push_back(mesh);
  auto node = [&](const std::string& name, int mesh_index) {
    tinygltf::Node n;
    n.name = name;
    n.mesh = mesh_index;
    m.nodes.push_back(n);
    return int(m.nodes.size()) - 1;
  };
  const int root = node("root", -1), a = node("a", 0), b = node("b", 0), tip = node("tip", -1), c = node("c", 0);
  m.nodes[root].rotation = {0.0, 0.0, std::sin(M_PI / 12), std::cos(M_PI / 12)};
  m.nodes[root].scale = {2.0, 2.0, 2.0};
  m.nodes[root].translation = {1.0, 2.0, 3.0};
  m.nodes[root].children = {a, b};
  m.nodes[a].translation = {0.0, 0.0, 1.0};
  m.nodes[b].translation = {0.0, 3.0, 0.0};
  m.nodes[b].scale = {1.0, 0.5, 1.0};
  m.nodes[b].children = {tip};
  m.nodes[tip].translation = {0.0, 1.0, 0.0};
  m.nodes[c].translation = {-5.0, 0.0, 0.0};
  tinygltf::Scene scene;
  scene.nodes = {root, c};
  m.scenes.push_back(scene);
  m.defaultScene = 0;
  const std::string path = test::out_dir() + "/scene_source.gltf";
  tinygltf::TinyGLTF io;
  REQUIRE(io.WriteGltfSceneToFile(&m, path, false, true, true, false));
  return path;
}

}  // namespace

TEST_CASE("Shared mesh, several primitives, node with children: each node gets its own morphed mesh",
          "[write][scene]") {
  const std::string src = make_scene();
  test::require_valid(src);
  Diagnostics diag;
  const Asset asset = read_asset(src, diag);
  MeshSelection sel;
  sel.nodes = {"a", "b"};
  const SceneMesh scene = scene_mesh(asset, sel);
  REQUIRE(scene.instances.size() == 4);  // two triangle primitives per selected node
  const Points& V = scene.mesh.V;
  const double d = bbox_diagonal(V);
  OutputContent content;
  OutputClip clip;
  clip.name = "wave";
  for (int f = 0; f < 6; ++f) {
    Points P = V;
    for (Eigen::Index v = 0; v < V.rows(); ++v) P(v, 2) += 0.1 * d * std::sin(f * 0.7 + 4.0 * V(v, 0) / d);
    clip.times.push_back(0.1 * f);
    clip.frames.push_back(P);
  }
  content.clips.push_back(clip);

  for (bool quantize : {false, true}) {
    INFO("quantize " << quantize);
    WriteOptions opt;
    opt.quantize = quantize;
    const std::string file = test::out_dir() + (quantize ? "/scene_quantized.glb" : "/scene_frames.glb");
    Diagnostics wd;
    const WriteStats stats = write_gltf(file, asset, scene, content, opt, wd);
    test::require_valid(file);
    // a and b got different meshes; c keeps the original, without targets
    REQUIRE(stats.instance_meshes.size() == 4);
    CHECK(stats.instance_meshes[0] == stats.instance_meshes[1]);
    CHECK(stats.instance_meshes[0] != stats.instance_meshes[2]);
    Diagnostics rd;
    const Asset back = read_asset(file, rd);
    int c = -1;
    for (std::size_t i = 0; i < back.nodes.size(); ++i)
      if (back.nodes[i].name == "c") c = int(i);
    REQUIRE(c >= 0);
    REQUIRE(back.nodes[c].mesh >= 0);
    CHECK(back.meshes[back.nodes[c].mesh].primitives[0].targets.empty());
    for (int i : {0, 2}) {
      const Mesh& m = back.meshes[stats.instance_meshes[i]];
      REQUIRE(m.primitives.size() == 3);
      for (const Primitive& p : m.primitives) CHECK(p.targets.size() == 6);  // lines too, all zero
    }
    // b has a child: with quantization its mesh moved to a new child node
    if (quantize) CHECK(back.nodes[stats.instance_nodes[2]].name == "b_quantized");
    double step = 0;
    for (const Points& f : clip.frames) step = std::max(step, (f - V).cwiseAbs().maxCoeff());
    const nlohmann::json check = test::morph_check(file, 0, {0.0, 0.2, 0.35, 0.5});
    const std::vector<std::pair<std::size_t, int>> expect = {{0, 0}, {1, 2}, {2, -1}, {3, 5}};
    for (auto [ti, f] : expect) {
      Points want = f >= 0 ? clip.frames[f] : Points(0.5 * (clip.frames[3] + clip.frames[4]));
      const auto& meshes = check["meshes"];
      const auto& flat = check["frames"][ti];
      double worst = 0;
      for (std::size_t i = 0; i < scene.instances.size(); ++i) {
        std::size_t off = 0;
        bool found = false;
        for (const auto& m : meshes) {
          if (m["node"] == stats.instance_nodes[i] && m["primitive"] == scene.instances[i].primitive) {
            for (int v = 0; v < scene.instances[i].vertex_count; ++v)
              for (int k = 0; k < 3; ++k)
                worst = std::max(worst, std::abs(flat[(off + v) * 3 + k].get<double>() -
                                                 want(scene.instances[i].first_vertex + v, k)));
            found = true;
          }
          off += m["vertices"].get<std::size_t>();
        }
        CHECK(found);
      }
      INFO("time index " << ti);
      CHECK(worst <= 1e-5 * d + (quantize ? 8 * step / 32767.0 : 0.0));
    }
  }
}
