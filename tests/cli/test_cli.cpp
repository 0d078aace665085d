

#include <cmath>
#include <cstdint>
#include <cstring>
#include <sstream>

#include <Eigen/Core>

#include "common/cli_test.h"
#include "dtx/hash.h"

TEST_CASE("version and help, with examples on every subcommand") {
  const auto v = run(dtx_exe() + " --version");
  CHECK(v.code == 0);
  CHECK_THAT(v.out, Contains("dtx 0."));
  const auto h = run(dtx_exe() + " --help");
  CHECK(h.code == 0);
  for (const char* sub : {"retarget", "correspond", "inspect", "batch", "preview"}) {
    CHECK_THAT(h.out, Contains(sub));
    const auto s = run(dtx_exe() + " " + sub + " --help");
    CHECK(s.code == 0);
    CHECK_THAT(s.out, Contains("Example") && Contains(std::string("dtx ") + sub));
  }
}

TEST_CASE("usage errors exit 2 with a message") {
  CHECK(run(dtx_exe()).code == 2);
  CHECK(run(dtx_exe() + " retarget a.obj b.obj").code == 2);  // -o missing
  CHECK(run(dtx_exe() + " retarget a.obj b.obj -o x.glb --mode sideways").code == 2);
  const auto ext = run(dtx_exe() + " retarget a.obj b.obj -o out.fbx");
  CHECK(ext.code == 2);
  CHECK_THAT(ext.err, Contains("error: ") && Contains(".glb or .gltf"));
  const auto both = run(dtx_exe() + " retarget a.obj b.obj -o x.glb --markers m.json --correspondence c.dtxcorr");
  CHECK(both.code == 2);
  CHECK_THAT(both.err, Contains("exclude"));
}

TEST_CASE("unreadable input exits 3 naming the file, and writes no output") {
  const fs::path dir = dtx::test::fresh_dir("cli-input");
  const std::string out = (dir / "o.glb").string();
  const auto r = run(dtx_exe() + " retarget " + quote((dir / "missing.obj").string()) + " " +
                     quote(kData + "/sumner/camel-reference.obj") + " -o " + quote(out));
  CHECK(r.code == 3);
  CHECK_THAT(r.err, Contains("missing.obj"));
  CHECK(!fs::exists(out));
  const auto frames = run(dtx_exe() + " retarget " + quote(kData + "/sumner/horse-reference.obj") + " " +
                          quote(kData + "/sumner/horse-reference.obj") + " --source-frames " +
                          quote(kData + "/sumner/camel-reference.obj") + " -o " + quote(out));
  CHECK(frames.code == 3);
  CHECK_THAT(frames.err, Contains("camel-reference.obj") && Contains("vertices"));
  CHECK(!fs::exists(out));
}

TEST_CASE("different topology without markers is a correspondence error (exit 5), no output") {
  const fs::path dir = dtx::test::fresh_dir("cli-corr");
  const std::string out = (dir / "o.glb").string();
  const auto r = run(dtx_exe() + " retarget " + quote(kData + "/sumner/horse-reference.obj") + " " +
                     quote(kData + "/sumner/camel-reference.obj") + " --source-frames " +
                     quote(kData + "/sumner/horse-poses/horse-01.obj") + " -o " + quote(out));
  CHECK(r.code == 5);
  CHECK_THAT(r.err, Contains("--markers"));
  CHECK(!fs::exists(out));
}

TEST_CASE("inspect --json gives the counts of real files") {
  const auto r = run(dtx_exe() + " inspect --json " + quote(kData + "/gltf/CesiumMan/CesiumMan.glb"));
  REQUIRE(r.code == 0);
  const json j = json::parse(r.out);
  CHECK(j["meshes"][0]["primitives"][0]["vertices"] == 3273);
  CHECK(j["meshes"][0]["primitives"][0]["triangles"] == 4672);
  CHECK(j["skins"][0]["joints"] == 19);
  CHECK(j["animations"].size() == 1);
  const auto obj = run(dtx_exe() + " inspect --json " + quote(kData + "/sumner/camel-reference.obj"));
  REQUIRE(obj.code == 0);
  const json o = json::parse(obj.out);
  CHECK(o["meshes"][0]["primitives"][0]["vertices"] == 21887);
  CHECK(o["meshes"][0]["primitives"][0]["triangles"] == 43814);
  const auto text = run(dtx_exe() + " inspect " + quote(kData + "/gltf/AnimatedMorphCube/AnimatedMorphCube.gltf"));
  CHECK(text.code == 0);
  CHECK_THAT(text.out, Contains("2 morph targets"));
}

