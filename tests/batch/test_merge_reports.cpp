// dtx batch --merge-reports: shard reports into one report of the manifest;
// dtx batch --list; the Kubernetes example against what --shard auto reads.

#include "common/cli_test.h"

namespace {

// n small jobs on the shipped samples, one shared correspondence.
std::string make_manifest(const fs::path& dir, int n, const std::string& name = "jobs.json") {
  json jobs = json::array();
  for (int i = 0; i < n; ++i)
    jobs.push_back({{"name", "job" + std::to_string(i)},
                    {"source", kSamples + "source.gltf"},
                    {"target", kSamples + "target.gltf"},
                    {"output", "out/wave-" + std::to_string(i) + ".glb"},
                    {"options", {{"fps", 4 + i}, {"interpolation", "step"}}}});
  const json m = {{"defaults", {{"markers", kSamples + "markers.json"}, {"cache-dir", "cache"}}}, {"jobs", jobs}};
  const std::string path = (dir / name).string();
  dtx::write_file_atomic(path, m.dump(1));
  return path;
}

dtx::test::CommandResult shard(const std::string& manifest, int i, int n, const fs::path& report, bool resume = false) {
  return run(dtx_exe() + " -q batch " + quote(manifest) + " --jobs 1 --shard " + std::to_string(i) + "/" +
             std::to_string(n) + (resume ? " --resume" : "") + " --report " + quote(report.string()));
}

dtx::test::CommandResult merge(const std::string& manifest, const fs::path& dir, const fs::path& out) {
  return run(dtx_exe() + " -q batch " + quote(manifest) + " --merge-reports " + quote(dir.string()) + " --report " +
             quote(out.string()));
}

dtx::test::CommandResult schema_check(const fs::path& doc) {
  return run("python3 " + quote(kSrc + "/tests/schema_check.py") + " " +
             quote(kSrc + "/schemas/batch-merged.schema.json") + " " + quote(doc.string()));
}

}  // namespace

TEST_CASE("batch --merge-reports lists every job of the manifest once, missing ones as missing, reruns once") {
  const fs::path dir = dtx::test::fresh_dir("merge");
  const std::string m = make_manifest(dir, 5);
  const fs::path reports = dir / "reports", merged = dir / "merged.json";
  fs::create_directories(reports);
  REQUIRE(shard(m, 0, 3, reports / "shard-0.json").code == 0);  // jobs 0, 3
  REQUIRE(shard(m, 2, 3, reports / "shard-2.json").code == 0);  // job 2
  dtx::write_file_atomic((reports / "notes.json").string(), R"({"not": "a batch report"})");  // ignored

  // shard 1 has not run: jobs 1 and 4 are missing, the merge says so and fails
  auto r = merge(m, reports, merged);
  CHECK(r.code == 9);
  CHECK(r.out.find("2 reports, 5 jobs: 3 done, 0 skipped, 0 failed, 2 missing") != std::string::npos);
  json doc = json::parse(dtx::read_file(merged.string()));
  CHECK(doc["status"] == "incomplete");
  CHECK(doc["counts"]["missing"] == 2);
  REQUIRE(doc["jobs"].size() == 5);
  CHECK(doc["jobs"][1]["status"] == "missing");
  CHECK(doc["jobs"][4]["status"] == "missing");
  CHECK(doc["jobs"][3]["shard"]["index"] == 0);
  CHECK(doc["jobs"][2]["shard"]["index"] == 2);
  {
    const auto c = schema_check(merged);
    INFO(c.out << c.err);
    CHECK(c.code == 0);
  }

  // all shards, plus a --resume rerun of shard 0 (an overlapping report): each job once
  REQUIRE(shard(m, 1, 3, reports / "shard-1.json").code == 0);
  REQUIRE(shard(m, 0, 3, reports / "shard-0-rerun.json", true).code == 0);
  r = merge(m, reports, merged);
  INFO(r.out << r.err);
  CHECK(r.code == 0);
  CHECK(r.out.find("4 reports, 5 jobs: 5 done, 0 skipped, 0 failed, 0 missing") != std::string::npos);
  doc = json::parse(dtx::read_file(merged.string()));
  CHECK(doc["status"] == "ok");
  CHECK(doc["reports"].size() == 4);
  for (int i = 0; i < 5; ++i) {
    const json& j = doc["jobs"][i];
    CHECK(j["index"] == i);
    CHECK(j["name"] == "job" + std::to_string(i));
    CHECK(j["status"] == "ok");  // the rerun's "skipped" does not hide the first run's "ok"
    CHECK(j["shard"]["index"] == i % 3);
    CHECK(j["reports"] == (i % 3 == 0 ? 2 : 1));
  }
  // the one correspondence: computed by exactly one job (first of its process), read by the others
  int computed = 0;
  for (const json& j : doc["jobs"]) computed += j.value("correspondence", "") == "computed";
  CHECK(computed == 1);
  {
    const auto c = schema_check(merged);
    INFO(c.out << c.err);
    CHECK(c.code == 0);
  }
  // merging again into the same folder ignores the earlier merged report
  r = merge(m, reports, reports / "merged.json");
  CHECK(r.code == 0);
  r = merge(m, reports, reports / "merged.json");
  CHECK(r.code == 0);
  CHECK(r.out.find("4 reports") != std::string::npos);
}

