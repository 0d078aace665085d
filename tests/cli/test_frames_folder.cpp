// Issue 13: --frames-obj into a folder that an earlier, longer run filled
// leaves exactly this run's frames there, in the CLI and in a batch.
#include <filesystem>
#include <fstream>

#include "common/cli_test.h"

namespace {

int frame_files(const fs::path& d) {
  int n = 0;
  for (const auto& e : fs::directory_iterator(d)) n += e.path().filename().string().rfind("frame_", 0) == 0;
  return n;
}

std::string retarget(const fs::path& d, const std::string& fps) {
  return dtx_exe() + " -q retarget " + quote(kSamples + "source.gltf") + " " + quote(kSamples + "target.gltf") +
         " --markers " + quote(kSamples + "markers.json") + " -o " + quote((d / "out.glb").string()) +
         " --frames-obj " + quote((d / "frames").string()) + " --fps " + fps + " --force";
}
}  // namespace

TEST_CASE("frames folder: a shorter run removes the frames a longer run left", "[cli][hostile]") {
  const fs::path d = dtx::test::fresh_dir("frames-stale");
  auto r = run(retarget(d, "30"));
  REQUIRE(r.code == 0);
  const int many = frame_files(d / "frames");
  std::ofstream(d / "frames" / "README.txt") << "kept\n";
  r = run(retarget(d, "5"));
  REQUIRE(r.code == 0);
  const int few = frame_files(d / "frames");
  REQUIRE(few > 0);
  CHECK(few < many);
  // every frame left is one of this run's, numbered from 0 without gaps
  for (int i = 0; i < few; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%04d.obj", i);
    CHECK(fs::exists(d / "frames" / name));
  }
  CHECK(fs::exists(d / "frames" / "README.txt"));  // not dtx's: left alone

  // a batch job likewise, at its commit
  r = run(retarget(d, "30"));
  REQUIRE(r.code == 0);
  REQUIRE(frame_files(d / "frames") == many);
  std::ofstream(d / "jobs.json") << R"({"jobs":[{"source":")" << kSamples << R"(source.gltf","target":")" << kSamples
                                 << R"(target.gltf","markers":")" << kSamples << R"(markers.json","output":"out.glb",)"
                                 << R"("frames-obj":"frames","fps":5}]})";
  r = run(dtx_exe() + " -q batch " + quote((d / "jobs.json").string()) + " --force");
  REQUIRE(r.code == 0);
  CHECK(frame_files(d / "frames") == few);
}
