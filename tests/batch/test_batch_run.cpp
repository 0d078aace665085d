
#include <map>
#include <set>

#include "common/cli_test.h"

namespace {

// Eight small jobs on the shipped samples that share one correspondence.
std::string make_manifest(const fs::path& dir, bool with_bad_job = false) {
  json jobs = json::array();
  const double fps[] = {4, 6, 8, 10};
  for (int i = 0; i < 8; ++i)
    jobs.push_back({{"name", "job" + std::to_string(i)},
                    {"source", kSamples + "source.gltf"},
                    {"target", kSamples + "target.gltf"},
                    {"output", "out/wave-" + std::to_string(i) + ".glb"},
                    {"options", {{"fps", fps[i % 4]}, {"interpolation", i < 4 ? "linear" : "step"}}}});
  if (with_bad_job)
    jobs.push_back({{"name", "broken"},
                    {"source", kSamples + "no-such-file.gltf"},
                    {"target", kSamples + "target.gltf"},
                    {"output", "out/broken.glb"}});
  const json m = {{"defaults", {{"markers", kSamples + "markers.json"}, {"cache-dir", "cache"}}}, {"jobs", jobs}};
  const std::string path = (dir / "jobs.json").string();
  dtx::write_file_atomic(path, m.dump(1));
  return path;
}

std::map<std::string, std::string> outputs(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::directory_iterator(dir / "out"))
    if (e.path().extension() == ".glb") out[e.path().filename().string()] = dtx::read_file(e.path().string());
  return out;
}

}  // namespace

TEST_CASE("four concurrent shards on one cache folder run every job once, same outputs as one process") {
  const fs::path one = dtx::test::fresh_dir("batch-one"), four = dtx::test::fresh_dir("batch-four");
  const std::string m1 = make_manifest(one), m4 = make_manifest(four);
  const auto r1 = run(dtx::test::dtx_exe() + " -q batch " + quote(m1) + " --jobs 2 --report " + quote((one / "r.json").string()));
  INFO(r1.err);
  REQUIRE(r1.code == 0);
  std::string cmd;
  for (int s = 0; s < 4; ++s)
    cmd += dtx::test::dtx_exe() + " -q batch " + quote(m4) + " --jobs 1 --shard " + std::to_string(s) + "/4 --report " +
           quote((four / ("r" + std::to_string(s) + ".json")).string()) + " & ";
  const auto r4 = run("( " + cmd + " wait )");
  REQUIRE(r4.code == 0);
  std::multiset<std::string> ran;
  for (int s = 0; s < 4; ++s) {
    const json rep = json::parse(dtx::read_file((four / ("r" + std::to_string(s) + ".json")).string()));
    CHECK(rep["status"] == "ok");
    for (const json& j : rep["jobs"]) {
      CHECK(j["status"] == "ok");
      ran.insert(j["name"].get<std::string>());
    }
  }
  CHECK(ran.size() == 8);
  for (int i = 0; i < 8; ++i) CHECK(ran.count("job" + std::to_string(i)) == 1);
  const auto a = outputs(one), b = outputs(four);
  REQUIRE(a.size() == 8);
  REQUIRE(b.size() == 8);
  for (const auto& [name, bytes] : a) CHECK(b.at(name) == bytes);
  // the shared cache holds the one correspondence, complete, no temporaries
  int files = 0;
  for (const auto& e : fs::directory_iterator(four / "cache")) {
    ++files;
    CHECK(e.path().string().find(".tmp-") == std::string::npos);
  }
  CHECK(files == 1);
}

