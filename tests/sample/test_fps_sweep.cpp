// --fps sampling: every rate gives key times that are strictly increasing in
// single precision (glTF stores float32 key times), start at the clip's start
// and end on its end exactly.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>

#include "dtx/read.h"
#include "dtx/sample.h"

namespace {

// Checks the sampled times of one clip; returns a message for the first problem.
std::string problem(const std::vector<double>& t, double start, double end, double fps) {
  if (t.empty()) return "no times";
  if (t.front() != start) return "first time " + std::to_string(t.front()) + " is not the start";
  if (t.back() != end) return "last time " + std::to_string(t.back()) + " is not the end";
  for (std::size_t i = 1; i < t.size(); ++i) {
    if (!(static_cast<float>(t[i]) > static_cast<float>(t[i - 1])))
      return "key " + std::to_string(i) + " does not follow key " + std::to_string(i - 1) + " in float32";
    // no gap longer than one step (plus what float32 merging may take away)
    const float f = static_cast<float>(std::abs(t[i]));
    const double spacing = double(std::nextafter(f, INFINITY)) - double(f);
    if (fps > 0 && t[i] - t[i - 1] > 1.0 / fps + 2 * spacing + 1e-12)
      return "gap " + std::to_string(t[i] - t[i - 1]) + " s after key " + std::to_string(i - 1);
  }
  if (fps > 0) {
    // as many keys as uniform steps, unless float32 cannot hold them apart
    const double steps = std::ceil((end - start) * fps - 1e-9) + 1;
    if (double(t.size()) > steps) return std::to_string(t.size()) + " keys for " + std::to_string(steps) + " steps";
  }
  return "";
}

dtx::Asset one_clip(const std::vector<std::vector<double>>& channel_times) {
  dtx::Asset a;
  dtx::Primitive p;
  p.position.resize(3, 3);
  p.position << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  p.triangles.resize(1, 3);
  p.triangles << 0, 1, 2;
  a.meshes.push_back({"m", {p}, {}, {}});
  dtx::Node n;
  n.mesh = 0;
  a.nodes.push_back(n);
  a.roots = {0};
  dtx::Animation an;
  for (const auto& times : channel_times) {
    dtx::Channel c;
    c.node = 0;
    c.path = dtx::AnimPath::Translation;
    c.input = times;
    c.output = Eigen::MatrixXd::Zero(Eigen::Index(times.size()), 3);
    for (Eigen::Index k = 0; k < c.output.rows(); ++k) c.output(k, 0) = double(k);
    an.channels.push_back(c);
  }
  a.animations.push_back(an);
  return a;
}

}  // namespace

TEST_CASE("fps 1..240 on every clip of the test data: float32-increasing times from start to end", "[sample][fps]") {
  int clips = 0;
  for (const auto& e : std::filesystem::recursive_directory_iterator(std::string(DTX_TEST_DATA) + "/gltf")) {
    const std::string ext = e.path().extension().string();
    if (ext != ".gltf" && ext != ".glb") continue;
    dtx::Diagnostics diag;
    const dtx::Asset a = dtx::read_asset(e.path().string(), diag);
    for (int k = 0; k < int(a.animations.size()); ++k, ++clips)
      for (int fps = 0; fps <= 240; ++fps) {
        dtx::SampleOptions o;
        o.fps = fps;
        const std::vector<double> t = dtx::sample_times(a, k, o);
        INFO(e.path().string() << " animation " << k << " at " << fps << " fps");
        CHECK(problem(t, a.animations[k].start(), a.animations[k].end(), fps) == "");
      }
  }
  CHECK(clips > 0);
}

TEST_CASE("fps sweep on awkward clips: Fox's Survey, late starts, float32-coarse times", "[sample][fps]") {
  const double survey_end = double(3.4166667f);  // Fox's Survey: 0 .. 3.4166667 s as stored
  const std::vector<std::vector<std::vector<double>>> clips = {
      {{0.0, survey_end}},
      {{double(0.0416667f), double(1.7083334f), double(10.000001f)}},
      {{double(1.0f / 3), double(2.0f / 3)}, {0.5, double(7.0f / 3)}},
      {{100000.0, double(100001.3f)}},          // float32 steps of 1/128 s here: 240 fps keys merge
      {{16777216.0, 16777216.0 + 5}},           // steps of 2 s in float32
      {{0.0, 1.0, 1.0 + 1e-9, 2.0}},            // two keys one float32 apart at most
  };
  for (std::size_t c = 0; c < clips.size(); ++c) {
    const dtx::Asset a = one_clip(clips[c]);
    for (int fps = 0; fps <= 240; ++fps) {
      dtx::SampleOptions o;
      o.fps = fps;
      const std::vector<double> t = dtx::sample_times(a, 0, o);
      INFO("clip " << c << " at " << fps << " fps");
      CHECK(problem(t, a.animations[0].start(), a.animations[0].end(), fps) == "");
    }
  }
  // The Survey at 24 fps: 82 steps and the end, 83 keys (81/24 = 3.375 s is the last step).
  dtx::SampleOptions o;
  o.fps = 24;
  const std::vector<double> t = dtx::sample_times(one_clip(clips[0]), 0, o);
  CHECK(t.size() == 83);
  CHECK(t[81] == Approx(81.0 / 24));
  // sample_animations uses the same times
  const dtx::Asset a = one_clip(clips[0]);
  const dtx::SceneMesh s = dtx::scene_mesh(a);
  dtx::Diagnostics diag;
  CHECK(dtx::sample_animations(a, s, {0}, o, diag).front().times == t);
}
