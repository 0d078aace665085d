// glTF files built in code: primitive modes, component types, strides,
// sparse data, skins, animations, and one test per refusal rule.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstring>
#include <limits>

#include "dtx/error.h"
#include "dtx/read.h"
#include "read/expect_error.h"
#include "read/gltf_builder.h"
#include "gltf/gltf_document.h"

using dtx_test::GltfBuilder;
using dtx_test::require_throws_with;
using nlohmann::json;

namespace {

constexpr int kByte = 5120, kUByte = 5121, kShort = 5122, kUShort = 5123, kUInt = 5125, kFloat = 5126;

// Five points along a zigzag: a strip/fan-friendly polygon.
std::vector<float> zigzag() { return {0, 0, 0, 0, 1, 0, 1, 0, 0, 1, 1, 0, 2, 0, 0}; }

// A builder with one triangle primitive (3 vertices, uint16 indices) ready to edit.
GltfBuilder one_triangle(json* prim_out = nullptr) {
  GltfBuilder b;
  int pos = b.data(std::vector<float>{0, 0, 0, 1, 0, 0, 0, 1, 0}, kFloat, 3, "VEC3");
  int idx = b.data(std::vector<std::uint16_t>{0, 1, 2}, kUShort, 3, "SCALAR");
  json prim = {{"attributes", {{"POSITION", pos}}}, {"indices", idx}};
  if (prim_out) *prim_out = prim;
  b.mesh({prim});
  return b;
}

dtx::Asset read(const std::string& path, dtx::Diagnostics& diag, const dtx::ReadOptions& o = {}) {
  return dtx::read_asset(path, diag, o);
}

}  // namespace

TEST_CASE("gltf synthetic: strip, fan, uint8 indices, non-indexed, lines skipped", "[read][gltf][synthetic]") {
  GltfBuilder b;
  const int pos = b.data(zigzag(), kFloat, 5, "VEC3");
  const int strip_idx = b.data(std::vector<std::uint8_t>{0, 1, 2, 3, 4}, kUByte, 5, "SCALAR");
  const int fan_idx = b.data(std::vector<std::uint8_t>{0, 1, 3, 4}, kUByte, 4, "SCALAR");
  b.mesh({{{"attributes", {{"POSITION", pos}}}, {"indices", strip_idx}, {"mode", 5}},
          {{"attributes", {{"POSITION", pos}}}, {"indices", fan_idx}, {"mode", 6}},
          {{"attributes", {{"POSITION", pos}}}, {"mode", 5}},  // non-indexed strip
          {{"attributes", {{"POSITION", pos}}}, {"mode", 1}}});
  dtx::Diagnostics diag;
  dtx::Asset a = read(b.write("modes.gltf"), diag);
  const auto& prims = a.meshes.at(0).primitives;
  REQUIRE(prims.size() == 4);
  // Strip: odd triangles swap their last two vertices to keep the winding.
  REQUIRE(prims[0].triangles.rows() == 3);
  CHECK(prims[0].triangles.row(0) == Eigen::RowVector3i(0, 1, 2));
  CHECK(prims[0].triangles.row(1) == Eigen::RowVector3i(1, 3, 2));
  CHECK(prims[0].triangles.row(2) == Eigen::RowVector3i(2, 3, 4));
  CHECK(prims[0].mode == 5);
  REQUIRE(prims[1].triangles.rows() == 2);
  CHECK(prims[1].triangles.row(0) == Eigen::RowVector3i(0, 1, 3));
  CHECK(prims[1].triangles.row(1) == Eigen::RowVector3i(0, 3, 4));
  CHECK(prims[2].triangles == prims[0].triangles);
  CHECK(prims[3].triangles.rows() == 0);
  CHECK(prims[3].mode == 1);
  // Strip triangles alternate direction in index order, yet all face the same way after conversion.
  auto nz = [&](const Eigen::MatrixX3i& F, int f) {
    Eigen::Vector3d p0 = prims[0].position.row(F(f, 0)), p1 = prims[0].position.row(F(f, 1)),
                    p2 = prims[0].position.row(F(f, 2));
    return (p1 - p0).cross(p2 - p0).z();
  };
  for (int f = 1; f < 3; ++f) CHECK(std::signbit(nz(prims[0].triangles, f)) == std::signbit(nz(prims[0].triangles, 0)));
  REQUIRE(diag.warnings().size() == 1);
  CHECK(diag.warnings()[0].find("primitive 3: lines primitive skipped") != std::string::npos);
}

