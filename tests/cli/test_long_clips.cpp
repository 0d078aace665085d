// Long clips (docs/transfer.md, "Long clips: the default basis"): beyond 64
// frames dtx retarget writes a basis at 1e-4 of the diagonal by default;
// --max-error 0 writes one target per frame; up to 64 frames nothing changes.

#include <catch2/catch.hpp>

#include <map>

#include <nlohmann/json.hpp>

#include "common/run_command.h"
#include "dtx/atomic_file.h"
#include "dtx/read.h"
#include "dtx/sample.h"
#include "write/js_tools.h"

namespace fs = std::filesystem;
using dtx::test::dtx_exe;
using dtx::test::quote;
using dtx::test::run;
using nlohmann::json;

namespace {

const std::string kCesium = std::string(DTX_TEST_DATA) + "/gltf/CesiumMan/CesiumMan.glb";

// Sampled world-space poses of every clip of a file, concatenated, and the
// range of every weight its animations hold.
struct Played {
  std::vector<dtx::Points> frames;
  double lo = 1e300, hi = -1e300;
};

Played play(const std::string& file) {
  dtx::Diagnostics diag;
  const dtx::Asset a = dtx::read_asset(file, diag);
  const dtx::SceneMesh scene = dtx::scene_mesh(a);
  Played p;
  std::vector<int> all;
  for (int i = 0; i < static_cast<int>(a.animations.size()); ++i) {
    all.push_back(i);
    for (const dtx::Channel& c : a.animations[std::size_t(i)].channels)
      if (c.path == dtx::AnimPath::Weights && c.output.size())
        p.lo = std::min(p.lo, c.output.minCoeff()), p.hi = std::max(p.hi, c.output.maxCoeff());
  }
  for (dtx::Clip& c : dtx::sample_animations(a, scene, all, {}, diag))
    for (dtx::Points& f : c.frames) p.frames.push_back(std::move(f));
  return p;
}

json retarget(const fs::path& dir, const std::string& name, const std::string& options) {
  const std::string out = (dir / (name + ".glb")).string(), rep = (dir / (name + ".json")).string();
  const auto r = run(dtx_exe() + " -q retarget " + quote(kCesium) + " " + quote(kCesium) + " -o " + quote(out) +
                     " --report " + quote(rep) + " " + options);
  INFO(name << ": " << r.err);
  REQUIRE(r.code == 0);
  return json::parse(dtx::read_file(rep));
}

}  // namespace

TEST_CASE("long clips: beyond 64 frames the default is a basis within its reported error of every frame") {
  const fs::path dir = dtx::test::fresh_dir("long-clips");
  // CesiumMan's walk at 50 fps: 101 frames
  const json def = retarget(dir, "default", "--fps 50");
  const json exact = retarget(dir, "exact", "--fps 50 --max-error 0");
  const json sign = retarget(dir, "signed", "--fps 50 --weights signed");
  REQUIRE(def["counts"]["frames"] == 101);
  CHECK(def["choices"]["basis"] == "default");
  const int size = def["counts"]["basis_size"].get<int>();
  const double error = def["counts"]["basis_error"].get<double>();
  CHECK(size > 1);
  CHECK(size < 50);
  CHECK(def["counts"]["morph_targets_written"] == size);
  CHECK(error > 0);
  CHECK(error <= 1e-4);
  CHECK(exact["choices"]["basis"] == "none");
  CHECK(exact["counts"]["morph_targets_written"] == 101);
  CHECK(exact["counts"].count("basis_size") == 0);
  CHECK(def["counts"]["output_bytes"].get<double>() < 0.5 * exact["counts"]["output_bytes"].get<double>());
  // signed weights: the same basis without the offset target
  CHECK(sign["counts"]["basis_size"].get<int>() + 1 == size);

  const std::string def_file = (dir / "default.glb").string();
  dtx::test::require_valid(def_file);
  const Played b = play(def_file), e = play((dir / "exact.glb").string()), s = play((dir / "signed.glb").string());
  CHECK(b.lo >= 0.0);  // nonnegative weights by default
  CHECK(b.hi <= 1.0);
  CHECK(s.lo < 0.0);
  REQUIRE(b.frames.size() == 101);
  REQUIRE(e.frames.size() == 101);
  // the error is a fraction of the rest mesh's diagonal (the target as read), not of a posed frame's
  dtx::Diagnostics rd;
  const double diagonal = dtx::bbox_diagonal(dtx::scene_mesh(dtx::read_asset(kCesium, rd)).mesh.V);
  double worst = 0, worst_signed = 0;  // the signed file: the same basis without the shift
  for (std::size_t k = 0; k < b.frames.size(); ++k) {
    worst = std::max(worst, (b.frames[k] - e.frames[k]).rowwise().norm().maxCoeff());
    worst_signed = std::max(worst_signed, (s.frames[k] - e.frames[k]).rowwise().norm().maxCoeff());
  }

  INFO("worst vertex / diagonal " << worst / diagonal << ", reported " << error);
  // the reported error, plus float storage of the deltas and weights
  CHECK(worst <= error * diagonal + 2e-6 * diagonal);
  CHECK(worst >= 0.25 * error * diagonal);  // and it is a real approximation
  CHECK(worst_signed <= sign["counts"]["basis_error"].get<double>() * diagonal + 2e-6 * diagonal);
}