TEST_CASE("horse self-transfer from OBJ: valid GLB, one OBJ per frame, a report") {
  const fs::path dir = dtx::test::fresh_dir("cli-horse");
  const std::string frames = dtx::test::horse_pose_args();
  const std::string out = (dir / "horse.glb").string(), rep = (dir / "report.json").string();
  const auto r = run(dtx_exe() + " -q retarget " + quote(kData + "/sumner/horse-reference.obj") + " " +
                     quote(kData + "/sumner/horse-reference.obj") + " --source-frames" + frames + " -o " + quote(out) +
                     " --frames-obj " + quote((dir / "frames").string()) + " --report " + quote(rep));
  INFO(r.err);
  REQUIRE(r.code == 0);
  CHECK(r.err.empty());  // -q
  const auto v = dtx::test::validate_gltf(out);
  INFO(v.out);
  CHECK(v.code == 0);
  std::vector<std::string> objs;
  for (const auto& e : fs::directory_iterator(dir / "frames")) objs.push_back(e.path().filename().string());
  std::sort(objs.begin(), objs.end());
  REQUIRE(objs.size() == 10);
  CHECK(objs.front() == "frame_0000.obj");
  CHECK(objs.back() == "frame_0009.obj");
  const json j = json::parse(dtx::read_file(rep));
  CHECK(j["status"] == "ok");
  CHECK(j["counts"]["frames"] == 10);
  CHECK(j["inputs"][0]["hash"].get<std::string>().size() == 32);
  CHECK(j["timings"].size() >= 5);
}

TEST_CASE("samples: retarget with markers and preview sheet") {
  const fs::path dir = dtx::test::fresh_dir("cli-samples");
  const std::string out = (dir / "wave.glb").string();
  const auto r = run(dtx_exe() + " -q retarget " + quote(kSamples + "source.gltf") + " " + quote(kSamples + "target.gltf") +
                     " --markers " + quote(kSamples + "markers.json") + " -o " + quote(out));
  INFO(r.err);
  REQUIRE(r.code == 0);
  CHECK(dtx::test::validate_gltf(out).code == 0);
  const std::string png = (dir / "sheet.png").string();
  const auto p = run(dtx_exe() + " -q preview " + quote(out) + " --source " + quote(kSamples + "source.gltf") +
                     " --frames 0,6,12 --size 96x72 -o " + quote(png));
  INFO(p.err);
  REQUIRE(p.code == 0);
  CHECK(dtx::read_file(png).substr(1, 3) == "PNG");
  const auto bad = run(dtx_exe() + " preview " + quote(out) + " --frames 0,999 -o " + quote(png));
  CHECK(bad.code == 2);
  CHECK_THAT(bad.err, Contains("999"));
}

TEST_CASE("progress goes to stderr as plain lines when it is not a terminal") {
  const fs::path dir = dtx::test::fresh_dir("cli-progress");
  const auto r = run(dtx_exe() + " retarget " + quote(kSamples + "source.gltf") + " " + quote(kSamples + "source.gltf") +
                     " -o " + quote((dir / "self.glb").string()));
  REQUIRE(r.code == 0);
  CHECK_THAT(r.err, Contains("dtx: transfer"));
  CHECK(r.err.find('\r') == std::string::npos);
  // stdout holds only the one summary line
  CHECK(std::count(r.out.begin(), r.out.end(), '\n') == 1);
  CHECK_THAT(r.out, Contains("self.glb:"));
}

