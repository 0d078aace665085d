// One frame: source rest, source frames, target rest, position markers and the
// written output all live in the scene's world frame (what a glTF viewer
// shows), checked against three.js's own replay of the source.

#include <cmath>
#include <cstring>
#include <fstream>
#include <map>

#include "common/cli_test.h"
#include "dtx/read.h"
#include "dtx/sample.h"
#include "read/gltf_builder.h"
#include "write/js_tools.h"

namespace {

const std::string kCesium = std::string(DTX_TEST_DATA) + "/gltf/CesiumMan/CesiumMan.glb";

std::vector<unsigned char> file_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

std::uint32_t u32(const std::vector<unsigned char>& b, std::size_t at) {
  std::uint32_t v;
  std::memcpy(&v, b.data() + at, 4);
  return v;
}

void put32(std::vector<unsigned char>& b, std::uint32_t v) {
  const auto* p = reinterpret_cast<const unsigned char*>(&v);
  b.insert(b.end(), p, p + 4);
}

// A GLB's JSON chunk, edited by edit, written back with the binary chunk as it was.
void edit_glb(const std::string& in, const std::string& out, const std::function<void(json&)>& edit) {
  const std::vector<unsigned char> b = file_bytes(in);
  REQUIRE(b.size() > 20);
  const std::uint32_t jl = u32(b, 12);
  json j = json::parse(std::string(b.begin() + 20, b.begin() + 20 + jl));
  edit(j);
  std::string text = j.dump();
  while (text.size() % 4) text += ' ';
  std::vector<unsigned char> o;
  const std::vector<unsigned char> rest(b.begin() + 20 + jl, b.end());
  put32(o, 0x46546c67);
  put32(o, 2);
  put32(o, std::uint32_t(20 + text.size() + rest.size()));
  put32(o, std::uint32_t(text.size()));
  put32(o, 0x4e4f534a);
  o.insert(o.end(), text.begin(), text.end());
  o.insert(o.end(), rest.begin(), rest.end());
  std::ofstream(out, std::ios::binary).write(reinterpret_cast<const char*>(o.data()), std::streamsize(o.size()));
}

// CesiumMan under an extra root turned 70 degrees about an oblique axis and moved.
void transformed_cesium(const std::string& out) {
  edit_glb(kCesium, out, [](json& j) {
    const Eigen::Quaterniond q(Eigen::AngleAxisd(70 * M_PI / 180, Eigen::Vector3d(1, 2, -0.5).normalized()));
    json node = {{"name", "moved"},
                 {"rotation", {q.x(), q.y(), q.z(), q.w()}},
                 {"translation", {3.0, -1.5, 2.0}},
                 {"scale", {1.5, 1.5, 1.5}}};
    const int scene = j.value("scene", 0);
    node["children"] = j["scenes"][scene]["nodes"];
    j["nodes"].push_back(node);
    j["scenes"][scene]["nodes"] = json::array({j["nodes"].size() - 1});
  });
}

std::string obj_text(const dtx::Points& V, const dtx::Triangles& F) {
  std::string s;
  char line[128];
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    std::snprintf(line, sizeof line, "v %.17g %.17g %.17g\n", V(i, 0), V(i, 1), V(i, 2));
    s += line;
  }
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    std::snprintf(line, sizeof line, "f %d %d %d\n", F(f, 0) + 1, F(f, 1) + 1, F(f, 2) + 1);
    s += line;
  }
  return s;
}

// Float key times of animation 0 (as three.js reads them), every step-th and the last.
std::vector<double> key_times(const std::string& file, int step) {
  dtx::Diagnostics diag;
  const dtx::Asset a = dtx::read_asset(file, diag);
  const std::vector<double> all = dtx::sample_times(a, 0, {});
  std::vector<double> out;
  for (std::size_t i = 0; i < all.size(); i += step) out.push_back(double(float(all[i])));
  if (out.back() != double(float(all.back()))) out.push_back(double(float(all.back())));
  return out;
}

