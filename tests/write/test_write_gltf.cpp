#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "dtx/atomic_file.h"
#include "dtx/error.h"
#include "dtx/read.h"
#include "dtx/sample.h"
#include "dtx/write.h"
#include "js_tools.h"
#include "gltf/tinygltf.h"

using namespace dtx;
namespace fs = std::filesystem;

namespace {

std::string gltf_asset(const std::string& rel) { return std::string(DTX_TEST_DATA) + "/gltf/" + rel; }

struct Loaded {
  Asset asset;
  SceneMesh scene;
};

tinygltf::Model load_model(const std::string& path) {
  tinygltf::TinyGLTF io;
  io.SetImageLoader([](tinygltf::Image*, const int, std::string*, std::string*, int, int, const unsigned char*, int,
                       void*) { return true; },
                    nullptr);
  tinygltf::Model m;
  std::string err, warn;
  const bool ok = path.size() > 4 && path.substr(path.size() - 4) == ".glb"
                      ? io.LoadBinaryFromFile(&m, &err, &warn, path)
                      : io.LoadASCIIFromFile(&m, &err, &warn, path);
  INFO(err);
  REQUIRE(ok);
  return m;
}

Loaded load(const std::string& path) {
  Diagnostics diag;
  Loaded l;
  l.asset = read_asset(path, diag);
  l.scene = scene_mesh(l.asset);
  return l;
}

// Worst distance between three.js's morphed positions at time index ti and
// the expected SceneMesh positions, over every instance.
double worst_distance(const nlohmann::json& check, std::size_t ti, const SceneMesh& scene, const WriteStats& stats,
                      const Points& expected) {
  const auto& meshes = check["meshes"];
  const auto& flat = check["frames"][ti];
  double worst = 0;
  for (std::size_t i = 0; i < scene.instances.size(); ++i) {
    const Instance& inst = scene.instances[i];
    std::size_t offset = 0;
    bool found = false;
    for (const auto& m : meshes) {
      const std::size_t n = m["vertices"].get<std::size_t>();
      if (m["node"].is_number() && m["node"].get<int>() == stats.instance_nodes[i] &&
          m["mesh"].get<int>() == stats.instance_meshes[i] && m["primitive"].get<int>() == inst.primitive) {
        REQUIRE(int(n) == inst.vertex_count);
        for (int v = 0; v < inst.vertex_count; ++v)
          for (int c = 0; c < 3; ++c)
            worst = std::max(worst, std::abs(flat[(offset + v) * 3 + c].get<double>() -
                                             expected(inst.first_vertex + v, c)));
        found = true;
        break;
      }
      offset += n;
    }
    INFO("instance " << i << " (output node " << stats.instance_nodes[i] << ")");
    REQUIRE(found);
  }
  return worst;
}

// A skinned walk as frames: the asset's own animation 0 sampled at its keys.
OutputContent own_clips(const Loaded& l, int max_frames = 0) {
  Diagnostics diag;
  OutputContent c;
  for (Clip& clip : sample_animations(l.asset, l.scene, {0}, {}, diag)) {
    OutputClip oc;
    oc.name = clip.name;
    const std::size_t n = max_frames > 0 ? std::min<std::size_t>(max_frames, clip.times.size()) : clip.times.size();
    oc.times.assign(clip.times.begin(), clip.times.begin() + n);
    oc.frames.assign(clip.frames.begin(), clip.frames.begin() + n);
    c.clips.push_back(std::move(oc));
  }
  return c;
}

// Targets mode content from the asset's own morph targets and weights animations.
OutputContent own_targets(const Loaded& l) {
  OutputContent c;
  const Instance& inst = l.scene.instances.front();
  const Mesh& mesh = l.asset.meshes[inst.mesh];
  const std::size_t n = mesh.primitives.front().targets.size();
  for (std::size_t k = 0; k < n; ++k) {
    std::vector<double> w(n, 0.0);
    w[k] = 1.0;
    const std::string name = k < mesh.target_names.size() ? mesh.target_names[k] : "t" + std::to_string(k);
    c.targets.push_back({name, pose_with_weights(l.asset, l.scene, {{inst.mesh, w}})});
  }
  for (const Animation& a : l.asset.animations) c.animations.push_back(a);
  return c;
}

// write -> read: dtx's own reader and sampler play the written clips back
// onto the frames (instances matched through the output node indices).
void check_frames_with_dtx(const std::string& file, const Loaded& l, const OutputContent& content,
                           const WriteStats& stats, double tolerance) {
  Diagnostics d;
  const Asset back = read_asset(file, d);
  const SceneMesh scene = scene_mesh(back);
  REQUIRE(back.animations.size() == content.clips.size());
  std::vector<int> all(back.animations.size());
  for (std::size_t a = 0; a < all.size(); ++a) all[a] = int(a);
  const std::vector<Clip> clips = sample_animations(back, scene, all, {}, d);
  REQUIRE(clips.size() == content.clips.size());
  for (std::size_t a = 0; a < clips.size(); ++a) {
    REQUIRE(clips[a].times.size() == content.clips[a].times.size());
    double worst = 0;
    for (std::size_t f = 0; f < clips[a].frames.size(); ++f)
      for (std::size_t i = 0; i < l.scene.instances.size(); ++i) {
        const Instance& want = l.scene.instances[i];
        const Instance* got = nullptr;
        for (const Instance& in : scene.instances)
          if (in.node == stats.instance_nodes[i] && in.primitive == want.primitive) got = &in;
        REQUIRE(got);
        REQUIRE(got->vertex_count == want.vertex_count);
        worst = std::max(worst, (clips[a].frames[f].middleRows(got->first_vertex, got->vertex_count) -
                                 content.clips[a].frames[f].middleRows(want.first_vertex, want.vertex_count))
                                    .cwiseAbs()
                                    .maxCoeff());
      }
    INFO(file << " clip " << content.clips[a].name << " read back by dtx");
    CHECK(worst <= tolerance);
  }
}

void check_frames_with_three(const std::string& file, const Loaded& l, const OutputContent& content,
                             const WriteStats& stats, double tolerance) {
  check_frames_with_dtx(file, l, content, stats, tolerance);
  for (std::size_t a = 0; a < content.clips.size(); ++a) {
    const OutputClip& clip = content.clips[a];
    std::vector<std::size_t> picks = {0, clip.times.size() / 3, clip.times.size() / 2, clip.times.size() - 1};
    std::vector<double> times;
    for (std::size_t p : picks) times.push_back(clip.times[p]);
    const nlohmann::json check = test::morph_check(file, int(a), times);
    for (std::size_t i = 0; i < picks.size(); ++i) {
      INFO(file << " clip " << clip.name << " frame " << picks[i]);
      CHECK(worst_distance(check, i, l.scene, stats, clip.frames[picks[i]]) <= tolerance);
    }
  }
}

}  // namespace

