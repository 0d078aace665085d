// Issue 13 in batch: a manifest writes only under its output root, never over
// an input or another job's output, commits each job's outputs together with
// the completion record last, and --resume checks every output.

#include <filesystem>
#include <fstream>
#include <functional>
#include <set>

#include "common/cli_test.h"
#include "dtx/batch.h"
#include "dtx/error.h"

namespace {

json sample_job(const std::string& output) {
  return {{"source", kSamples + "source.gltf"}, {"target", kSamples + "target.gltf"},
          {"markers", kSamples + "markers.json"}, {"output", output}};
}

std::string write_manifest(const fs::path& dir, const json& jobs, const std::string& name = "jobs.json") {
  const std::string p = (dir / name).string();
  std::ofstream(p) << json({{"jobs", jobs}}).dump(1);
  return p;
}

template <class E>
std::string refusal(const std::function<void()>& f) {
  try {
    f();
  } catch (const E& e) {
    return e.what();
  } catch (const std::exception& e) {
    return std::string("wrong type: ") + e.what();
  }
  return "not refused";
}

int temporaries(const fs::path& dir) {
  int n = 0;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    n += e.path().filename().string().find(".tmp-") != std::string::npos;
  return n;
}

}  // namespace

TEST_CASE("manifest: written paths stay under the output root, with their role's extension, no control characters",
          "[batch][hostile]") {
  const fs::path d = dtx::test::fresh_dir("hostile-root");
  fs::create_directories(d / "a" / "b");
  const fs::path root = d / "a" / "b";
  std::ofstream(d / "victim.txt") << "precious";
  // "fitted": "../../victim.txt" (no extension check before) and "../../victim.obj" (outside)
  json j = sample_job("out.glb");
  j["markers"] = kSamples + "markers.json";
  j["fitted"] = "../../victim.txt";
  std::string m = write_manifest(root, json::array({j}));
  CHECK_THAT(refusal<dtx::InputError>([&] { dtx::read_manifest(m); }), Catch::Contains("must end in .obj"));
  j["fitted"] = "../../victim.obj";
  m = write_manifest(root, json::array({j}));
  CHECK_THAT(refusal<dtx::InputError>([&] { dtx::read_manifest(m); }),
             Catch::Contains("outside the output root") && Catch::Contains("--allow-outside"));
  // fitted naming the manifest itself
  j["fitted"] = "jobs.json";
  m = write_manifest(root, json::array({j}));
  CHECK_THAT(refusal<dtx::InputError>([&] { dtx::read_manifest(m); }), Catch::Contains("must end in .obj"));
  // an output with a NUL before its extension
  json k = sample_job(std::string("../../victim2.txt\0.glb", 22));
  m = write_manifest(root, json::array({k}));
  CHECK_THAT(refusal<dtx::InputError>([&] { dtx::read_manifest(m); }), Catch::Contains("control character 0x00"));
  // a symlinked folder inside the root that leads out of it
  fs::create_directory_symlink(d, root / "up");
  m = write_manifest(root, json::array({sample_job("up/escaped.glb")}));
  CHECK_THAT(refusal<dtx::InputError>([&] { dtx::read_manifest(m); }), Catch::Contains("outside the output root"));
  // frames-obj and cache-dir are written too
  json f = sample_job("ok.glb");
  f["frames-obj"] = "../frames";
  m = write_manifest(root, json::array({f}));
  CHECK_THAT(refusal<dtx::InputError>([&] { dtx::read_manifest(m); }), Catch::Contains("frames-obj"));
  // --allow-outside and --output-root
  m = write_manifest(root, json::array({sample_job("../../elsewhere.glb")}));
  CHECK_THROWS_AS(dtx::read_manifest(m), dtx::InputError);
  dtx::ManifestOptions outside;
  outside.allow_outside = true;
  CHECK(dtx::read_manifest(m, outside).size() == 1);
  dtx::ManifestOptions rooted;
  rooted.output_root = d.string();
  CHECK(dtx::read_manifest(m, rooted).size() == 1);
  CHECK(dtx::test::slurp((d / "victim.txt").string()) == "precious");
}