TEST_CASE("gltf synthetic: strips drop their zero-area stitching triangles", "[read][gltf][synthetic]") {
  GltfBuilder b;
  const int pos = b.data(zigzag(), kFloat, 5, "VEC3");
  const int idx = b.data(std::vector<std::uint32_t>{0, 1, 2, 2, 2, 3, 4}, kUInt, 7, "SCALAR");
  b.mesh({{{"attributes", {{"POSITION", pos}}}, {"indices", idx}, {"mode", 5}}});
  dtx::Diagnostics diag;
  dtx::Asset a = read(b.write("strip_restart.gltf"), diag);
  const auto& F = a.meshes[0].primitives[0].triangles;
  for (Eigen::Index f = 0; f < F.rows(); ++f) CHECK((F(f, 0) != F(f, 1) && F(f, 1) != F(f, 2) && F(f, 0) != F(f, 2)));
  CHECK(F.rows() == 2);
}

TEST_CASE("gltf synthetic: interleaved attributes with byteStride", "[read][gltf][synthetic]") {
  GltfBuilder b;
  // position xyz, normal xyz, per vertex: stride 24.
  std::vector<float> inter = {0, 0, 0, 0, 0, 1, 1, 0, 0, 0, 0, 1, 0, 1, 0, 0, 0, -1};
  const int v = b.view(inter, 24);
  const int pos = b.accessor(v, kFloat, 3, "VEC3");
  const int nrm = b.accessor(v, kFloat, 3, "VEC3", false, 12);
  b.mesh({{{"attributes", {{"POSITION", pos}, {"NORMAL", nrm}}}}});
  dtx::Diagnostics diag;
  dtx::Asset a = read(b.write("stride.gltf"), diag);
  const auto& p = a.meshes[0].primitives[0];
  CHECK(p.position.row(1) == Eigen::RowVector3d(1, 0, 0));
  CHECK(p.position.row(2) == Eigen::RowVector3d(0, 1, 0));
  CHECK(p.normal.row(2) == Eigen::RowVector3d(0, 0, -1));
  CHECK(p.triangles.rows() == 1);
}

TEST_CASE("gltf synthetic: quantized and normalized component types", "[read][gltf][synthetic]") {
  GltfBuilder b;
  b.j["extensionsUsed"] = {"KHR_mesh_quantization"};
  b.j["extensionsRequired"] = {"KHR_mesh_quantization"};
  // SHORT normalized positions: 32767 → 1, -32768 → clamped to -1.
  const int pos = b.data(std::vector<std::int16_t>{0, 0, 0, 32767, -32768, 16384, 0, 32767, 0}, kShort, 3, "VEC3", true);
  const int nrm = b.data(std::vector<std::int8_t>{0, 0, 127, 0, 0, -127, 0, 127, 0}, kByte, 3, "VEC3", true);
  // UNSIGNED_BYTE texture coordinates, not normalized (plain integers).
  const int uv = b.data(std::vector<std::uint8_t>{0, 1, 2, 3, 200, 255, 0, 0}, kUByte, 3, "VEC2");
  const int joints = b.data(std::vector<std::uint8_t>{0, 1, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0}, kUByte, 3, "VEC4");
  const int weights = b.data(std::vector<std::uint16_t>{65535, 0, 0, 0, 32768, 32767, 0, 0, 0, 65535, 0, 0}, kUShort, 3, "VEC4", true);
  b.mesh({{{"attributes", {{"POSITION", pos}, {"NORMAL", nrm}, {"TEXCOORD_0", uv}, {"JOINTS_0", joints}, {"WEIGHTS_0", weights}}}}});
  b.j["nodes"][0]["skin"] = 0;
  b.j["nodes"].push_back(json::object());
  b.j["nodes"].push_back(json::object());
  b.j["skins"] = {{{"joints", {1, 2}}}};
  dtx::Diagnostics diag;
  dtx::Asset a = read(b.write("quantized.gltf"), diag);
  const auto& p = a.meshes[0].primitives[0];
  CHECK(p.position(1, 0) == 1.0);
  CHECK(p.position(1, 1) == -1.0);
  CHECK(p.position(1, 2) == Approx(16384.0 / 32767.0));
  CHECK(p.normal(1, 2) == -1.0);
  CHECK(p.normal(0, 2) == 1.0);
  CHECK(p.weights(0, 0) == 1.0);
  CHECK(p.weights(1, 0) + p.weights(1, 1) == Approx(1.0));
  CHECK(p.joints(0, 1) == 1);
  CHECK(a.skins.at(0).inverse_bind_matrices.size() == 2);
  CHECK(a.skins[0].inverse_bind_matrices[1].isIdentity());
  CHECK(diag.warnings().empty());  // 32768+32767 = 65535: normalized within quantization
}