TEST_CASE("batch --merge-reports refuses reports of another manifest, a job that does not match, an empty folder") {
  const fs::path dir = dtx::test::fresh_dir("merge-bad");
  const std::string m = make_manifest(dir, 2);
  const fs::path reports = dir / "reports";
  fs::create_directories(reports);
  auto r = merge(m, reports, dir / "merged.json");
  CHECK(r.code == 3);
  CHECK(r.err.find("no batch report") != std::string::npos);

  REQUIRE(shard(m, 0, 1, reports / "all.json").code == 0);
  const std::string other = make_manifest(dir, 3, "other.json");  // a different manifest
  r = merge(other, reports, dir / "merged.json");
  CHECK(r.code == 3);
  CHECK(r.err.find("all.json") != std::string::npos);
  CHECK(r.err.find("another manifest") != std::string::npos);

  json rep = json::parse(dtx::read_file((reports / "all.json").string()));
  rep["jobs"][1]["name"] = "renamed";
  dtx::write_file_atomic((reports / "all.json").string(), rep.dump());
  r = merge(m, reports, dir / "merged.json");
  CHECK(r.code == 3);
  CHECK(r.err.find("is named 'renamed' but the manifest's is 'job1'") != std::string::npos);
  dtx::write_file_atomic((reports / "all.json").string(), "{\"command\": \"batch\", ");
  r = merge(m, reports, dir / "merged.json");
  CHECK(r.code == 3);
  CHECK(r.err.find("all.json: not valid JSON") != std::string::npos);
  CHECK_FALSE(fs::exists(dir / "merged.json"));  // no partial output
}

TEST_CASE("batch --list prints the jobs of a shard, and with Slurm's variables --shard auto picks the same shard") {
  const fs::path dir = dtx::test::fresh_dir("list");
  const std::string m = make_manifest(dir, 7);
  const auto r = run(dtx_exe() + " batch " + quote(m) + " --shard 1/3 --list");
  CHECK(r.code == 0);
  CHECK(r.out == "1\tjob1\t" + (dir / "out/wave-1.glb").string() + "\n4\tjob4\t" + (dir / "out/wave-4.glb").string() +
                     "\n");
  const auto s = run("SLURM_ARRAY_TASK_ID=6 SLURM_ARRAY_TASK_MIN=5 SLURM_ARRAY_TASK_COUNT=3 " + dtx_exe() + " batch " +
                     quote(m) + " --shard auto --list");
  CHECK(s.out == r.out);
  CHECK_FALSE(fs::exists(dir / "out"));  // nothing ran
}

TEST_CASE("the Kubernetes Indexed Job example is valid YAML whose command matches what --shard auto reads") {
  REQUIRE(run("python3 -c 'import yaml'").code == 0);  // python3-yaml (scripts/deps.sh)
  const auto r = run("python3 " + quote(kSrc + "/tests/batch/check_indexed_job.py") + " " +
                     quote(kSrc + "/docs/examples/dtx-indexed-job.yaml") + " " + dtx_exe());
  INFO(r.out << r.err);
  CHECK(r.code == 0);
}