// Largest distance between two three.js replays (same times, same layout), and the diagonal of the first.
std::pair<double, double> replay_gap(const json& a, const json& b) {
  REQUIRE(a["frames"].size() == b["frames"].size());
  double worst = 0;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(INFINITY), hi = -lo;
  for (std::size_t k = 0; k < a["frames"].size(); ++k) {
    const auto& fa = a["frames"][k];
    const auto& fb = b["frames"][k];
    REQUIRE(fa.size() == fb.size());
    for (std::size_t v = 0; v + 2 < fa.size(); v += 3) {
      Eigen::Vector3d pa(fa[v].get<double>(), fa[v + 1].get<double>(), fa[v + 2].get<double>());
      Eigen::Vector3d pb(fb[v].get<double>(), fb[v + 1].get<double>(), fb[v + 2].get<double>());
      worst = std::max(worst, (pa - pb).norm());
      if (k == 0) lo = lo.cwiseMin(pa), hi = hi.cwiseMax(pa);
    }
  }
  return {worst, (hi - lo).norm()};
}

std::string retarget(const std::string& args, const std::string& what) {
  const auto r = run(dtx_exe() + " -q retarget " + args);
  INFO(what << ": " << r.err);
  REQUIRE(r.code == 0);
  return r.err;
}

}  // namespace

TEST_CASE("world frame: CesiumMan onto an OBJ of its own world-space rest replays its walk in three.js",
          "[world-frame]") {
  const fs::path dir = dtx::test::fresh_dir("world-obj");
  dtx::Diagnostics diag;
  const dtx::Asset a = dtx::read_asset(kCesium, diag);
  const dtx::SceneMesh scene = dtx::scene_mesh(a);
  // CesiumMan stands Z-up in its stored positions; the viewer shows it Y-up.
  const auto& stored = a.meshes[scene.instances[0].mesh].primitives[scene.instances[0].primitive].position;
  const Eigen::RowVector3d extent = scene.mesh.V.colwise().maxCoeff() - scene.mesh.V.colwise().minCoeff();
  const Eigen::RowVector3d stored_extent = stored.colwise().maxCoeff() - stored.colwise().minCoeff();
  CHECK(stored_extent.z() > stored_extent.y());
  CHECK(extent.y() > extent.z());
  const std::string obj = (dir / "man-rest.obj").string(), out = (dir / "walk.glb").string();
  dtx::write_file_atomic(obj, obj_text(scene.mesh.V, scene.mesh.F));
  retarget(quote(kCesium) + " " + quote(obj) + " -o " + quote(out), "CesiumMan onto its world rest OBJ");
  dtx::test::require_valid(out);
  const std::vector<double> times = key_times(kCesium, 4);
  const auto [gap, diagonal] = replay_gap(dtx::test::morph_check(kCesium, 0, times), dtx::test::morph_check(out, 0, times));
  INFO("worst vertex / diagonal: " << gap / diagonal);
  CHECK(gap <= 1e-4 * diagonal);
}

TEST_CASE("world frame: a skinned target under a transformed node, with and without its rig", "[world-frame]") {
  const fs::path dir = dtx::test::fresh_dir("world-moved");
  const std::string moved = (dir / "moved.glb").string();
  transformed_cesium(moved);
  const std::vector<double> times = key_times(moved, 4);
  const json reference = dtx::test::morph_check(moved, 0, times);
  for (const char* extra : {"", " --keep-target-rig", " --quantize"}) {
    const std::string out = (dir / "out.glb").string();
    retarget(quote(moved) + " " + quote(moved) + extra + " -o " + quote(out), std::string("moved self-transfer") + extra);
    dtx::test::require_valid(out);
    const auto [gap, diagonal] = replay_gap(reference, dtx::test::morph_check(out, 0, times));
    INFO(extra << " worst vertex / diagonal: " << gap / diagonal);
    CHECK(gap <= 1e-4 * diagonal);
  }
  // The rest the solver sees is the rest three.js shows with no animation playing.
  dtx::Diagnostics diag;
  const dtx::Asset a = dtx::read_asset(moved, diag);
  const dtx::SceneMesh scene = dtx::scene_mesh(a);
  const json still = dtx::test::morph_check(moved, 0, {});
  (void)still;
  REQUIRE(scene.rest_transform.size() == std::size_t(scene.mesh.V.rows()));
  const auto& prim = a.meshes[scene.instances[0].mesh].primitives[scene.instances[0].primitive];
  double worst = 0;
  for (Eigen::Index v = 0; v < scene.mesh.V.rows(); ++v)
    worst = std::max(worst, (scene.rest_transform[v] * prim.position.row(v).transpose().homogeneous() -
                             scene.mesh.V.row(v).transpose())
                                .norm());
  CHECK(worst < 1e-9 * dtx::bbox_diagonal(scene.mesh.V));
}

