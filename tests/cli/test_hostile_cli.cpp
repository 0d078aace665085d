// Issue 13 through the command line: outputs that are inputs, --report - and
// non-regular report paths, read-only folders, option combinations that
// wrote nothing, the memory budget's exit code, overflowing outputs.

#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "common/cli_test.h"
#include "common/permissions.h"

namespace {
const std::string kSource = kSamples + "source.gltf", kTarget = kSamples + "target.gltf";

// The samples' source and target differ in topology: every retarget takes the markers.
std::string retarget(const std::string& args) {
  return dtx_exe() + " -q retarget " + args + " --markers " + quote(kSamples + "markers.json");
}
}  // namespace

TEST_CASE("hostile CLI: an output that is an input, its buffer or another output is refused unless --force",
          "[cli][hostile]") {
  const fs::path d = dtx::test::fresh_dir("hostile-cli-self");
  fs::copy_file(kTarget, d / "t.gltf");
  const std::string before = dtx::test::slurp((d / "t.gltf").string());
  // -o equal to TARGET (through a symlinked folder)
  fs::create_directory_symlink(d, d / "alias");
  auto r = run(retarget(quote(kSource) + " " + quote((d / "t.gltf").string()) + " -o " + quote((d / "alias" / "t.gltf").string())));
  CHECK(r.code == 2);
  CHECK_THAT(r.err, Contains("is the input TARGET") && Contains("--force"));
  CHECK(dtx::test::slurp((d / "t.gltf").string()) == before);
  // a .gltf with an external buffer; another .gltf output would write that buffer
  r = run(retarget(quote(kSource) + " " + quote(kTarget) + " -o " + quote((d / "ext.gltf").string())));
  REQUIRE(r.code == 0);
  REQUIRE(fs::exists(d / "ext.bin"));
  fs::copy_file(d / "ext.gltf", d / "ref.gltf");  // refers to ext.bin
  fs::rename(d / "ext.gltf", d / "moved.gltf");
  const std::string bin = dtx::test::slurp((d / "ext.bin").string());
  r = run(retarget(quote(kSource) + " " + quote((d / "ref.gltf").string()) + " -o " + quote((d / "ext.gltf").string())));
  CHECK(r.code == 2);
  CHECK_THAT(r.err, Contains("ext.bin") && Contains("buffer"));
  CHECK(dtx::test::slurp((d / "ext.bin").string()) == bin);
  // --report equal to -o
  r = run(retarget(quote(kSource) + " " + quote(kTarget) + " -o " + quote((d / "o.glb").string()) + " --report " +
                   quote((d / "o.glb").string())));
  CHECK(r.code == 2);
  CHECK_THAT(r.err, Contains("--report"));
  CHECK(!fs::exists(d / "o.glb"));
  // correspond: --fitted equal to -o; preview -o equal to its input; inspect --report equal to its file
  r = run(dtx_exe() + " correspond " + quote(kSource) + " " + quote(kTarget) + " --markers " + quote(kSamples + "markers.json") +
          " -o " + quote((d / "c.obj").string()) + " --fitted " + quote((d / "c.obj").string()));
  CHECK(r.code == 2);
  fs::copy_file(kSource, d / "s.gltf");
  r = run(dtx_exe() + " preview " + quote((d / "s.gltf").string()) + " -o " + quote((d / "s.gltf").string()));
  CHECK(r.code == 2);
  r = run(dtx_exe() + " inspect " + quote((d / "s.gltf").string()) + " --report " + quote((d / "s.gltf").string()));
  CHECK(r.code == 2);
  CHECK(dtx::test::slurp((d / "s.gltf").string()) == dtx::test::slurp(kSource));
  // --force: the user asked for it
  r = run(retarget(quote(kSource) + " " + quote((d / "t.gltf").string()) + " -o " + quote((d / "t.gltf").string()) + " --force"));
  CHECK(r.code == 0);
}