TEST_CASE("a failing job does not stop the others; --resume skips up-to-date jobs by content") {
  const fs::path dir = dtx::test::fresh_dir("batch-resume");
  const std::string m = make_manifest(dir, /*with_bad_job=*/true);
  const auto r = run(dtx::test::dtx_exe() + " -q batch " + quote(m) + " --report " + quote((dir / "r.json").string()));
  CHECK(r.code == 9);
  CHECK(r.out.find("8 done, 0 skipped, 1 failed") != std::string::npos);
  const json rep = json::parse(dtx::read_file((dir / "r.json").string()));
  CHECK(rep["status"] == "failed");
  CHECK(rep["jobs"][8]["status"] == "failed");
  CHECK(rep["jobs"][8]["exit_code"] == 3);
  CHECK(rep["jobs"][8]["error"].get<std::string>().find("no-such-file.gltf") != std::string::npos);
  CHECK(!fs::exists(dir / "out/broken.glb"));

  const auto again = run(dtx::test::dtx_exe() + " -q batch " + quote(m) + " --resume");
  CHECK(again.out.find("0 done, 8 skipped, 1 failed") != std::string::npos);
  // an output that changed on disk is no longer up to date
  dtx::write_file_atomic((dir / "out/wave-3.glb").string(), "damaged");
  const auto third = run(dtx::test::dtx_exe() + " -q batch " + quote(m) + " --resume");
  CHECK(third.out.find("1 done, 7 skipped, 1 failed") != std::string::npos);
  CHECK(dtx::read_file((dir / "out/wave-3.glb").string()) != "damaged");
}

TEST_CASE("SIGTERM during a batch leaves finished outputs intact and no partial file; --resume finishes") {
  const fs::path dir = dtx::test::fresh_dir("batch-signal");
  const std::string m = make_manifest(dir);
  // Start the batch, wait for its first finished output, then terminate it.
  const std::string out = (dir / "out").string();
  const auto r = run("( " + dtx::test::dtx_exe() + " -q batch " + quote(m) + " --jobs 1 & pid=$!; " +
                     "for i in $(seq 1 600); do ls " + quote(out) + "/*.glb >/dev/null 2>&1 && break; sleep 0.01; done; " +
                     "kill -TERM $pid; wait $pid; echo rc=$? )");
  CHECK(r.out.find("rc=143") != std::string::npos);
  int finished = 0;
  for (const auto& e : fs::directory_iterator(dir / "out")) {
    CHECK(e.path().string().find(".tmp-") == std::string::npos);  // no partial file
    finished += e.path().extension() == ".glb";
  }
  CHECK(finished >= 1);
  CHECK(finished < 8);
  const auto resumed = run(dtx::test::dtx_exe() + " -q batch " + quote(m) + " --resume");
  CHECK(resumed.code == 0);
  CHECK(outputs(dir).size() == 8);
}

TEST_CASE("a batch job with bad markers fails the quality gate (exit code 10, no output); the others run") {
  const fs::path dir = dtx::test::fresh_dir("batch-gate");
  json m = json::parse(dtx::read_file(kSamples + "markers.json"));
  std::vector<json> targets;
  for (const json& e : m["markers"]) targets.push_back(e["target"]);
  for (std::size_t k = 0; k < targets.size(); ++k) m["markers"][k]["target"] = targets[(k + 2) % targets.size()];
  m.erase("$schema");
  dtx::write_file_atomic((dir / "shuffled.json").string(), m.dump());
  const json manifest = {
      {"defaults", {{"source", kSamples + "source.gltf"}, {"target", kSamples + "target.gltf"}, {"max-fit-distance", 0.004},
                    {"orientation", "auto"}, {"max-folds", 100}}},
      {"jobs", json::array({{{"name", "good"}, {"markers", kSamples + "markers.json"}, {"output", "good.glb"}},
                            {{"name", "bad"}, {"markers", "shuffled.json"}, {"output", "bad.glb"}}})}};
  const std::string path = (dir / "jobs.json").string();
  dtx::write_file_atomic(path, manifest.dump(1));
  const std::string report = (dir / "report.json").string();
  const auto r = run(std::string(DTX_EXE) + " -q batch " + quote(path) + " --jobs 1 --report " + quote(report));
  INFO(r.out << r.err);
  CHECK(r.code == 9);
  CHECK(fs::exists(dir / "good.glb"));
  CHECK(!fs::exists(dir / "bad.glb"));
  const json rep = json::parse(dtx::read_file(report));
  for (const json& j : rep["jobs"]) {
    if (j["name"] == "good") CHECK(j["status"] == "ok");
    if (j["name"] == "bad") {
      CHECK(j["status"] == "failed");
      CHECK(j["exit_code"] == 10);
    }
  }
}