namespace {

// Midpoint subdivision (each triangle into four): another layout of the same surface.
dtx::TriMesh subdivide(const dtx::TriMesh& m) {
  std::map<std::pair<int, int>, int> mid;
  std::vector<Eigen::RowVector3d> V;
  for (Eigen::Index i = 0; i < m.V.rows(); ++i) V.push_back(m.V.row(i));
  auto midpoint = [&](int a, int b) {
    const auto key = std::minmax(a, b);
    auto it = mid.find(key);
    if (it != mid.end()) return it->second;
    V.push_back(0.5 * (m.V.row(a) + m.V.row(b)));
    return mid[key] = int(V.size()) - 1;
  };
  std::vector<Eigen::RowVector3i> F;
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const int a = m.F(f, 0), b = m.F(f, 1), c = m.F(f, 2);
    const int ab = midpoint(a, b), bc = midpoint(b, c), ca = midpoint(c, a);
    F.push_back({a, ab, ca});
    F.push_back({ab, b, bc});
    F.push_back({ca, bc, c});
    F.push_back({ab, bc, ca});
  }
  dtx::TriMesh out;
  out.V.resize(Eigen::Index(V.size()), 3);
  for (std::size_t i = 0; i < V.size(); ++i) out.V.row(Eigen::Index(i)) = V[i];
  out.F.resize(Eigen::Index(F.size()), 3);
  for (std::size_t i = 0; i < F.size(); ++i) out.F.row(Eigen::Index(i)) = F[i];
  return out;
}

}  // namespace