TEST_CASE("AnimatedMorphCube: targets mode keeps targets, names and the weights animation", "[write][gltf]") {
  const Loaded l = load(gltf_asset("AnimatedMorphCube/AnimatedMorphCube.gltf"));
  OutputContent content = own_targets(l);
  REQUIRE(content.targets.size() == 2);
  WriteOptions opt;
  opt.mode = WriteOptions::Mode::Targets;
  const double diag = bbox_diagonal(l.scene.mesh.V);
  for (const char* ext : {".glb", ".gltf"}) {
    const std::string file = test::out_dir() + "/morph_cube_targets" + ext;
    Diagnostics d;
    const WriteStats stats = write_gltf(file, l.asset, l.scene, content, opt, d);
    CHECK(stats.morph_targets == 2);
    CHECK(stats.bytes == fs::file_size(file) + (std::string(ext) == ".gltf"
                                                    ? fs::file_size(test::out_dir() + "/morph_cube_targets.bin")
                                                    : 0));
    test::require_valid(file);

    // three.js plays the copied animation like dtx samples the source
    Diagnostics sd;
    const std::vector<Clip> src = sample_animations(l.asset, l.scene, {0}, {}, sd);
    std::vector<std::size_t> picks = {0, 20, 63, 100, src[0].times.size() - 1};
    std::vector<double> times;
    for (std::size_t p : picks) times.push_back(src[0].times[p]);
    const nlohmann::json check = test::morph_check(file, 0, times);
    for (std::size_t i = 0; i < picks.size(); ++i)
      CHECK(worst_distance(check, i, l.scene, stats, src[0].frames[picks[i]]) <= 1e-5 * diag);

    // write -> read round trip
    Diagnostics rd;
    const Asset back = read_asset(file, rd);
    REQUIRE(back.meshes.size() == l.asset.meshes.size());
    const Primitive& p0 = l.asset.meshes[0].primitives[0];
    const Primitive& p1 = back.meshes[0].primitives[0];
    REQUIRE(p1.targets.size() == 2);
    CHECK(back.meshes[0].target_names == std::vector<std::string>{content.targets[0].name, content.targets[1].name});
    CHECK(p1.position.isApprox(p0.position, 1e-7));
    CHECK(p1.triangles == p0.triangles);
    for (int k = 0; k < 2; ++k) {
      CHECK((p1.targets[k].position - p0.targets[k].position).cwiseAbs().maxCoeff() <= 1e-6 * diag);
      REQUIRE(p1.targets[k].normal.rows() == p0.position.rows());
      REQUIRE(p1.targets[k].tangent.rows() == p0.position.rows());
    }
    REQUIRE(back.animations.size() == 1);
    CHECK(back.animations[0].name == l.asset.animations[0].name);
    CHECK(back.extensions_used.empty());
    REQUIRE(back.animations[0].channels.size() == 1);
    const Channel& c0 = l.asset.animations[0].channels[0];
    const Channel& c1 = back.animations[0].channels[0];
    CHECK(c1.path == AnimPath::Weights);
    CHECK(c1.interpolation == c0.interpolation);
    CHECK(c1.input.size() == c0.input.size());
    CHECK((c1.output - c0.output).cwiseAbs().maxCoeff() < 1e-6);
  }
}

