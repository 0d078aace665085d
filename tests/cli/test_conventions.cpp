// The command-line conventions users expect (issue 15): global flags after
// the subcommand, one summary line, integer counts, preview of a source's
// chosen clip or of an OBJ pose sequence.

#include "common/cli_test.h"

namespace {

std::size_t lines(const std::string& s) { return static_cast<std::size_t>(std::count(s.begin(), s.end(), '\n')); }
}  // namespace

TEST_CASE("global flags are accepted after the subcommand") {
  const fs::path dir = dtx::test::fresh_dir("conv-quiet");
  const std::string src = kSamples + "source.gltf";
  const auto r = run(dtx_exe() + " retarget " + quote(src) + " " + quote(src) + " -o " +
                     quote((dir / "a.glb").string()) + " -q");
  INFO(r.err);
  CHECK(r.code == 0);
  CHECK(r.err.empty());
  CHECK(r.out.empty());
  const auto v = run(dtx_exe() + " inspect " + quote(src) + " --verbose");
  CHECK(v.code == 0);
}

TEST_CASE("a successful run prints one summary line: output, size, frames, time") {
  const fs::path dir = dtx::test::fresh_dir("conv-summary");
  const std::string src = kSamples + "source.gltf", out = (dir / "a.glb").string();
  const auto r = run(dtx_exe() + " retarget " + quote(src) + " " + quote(src) + " -o " + quote(out));
  INFO(r.out);
  REQUIRE(r.code == 0);
  CHECK(lines(r.out) == 1);
  CHECK_THAT(r.out, Contains(out + ":") && Contains("KiB") && Contains("25 frames") && Contains("1 clip") &&
                        Contains(" s\n"));
  const std::string png = (dir / "p.png").string();
  const auto p = run(dtx_exe() + " preview " + quote(out) + " --frames 0,1 --size 32x32 -o " + quote(png));
  REQUIRE(p.code == 0);
  CHECK(lines(p.out) == 1);
  CHECK_THAT(p.out, Contains(png + ":") && Contains("2 frames"));
}

TEST_CASE("report counts are integers where they count things") {
  const fs::path dir = dtx::test::fresh_dir("conv-counts");
  const std::string rep = (dir / "r.json").string();
  const auto r = run(dtx_exe() + " -q retarget " + quote(kSamples + "source.gltf") + " " +
                     quote(kSamples + "target.gltf") + " --markers " + quote(kSamples + "markers.json") + " -o " +
                     quote((dir / "a.glb").string()) + " --report " + quote(rep));
  INFO(r.err);
  REQUIRE(r.code == 0);
  const std::string text = dtx::read_file(rep);
  CHECK_THAT(text, Contains("\"clips\": 1,"));
  const json c = json::parse(text)["counts"];
  for (const char* k : {"frames", "clips", "pairs", "source_vertices", "target_triangles", "output_bytes",
                        "morph_targets_written", "target_flipped_triangles_max"}) {
    INFO(k);
    CHECK(c.at(k).is_number_integer());
  }
  CHECK(c.at("fit_mean_distance").is_number_float());
}

TEST_CASE("preview --source honours --animation, previews an OBJ pose sequence, warns on a static source") {
  const fs::path dir = dtx::test::fresh_dir("conv-preview");
  const std::string src = kSamples + "source.gltf", out = (dir / "a.glb").string(), png = (dir / "p.png").string();
  REQUIRE(run(dtx_exe() + " -q retarget " + quote(src) + " " + quote(src) + " -o " + quote(out)).code == 0);
  // The source's clip is chosen by --animation too: CesiumMan has no clip 'wave'.
  const auto ok = run(dtx_exe() + " -q preview " + quote(out) + " --source " + quote(src) +
                      " --animation wave --frames 0 --size 32x32 -o " + quote(png));
  INFO(ok.err);
  CHECK(ok.code == 0);
  const auto other = run(dtx_exe() + " -q preview " + quote(out) + " --source " +
                         quote(kData + "/gltf/CesiumMan/CesiumMan.glb") + " --animation wave --frames 0 --size 32x32 -o " +
                         quote((dir / "q.png").string()));
  CHECK(other.code == 2);
  CHECK_THAT(other.err, Contains("'wave'") && Contains("CesiumMan"));
  CHECK(!fs::exists(dir / "q.png"));
  // An OBJ pose sequence as the source.
  const std::string ref = kData + "/sumner/horse-reference.obj";
  const auto seq = run(dtx_exe() + " preview " + quote(out) + " --source " + quote(ref) + " --source-frames " +
                       quote(kData + "/sumner/horse-poses/horse-01.obj") + " " +
                       quote(kData + "/sumner/horse-poses/horse-05.obj") + " --frames 0,1 --size 32x32 -o " +
                       quote(png));
  INFO(seq.err);
  CHECK(seq.code == 0);
  CHECK(seq.err.find("does not move") == std::string::npos);
  const auto bad = run(dtx_exe() + " -q preview " + quote(out) + " --source " + quote(ref) + " --source-frames " +
                       quote(kData + "/sumner/camel-reference.obj") + " --size 32x32 -o " + quote(png));
  CHECK(bad.code == 3);
  CHECK_THAT(bad.err, Contains("camel-reference.obj") && Contains("vertices"));
  // A static source is drawn at rest, with a warning.
  const auto still = run(dtx_exe() + " preview " + quote(out) + " --source " + quote(ref) +
                         " --frames 0 --size 32x32 -o " + quote(png));
  CHECK(still.code == 0);
  CHECK_THAT(still.err, Contains("warning") && Contains("does not move"));
}