TEST_CASE("SIGINT during retarget: exit 130, nothing at the output path, no temporaries") {
  const fs::path dir = dtx::test::fresh_dir("cli-sigint");
  const std::string frames = dtx::test::horse_pose_args();
  const std::string out = (dir / "camel.glb").string();
  const auto r = run("( " + dtx_exe() + " -q retarget " + quote(kData + "/sumner/horse-reference.obj") + " " +
                     quote(kData + "/sumner/camel-reference.obj") + " --source-frames" + frames + " --markers " +
                     quote(kData + "/sumner/horse-camel.cons") + " -o " + quote(out) +
                     " & pid=$!; sleep 0.4; kill -INT $pid; wait $pid; echo rc=$? )");
  CHECK_THAT(r.out, Contains("rc=130"));
  CHECK_THAT(r.err, Contains("interrupted"));
  CHECK(fs::is_empty(dir));
}

TEST_CASE("pins: a pinned target vertex follows its source vertex exactly") {
  // Self-transfer of the horse with target vertex 0 pinned to source vertex 100.
  const fs::path dir = dtx::test::fresh_dir("cli-pin");
  const std::string pins = (dir / "pins.cons").string();
  dtx::write_file_atomic(pins, "1\n100, 0\n");
  const std::string ref = kData + "/sumner/horse-reference.obj", pose = kData + "/sumner/horse-poses/horse-04.obj";
  const auto r = run(dtx_exe() + " -q retarget " + quote(ref) + " " + quote(ref) + " --source-frames " + quote(pose) +
                     " --pin " + quote(pins) + " -o " + quote((dir / "o.glb").string()) + " --frames-obj " +
                     quote((dir / "f").string()));
  INFO(r.err);
  REQUIRE(r.code == 0);
  auto vertex = [](const std::string& obj, int index) {
    std::istringstream in(dtx::read_file(obj));
    std::string line;
    for (int i = 0; std::getline(in, line);)
      if (line.rfind("v ", 0) == 0 && i++ == index) {
        std::istringstream v(line.substr(2));
        double x, y, z;
        v >> x >> y >> z;
        return Eigen::RowVector3d(x, y, z);
      }
    return Eigen::RowVector3d(NAN, NAN, NAN);
  };
  const Eigen::RowVector3d expect = vertex(ref, 0) + vertex(pose, 100) - vertex(ref, 100);
  CHECK((vertex((dir / "f/frame_0000.obj").string(), 0) - expect).norm() < 1e-6);
  const auto bad = run(dtx_exe() + " -q retarget " + quote(ref) + " " + quote(ref) + " --source-frames " + quote(pose) +
                       " --pin " + quote((dir / "missing.cons").string()) + " -o " + quote((dir / "x.glb").string()));
  CHECK(bad.code == 3);
}

TEST_CASE("correspond once, retarget with --correspondence; a file for another target is refused") {
  const fs::path dir = dtx::test::fresh_dir("cli-corrfile");
  const std::string corr = (dir / "c.dtxcorr").string(), rep = (dir / "c.json").string();
  const auto c = run(dtx_exe() + " -q correspond " + quote(kSamples + "source.gltf") + " " + quote(kSamples + "target.gltf") +
                     " --markers " + quote(kSamples + "markers.json") + " -o " + quote(corr) + " --fitted " +
                     quote((dir / "fitted.obj").string()) + " --report " + quote(rep));
  INFO(c.err);
  REQUIRE(c.code == 0);
  CHECK(fs::exists(dir / "fitted.obj"));
  const json report = json::parse(dtx::read_file(rep));
  CHECK(report["counts"]["pairs"].get<double>() > 0);
  CHECK(report["counts"]["fit_mean_distance"].get<double>() < 0.01);
  const auto r = run(dtx_exe() + " -q retarget " + quote(kSamples + "source.gltf") + " " + quote(kSamples + "target.gltf") +
                     " --correspondence " + quote(corr) + " -o " + quote((dir / "o.glb").string()));
  INFO(r.err);
  CHECK(r.code == 0);
  const auto stale = run(dtx_exe() + " -q retarget " + quote(kSamples + "source.gltf") + " " +
                         quote(kSamples + "source.gltf") + " --correspondence " + quote(corr) + " -o " +
                         quote((dir / "s.glb").string()));
  CHECK(stale.code == 5);
  CHECK_THAT(stale.err, Contains("target mesh"));
  CHECK(!fs::exists(dir / "s.glb"));
}