TEST_CASE("gltf synthetic: two JOINTS/WEIGHTS sets side by side, renormalized with one warning", "[read][gltf][synthetic]") {
  GltfBuilder b;
  const int pos = b.data(std::vector<float>{0, 0, 0, 1, 0, 0, 0, 1, 0}, kFloat, 3, "VEC3");
  const int j0 = b.data(std::vector<std::uint16_t>{0, 1, 2, 3, 0, 0, 0, 0, 4, 0, 0, 0}, kUShort, 3, "VEC4");
  const int j1 = b.data(std::vector<std::uint16_t>{4, 5, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0}, kUShort, 3, "VEC4");
  const int w0 = b.data(std::vector<float>{0.25f, 0.25f, 0.25f, 0.25f, 2, 0, 0, 0, 0.5f, 0, 0, 0}, kFloat, 3, "VEC4");
  const int w1 = b.data(std::vector<float>{0.5f, 0.5f, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0}, kFloat, 3, "VEC4");
  b.mesh({{{"attributes", {{"POSITION", pos}, {"JOINTS_0", j0}, {"JOINTS_1", j1}, {"WEIGHTS_0", w0}, {"WEIGHTS_1", w1}}}}});
  dtx::Diagnostics diag;
  dtx::Asset a = read(b.write("two_sets.gltf"), diag);
  const auto& p = a.meshes[0].primitives[0];
  REQUIRE(p.joints.cols() == 8);
  REQUIRE(p.weights.cols() == 8);
  CHECK(p.joints(0, 4) == 4);
  CHECK(p.joints(0, 5) == 5);
  CHECK(p.weights(0, 0) == Approx(0.125));
  CHECK(p.weights(0, 4) == Approx(0.25));
  CHECK(p.weights(1, 0) == 1.0);
  CHECK(p.weights(2, 0) == 1.0);
  CHECK(((p.weights.rowwise().sum().array() - 1.0).abs() < 1e-12).all());
  REQUIRE(diag.warnings().size() == 1);
  CHECK(diag.warnings()[0].find("skin weights of 3 of 3 vertices did not sum to 1") != std::string::npos);
}

TEST_CASE("gltf synthetic: sparse morph target without buffer view, and sparse on base", "[read][gltf][synthetic][sparse]") {
  GltfBuilder b;
  const int pos = b.data(std::vector<float>{0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0}, kFloat, 4, "VEC3");
  const int idx = b.data(std::vector<std::uint8_t>{0, 1, 2, 1, 3, 2}, kUByte, 6, "SCALAR");
  const int si = b.view(std::vector<std::uint8_t>{1, 3});
  const int sv = b.view(std::vector<float>{0, 0, 1, 0, 0, 2});
  const int target = b.accessor(-1, kFloat, 4, "VEC3");
  b.j["accessors"][std::size_t(target)]["sparse"] = {
      {"count", 2}, {"indices", {{"bufferView", si}, {"componentType", kUByte}}}, {"values", {{"bufferView", sv}}}};
  b.mesh({{{"attributes", {{"POSITION", pos}}}, {"indices", idx}, {"targets", {{{"POSITION", target}}}}}});
  b.j["meshes"][0]["weights"] = {0.5};
  b.j["meshes"][0]["extras"] = {{"targetNames", {"lift"}}};
  dtx::Diagnostics diag;
  dtx::Asset a = read(b.write("sparse_target.gltf"), diag);
  const auto& t = a.meshes[0].primitives[0].targets.at(0);
  CHECK(t.name == "lift");
  CHECK(t.position.row(0) == Eigen::RowVector3d(0, 0, 0));
  CHECK(t.position.row(1) == Eigen::RowVector3d(0, 0, 1));
  CHECK(t.position.row(2) == Eigen::RowVector3d(0, 0, 0));
  CHECK(t.position.row(3) == Eigen::RowVector3d(0, 0, 2));
  CHECK(a.meshes[0].weights == std::vector<double>{0.5});
}