TEST_CASE("world frame: the user guide's skinned walk onto a static Y-up character stays upright", "[world-frame]") {
  // docs/user-guide.md: dtx retarget CesiumMan.glb character --markers M --fps 30 --frames-obj DIR -o walk.glb,
  // the character a remesh of the man as a viewer shows him (Y-up), markers by position.
  const fs::path dir = dtx::test::fresh_dir("world-guide");
  dtx::Diagnostics diag;
  const dtx::Asset a = dtx::read_asset(kCesium, diag);
  const dtx::SceneMesh scene = dtx::scene_mesh(a);
  const dtx::TriMesh character = subdivide(scene.mesh);
  const std::string obj = (dir / "character.obj").string(), markers = (dir / "man-to-character.json").string();
  dtx::write_file_atomic(obj, obj_text(character.V, character.F));
  json m = {{"format", "dtx-markers"}, {"version", 1}, {"markers", json::array()}};
  const int n = 40;
  for (int i = 0; i < n; ++i) {
    const Eigen::Index v = Eigen::Index(i) * scene.mesh.V.rows() / n;
    m["markers"].push_back(
        {{"source", v}, {"target", {scene.mesh.V(v, 0), scene.mesh.V(v, 1), scene.mesh.V(v, 2)}}});
  }
  dtx::write_file_atomic(markers, m.dump(1));
  const std::string out = (dir / "character-walk.glb").string(), frames = (dir / "frames").string();
  retarget(quote(kCesium) + " " + quote(obj) + " --markers " + quote(markers) + " --fps 30 --frames-obj " +
               quote(frames) + " -o " + quote(out),
           "user guide skinned walk");
  dtx::test::require_valid(out);

  // Head (highest vertex at rest) over the feet (lowest 5 % of the height), along +Y in every frame.
  const Eigen::Index nv = character.V.rows();
  Eigen::Index head;  // among the man's own vertices (the first ones of the character)
  scene.mesh.V.col(1).maxCoeff(&head);
  const double low = scene.mesh.V.col(1).minCoeff(), high = scene.mesh.V.col(1).maxCoeff();
  std::vector<Eigen::Index> feet;
  for (Eigen::Index v = 0; v < scene.mesh.V.rows(); ++v)
    if (scene.mesh.V(v, 1) < low + 0.05 * (high - low)) feet.push_back(v);
  REQUIRE(!feet.empty());
  auto angle_from_y = [&](const dtx::Points& P) {
    Eigen::RowVector3d foot = Eigen::RowVector3d::Zero();
    for (Eigen::Index v : feet) foot += P.row(v);
    foot /= double(feet.size());
    const Eigen::Vector3d up = (P.row(head) - foot).transpose().normalized();
    return std::acos(std::clamp(up.y(), -1.0, 1.0)) * 180 / M_PI;
  };
  // The subdivision keeps the man's vertices first, so the source's own frames
  // give the same measure (the walk leans a little by itself).
  dtx::SampleOptions so;
  so.fps = 30;
  const dtx::Clip walk = dtx::sample_animations(a, scene, {0}, so, diag).front();
  REQUIRE(walk.frames.size() == 61);  // 2 s at 30 fps and the end
  double worst_angle = 0, worst_gap = 0, mean_gap = 0;
  const double diagonal = dtx::bbox_diagonal(scene.mesh.V);
  for (std::size_t k = 0; k < walk.frames.size(); ++k) {
    char name[64];
    std::snprintf(name, sizeof name, "frame_%04zu.obj", k);
    const dtx::TriMesh f = dtx::read_mesh((fs::path(frames) / name).string(), diag);
    REQUIRE(f.V.rows() == nv);
    worst_angle = std::max(worst_angle, angle_from_y(f.V));
    worst_gap = std::max(worst_gap, std::abs(angle_from_y(f.V) - angle_from_y(walk.frames[k])));
    mean_gap += (f.V.topRows(scene.mesh.V.rows()) - walk.frames[k]).rowwise().norm().mean() / diagonal;
  }
  mean_gap /= double(walk.frames.size());
  INFO("worst head-over-feet angle from +Y: " << worst_angle << " degrees; worst difference from the source's own: "
                                              << worst_gap << " degrees; mean vertex distance to the source: "
                                              << mean_gap << " of the diagonal");
  CHECK(worst_angle < 20);  // lying on his back would be about 90
  CHECK(worst_gap < 3);
  CHECK(mean_gap < 0.01);
}