// --correspondence goes through load_correspondence: a file made for other
// meshes is exit 5 (docs/user-guide.md), and a file whose recorded sizes do
// not match the meshes its hashes name (a forged or damaged header, here with
// a pair past the real source's triangles) is exit 3, before any transfer.
TEST_CASE("retarget --correspondence: a file for other meshes is exit 5, one with sizes that do not match is exit 3") {
  const fs::path dir = dtx::test::fresh_dir("cli-corrsizes");
  const std::string src = kSamples + "source.gltf", tgt = kSamples + "target.gltf";
  const std::string corr = (dir / "c.dtxcorr").string();
  REQUIRE(run(dtx_exe() + " -q correspond " + quote(src) + " " + quote(tgt) + " --markers " +
              quote(kSamples + "markers.json") + " -o " + quote(corr))
              .code == 0);
  // Rewrites the file's header (and payload), both checksums recomputed so
  // that only the checks of load_correspondence can tell.
  const std::string bytes = dtx::read_file(corr);
  const std::size_t eol1 = bytes.find('\n'), eol2 = bytes.find('\n', eol1 + 1);
  const json header = json::parse(bytes.substr(eol1 + 1, eol2 - eol1 - 1));
  const std::string payload = bytes.substr(eol2 + 1);
  auto forge = [&](const std::string& name, json h, std::string p) {
    h["payload"]["xxh3_128"] = dtx::hash_bytes(p);
    const std::string text = h.dump();
    const std::string path = (dir / name).string();
    dtx::write_file_atomic(path, "dtx-correspondence " + dtx::hash_bytes(text) + "\n" + text + "\n" + p);
    return path;
  };
  auto retarget = [&](const std::string& file, const std::string& out) {
    return run(dtx_exe() + " -q retarget " + quote(src) + " " + quote(tgt) + " --correspondence " + quote(file) +
               " -o " + quote((dir / out).string()));
  };

  // Made for another source mesh.
  json other = header;
  other["source_mesh"]["hash"] = std::string(32, '0');
  const auto stale = retarget(forge("other.dtxcorr", other, payload), "o.glb");
  CHECK(stale.code == 5);
  CHECK_THAT(stale.err, Contains("other.dtxcorr") && Contains("source mesh") && Contains("dtx correspond"));
  CHECK(!fs::exists(dir / "o.glb"));

  // 10 more source triangles recorded, the first pair past the real ones.
  json sizes = header;
  const int real = header["source_mesh"]["triangles"].get<int>();
  sizes["source_mesh"]["triangles"] = real + 10;
  std::string moved = payload;
  const int32_t past = real + 5;
  std::memcpy(moved.data(), &past, 4);
  const auto bad = retarget(forge("sizes.dtxcorr", sizes, moved), "s.glb");
  INFO(bad.err);
  CHECK(bad.code == 3);
  CHECK_THAT(bad.err, Contains("sizes.dtxcorr") && Contains("mesh sizes do not match"));
  CHECK(!fs::exists(dir / "s.glb"));

  // The file itself still works.
  CHECK(retarget(corr, "ok.glb").code == 0);
}

TEST_CASE("animation selection picks clips by name or index; an unknown one lists the clips") {
  const fs::path dir = dtx::test::fresh_dir("cli-anim");
  const std::string src = kSamples + "source.gltf";
  CHECK(run(dtx_exe() + " -q retarget " + quote(src) + " " + quote(src) + " --animation wave -o " +
            quote((dir / "a.glb").string()))
            .code == 0);
  CHECK(run(dtx_exe() + " -q retarget " + quote(src) + " " + quote(src) + " --animation 0 -o " +
            quote((dir / "b.glb").string()))
            .code == 0);
  const auto bad = run(dtx_exe() + " -q retarget " + quote(src) + " " + quote(src) + " --animation Run -o " +
                       quote((dir / "c.glb").string()));
  CHECK(bad.code == 2);
  CHECK_THAT(bad.err, Contains("'Run'") && Contains("0 'wave'"));
}