TEST_CASE("AnimatedMorphCube: quantized targets play back within the int16 step", "[write][gltf]") {
  const Loaded l = load(gltf_asset("AnimatedMorphCube/AnimatedMorphCube.gltf"));
  const OutputContent content = own_targets(l);
  WriteOptions opt;
  opt.mode = WriteOptions::Mode::Targets;
  opt.quantize = true;
  const std::string file = test::out_dir() + "/morph_cube_quantized.gltf";
  Diagnostics d;
  const WriteStats stats = write_gltf(file, l.asset, l.scene, content, opt, d);
  test::require_valid(file);
  double step = 0;
  for (const OutputTarget& t : content.targets) step = std::max(step, (t.shape - l.scene.mesh.V).cwiseAbs().maxCoeff());
  step /= 32767.0;
  Diagnostics sd;
  const std::vector<Clip> src = sample_animations(l.asset, l.scene, {0}, {}, sd);
  const std::vector<std::size_t> picks = {0, 30, 90};
  std::vector<double> times;
  for (std::size_t p : picks) times.push_back(src[0].times[p]);
  const nlohmann::json check = test::morph_check(file, 0, times);
  for (std::size_t i = 0; i < picks.size(); ++i)
    CHECK(worst_distance(check, i, l.scene, stats, src[0].frames[picks[i]]) <=
          1e-5 * bbox_diagonal(l.scene.mesh.V) + 3 * step);
  Diagnostics rd;
  const Asset back = read_asset(file, rd);
  CHECK(std::find(back.extensions_used.begin(), back.extensions_used.end(), "KHR_mesh_quantization") !=
        back.extensions_used.end());
}

TEST_CASE("Targets mode copies a CUBICSPLINE weights animation", "[write][gltf]") {
  Loaded l = load(gltf_asset("AnimatedMorphCube/AnimatedMorphCube.gltf"));
  // the cube's LINEAR weights as a cubic spline with non-zero tangents
  Channel& ch = l.asset.animations[0].channels[0];
  REQUIRE(ch.path == AnimPath::Weights);
  const Eigen::MatrixXd values = ch.output;
  const Eigen::Index keys = values.rows();
  Eigen::MatrixXd cubic(3 * keys, values.cols());
  for (Eigen::Index k = 0; k < keys; ++k) {
    const Eigen::Index k1 = std::min(k + 1, keys - 1), k0 = std::max<Eigen::Index>(k - 1, 0);
    const Eigen::RowVectorXd slope = (values.row(k1) - values.row(k0)) / std::max(1e-9, ch.input[k1] - ch.input[k0]);
    cubic.row(3 * k) = 0.5 * slope;
    cubic.row(3 * k + 1) = values.row(k);
    cubic.row(3 * k + 2) = 1.5 * slope;
  }
  ch.interpolation = Interpolation::CubicSpline;
  ch.output = cubic;
  const OutputContent content = own_targets(l);
  WriteOptions opt;
  opt.mode = WriteOptions::Mode::Targets;
  const std::string file = test::out_dir() + "/morph_cube_cubic.glb";
  Diagnostics d;
  const WriteStats stats = write_gltf(file, l.asset, l.scene, content, opt, d);
  test::require_valid(file);
  Diagnostics rd;
  const Asset back = read_asset(file, rd);
  REQUIRE(back.animations.size() == 1);
  CHECK(back.animations[0].channels[0].interpolation == Interpolation::CubicSpline);
  CHECK((back.animations[0].channels[0].output - cubic).cwiseAbs().maxCoeff() < 1e-6);
  // between keys three.js and dtx's sampler agree on the cubic Hermite curve
  SampleOptions so;
  so.fps = 7;
  Diagnostics sd;
  const std::vector<Clip> src = sample_animations(l.asset, l.scene, {0}, so, sd);
  std::vector<double> times;
  std::vector<std::size_t> picks;
  for (std::size_t i = 1; i < src[0].times.size(); i += 5) picks.push_back(i), times.push_back(src[0].times[i]);
  const nlohmann::json check = test::morph_check(file, 0, times);
  for (std::size_t i = 0; i < picks.size(); ++i)
    CHECK(worst_distance(check, i, l.scene, stats, src[0].frames[picks[i]]) <= 1e-5 * bbox_diagonal(l.scene.mesh.V));
}