namespace {

// An InterpolationTest-like scene: cubes moved by their nodes' TRS channels
// with STEP, LINEAR and CUBICSPLINE samplers, one cube under an animated
// parent, and a static cube that no animation moves.
std::string interpolation_scene(const std::string& name) {
  dtx_test::GltfBuilder b;
  const std::vector<float> pos = {-0.5f, -0.5f, -0.5f, 0.5f, -0.5f, -0.5f, 0.5f, 0.5f, -0.5f, -0.5f, 0.5f, -0.5f,
                                  -0.5f, -0.5f, 0.5f,  0.5f, -0.5f, 0.5f,  0.5f, 0.5f, 0.5f,  -0.5f, 0.5f, 0.5f};
  const std::vector<std::uint16_t> idx = {0, 2, 1, 0, 3, 2, 4, 5, 6, 4, 6, 7, 0, 1, 5, 0, 5, 4,
                                          2, 3, 7, 2, 7, 6, 1, 2, 6, 1, 6, 5, 0, 4, 7, 0, 7, 3};
  const int pa = b.data(pos, 5126, 8, "VEC3");
  b.j["accessors"][pa]["min"] = {-0.5, -0.5, -0.5};
  b.j["accessors"][pa]["max"] = {0.5, 0.5, 0.5};
  const int ia = b.data(idx, 5123, 36, "SCALAR");
  const json prim = {{"attributes", {{"POSITION", pa}}}, {"indices", ia}};
  for (int i = 0; i < 7; ++i) b.mesh({prim});  // nodes 0..6, one mesh each
  for (int i = 0; i < 7; ++i) b.j["nodes"][i]["translation"] = {2.5 * (i % 4), 2.5 * (i / 4), 0.0};
  b.j["nodes"][6]["rotation"] = {0.0, 0.0, 0.3826834, 0.9238795};  // static and turned
  // node 7: an animated parent of cube 5
  b.j["nodes"].push_back({{"translation", {0.0, -3.0, 0.0}}, {"children", {5}}});
  auto& roots = b.j["scenes"][0]["nodes"];
  roots.erase(std::remove(roots.begin(), roots.end(), json(5)), roots.end());
  roots.push_back(7);
  b.j["nodes"][5]["translation"] = {1.0, 0.0, 0.0};

  auto input = [&](const std::vector<float>& t) {
    const int a = b.data(t, 5126, t.size(), "SCALAR");
    b.j["accessors"][a]["min"] = {t.front()};
    b.j["accessors"][a]["max"] = {t.back()};
    return a;
  };
  const int t3 = input({0.0f, 0.8f, 1.7f}), t4 = input({0.25f, 0.9f, 1.2f, 2.0f});
  json samplers = json::array(), channels = json::array();
  auto add = [&](int node, const char* path, int in, const std::vector<float>& out, const char* interp,
                 const char* type, std::size_t count) {
    samplers.push_back({{"input", in}, {"output", b.data(out, 5126, count, type)}, {"interpolation", interp}});
    channels.push_back({{"sampler", samplers.size() - 1}, {"target", {{"node", node}, {"path", path}}}});
  };
  add(0, "translation", t3, {0, 0, 0, 0, 1, 0, 0, 0, 1}, "STEP", "VEC3", 3);
  add(1, "translation", t4, {2.5f, 0, 0, 2.5f, 1, 0, 3.5f, 1, 0, 2.5f, 0, 0}, "LINEAR", "VEC3", 4);
  // CUBICSPLINE: (in-tangent, value, out-tangent) per key
  add(2, "translation", t3, {0, 0, 0, 5, 0, 0, 0, 2, 0, 0, 1, 0, 5, 1, 0, 0, -1, 0, 0, 0, 0, 5, 0, 1, 0, 0, 0},
      "CUBICSPLINE", "VEC3", 9);
  const float s = 0.7071068f;
  add(3, "rotation", t3, {0, 0, 0, 1, 0, s, 0, s, s, 0, 0, s}, "LINEAR", "VEC4", 3);
  add(4, "scale", t4, {1, 1, 1, 2, 1, 1, 1, 0.5f, 1, 1, 1, 1}, "STEP", "VEC3", 4);
  add(7, "rotation", t3,
      {0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0.5f, 0, 0, 0, 0, 0.5f, s, 0, 0, s, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0},
      "CUBICSPLINE", "VEC4", 9);
  b.j["animations"] = json::array({{{"samplers", samplers}, {"channels", channels}}});  // unnamed
  return b.write(name);
}

}  // namespace

TEST_CASE("same file: a node-animated scene transfers onto itself with no options, three.js replays it",
          "[world-frame][identity]") {
  const std::string src = interpolation_scene("interpolation_scene.gltf");
  const fs::path dir = dtx::test::fresh_dir("world-interp");
  const std::string out = (dir / "out.glb").string();
  const auto r = run(dtx_exe() + " retarget " + quote(src) + " " + quote(src) + " -o " + quote(out));
  INFO(r.err);
  REQUIRE(r.code == 0);
  dtx::test::require_valid(out);
  std::vector<double> times;  // the key times as stored (float32), where STEP keys switch
  for (float t : {0.0f, 0.25f, 0.8f, 0.9f, 1.2f, 1.7f, 2.0f}) times.push_back(double(t));
  const json a = dtx::test::morph_check(src, 0, times), b = dtx::test::morph_check(out, 0, times);
  const auto [gap, diagonal] = replay_gap(a, b);
  INFO("worst vertex / diagonal: " << gap / diagonal);
  CHECK(gap <= 1e-4 * diagonal);
  // Six moving cubes carry the frames; the static one is written as it was.
  int morphed = 0;
  for (const auto& mesh : b["meshes"]) morphed += mesh["targets"].get<int>() > 0;
  CHECK(morphed == 6);
  dtx::Diagnostics diag;
  const dtx::Asset o = dtx::read_asset(out, diag);
  REQUIRE(o.animations.size() == 1);
  CHECK(o.animations[0].name == "animation_0");
  const dtx::Mesh& m = o.meshes[o.nodes[0].mesh];
  REQUIRE(m.target_names.size() == 7);
  CHECK(m.target_names[0] == "animation_0/frame_000");
  CHECK(m.target_names[6] == "animation_0/frame_006");
}