TEST_CASE("manifest: outputs that are inputs or other jobs' outputs are refused before running", "[batch][hostile]") {
  const fs::path d = dtx::test::fresh_dir("hostile-clash");
  fs::create_directories(d / "real");
  fs::create_directory_symlink(d / "real", d / "alias");
  // two jobs writing the same file through a symlinked folder
  std::string m = write_manifest(d, json::array({sample_job("real/x.glb"), sample_job("alias/x.glb")}));
  CHECK_THAT(refusal<dtx::UsageError>([&] { dtx::read_manifest(m); }),
             Catch::Contains("job 1") && Catch::Contains("job 0") && Catch::Contains("before running"));
  // two jobs sharing a frames folder
  json a = sample_job("a.glb"), b = sample_job("b.glb");
  a["frames-obj"] = "real/frames";
  b["frames-obj"] = "alias/frames/";
  m = write_manifest(d, json::array({a, b}));
  CHECK_THAT(refusal<dtx::UsageError>([&] { dtx::read_manifest(m); }), Catch::Contains("frames-obj"));
  // an output that is the manifest's own input (and a hard link to it)
  fs::copy_file(kSamples + "target.gltf", d / "real" / "t.gltf");
  fs::create_hard_link(d / "real" / "t.gltf", d / "real" / "hard.gltf");
  json c = sample_job("real/hard.gltf");
  c["target"] = (d / "real" / "t.gltf").string();
  m = write_manifest(d, json::array({c}));
  CHECK_THAT(refusal<dtx::UsageError>([&] { dtx::read_manifest(m); }), Catch::Contains("input"));
  // duplicate keys: "jobs" twice used to run 0 jobs and exit 0
  std::ofstream(d / "dup.json") << R"({"jobs": [{"source": "s.gltf", "target": "t.gltf", "output": "o.glb"}], "jobs": []})";
  CHECK_THAT(refusal<dtx::InputError>([&] { dtx::read_manifest((d / "dup.json").string()); }),
             Catch::Contains("duplicate key \"jobs\""));
  const auto r = run(dtx::test::dtx_exe() + " batch " + quote((d / "dup.json").string()));
  CHECK(r.code == 3);
  // --force lets the clash through
  dtx::ManifestOptions force;
  force.force = true;
  m = write_manifest(d, json::array({sample_job("real/x.glb"), sample_job("alias/y.glb")}));
  CHECK(dtx::read_manifest(m, force).size() == 2);
}

TEST_CASE("batch: jobs sharing a correspondence each write their fitted file; --resume checks every output",
          "[batch][hostile]") {
  const fs::path d = dtx::test::fresh_dir("hostile-resume");
  json jobs = json::array();
  for (int i = 0; i < 2; ++i) {
    json j = sample_job("out/w" + std::to_string(i) + ".glb");
    j["markers"] = kSamples + "markers.json";
    j["fitted"] = "out/fitted" + std::to_string(i) + ".obj";
    j["frames-obj"] = "out/frames" + std::to_string(i);
    j["fps"] = 4;
    jobs.push_back(j);
  }
  const std::string m = write_manifest(d, jobs);
  const std::string batch = dtx::test::dtx_exe() + " -q batch " + quote(m) + " --jobs 1";
  auto r = run(batch);
  INFO(r.out << r.err);
  REQUIRE(r.code == 0);
  CHECK(fs::exists(d / "out" / "fitted0.obj"));
  CHECK(fs::exists(d / "out" / "fitted1.obj"));  // the second job shares the first one's correspondence
  const json record = json::parse(dtx::read_file((d / "out" / "w1.glb.dtx-job").string()));
  std::set<std::string> listed;
  for (const json& o : record["outputs"]) listed.insert(fs::path(o["path"].get<std::string>()).filename().string());
  CHECK(listed.count("w1.glb"));
  CHECK(listed.count("fitted1.obj"));
  CHECK(listed.count("frame_0000.obj"));
  r = run(batch + " --resume");
  CHECK_THAT(r.out, Catch::Contains("0 done, 2 skipped"));
  // deleting a frames folder or a fitted file makes that job run again
  fs::remove_all(d / "out" / "frames0");
  fs::remove(d / "out" / "fitted1.obj");
  r = run(batch + " --resume");
  CHECK_THAT(r.out, Catch::Contains("2 done, 0 skipped"));
  CHECK(fs::exists(d / "out" / "frames0" / "frame_0000.obj"));
  CHECK(fs::exists(d / "out" / "fitted1.obj"));
  // a changed frame too
  std::ofstream(d / "out" / "frames1" / "frame_0001.obj", std::ios::app) << "# edited\n";
  r = run(batch + " --resume");
  CHECK_THAT(r.out, Catch::Contains("1 done, 1 skipped"));
}

TEST_CASE("batch: a job whose completion record cannot be written leaves none of its outputs", "[batch][hostile]") {
  const fs::path d = dtx::test::fresh_dir("hostile-commit");
  json j = sample_job("out/w.glb");
  j["frames-obj"] = "out/frames";
  j["fps"] = 4;
  const std::string m = write_manifest(d, json::array({j}));
  // the record's place is taken by a folder: writing it fails after every other output was written
  fs::create_directories(d / "out" / "w.glb.dtx-job" / "x");
  const auto r = run(dtx::test::dtx_exe() + " -q batch " + quote(m));
  CHECK(r.code == 9);
  CHECK_THAT(r.out, Catch::Contains("failed"));
  CHECK(!fs::exists(d / "out" / "w.glb"));
  CHECK((!fs::exists(d / "out" / "frames") || fs::is_empty(d / "out" / "frames")));
  CHECK(temporaries(d) == 0);
}