TEST_CASE("SparseMorphCube: targets mode round-trips the sparse-stored target", "[write][gltf]") {
  const Loaded l = load(gltf_asset("SparseMorphCube/singleBlendshapeCube_sparse.glb"));
  OutputContent content = own_targets(l);
  REQUIRE(content.targets.size() == 1);
  WriteOptions opt;
  opt.mode = WriteOptions::Mode::Targets;
  const std::string file = test::out_dir() + "/sparse_cube_targets.glb";
  Diagnostics d;
  const WriteStats stats = write_gltf(file, l.asset, l.scene, content, opt, d);
  // 24 vertices: a sparse accessor's JSON outweighs the bytes it saves
  CHECK(stats.sparse_accessors == 0);
  test::require_valid(file);
  Diagnostics rd;
  const Asset back = read_asset(file, rd);
  const double diag = bbox_diagonal(l.scene.mesh.V);
  REQUIRE(back.meshes[0].primitives[0].targets.size() == 1);
  CHECK((back.meshes[0].primitives[0].targets[0].position - l.asset.meshes[0].primitives[0].targets[0].position)
            .cwiseAbs()
            .maxCoeff() <= 1e-6 * diag);
  if (!content.animations.empty()) {
    Diagnostics sd;
    const std::vector<Clip> src = sample_animations(l.asset, l.scene, {0}, {}, sd);
    std::vector<double> times;
    for (std::size_t i = 0; i < src[0].times.size(); i += std::max<std::size_t>(1, src[0].times.size() / 5))
      times.push_back(src[0].times[i]);
    const nlohmann::json check = test::morph_check(file, 0, times);
    for (std::size_t i = 0; i < times.size(); ++i)
      CHECK(worst_distance(check, i, l.scene, stats, src[0].frames[i * std::max<std::size_t>(1, src[0].times.size() / 5)]) <= 1e-5 * diag);
  } else {
    WARN("SparseMorphCube has no animation");
  }
}

TEST_CASE("Sparse targets: a target moving a few vertices is sparse and smaller", "[write][gltf]") {
  const Loaded l = load(gltf_asset("CesiumMan/CesiumMan.glb"));
  const Points& V = l.scene.mesh.V;
  const double top = V.col(1).maxCoeff(), d = bbox_diagonal(V);
  OutputContent content;
  Points head = V;
  for (Eigen::Index v = 0; v < V.rows(); ++v)
    if (V(v, 1) > top - 0.1 * d) head(v, 0) += 0.01 * d;
  content.targets.push_back({"head", head});
  content.targets.push_back({"none", V});
  Animation anim;
  anim.name = "nod";
  Channel ch;
  ch.path = AnimPath::Weights;
  ch.input = {0.0, 1.0};
  ch.output.resize(2, 2);
  ch.output << 1.0, 0.0, 0.0, 1.0;
  anim.channels.push_back(ch);
  content.animations.push_back(anim);
  WriteOptions opt;
  opt.mode = WriteOptions::Mode::Targets;
  const std::string file = test::out_dir() + "/cesium_sparse_targets.glb";
  Diagnostics wd;
  const WriteStats sparse = write_gltf(file, l.asset, l.scene, content, opt, wd);
  CHECK(sparse.sparse_accessors >= 2);  // head POSITION and NORMAL
  CHECK(sparse.zero_accessors >= 1);    // "none" POSITION
  test::require_valid(file);
  opt.sparse = false;
  const std::string dense_file = test::out_dir() + "/cesium_dense_targets.glb";
  const WriteStats dense = write_gltf(dense_file, l.asset, l.scene, content, opt, wd);
  CHECK(dense.sparse_accessors == 0);
  CHECK(dense.bytes > sparse.bytes);
  test::require_valid(dense_file);
  Diagnostics rd;
  const Asset back = read_asset(file, rd);
  const Primitive& p = back.meshes[back.nodes[sparse.instance_nodes[0]].mesh].primitives[0];
  REQUIRE(p.targets.size() == 2);
  CHECK((p.targets[0].position - (head - V)).cwiseAbs().maxCoeff() <= 1e-6 * d);
  CHECK(p.targets[1].position.cwiseAbs().maxCoeff() == 0.0);
  // three.js reads the sparse and the data-less accessors
  const nlohmann::json check = test::morph_check(file, 0, {0.0, 0.5, 1.0});
  CHECK(worst_distance(check, 0, l.scene, sparse, head) <= 1e-5 * d);
  CHECK(worst_distance(check, 1, l.scene, sparse, Points(0.5 * (head + V))) <= 1e-5 * d);
  CHECK(worst_distance(check, 2, l.scene, sparse, V) <= 1e-5 * d);
}

TEST_CASE("CesiumMan: a skinned walk as frames, world-space rest mesh without the skin", "[write][gltf][skin]") {
  const Loaded l = load(gltf_asset("CesiumMan/CesiumMan.glb"));
  const OutputContent content = own_clips(l);
  REQUIRE(!content.clips.empty());
  const double diag = bbox_diagonal(l.scene.mesh.V);
  const std::string file = test::out_dir() + "/cesium_frames.glb";
  Diagnostics d;
  const WriteStats stats = write_gltf(file, l.asset, l.scene, content, {}, d);
  CHECK(stats.morph_targets == int(content.clips[0].frames.size()));
  test::require_valid(file);
  check_frames_with_three(file, l, content, stats, 1e-5 * diag);

  Diagnostics rd;
  const Asset back = read_asset(file, rd);
  CHECK(back.skins.empty());
  REQUIRE(back.animations.size() == 1);
  // CesiumMan's clip has no name: the sampled clip (and the output) call it animation_0
  CHECK(l.asset.animations[0].name.empty());
  CHECK(back.animations[0].name == "animation_0");

  // the scene is kept: material, texture, embedded image, UVs; no skin attributes
  const tinygltf::Model out = load_model(file);
  const tinygltf::Model src = load_model(gltf_asset("CesiumMan/CesiumMan.glb"));
  CHECK(out.materials.size() == src.materials.size());
  CHECK(out.textures.size() == src.textures.size());
  REQUIRE(out.images.size() == src.images.size());
  CHECK(out.images[0].bufferView >= 0);
  CHECK(out.images[0].mimeType == "image/jpeg");
  const auto& prim = out.meshes[0].primitives[0];
  CHECK(prim.attributes.count("TEXCOORD_0") == 1);
  CHECK(prim.attributes.count("JOINTS_0") == 0);
  CHECK(prim.attributes.count("WEIGHTS_0") == 0);
  CHECK(prim.material == src.meshes[0].primitives[0].material);
  const int node = stats.instance_nodes[0];
  const auto& roots = out.scenes[out.defaultScene].nodes;
  CHECK(std::find(roots.begin(), roots.end(), node) != roots.end());
}

