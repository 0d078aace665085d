
#include <cstdlib>
#include <set>

#include "common/cli_test.h"
#include "dtx/batch.h"
#include "dtx/error.h"

namespace {
std::string write_manifest(const std::filesystem::path& dir, const std::string& text) {
  const std::string p = (dir / "jobs.json").string();
  dtx::write_file_atomic(p, text);
  return p;
}
}  // namespace

TEST_CASE("manifest: defaults, per-job options, paths relative to the manifest") {
  const auto dir = dtx::test::fresh_dir("manifest");
  const std::string m = write_manifest(dir, R"({
    "defaults": {"cache-dir": "cache", "fps": 24, "markers": "m.json"},
    "jobs": [
      {"name": "walk", "source": "a.glb", "target": "/abs/b.obj", "output": "out/a.glb"},
      {"source": "c.glb", "target": "b.obj", "output": "out/c.glb",
       "options": {"fps": 12, "max-error": 0.001, "animation": ["Run", 2], "quantize": true}}
    ]})");
  const auto jobs = dtx::read_manifest(m);
  REQUIRE(jobs.size() == 2);
  CHECK(jobs[0].name == "walk");
  CHECK(jobs[1].name == "job-1");
  CHECK(jobs[0].settings.source == (dir / "a.glb").string());
  CHECK(jobs[0].settings.target == "/abs/b.obj");
  CHECK(jobs[0].settings.cache_dir == (dir / "cache").string());
  CHECK(jobs[0].settings.markers == (dir / "m.json").string());
  CHECK(jobs[0].settings.fps == 24);
  CHECK(jobs[1].settings.fps == 12);
  CHECK(jobs[1].settings.max_error == 0.001);
  CHECK(jobs[1].settings.quantize);
  CHECK(jobs[1].settings.animations == std::vector<std::string>{"Run", "2"});
}

TEST_CASE("manifest errors name the file, the job and the problem") {
  const auto dir = dtx::test::fresh_dir("manifest-err");
  auto err = [&](const std::string& text) {
    try {
      dtx::read_manifest(write_manifest(dir, text));
    } catch (const dtx::InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  CHECK_THAT(err("{"), Contains("jobs.json") && Contains("not valid JSON"));
  CHECK_THAT(err(R"({"defaults": {}})"), Contains("missing \"jobs\""));
  CHECK_THAT(err(R"({"jobs": [{"source": "a", "target": "b", "output": "c.glb", "maxerror": 1}]})"),
             Contains("job 0") && Contains("'maxerror'") && Contains("unknown option"));
  CHECK_THAT(err(R"({"jobs": [{"source": "a", "target": "b"}]})"), Contains("job 0") && Contains("\"output\""));
  CHECK_THAT(err(R"({"jobs": [{"source": "a", "target": "b", "output": "c.glb", "fps": "fast"}]})"),
             Contains("'fps'") && Contains("number"));
  CHECK_THAT(err(R"({"jobs": [{"source": "a", "target": "b", "output": "c.glb"},
                              {"source": "d", "target": "b", "output": "c.glb"}]})"),
             Contains("job 1") && Contains("earlier job"));
  CHECK_THAT(err(R"({"jobs": [], "extra": 1})"), Contains("'extra'"));
}

TEST_CASE("shards partition the jobs deterministically") {
  std::vector<dtx::BatchJob> jobs(23);
  for (int i = 0; i < 23; ++i) jobs[i].index = i;
  for (int n : {1, 2, 4, 7}) {
    std::multiset<int> seen;
    for (int s = 0; s < n; ++s)
      for (const auto& j : jobs)
        if (dtx::in_shard(j, s, n)) seen.insert(j.index);
    CHECK(seen.size() == 23);
    for (int i = 0; i < 23; ++i) CHECK(seen.count(i) == 1);
  }
}

TEST_CASE("shard specs: explicit, Slurm array, Kubernetes indexed job") {
  dtx::BatchOptions o;
  dtx::parse_shard("2/4", 0, o);
  CHECK((o.shard_index == 2 && o.shard_count == 4));
  CHECK_THROWS_AS(dtx::parse_shard("4/4", 0, o), dtx::UsageError);
  CHECK_THROWS_AS(dtx::parse_shard("x/4", 0, o), dtx::UsageError);
  CHECK_THROWS_AS(dtx::parse_shard("3", 0, o), dtx::UsageError);

  ::unsetenv("JOB_COMPLETION_INDEX");
  ::setenv("SLURM_ARRAY_TASK_ID", "11", 1);
  ::setenv("SLURM_ARRAY_TASK_MIN", "10", 1);
  ::setenv("SLURM_ARRAY_TASK_COUNT", "3", 1);
  dtx::parse_shard("auto", 0, o);
  CHECK((o.shard_index == 1 && o.shard_count == 3));
  ::unsetenv("SLURM_ARRAY_TASK_ID");
  ::unsetenv("SLURM_ARRAY_TASK_MIN");
  ::unsetenv("SLURM_ARRAY_TASK_COUNT");

  ::setenv("JOB_COMPLETION_INDEX", "5", 1);
  CHECK_THROWS_WITH(dtx::parse_shard("auto", 0, o), Contains("--shard-count"));
  dtx::parse_shard("auto", 8, o);
  CHECK((o.shard_index == 5 && o.shard_count == 8));
  ::unsetenv("JOB_COMPLETION_INDEX");
  CHECK_THROWS_AS(dtx::parse_shard("auto", 0, o), dtx::UsageError);
}

TEST_CASE("manifest: a number out of range is an InputError (nlohmann out_of_range)") {
  const auto dir = dtx::test::fresh_dir("manifest-range");
  CHECK_THROWS_AS(dtx::read_manifest(write_manifest(dir, R"({"jobs": [], "defaults": {"fps": 1e99999}})")),
                  dtx::InputError);
}