TEST_CASE("hostile CLI: --report - is stdout; a symlinked or device report path is written, never replaced",
          "[cli][hostile]") {
  const fs::path d = dtx::test::fresh_dir("hostile-cli-report");
  auto r = run("cd " + quote(d.string()) + " && " + dtx_exe() + " inspect " + quote(kTarget) + " --report -");
  REQUIRE(r.code == 0);
  CHECK(!fs::exists(d / "-"));
  CHECK_THAT(r.out, Contains("\"command\": \"inspect\""));
  fs::create_symlink("/dev/null", d / "null.json");
  r = run(dtx_exe() + " inspect " + quote(kTarget) + " --report " + quote((d / "null.json").string()));
  CHECK(r.code == 0);
  CHECK(fs::is_symlink(fs::symlink_status(d / "null.json")));
  CHECK(fs::is_character_file("/dev/null"));
  // /dev/stdout into a pipe: the report arrives on stdout
  r = run(dtx_exe() + " inspect " + quote(kTarget) + " --report /dev/stdout");
  CHECK(r.code == 0);
  CHECK_THAT(r.out, Contains("\"status\": \"ok\""));
}

TEST_CASE("hostile CLI: a read-only output folder is refused before the work, naming the path and the reason",
          "[cli][hostile]") {
  const fs::path d = dtx::test::fresh_dir("hostile-cli-ro");
  fs::create_directories(d / "ro");
  fs::permissions(d / "ro", fs::perms::owner_read | fs::perms::owner_exec | fs::perms::group_read |
                                fs::perms::group_exec | fs::perms::others_read | fs::perms::others_exec);
  // as root (CI), without the capability that ignores permission bits
  const auto r = run(dtx::test::without_dac_override(
      retarget(quote(kSource) + " " + quote(kTarget) + " -o " + quote((d / "ro" / "out.glb").string()))));
  fs::permissions(d / "ro", fs::perms::owner_all);
  CHECK(r.code == 7);
  CHECK_THAT(r.err, Contains("ro/out.glb") && Contains("Permission denied"));
  CHECK_THAT(r.err, !Contains(".tmp-"));
  CHECK(!fs::exists(d / "ro" / "out.glb"));
}

TEST_CASE("hostile CLI: --fitted needs --markers and an .obj name", "[cli][hostile]") {
  const fs::path d = dtx::test::fresh_dir("hostile-cli-fitted");
  auto r = run(dtx_exe() + " retarget " + quote(kSource) + " " + quote(kTarget) + " -o " + quote((d / "o.glb").string()) +
               " --correspondence c.dtxcorr --fitted " + quote((d / "f.obj").string()));
  CHECK(r.code == 2);
  CHECK_THAT(r.err, Contains("--fitted") && Contains("--correspondence"));
  r = run(retarget(quote(kSource) + " " + quote(kTarget) + " -o " + quote((d / "o.glb").string()) + " --fitted " +
                   quote(kSamples + "markers.json")));
  CHECK(r.code == 2);
  CHECK_THAT(r.err, Contains(".obj"));
  CHECK(!fs::exists(d / "o.glb"));
}

TEST_CASE("hostile CLI: the memory budget refuses before allocating, exit 11 naming the input and the amount",
          "[cli][hostile][memory]") {
  const fs::path d = dtx::test::fresh_dir("hostile-cli-memory");
  auto r = run(retarget(quote(kSource) + " " + quote(kTarget) + " -o " + quote((d / "o.glb").string()) + " --max-memory 64K"));
  CHECK(r.code == 11);
  CHECK_THAT(r.err, Contains("source.gltf") && Contains("memory budget") && Contains("64 KiB"));
  CHECK(!fs::exists(d / "o.glb"));
  // frames: --fps 100000 on a clip of 2 s is 200 002 frames, capped from the memory they need: with
  // one target per frame the targets are streamed, but the document describes each (2 KiB a frame
  // counted: 391 MiB, above 256 MiB); streamed into the default basis they take a few KiB each
  // (1.5 GiB: above 256 MiB)
  for (const std::string& options : {std::string(" --max-error 0 --max-memory 256M"), std::string(" --max-memory 256M")}) {
    INFO(options);
    r = run(retarget(quote(kSource) + " " + quote(kTarget) + " -o " + quote((d / "o.glb").string()) + " --fps 100000" +
                     options));
    CHECK(r.code == 11);
    CHECK_THAT(r.err, Contains("frames") && Contains("--max-memory") && Contains("frames fit"));
  }
  r = run(dtx_exe() + " inspect " + quote(kTarget) + " --max-memory 1K");
  CHECK(r.code == 11);
  r = run(retarget(quote(kSource) + " " + quote(kTarget) + " -o " + quote((d / "o.glb").string()) + " --max-memory lots"));
  CHECK(r.code == 2);
}