TEST_CASE("CesiumMan: keep_target_rig, quantize, max_error and gltf+bin outputs validate and play back",
          "[write][gltf][skin]") {
  const Loaded l = load(gltf_asset("CesiumMan/CesiumMan.gltf"));
  const OutputContent content = own_clips(l);
  const double diag = bbox_diagonal(l.scene.mesh.V);

  SECTION("keep_target_rig") {
    WriteOptions opt;
    opt.keep_target_rig = true;
    const std::string file = test::out_dir() + "/cesium_rig.glb";
    Diagnostics d;
    const WriteStats stats = write_gltf(file, l.asset, l.scene, content, opt, d);
    test::require_valid(file);
    check_frames_with_three(file, l, content, stats, 1e-5 * diag);
    Diagnostics rd;
    CHECK(read_asset(file, rd).skins.size() == 1);
  }
  SECTION("keep_target_rig + quantize: the scale goes into the inverse bind matrices") {
    WriteOptions opt;
    opt.keep_target_rig = true;
    opt.quantize = true;
    const std::string file = test::out_dir() + "/cesium_rig_quantized.glb";
    Diagnostics d;
    const WriteStats stats = write_gltf(file, l.asset, l.scene, content, opt, d);
    test::require_valid(file);
    double step = 0;
    for (const Points& f : content.clips[0].frames) step = std::max(step, (f - l.scene.mesh.V).cwiseAbs().maxCoeff());
    check_frames_with_three(file, l, content, stats, 1e-5 * diag + 2 * step / 32767.0);
  }
  SECTION("quantize") {
    WriteOptions opt;
    opt.quantize = true;
    const std::string file = test::out_dir() + "/cesium_quantized.glb";
    Diagnostics d;
    const WriteStats stats = write_gltf(file, l.asset, l.scene, content, opt, d);
    test::require_valid(file);
    // worst delta over the walk bounds the int16 step
    double step = 0;
    for (const Points& f : content.clips[0].frames) step = std::max(step, (f - l.scene.mesh.V).cwiseAbs().maxCoeff());
    step /= 32767.0;
    check_frames_with_three(file, l, content, stats, 1e-5 * diag + 2 * step);
  }
  SECTION("max_error") {
    WriteOptions opt;
    opt.max_error = 1e-3;
    const std::string file = test::out_dir() + "/cesium_basis.glb";
    Diagnostics d;
    const WriteStats stats = write_gltf(file, l.asset, l.scene, content, opt, d);
    CHECK(stats.basis_size >= 1);
    CHECK(stats.basis_size < int(content.clips[0].frames.size()));
    CHECK(stats.basis_error <= 1e-3);
    CHECK(stats.bytes_saved > 0);
    // measured without a second build, it matches the size of the per-frame file
    Diagnostics q;
    const double per_frame = double(gltf_bytes(l.asset, l.scene, content, WriteOptions{}, true, q).size());
    const double truth = per_frame - double(stats.bytes);
    CHECK(std::abs(double(stats.bytes_saved) - truth) <= 0.02 * truth);
    test::require_valid(file);
    check_frames_with_three(file, l, content, stats, 1e-3 * diag + 1e-5 * diag);
  }
  SECTION("max_error: nonnegative weights (the default) stay in [0, 1], signed ones do not") {
    // every weight the written animations hold, read back by dtx
    auto weights_range = [](const std::string& file) {
      Diagnostics rd;
      const Asset back = read_asset(file, rd);
      double lo = 1e300, hi = -1e300;
      for (const Animation& a : back.animations)
        for (const Channel& c : a.channels)
          if (c.path == AnimPath::Weights) lo = std::min(lo, c.output.minCoeff()), hi = std::max(hi, c.output.maxCoeff());
      return std::pair{lo, hi};
    };
    WriteOptions opt;
    opt.max_error = 1e-4;
    REQUIRE(opt.weights == WriteOptions::Weights::Nonnegative);
    const std::string file = test::out_dir() + "/cesium_basis_nonnegative.glb";
    Diagnostics d;
    const WriteStats stats = write_gltf(file, l.asset, l.scene, content, opt, d);
    CHECK(stats.basis_error <= 1e-4);
    const auto [lo, hi] = weights_range(file);
    CHECK(lo >= 0.0);
    CHECK(hi <= 1.0);
    CHECK(hi == 1.0);  // the offset target plays at weight 1
    const tinygltf::Model m = load_model(file);
    REQUIRE(m.meshes[0].extras.Has("targetNames"));
    const auto& names = m.meshes[0].extras.Get("targetNames");
    CHECK(names.Get(int(names.ArrayLen()) - 1).Get<std::string>() == "basis_offset");
    test::require_valid(file);
    check_frames_with_three(file, l, content, stats, stats.basis_error * diag + 1e-5 * diag);

    opt.weights = WriteOptions::Weights::Signed;
    const std::string signed_file = test::out_dir() + "/cesium_basis_signed.glb";
    const WriteStats ss = write_gltf(signed_file, l.asset, l.scene, content, opt, d);
    CHECK(ss.basis_size + 1 == stats.basis_size);  // no offset target
    CHECK(ss.basis_error == Approx(stats.basis_error).epsilon(1e-9));
    CHECK(weights_range(signed_file).first < 0.0);
    test::require_valid(signed_file);
    check_frames_with_three(signed_file, l, content, ss, ss.basis_error * diag + 1e-5 * diag);
  }
  SECTION("gltf + bin, step interpolation") {
    WriteOptions opt;
    opt.interpolation = Interpolation::Step;
    const std::string file = test::out_dir() + "/cesium_step.gltf";
    Diagnostics d;
    const WriteStats stats = write_gltf(file, l.asset, l.scene, content, opt, d);
    REQUIRE(fs::exists(test::out_dir() + "/cesium_step.bin"));
    test::require_valid(file);
    const OutputClip& clip = content.clips[0];
    // between keys 3 and 4 STEP holds key 3
    const double t = 0.5 * (clip.times[3] + clip.times[4]);
    const nlohmann::json check = test::morph_check(file, 0, {t});
    CHECK(worst_distance(check, 0, l.scene, stats, clip.frames[3]) <= 1e-5 * diag);
  }
}