TEST_CASE("gltf synthetic: CUBICSPLINE and STEP animations", "[read][gltf][synthetic][animation]") {
  GltfBuilder b = one_triangle();
  const int times = b.data(std::vector<float>{0.0f, 0.5f, 2.0f}, kFloat, 3, "SCALAR");
  std::vector<float> cubic;
  for (int k = 0; k < 3; ++k)
    for (int r = 0; r < 3; ++r) cubic.insert(cubic.end(), {float(10 * k + r), 0, 0});
  const int out_c = b.data(cubic, kFloat, 9, "VEC3");
  const int out_s = b.data(std::vector<float>{0, 0, 0, 1, 0, 0, 0, 1, 0.5f, 0.5f, 0.5f, 0.5f}, kFloat, 3, "VEC4");
  b.j["animations"] = {{{"name", "clip"},
                        {"samplers", {{{"input", times}, {"output", out_c}, {"interpolation", "CUBICSPLINE"}},
                                      {{"input", times}, {"output", out_s}, {"interpolation", "STEP"}}}},
                        {"channels", {{{"sampler", 0}, {"target", {{"node", 0}, {"path", "translation"}}}},
                                      {{"sampler", 1}, {"target", {{"node", 0}, {"path", "rotation"}}}}}}}};
  dtx::Diagnostics diag;
  dtx::Asset a = read(b.write("cubic.gltf"), diag);
  REQUIRE(a.animations.size() == 1);
  const auto& c = a.animations[0].channels;
  REQUIRE(c.size() == 2);
  CHECK(c[0].interpolation == dtx::Interpolation::CubicSpline);
  REQUIRE(c[0].output.rows() == 9);  // in-tangent, value, out-tangent per key
  CHECK(c[0].output(4, 0) == 11.0);  // key 1 value
  CHECK(c[1].interpolation == dtx::Interpolation::Step);
  CHECK(c[1].output.rows() == 3);
  CHECK(c[1].output(2, 3) == 0.5);
  CHECK(a.animations[0].end() == 2.0);
}

TEST_CASE("gltf synthetic: images are carried, not decoded", "[read][gltf][synthetic]") {
  GltfBuilder b = one_triangle();
  const std::string png_uri = "data:image/png;base64," + dtx_test::base64({0x89, 'P', 'N', 'G', 1, 2, 3, 4});
  dtx_test::write_bytes("texture.png", {0x89, 'P', 'N', 'G'});
  b.j["images"] = {{{"uri", png_uri}}, {{"uri", "texture.png"}}, {{"uri", "missing%20file.png"}}};
  dtx::Diagnostics diag;
  dtx::Asset a = read(b.write("images.gltf"), diag);
  const auto& images = a.document->model.images;
  REQUIRE(images.size() == 3);
  CHECK(images[0].uri == png_uri);
  CHECK(images[1].uri == "texture.png");
  CHECK(images[2].uri == "missing%20file.png");
  CHECK(images[0].image.empty());  // never decoded
  REQUIRE(diag.warnings().size() == 1);
  CHECK(diag.warnings()[0].find("image 2: file 'missing%20file.png' not found") != std::string::npos);
  CHECK(a.document->base_dir == std::filesystem::path(dtx_test::temp_dir()).string());
}

// ---- refusals: one test per rule -------------------------------------------------

TEST_CASE("gltf malformed: index out of range", "[read][gltf][malformed]") {
  GltfBuilder b;
  int pos = b.data(std::vector<float>{0, 0, 0, 1, 0, 0, 0, 1, 0}, kFloat, 3, "VEC3");
  int idx = b.data(std::vector<std::uint16_t>{0, 1, 7}, kUShort, 3, "SCALAR");
  b.mesh({{{"attributes", {{"POSITION", pos}}}, {"indices", idx}}});
  dtx::Diagnostics diag;
  const std::string path = b.write("bad_index.gltf");
  require_throws_with<dtx::InputError>([&] { read(path, diag); }, "bad_index.gltf: mesh 0 primitive 0 indices: index 7 at position 2 of accessor 1 is out of range (3 vertices)");
}

