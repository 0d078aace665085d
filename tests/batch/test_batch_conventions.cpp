// dtx batch conventions (issue 15): source-frames globs, per-job figures in
// the report, a report after an interrupt, --dry-run.

#include "common/cli_test.h"

namespace {

std::string write_manifest(const fs::path& dir, const json& m) {
  const std::string path = (dir / "jobs.json").string();
  dtx::write_file_atomic(path, m.dump(1));
  return path;
}

json sample_jobs(int n) {
  json jobs = json::array();
  for (int i = 0; i < n; ++i)
    jobs.push_back({{"name", "wave" + std::to_string(i)},
                    {"source", kSamples + "source.gltf"},
                    {"target", kSamples + "target.gltf"},
                    {"markers", kSamples + "markers.json"},
                    {"fps", 20 + i},
                    {"output", "out/wave-" + std::to_string(i) + ".glb"}});
  return jobs;
}
}  // namespace

TEST_CASE("batch: source-frames patterns are expanded in name order, one matching nothing is an error") {
  const fs::path dir = dtx::test::fresh_dir("batchconv-glob");
  const std::string ref = kData + "/sumner/horse-reference.obj";
  const json job = {{"name", "horse"}, {"source", ref}, {"target", ref},
                    {"source-frames", kData + "/sumner/horse-poses/horse-0[1-3].obj"}, {"output", "horse.glb"}};
  const std::string m = write_manifest(dir, {{"jobs", {job}}});
  const std::string rep = (dir / "r.json").string();
  const auto r = run(dtx_exe() + " -q batch " + quote(m) + " --report " + quote(rep));
  INFO(r.out << r.err);
  REQUIRE(r.code == 0);
  const json j = json::parse(dtx::read_file(rep));
  CHECK(j["jobs"][0]["counts"]["frames"] == 3);
  json none = job;
  none["source-frames"] = kData + "/sumner/horse-poses/zebra-*.obj";
  const auto bad = run(dtx_exe() + " -q batch " + quote(write_manifest(dir, {{"jobs", {none}}})));
  CHECK(bad.code == 3);
  CHECK_THAT(bad.err, Contains("zebra-*.obj") && Contains("matches no file"));
}

TEST_CASE("batch: per-job report entries carry the fit, flip and warning figures") {
  const fs::path dir = dtx::test::fresh_dir("batchconv-figures");
  const std::string m = write_manifest(dir, {{"jobs", sample_jobs(2)}});
  const std::string rep = (dir / "r.json").string();
  const auto r = run(dtx_exe() + " -q batch " + quote(m) + " --jobs 1 --report " + quote(rep));
  INFO(r.err);
  REQUIRE(r.code == 0);
  const json j = json::parse(dtx::read_file(rep));
  REQUIRE(j["jobs"].size() == 2);
  for (const json& job : j["jobs"]) {
    // Both jobs, not only the one that computed the shared correspondence.
    CHECK(job["counts"]["fit_mean_distance"].is_number());
    CHECK(job["counts"]["fit_mean_distance"].get<double>() < 0.01);
    CHECK(job["counts"]["target_flipped_triangles_max"].is_number_integer());
    CHECK(job["counts"]["frames"].is_number_integer());
    CHECK(job["warnings"].is_array());
  }
}

TEST_CASE("batch --dry-run lists the jobs and their outputs and runs nothing") {
  const fs::path dir = dtx::test::fresh_dir("batchconv-dry");
  const std::string m = write_manifest(dir, {{"jobs", sample_jobs(3)}});
  const auto r = run(dtx_exe() + " batch " + quote(m) + " --dry-run --report " + quote((dir / "r.json").string()));
  INFO(r.err);
  REQUIRE(r.code == 0);
  for (int i = 0; i < 3; ++i)
    CHECK_THAT(r.out, Contains("planned\twave" + std::to_string(i) + "\t" +
                               (dir / ("out/wave-" + std::to_string(i) + ".glb")).string()));
  CHECK_THAT(r.out, Contains("3 to run"));
  CHECK(!fs::exists(dir / "out"));
  CHECK(!fs::exists(dir / "r.json"));
}

TEST_CASE("batch: SIGINT stops the jobs and still writes the report, status interrupted") {
  const fs::path dir = dtx::test::fresh_dir("batchconv-sigint");
  const std::string m = write_manifest(dir, {{"jobs", sample_jobs(200)}});
  const std::string rep = (dir / "r.json").string();
  const auto r = run("( " + dtx_exe() + " -q batch " + quote(m) + " --jobs 1 --report " + quote(rep) +
                     " & pid=$!; "
                     // signal once the first job is done (the batch is running), whatever the machine's load
                     "for i in $(seq 1200); do [ -e " + quote((dir / "out" / "wave-0.glb").string()) +
                     " ] && break; sleep 0.05; done; kill -INT $pid; wait $pid; echo rc=$? )");
  INFO(r.out << r.err);
  CHECK_THAT(r.out, Contains("rc=130"));
  REQUIRE(fs::exists(rep));
  const json j = json::parse(dtx::read_file(rep));
  CHECK(j["status"] == "interrupted");
  REQUIRE(j["jobs"].size() == 200);
  int interrupted = 0;
  for (const json& job : j["jobs"]) interrupted += job["status"] == "interrupted";
  CHECK(interrupted > 0);
  CHECK(j["jobs"].back()["status"] == "interrupted");
}