TEST_CASE("CesiumMan Draco: written uncompressed with a warning", "[write][gltf][draco]") {
  const Loaded l = load(gltf_asset("CesiumMan/CesiumMan_draco.glb"));
  const OutputContent content = own_clips(l, 12);
  const double diag = bbox_diagonal(l.scene.mesh.V);
  const std::string file = test::out_dir() + "/cesium_draco_frames.glb";
  Diagnostics d;
  const WriteStats stats = write_gltf(file, l.asset, l.scene, content, {}, d);
  bool warned = false;
  for (const std::string& w : d.warnings()) warned = warned || w.find("Draco") != std::string::npos;
  CHECK(warned);
  test::require_valid(file);
  check_frames_with_three(file, l, content, stats, 1e-5 * diag);
  Diagnostics rd;
  const Asset back = read_asset(file, rd);
  CHECK(std::find(back.extensions_used.begin(), back.extensions_used.end(), "KHR_draco_mesh_compression") ==
        back.extensions_used.end());
}

TEST_CASE("OBJ target: frames on the camel, normals follow a rigid motion", "[write][obj]") {
  Diagnostics diag;
  Loaded l;
  l.asset = read_asset(std::string(DTX_TEST_DATA) + "/sumner/camel-reference.obj", diag);
  l.scene = scene_mesh(l.asset);
  const Points& V = l.scene.mesh.V;
  const Eigen::RowVector3d center = V.colwise().mean();
  const double d = bbox_diagonal(V);
  // frames: a rigid turn, then a bend growing along x
  OutputContent content;
  OutputClip clip;
  clip.name = "bend";
  for (int f = 0; f < 5; ++f) {
    const double angle = 0.2 * f;
    const Eigen::Matrix3d R = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitY()).toRotationMatrix();
    Points P = ((V.rowwise() - center) * R.transpose()).rowwise() + center;
    if (f >= 3)
      for (Eigen::Index v = 0; v < P.rows(); ++v) P(v, 1) += 0.05 * d * std::sin(3.0 * (V(v, 0) - center(0)) / d);
    clip.times.push_back(f / 24.0);
    clip.frames.push_back(P);
  }
  content.clips.push_back(clip);
  const std::string file = test::out_dir() + "/camel_frames.glb";
  Diagnostics wd;
  const WriteStats stats = write_gltf(file, l.asset, l.scene, content, {}, wd);
  CHECK(stats.morph_targets == 5);
  test::require_valid(file);
  check_frames_with_three(file, l, content, stats, 1e-5 * d);

  // rigid frame 2: every normal is rotated by the same rotation
  Diagnostics rd;
  const Asset back = read_asset(file, rd);
  const Primitive& p = back.meshes[0].primitives[0];
  REQUIRE(p.targets.size() == 5);
  REQUIRE(p.normal.rows() == V.rows());
  REQUIRE(p.targets[2].normal.rows() == V.rows());
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitY()).toRotationMatrix();
  double worst = 0;
  for (Eigen::Index v = 0; v < V.rows(); ++v) {
    const Eigen::Vector3d n0 = p.normal.row(v).transpose();
    const Eigen::Vector3d n1 = n0 + p.targets[2].normal.row(v).transpose();
    worst = std::max(worst, (n1.normalized() - R * n0.normalized()).norm());
  }
  CHECK(worst < 1e-4);

  // quantized: int8 normal deltas keep directions within about a degree
  WriteOptions q;
  q.quantize = true;
  const std::string qfile = test::out_dir() + "/camel_frames_quantized.gltf";
  const WriteStats qs = write_gltf(qfile, l.asset, l.scene, content, q, wd);
  test::require_valid(qfile);
  CHECK(qs.bytes < stats.bytes);
  const Asset qback = read_asset(qfile, rd);
  const Primitive& qp = qback.meshes[0].primitives[0];
  REQUIRE(qp.targets.size() == 5);
  worst = 0;
  for (Eigen::Index v = 0; v < V.rows(); ++v) {
    const Eigen::Vector3d n0 = qp.normal.row(v).transpose();
    const Eigen::Vector3d n1 = n0 + qp.targets[2].normal.row(v).transpose();
    worst = std::max(worst, (n1.normalized() - R * n0.normalized()).norm());
  }
  CHECK(worst < 0.03);
  double step = 0;
  for (const Points& f : content.clips[0].frames) step = std::max(step, (f - V).cwiseAbs().maxCoeff());
  check_frames_with_three(qfile, l, content, qs, 1e-5 * d + 2 * step / 32767.0);
}