TEST_CASE("gltf malformed: accessor count exceeds its buffer view", "[read][gltf][malformed]") {
  GltfBuilder b = one_triangle();
  b.j["accessors"][0]["count"] = 1000000;
  dtx::Diagnostics diag;
  const std::string path = b.write("long_accessor.gltf");
  require_throws_with<dtx::InputError>([&] { read(path, diag); }, "accessor 0 count 1000000 exceeds its buffer view 0 (36 bytes");
}

TEST_CASE("gltf malformed: byteStride smaller than the element", "[read][gltf][malformed]") {
  GltfBuilder b = one_triangle();
  b.j["bufferViews"][0]["byteStride"] = 4;
  dtx::Diagnostics diag;
  const std::string path = b.write("small_stride.gltf");
  require_throws_with<dtx::InputError>([&] { read(path, diag); }, "byte stride 4 of buffer view 0 is smaller than its element (12 bytes)");
}

TEST_CASE("gltf malformed: buffer view exceeds its buffer", "[read][gltf][malformed]") {
  GltfBuilder b = one_triangle();
  b.j["bufferViews"][1]["byteLength"] = 4000;
  dtx::Diagnostics diag;
  const std::string path = b.write("long_view.gltf");
  require_throws_with<dtx::InputError>([&] { read(path, diag); }, "long_view.gltf: buffer view 1 (offset 36, 4000 bytes) exceeds buffer 0");
}

TEST_CASE("gltf malformed: missing and misdeclared buffers", "[read][gltf][malformed]") {
  dtx::Diagnostics diag;
  GltfBuilder b = one_triangle();
  json j = b.finished();
  j["buffers"][0]["uri"] = "no_such.bin";
  const std::string missing = dtx_test::write_text("missing_buffer.gltf", j.dump());
  require_throws_with<dtx::InputError>([&] { read(missing, diag); }, "missing_buffer.gltf: buffer 0: file 'no_such.bin' not found");

  dtx_test::write_bytes("short.bin", std::vector<unsigned char>(10, 0));
  j["buffers"][0]["uri"] = "short.bin";
  const std::string short_buf = dtx_test::write_text("short_buffer.gltf", j.dump());
  require_throws_with<dtx::InputError>([&] { read(short_buf, diag); }, "buffer 0: 'short.bin' has 10 bytes, byteLength says 42");

  j = b.finished();
  j["bufferViews"][0]["buffer"] = 3;
  const std::string no_buffer = dtx_test::write_text("no_buffer.gltf", j.dump());
  require_throws_with<dtx::InputError>([&] { read(no_buffer, diag); }, "buffer view 0: buffer 3 does not exist (1 buffers)");

  j = b.finished();
  j["buffers"][0].erase("uri");
  const std::string no_uri = dtx_test::write_text("no_uri.gltf", j.dump());
  require_throws_with<dtx::InputError>([&] { read(no_uri, diag); }, "buffer 0: no uri");
}

TEST_CASE("gltf malformed: bad base64", "[read][gltf][malformed]") {
  GltfBuilder b = one_triangle();
  json j = b.finished();
  std::string uri = j["buffers"][0]["uri"];
  uri[uri.find(',') + 5] = '!';
  j["buffers"][0]["uri"] = uri;
  dtx::Diagnostics diag;
  const std::string path = dtx_test::write_text("bad_base64.gltf", j.dump());
  require_throws_with<dtx::InputError>([&] { read(path, diag); }, "bad_base64.gltf: buffer 0: bad base64 in data URI (character '!' at offset 4)");
  j = b.finished();
  j["buffers"][0]["byteLength"] = 48;
  const std::string path2 = dtx_test::write_text("base64_length.gltf", j.dump());
  require_throws_with<dtx::InputError>([&] { read(path2, diag); }, "buffer 0: data URI holds 42 bytes, byteLength says 48");
}