TEST_CASE("long clips: up to 64 frames the default output is one target per frame, as with --max-error 0") {
  const fs::path dir = dtx::test::fresh_dir("long-clips-short");
  // the walk at its 49 key times
  const json def = retarget(dir, "default", "");
  const json exact = retarget(dir, "exact", "--max-error 0");
  CHECK(def["counts"]["frames"] == 49);
  CHECK(def["choices"]["basis"] == "none");
  CHECK(def["counts"]["morph_targets_written"] == 49);
  CHECK(dtx::read_file((dir / "default.glb").string()) == dtx::read_file((dir / "exact.glb").string()));
}

TEST_CASE("long clips: an unknown --weights kind is a usage error, with no output") {
  const fs::path dir = dtx::test::fresh_dir("long-clips-usage");
  const auto r = run(dtx_exe() + " -q retarget " + quote(kCesium) + " " + quote(kCesium) + " -o " +
                     quote((dir / "x.glb").string()) + " --weights clamped");
  CHECK(r.code == 2);
  CHECK(r.err.find("--weights") != std::string::npos);
  CHECK_FALSE(fs::exists(dir / "x.glb"));
}

namespace {

// The files of a folder (name -> bytes).
std::map<std::string, std::string> folder_files(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) out[e.path().filename().string()] = dtx::read_file(e.path().string());
  return out;
}

}  // namespace

TEST_CASE("long clips: streamed in blocks, the output is the one-block output byte for byte") {
  // frames are sampled, transferred and spilled --block-frames at a time and
  // the writer reads them back in its own blocks: neither may change a byte
  const fs::path dir = dtx::test::fresh_dir("long-clips-blocks");
  for (const std::string& mode : {std::string("--fps 50"), std::string("--fps 30 --max-error 0")}) {
    INFO(mode);
    const json one = retarget(dir, "one", mode + " --block-frames 100000 --frames-obj " + quote((dir / "one-obj").string()));
    CHECK(one["counts"]["block_frames"] == one["counts"]["frames"]);
    const std::string reference = dtx::read_file((dir / "one.glb").string());
    const auto reference_obj = folder_files(dir / "one-obj");
    REQUIRE(reference_obj.size() == one["counts"]["frames"].get<std::size_t>());
    for (int block : {1, 7}) {
      const std::string name = "block" + std::to_string(block);
      const json r = retarget(dir, name, mode + " --block-frames " + std::to_string(block) + " --frames-obj " +
                                             quote((dir / (name + "-obj")).string()));
      // rounded up to the transfer's back-substitution block, and several blocks
      CHECK(r["counts"]["block_frames"].get<int>() >= block);
      CHECK(r["counts"]["block_frames"].get<int>() < r["counts"]["frames"].get<int>());
      CHECK(r["counts"]["output_bytes"] == one["counts"]["output_bytes"]);
      CHECK(dtx::read_file((dir / (name + ".glb")).string()) == reference);
      CHECK(folder_files(dir / (name + "-obj")) == reference_obj);
    }
  }
  // the spilled frames leave nothing behind: only the outputs and reports
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string n = e.path().filename().string();
    INFO(n);
    CHECK((e.is_directory() || n.size() > 5));
    CHECK(n.rfind(".dtx", 0) != 0);
  }
}

TEST_CASE("long clips: a streamed run refused by the quality gate leaves no output and no frames") {
  // the folds are known once every block is transferred: nothing, not even
  // the OBJ frames' folder, may be written before
  const fs::path dir = dtx::test::fresh_dir("long-clips-gate"), failed = dtx::test::fresh_dir("long-clips-gate-failed");
  const std::string src = quote(std::string(DTX_SOURCE_DIR) + "/samples/source.gltf");
  const std::string report = (dir / "r.json").string();
  REQUIRE(run(dtx_exe() + " -q retarget " + src + " " + src + " -o " + quote((dir / "x.glb").string()) +
              " --report " + quote(report))
              .code == 0);
  const int folds = json::parse(dtx::read_file(report))["counts"]["target_flipped_triangles_max"].get<int>();
  REQUIRE(folds > 0);
  const auto r = run(dtx_exe() + " -q retarget " + src + " " + src + " -o " + quote((failed / "x.glb").string()) +
                     " --block-frames 2 --frames-obj " + quote((failed / "obj").string()) + " --max-folds " +
                     std::to_string(folds - 1));
  INFO(r.err);
  CHECK(r.code == 10);
  CHECK(fs::is_empty(failed));
}