TEST_CASE("write_gltf is deterministic and gltf_bytes builds the same file", "[write]") {
  const Loaded l = load(gltf_asset("AnimatedMorphCube/AnimatedMorphCube.gltf"));
  const OutputContent content = own_targets(l);
  WriteOptions opt;
  opt.mode = WriteOptions::Mode::Targets;
  const std::string a = test::out_dir() + "/det_a.glb", b = test::out_dir() + "/det_b.glb";
  Diagnostics d;
  write_gltf(a, l.asset, l.scene, content, opt, d);
  write_gltf(b, l.asset, l.scene, content, opt, d);
  CHECK(read_file(a) == read_file(b));
  WriteStats st;
  const std::string bytes = gltf_bytes(l.asset, l.scene, content, opt, true, d, &st);
  CHECK(bytes == read_file(a));
  CHECK(st.bytes == bytes.size());
  // the embedded .gltf variant validates on its own
  const std::string embedded = test::out_dir() + "/det_embedded.gltf";
  { std::ofstream(embedded, std::ios::binary) << gltf_bytes(l.asset, l.scene, content, opt, false, d); }
  test::require_valid(embedded);
}

TEST_CASE("write_gltf is atomic and checks its content", "[write]") {
  const Loaded l = load(gltf_asset("AnimatedMorphCube/AnimatedMorphCube.gltf"));
  OutputContent content;
  OutputClip clip;
  clip.name = "bad";
  clip.times = {0.0, 1.0};
  clip.frames = {l.scene.mesh.V, Points::Zero(3, 3)};
  content.clips.push_back(clip);
  const std::string dir = test::out_dir() + "/atomic";  // alone: other tests write in parallel
  fs::create_directories(dir);
  const std::string file = dir + "/must_not_exist.gltf";
  fs::remove(file);
  fs::remove(dir + "/must_not_exist.bin");
  Diagnostics d;
  CHECK_THROWS_AS(write_gltf(file, l.asset, l.scene, content, {}, d), UsageError);
  CHECK(!fs::exists(file));
  CHECK(!fs::exists(dir + "/must_not_exist.bin"));
  content.clips[0].frames[1] = l.scene.mesh.V;
  CHECK_THROWS_AS(write_gltf(dir + "/no/such/dir/out.glb", l.asset, l.scene, content, {}, d), Error);
  CHECK_THROWS_AS(write_gltf(dir + "/out.fbx", l.asset, l.scene, content, {}, d), UsageError);
  content.clips[0].times = {1.0, 1.0};
  CHECK_THROWS_AS(write_gltf(file, l.asset, l.scene, content, {}, d), UsageError);
  CHECK(!fs::exists(file));
  // a failed write leaves an existing file as it was
  const std::string old = dir + "/old.glb";
  { std::ofstream(old) << "old"; }
  CHECK_THROWS_AS(write_gltf(old, l.asset, l.scene, content, {}, d), UsageError);
  CHECK(dtx::read_file(old) == "old");
  content.clips[0].times = {0.0, 1.0};
  write_gltf(old, l.asset, l.scene, content, {}, d);
  CHECK(dtx::read_file(old).substr(0, 4) == "glTF");
  // no temporaries left behind
  for (const auto& e : fs::directory_iterator(dir))
    CHECK(e.path().filename().string().find(".tmp-") == std::string::npos);
}

namespace {

// Frames handed to the writer one block at a time (as the pipeline's spill
// does), counting the frames read and the most read at once.
class CountingFrames : public FrameSource {
 public:
  explicit CountingFrames(std::vector<Points> frames) : frames_(std::move(frames)) {}
  std::size_t size() const override { return frames_.size(); }
  void read(std::size_t first, std::vector<Points>& out) const override {
    largest = std::max(largest, out.size());
    for (std::size_t i = 0; i < out.size(); ++i) out[i] = frames_.at(first + i);
  }
  mutable std::size_t largest = 0;