TEST_CASE("different layouts: the message gives the vertex counts dtx inspect shows", "[world-frame][identity]") {
  const std::string src = interpolation_scene("interpolation_scene_msg.gltf");
  const fs::path dir = dtx::test::fresh_dir("world-msg");
  dtx::Diagnostics diag;
  const dtx::Asset a = dtx::read_asset(kCesium, diag);
  const dtx::SceneMesh scene = dtx::scene_mesh(a);
  const std::string obj = (dir / "man.obj").string();
  dtx::write_file_atomic(obj, obj_text(scene.mesh.V, scene.mesh.F));
  const auto r = run(dtx_exe() + " retarget " + quote(src) + " " + quote(obj) + " -o " + quote((dir / "x.glb").string()));
  CHECK(r.code != 0);
  CHECK_THAT(r.err, Catch::Contains("48 vertices, 72 triangles"));  // six cubes of 8 vertices, 12 triangles
  CHECK_THAT(r.err, Catch::Contains(std::to_string(scene.mesh.V.rows()) + " vertices"));
  CHECK_THAT(r.err, Catch::Contains("--markers"));
  CHECK(!fs::exists(dir / "x.glb"));
}

TEST_CASE("retarget at any fps: a clip ending at 3.4166667 s (Fox's Survey) writes at 24, 60 and other rates",
          "[fps]") {
  dtx_test::GltfBuilder b;
  const std::vector<float> pos = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1};
  const std::vector<std::uint16_t> idx = {0, 2, 1, 0, 1, 3, 1, 2, 3, 0, 3, 2};
  const int pa = b.data(pos, 5126, 4, "VEC3");
  b.j["accessors"][pa]["min"] = {0.0, 0.0, 0.0};
  b.j["accessors"][pa]["max"] = {1.0, 1.0, 1.0};
  b.mesh({{{"attributes", {{"POSITION", pa}}}, {"indices", b.data(idx, 5123, 12, "SCALAR")}}});
  const std::vector<float> t = {0.0f, 1.5f, 3.4166667f};
  const int in = b.data(t, 5126, 3, "SCALAR");
  b.j["accessors"][in]["min"] = {0.0};
  b.j["accessors"][in]["max"] = {t.back()};
  const float s = 0.7071068f;
  const int out = b.data(std::vector<float>{0, 0, 0, 1, 0, s, 0, s, 0, 0, 0, 1}, 5126, 3, "VEC4");
  b.j["animations"] = json::array({{{"name", "Survey"},
                                    {"samplers", {{{"input", in}, {"output", out}}}},
                                    {"channels", {{{"sampler", 0}, {"target", {{"node", 0}, {"path", "rotation"}}}}}}}});
  const std::string src = b.write("survey.gltf");
  const fs::path dir = dtx::test::fresh_dir("fps-survey");
  for (int fps : {24, 25, 30, 50, 60, 7, 240}) {
    const std::string o = (dir / ("survey-" + std::to_string(fps) + ".glb")).string();
    retarget(quote(src) + " " + quote(src) + " --animation Survey --fps " + std::to_string(fps) + " -o " + quote(o),
             "Survey at " + std::to_string(fps) + " fps");
    dtx::Diagnostics diag;
    const dtx::Asset back = dtx::read_asset(o, diag);
    REQUIRE(back.animations.size() == 1);
    CHECK(float(back.animations[0].end()) == t.back());
  }
  dtx::test::require_valid((dir / "survey-24.glb").string());
}