TEST_CASE("gltf malformed: truncated and corrupt GLB", "[read][gltf][malformed]") {
  const auto bytes = dtx_test::read_bytes(std::string(DTX_TEST_DATA) + "/gltf/BoxDraco/Box_Draco.glb");
  REQUIRE(bytes.size() > 100);
  dtx::Diagnostics diag;
  const std::string cut = dtx_test::write_bytes("truncated.glb", {bytes.begin(), bytes.begin() + long(bytes.size() / 2)});
  require_throws_with<dtx::InputError>([&] { read(cut, diag); }, "truncated.glb: truncated GLB: header says");
  const std::string tiny = dtx_test::write_bytes("tiny.glb", {bytes.begin(), bytes.begin() + 8});
  require_throws_with<dtx::InputError>([&] { read(tiny, diag); }, "truncated GLB: 8 bytes");
  auto chunk = bytes;
  const std::uint32_t huge = 0x7fffffff;
  std::memcpy(chunk.data() + 12, &huge, 4);  // JSON chunk length beyond the file
  const std::string bad_chunk = dtx_test::write_bytes("bad_chunk.glb", chunk);
  require_throws_with<dtx::InputError>([&] { read(bad_chunk, diag); }, "truncated GLB: chunk 0 needs 2147483647 bytes");
  auto bad_magic = bytes;
  bad_magic[0] = 'X';
  const std::string magic = dtx_test::write_bytes("bad_magic.glb", bad_magic);
  require_throws_with<dtx::InputError>([&] { read(magic, diag); }, "bad_magic.glb: invalid JSON");
}

TEST_CASE("gltf malformed: invalid JSON and not glTF", "[read][gltf][malformed]") {
  dtx::Diagnostics diag;
  const std::string p1 = dtx_test::write_text("invalid.gltf", "{\"asset\": {\"version\": \"2.0\"}, \"meshes\": [");
  require_throws_with<dtx::InputError>([&] { read(p1, diag); }, "invalid.gltf: invalid JSON");
  const std::string p2 = dtx_test::write_text("noasset.gltf", "{\"meshes\": []}");
  require_throws_with<dtx::InputError>([&] { read(p2, diag); }, "noasset.gltf: not a glTF file");
  const std::string deep = dtx_test::write_text("deep.gltf", "{\"asset\": {\"version\": \"2.0\"}, \"extras\": " +
                                                             std::string(100000, '[') + std::string(100000, ']') + "}");
  require_throws_with<dtx::InputError>([&] { read(deep, diag); }, "deep.gltf: JSON nested deeper than 256 levels");
  const std::string p3 = dtx_test::write_text("v1.gltf", "{\"asset\": {\"version\": \"1.0\"}}");
  require_throws_with<dtx::UnsupportedError>([&] { read(p3, diag); }, "v1.gltf: glTF version 1.0");
  require_throws_with<dtx::InputError>([&] { read(dtx_test::temp_dir() + "/absent.glb", diag); }, "absent.glb: file not found");
}

TEST_CASE("gltf malformed: NaN and Inf positions", "[read][gltf][malformed]") {
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  for (float bad : {nan, inf}) {
    GltfBuilder b;
    int pos = b.data(std::vector<float>{0, 0, 0, 1, bad, 0, 0, 1, 0}, kFloat, 3, "VEC3");
    b.mesh({{{"attributes", {{"POSITION", pos}}}}});
    dtx::Diagnostics diag;
    const std::string path = b.write("nan_position.gltf");
    require_throws_with<dtx::InputError>([&] { read(path, diag); }, "nan_position.gltf: mesh 0 primitive 0: POSITION of vertex 1 is not finite");
  }
}

TEST_CASE("gltf malformed: meshes without triangles", "[read][gltf][malformed]") {
  GltfBuilder b;
  int pos = b.data(std::vector<float>{0, 0, 0, 1, 0, 0, 0, 1, 0}, kFloat, 3, "VEC3");
  b.mesh({{{"attributes", {{"POSITION", pos}}}, {"mode", 0}}});
  dtx::Diagnostics diag;
  const std::string path = b.write("points_only.gltf");
  require_throws_with<dtx::InputError>([&] { read(path, diag); }, "points_only.gltf: no triangles in any mesh");
  GltfBuilder e;
  e.j["scenes"] = {{{"nodes", json::array()}}};
  e.view(std::vector<std::uint8_t>{0, 0, 0, 0});
  const std::string empty = e.write("no_meshes.gltf");
  require_throws_with<dtx::InputError>([&] { read(empty, diag); }, "no triangles in any mesh (0 meshes)");
  GltfBuilder c = one_triangle();
  c.j["accessors"][1]["count"] = 2;
  const std::string partial = c.write("partial_triangle.gltf");
  require_throws_with<dtx::InputError>([&] { read(partial, diag); }, "2 indices do not make whole triangles");
}

