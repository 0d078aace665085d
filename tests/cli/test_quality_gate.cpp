// Orientation choice in the report, and the quality gate: poor fits and folds
// warn; --max-fit-distance / --max-folds fail with exit 10 and no output.

#include "common/cli_test.h"

namespace {

// The samples' markers with each target position moved two markers on:
// every marker pairs two different body points.
std::string shuffled_markers(const fs::path& dir) {
  json m = json::parse(dtx::read_file(kSamples + "markers.json"));
  json& list = m["markers"];
  const std::size_t n = list.size();
  std::vector<json> targets;
  for (const json& e : list) targets.push_back(e["target"]);
  for (std::size_t k = 0; k < n; ++k) list[k]["target"] = targets[(k + 2) % n];
  m.erase("$schema");
  const std::string path = (dir / "shuffled.json").string();
  dtx::write_file_atomic(path, m.dump(1));
  return path;
}

std::string retarget(const std::string& markers, const std::string& out, const std::string& extra = {}) {
  return dtx_exe() + " retarget " + quote(kSamples + "source.gltf") + " " + quote(kSamples + "target.gltf") +
         " --markers " + quote(markers) + " -o " + quote(out) + extra;
}

}  // namespace

TEST_CASE("quality gate: good markers pass, shuffled markers warn, and fail under --max-fit-distance") {
  const fs::path dir = dtx::test::fresh_dir("quality-gate");
  const std::string good = (dir / "good.glb").string(), bad = (dir / "bad.glb").string();
  const std::string good_report = (dir / "good.json").string(), bad_report = (dir / "bad.json").string();

  const auto ok = run(retarget(kSamples + "markers.json", good,
                               " --max-fit-distance 0.004 --report " + quote(good_report)));
  INFO(ok.err);
  REQUIRE(ok.code == 0);
  CHECK(fs::exists(good));
  CHECK_THAT(ok.err, !Contains("poor"));
  const json gr = json::parse(dtx::read_file(good_report));
  CHECK(gr["counts"]["fit_mean_distance"].get<double>() < 0.004);
  CHECK(gr["choices"]["orientation"] == "identity");  // source and target stand in the same frame
  CHECK(gr["counts"]["orientation_measured_degrees"].get<double>() < 5);

  const std::string shuffled = shuffled_markers(dir);
  const auto warned = run(retarget(shuffled, bad, " --report " + quote(bad_report)));
  INFO(warned.err);
  REQUIRE(warned.code == 0);
  CHECK_THAT(warned.err, Contains("poor"));
  const json br = json::parse(dtx::read_file(bad_report));
  CHECK(br["counts"]["fit_mean_distance"].get<double>() > 0.004);
  CHECK(!br["warnings"].empty());
  fs::remove(bad);

  const auto failed = run(retarget(shuffled, bad, " --max-fit-distance 0.004 --fitted " +
                                                      quote((dir / "fitted.obj").string()) + " --report " +
                                                      quote(bad_report)));
  CHECK(failed.code == 10);
  CHECK_THAT(failed.err, Contains("--max-fit-distance"));
  CHECK(!fs::exists(bad));
  CHECK(!fs::exists(dir / "fitted.obj"));
  CHECK(json::parse(dtx::read_file(bad_report))["status"] == "quality");

  // --max-fit-distance needs markers.
  CHECK(run(dtx_exe() + " retarget " + quote(kSamples + "source.gltf") + " " + quote(kSamples + "source.gltf") +
            " -o " + quote(bad) + " --max-fit-distance 0.01")
            .code == 2);
}

TEST_CASE("quality gate: --max-folds below a transfer's folds fails with exit 10 and no output") {
  const fs::path dir = dtx::test::fresh_dir("quality-folds");
  const std::string out = (dir / "self.glb").string(), report = (dir / "r.json").string();
  const std::string src = quote(kSamples + "source.gltf");
  // Self-transfer: the target folds exactly as much as the source's own motion.
  const auto r = run(dtx_exe() + " -q retarget " + src + " " + src + " -o " + quote(out) + " --report " + quote(report));
  REQUIRE(r.code == 0);
  const int folds = json::parse(dtx::read_file(report))["counts"]["target_flipped_triangles_max"].get<int>();
  REQUIRE(folds > 0);
  CHECK(run(dtx_exe() + " -q retarget " + src + " " + src + " -o " + quote(out) + " --max-folds " +
            std::to_string(folds))
            .code == 0);
  fs::remove(out);
  const auto f = run(dtx_exe() + " retarget " + src + " " + src + " -o " + quote(out) + " --frames-obj " +
                     quote((dir / "frames").string()) + " --max-folds " + std::to_string(folds - 1));
  CHECK(f.code == 10);
  CHECK_THAT(f.err, Contains("--max-folds"));
  CHECK(!fs::exists(out));
  CHECK(!fs::exists(dir / "frames"));
}

TEST_CASE("retarget --orientation overrides the choice and the report says so") {
  const fs::path dir = dtx::test::fresh_dir("orientation-cli");
  const std::string out = (dir / "o.glb").string(), report = (dir / "r.json").string();
  const auto r = run(retarget(kSamples + "markers.json", out, " --orientation fitted --report " + quote(report)));
  INFO(r.err);
  REQUIRE(r.code == 0);
  const json j = json::parse(dtx::read_file(report));
  CHECK(j["choices"]["orientation"] == "fitted");
  CHECK(j["counts"]["orientation_degrees"].get<double>() == Approx(j["counts"]["orientation_measured_degrees"].get<double>()));
  CHECK(run(retarget(kSamples + "markers.json", out, " --orientation sideways")).code == 2);
}