 private:
  std::vector<Points> frames_;
};

}  // namespace

TEST_CASE("Streamed frames (OutputContent::frames) give the bytes of the same frames in memory", "[write][gltf]") {
  const Loaded l = load(gltf_asset("CesiumMan/CesiumMan.gltf"));
  const OutputContent in_memory = own_clips(l);
  OutputContent streamed = in_memory;
  const CountingFrames frames(streamed.clips[0].frames);
  streamed.clips[0].frames.clear();
  streamed.frames = &frames;
  for (double max_error : {0.0, 1e-4}) {
    INFO("max_error " << max_error);
    WriteOptions opt;
    opt.max_error = max_error;
    Diagnostics d;
    const std::string a = gltf_bytes(l.asset, l.scene, in_memory, opt, true, d);
    frames.largest = 0;
    const std::string b = gltf_bytes(l.asset, l.scene, streamed, opt, true, d);
    CHECK(a == b);
    CHECK(frames.largest > 0);
    CHECK(frames.largest <= 64);  // never the whole clip at once
  }
  // the clips' times must count the frames the source gives
  streamed.clips[0].times.pop_back();
  Diagnostics d;
  CHECK_THROWS_AS(gltf_bytes(l.asset, l.scene, streamed, WriteOptions{}, true, d), UsageError);
}

TEST_CASE("One target per frame is streamed: write_gltf's file is gltf_bytes's, frames read a block at a time",
          "[write][gltf]") {
  const Loaded l = load(gltf_asset("CesiumMan/CesiumMan.gltf"));
  // the walk looped to 150 frames: more than two of the writer's blocks
  const OutputContent walk = own_clips(l);
  REQUIRE(!walk.clips.empty());
  const std::vector<Points>& poses = walk.clips[0].frames;
  std::vector<Points> frames;
  OutputContent streamed;
  streamed.clips.push_back({"walk", {}, {}});
  for (int i = 0; i < 150; ++i) {
    frames.push_back(poses[std::size_t(i) % poses.size()]);
    streamed.clips[0].times.push_back(i / 30.0);
  }
  const CountingFrames source(frames);
  streamed.frames = &source;
  for (bool quantize : {false, true}) {
    INFO("quantize " << quantize);
    WriteOptions opt;
    opt.quantize = quantize;
    Diagnostics d;
    const std::string glb = test::out_dir() + "/streamed_frames.glb", gltf = test::out_dir() + "/streamed_frames.gltf";
    source.largest = 0;
    const WriteStats stats = write_gltf(glb, l.asset, l.scene, streamed, opt, d);
    CHECK(stats.morph_targets == 150);
    CHECK(source.largest > 0);
    CHECK(source.largest <= 64);
    const std::string file = dtx::read_file(glb);
    CHECK(file == gltf_bytes(l.asset, l.scene, streamed, opt, true, d));
    CHECK(stats.bytes == file.size());
    // the .gltf's .bin holds the GLB's BIN chunk, byte for byte
    write_gltf(gltf, l.asset, l.scene, streamed, opt, d);
    const std::string bin = dtx::read_file(test::out_dir() + "/streamed_frames.bin");
    std::uint32_t json_len = 0;
    std::memcpy(&json_len, file.data() + 12, 4);
    REQUIRE(file.size() >= 28 + json_len);
    const std::string chunk = file.substr(28 + json_len);
    CHECK(bin.size() > 1000);
    CHECK(chunk.substr(0, bin.size()) == bin);
    CHECK(chunk.size() - bin.size() < 4);  // padding
    // ... and the same document, pretty-printed: the targets' accessors, views
    // and names written in as text keep their indentation and their values
    nlohmann::json from_glb = nlohmann::json::parse(file.substr(20, json_len));
    nlohmann::json from_gltf = nlohmann::json::parse(dtx::read_file(gltf));
    CHECK(from_gltf["buffers"][0]["uri"] == "streamed_frames.bin");
    from_gltf["buffers"][0].erase("uri");
    CHECK(from_glb == from_gltf);
    CHECK(from_glb["meshes"][0]["primitives"][0]["targets"].size() == 150);
    CHECK(from_glb["meshes"][0]["extras"]["targetNames"][149] == "walk/frame_149");
    const std::string text = dtx::read_file(gltf);
    CHECK(text.find("\n              \"POSITION\": ") != std::string::npos);  // a target's attribute, indented
    test::require_valid(glb);
    test::require_valid(gltf);
  }
}

TEST_CASE("write_gltf refuses a document holding the string its deferred lists are marked with", "[write][hostile]") {
  Loaded l = load(gltf_asset("AnimatedMorphCube/AnimatedMorphCube.gltf"));
  l.asset.nodes[0].name = "\x01" "dtx:accessors";
  WriteOptions opt;
  opt.mode = WriteOptions::Mode::Targets;
  Diagnostics d;
  CHECK_THROWS_AS(gltf_bytes(l.asset, l.scene, own_targets(l), opt, true, d), UnsupportedError);
}