TEST_CASE("gltf malformed: URIs outside the file's folder are refused", "[read][gltf][malformed]") {
  dtx::Diagnostics diag;
  json j = one_triangle().finished();
  j["buffers"][0]["uri"] = "../outside.bin";
  const std::string p1 = dtx_test::write_text("escape.gltf", j.dump());
  require_throws_with<dtx::InputError>([&] { read(p1, diag); }, "escape.gltf: buffer 0: uri '../outside.bin' points outside the folder of the file");
  j["buffers"][0]["uri"] = "sub/%2E%2E/%2e%2e/x.bin";
  const std::string p2 = dtx_test::write_text("escape_encoded.gltf", j.dump());
  require_throws_with<dtx::InputError>([&] { read(p2, diag); }, "points outside the folder");
  j["buffers"][0]["uri"] = "/etc/passwd";
  const std::string p3 = dtx_test::write_text("absolute.gltf", j.dump());
  require_throws_with<dtx::InputError>([&] { read(p3, diag); }, "uri '/etc/passwd' is an absolute path");
  j = one_triangle().finished();
  j["images"] = {{{"uri", "../../secret.png"}}};
  const std::string p4 = dtx_test::write_text("image_escape.gltf", j.dump());
  require_throws_with<dtx::InputError>([&] { read(p4, diag); }, "image 0: uri '../../secret.png' points outside");
  // A symbolic link leading out of the folder is refused too.
  j = one_triangle().finished();
  const std::string outside = std::filesystem::temp_directory_path().string() + "/dtx_outside.bin";
  {
    std::ofstream(outside, std::ios::binary) << std::string(42, '\0');
    const std::filesystem::path link = std::filesystem::path(dtx_test::temp_dir()) / "link.bin";
    std::filesystem::remove(link);
    std::filesystem::create_symlink(outside, link);
    j["buffers"][0]["uri"] = "link.bin";
    const std::string p6 = dtx_test::write_text("symlink_escape.gltf", j.dump());
    require_throws_with<dtx::InputError>([&] { read(p6, diag); }, "buffer 0: uri 'link.bin' resolves outside the folder of the file");
  }
  j = one_triangle().finished();
  j["images"] = {{{"uri", "http://example.com/a.png"}}};
  const std::string p5 = dtx_test::write_text("image_url.gltf", j.dump());
  require_throws_with<dtx::InputError>([&] { read(p5, diag); }, "is not a relative file path");
}

TEST_CASE("gltf malformed: unsupported required extension", "[read][gltf][malformed]") {
  GltfBuilder b = one_triangle();
  b.j["extensionsUsed"] = {"EXT_meshopt_compression"};
  b.j["extensionsRequired"] = {"EXT_meshopt_compression"};
  dtx::Diagnostics diag;
  const std::string path = b.write("meshopt.gltf");
  require_throws_with<dtx::UnsupportedError>([&] { read(path, diag); }, "meshopt.gltf: required extension EXT_meshopt_compression is not supported");
  // Used but not required: read, and listed.
  b.j["extensionsRequired"] = json::array();
  dtx::Asset a = read(b.write("meshopt_optional.gltf"), diag);
  CHECK(a.extensions_used == std::vector<std::string>{"EXT_meshopt_compression"});
}

TEST_CASE("gltf malformed: element counts above max_elements", "[read][gltf][malformed]") {
  GltfBuilder b = one_triangle();
  dtx::ReadOptions small;
  small.max_elements = 2;
  dtx::Diagnostics diag;
  const std::string path = b.write("limit.gltf");
  require_throws_with<dtx::InputError>([&] { read(path, diag, small); }, "accessor 0 count 3 exceeds the limit of 2 elements");
}

TEST_CASE("gltf malformed: sparse indices out of order or out of range", "[read][gltf][malformed][sparse]") {
  for (auto [indices, message] : {std::pair<std::vector<std::uint8_t>, std::string>{{2, 1}, "sparse indices are not strictly increasing (2 then 1)"},
                                  {{1, 9}, "sparse index 9 is out of range (count 3)"}}) {
    GltfBuilder b = one_triangle();
    const int si = b.view(indices);
    const int sv = b.view(std::vector<float>{0, 0, 1, 0, 0, 2});
    b.j["accessors"][0]["sparse"] = {
        {"count", 2}, {"indices", {{"bufferView", si}, {"componentType", kUByte}}}, {"values", {{"bufferView", sv}}}};
    dtx::Diagnostics diag;
    const std::string path = b.write("bad_sparse.gltf");
    require_throws_with<dtx::InputError>([&] { read(path, diag); }, message);
  }
}