#if !defined(__SANITIZE_ADDRESS__)  // ASan reserves terabytes of address space: ulimit -v cannot apply
TEST_CASE("hostile CLI: running out of memory is a resource error (exit 11), never internal", "[cli][hostile][memory]") {
  const fs::path d = dtx::test::fresh_dir("hostile-cli-oom");
  // 400 morph targets sharing one accessor of 100 000 vertices: 1.2 MB of floats, ~1 GB decoded
  constexpr int kVertices = 100'000;
  std::vector<float> pos(3 * kVertices);
  for (std::size_t i = 0; i < pos.size(); ++i) pos[i] = float(i % 97);
  std::ofstream(d / "t400.bin", std::ios::binary).write(reinterpret_cast<const char*>(pos.data()), std::streamsize(pos.size() * 4));
  json prim = {{"attributes", {{"POSITION", 0}}}, {"targets", json::array()}};
  for (int t = 0; t < 400; ++t) prim["targets"].push_back({{"POSITION", 0}});
  const json doc = {{"asset", {{"version", "2.0"}}},
                    {"buffers", {{{"byteLength", pos.size() * 4}, {"uri", "t400.bin"}}}},
                    {"bufferViews", {{{"buffer", 0}, {"byteLength", pos.size() * 4}}}},
                    {"accessors", {{{"bufferView", 0}, {"componentType", 5126}, {"count", kVertices}, {"type", "VEC3"},
                                    {"min", {0, 0, 0}}, {"max", {96, 96, 96}}}}},
                    {"meshes", {{{"primitives", {prim}}}}},
                    {"nodes", {{{"mesh", 0}}}},
                    {"scenes", {{{"nodes", {0}}}}}};
  std::ofstream(d / "t400.gltf") << doc.dump();
  // 800 MB of address space and the budget raised out of the way: the allocation itself fails
  const auto r = run("ulimit -v 800000; " + dtx_exe() + " inspect " + quote((d / "t400.gltf").string()) + " --max-memory 1T");
  INFO(r.err);
  CHECK(r.code == 11);
  CHECK_THAT(r.err, Contains("t400.gltf: out of memory") && Contains("MiB"));
  CHECK_THAT(r.err, !Contains("internal"));
  // the default budget (8 GiB) would let it through; a lower one refuses it before allocating
  const auto b = run(dtx_exe() + " inspect " + quote((d / "t400.gltf").string()) + " --max-memory 1G");
  CHECK(b.code == 11);
  CHECK_THAT(b.err, Contains("above the memory budget of 1.0 GiB"));
}
#endif

TEST_CASE("hostile CLI: a node translation of 1e39 (finite double, no float) is refused, nothing written",
          "[cli][hostile]") {
  const fs::path d = dtx::test::fresh_dir("hostile-cli-overflow");
  json t = json::parse(dtx::read_file(kTarget));
  t["nodes"][0]["translation"] = {1e39, 0, 0};
  std::ofstream(d / "far.gltf") << t.dump();
  const auto r = run(retarget(quote(kSource) + " " + quote((d / "far.gltf").string()) + " -o " + quote((d / "o.glb").string())));
  // Refused before anything is written: either the world-frame rest (at 1e39)
  // cannot hold the position markers (correspondence error), or the output
  // values would not fit a float (input error).
  CHECK((r.code == 3 || r.code == 5));
  CHECK_THAT(r.err, Contains("32-bit float") || Contains("collinear"));
  CHECK(!fs::exists(d / "o.glb"));
}