TEST_CASE("gltf malformed: skins and animations", "[read][gltf][malformed][animation]") {
  dtx::Diagnostics diag;
  {
    GltfBuilder b = one_triangle();
    b.j["skins"] = {{{"joints", {0, 5}}}};
    const std::string path = b.write("bad_joint.gltf");
    require_throws_with<dtx::InputError>([&] { read(path, diag); }, "bad_joint.gltf: skin 0: joint 5 is not a node (1 nodes)");
  }
  {
    GltfBuilder b = one_triangle();
    const int times = b.data(std::vector<float>{0.0f, 1.0f, 1.0f}, kFloat, 3, "SCALAR");
    const int out = b.data(std::vector<float>(9, 0.0f), kFloat, 3, "VEC3");
    b.j["animations"] = {{{"samplers", {{{"input", times}, {"output", out}}}},
                          {"channels", {{{"sampler", 0}, {"target", {{"node", 0}, {"path", "scale"}}}}}}}};
    const std::string path = b.write("bad_times.gltf");
    require_throws_with<dtx::InputError>([&] { read(path, diag); }, "animation 0 channel 0: key times are not strictly increasing (key 2: 1.000000 after 1.000000)");
  }
  {
    GltfBuilder b = one_triangle();
    const int times = b.data(std::vector<float>{0.0f, 1.0f}, kFloat, 2, "SCALAR");
    const int out = b.data(std::vector<float>(6, 0.0f), kFloat, 2, "VEC3");
    b.j["animations"] = {{{"samplers", {{{"input", times}, {"output", out}, {"interpolation", "CUBICSPLINE"}}}},
                          {"channels", {{{"sampler", 0}, {"target", {{"node", 0}, {"path", "translation"}}}}}}}};
    const std::string path = b.write("short_cubic.gltf");
    require_throws_with<dtx::InputError>([&] { read(path, diag); }, "output has 2 values of 3, expected 6 (2 keys x 3 for CUBICSPLINE)");
  }
  {
    GltfBuilder b = one_triangle();
    b.j["nodes"][0]["children"] = {0};
    const std::string path = b.write("cycle.gltf");
    require_throws_with<dtx::InputError>([&] { read(path, diag); }, "cycle.gltf: node 0");
  }
}

TEST_CASE("gltf: Draco primitive whose indices accessor has no buffer view", "[read][gltf][draco]") {
  // The tinygltf 2.7 trap: this must not be rejected, and must decode all attributes.
  dtx::Diagnostics diag;
  dtx::Asset a = read(std::string(DTX_TEST_DATA) + "/gltf/CesiumMan/CesiumMan_draco.glb", diag);
  const auto& p = a.meshes.at(0).primitives.at(0);
  CHECK(p.draco);
  CHECK(p.triangles.rows() == 4672);
  // Every attribute decoded once into the Asset, with the format it was stored in.
  REQUIRE(p.attributes.size() == 5);
  CHECK(p.position.rows() == 3572);
  CHECK(p.normal.rows() == 3572);
  CHECK(p.joints.rows() == 3572);
  CHECK(p.weights.rows() == 3572);
  REQUIRE(p.other_attributes.size() == 1);
  CHECK(p.other_attributes[0].name == "TEXCOORD_0");
  CHECK(p.other_attributes[0].values.rows() == 3572);
  CHECK(p.other_attributes[0].values.cols() == 2);
  CHECK(p.formats.size() == 5);
  CHECK(p.formats.at("JOINTS_0").component == dtx::ComponentType::UInt16);
  // Corrupt compressed bytes: a clear error, not a crash.
  auto bytes = dtx_test::read_bytes(std::string(DTX_TEST_DATA) + "/gltf/BoxDraco/Box_Draco.glb");
  std::uint32_t json_len;
  std::memcpy(&json_len, bytes.data() + 12, 4);
  const std::size_t bin = 20 + json_len + 8;
  for (std::size_t i = bin; i < bin + 40 && i < bytes.size(); ++i) bytes[i] = 0xA5;
  const std::string path = dtx_test::write_bytes("corrupt_draco.glb", bytes);
  require_throws_with<dtx::InputError>([&] { read(path, diag); }, "corrupt_draco.glb: mesh 0 primitive 0 (Draco): Draco decoding failed");
}
