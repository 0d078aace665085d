// dtx markers check / convert from the command line (docs/markers.md).

#include <fstream>
#include <sstream>

#include "common/cli_test.h"
#include "dtx/diagnostics.h"
#include "dtx/markers.h"
#include "dtx/prepare.h"
#include "dtx/read.h"

namespace {
const std::string kSumner = std::string(DTX_TEST_DATA) + "/sumner/";

std::string check_cmd(const std::string& markers, const std::string& extra = "") {
  return dtx_exe() + " markers check " + quote(kSumner + "horse-reference.obj") + " " +
         quote(kSumner + "camel-reference.obj") + " --markers " + quote(markers) + " " + extra;
}

void write(const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }

// horse-camel.cons with line `line` (1-based marker) replaced.
std::string cons_with(int marker, const std::string& replacement) {
  std::istringstream in(dtx::test::slurp(kSumner + "horse-camel.cons"));
  std::string out, l;
  for (int i = 0; std::getline(in, l); ++i) out += (i == marker + 1 ? replacement : l) + "\n";
  return out;
}
}  // namespace

TEST_CASE("markers check: horse -> camel text, JSON against its schema, --strict", "[sumner]") {
  const fs::path dir = dtx::test::fresh_dir("markers-check");
  const auto t = run(check_cmd(kSumner + "horse-camel.cons", "--strict"));
  INFO(t.err);
  REQUIRE(t.code == 0);
  CHECK_THAT(t.out, Contains("107 (107 distinct)") && Contains("flagged: 0") && Contains("fit: mean distance"));
  CHECK_THAT(t.out, Contains("750:") && Contains("3386:"));

  const auto j = run(check_cmd(kSumner + "horse-camel.cons", "--json --no-fit"));
  REQUIRE(j.code == 0);
  write(dir / "check.json", j.out);
  const auto v = run("python3 " + quote(kSrc + "/tests/schema_check.py") + " " +
                     quote(kSrc + "/schemas/markers-check.schema.json") + " " + quote((dir / "check.json").string()));
  INFO(v.out);
  CHECK(v.code == 0);
  const json doc = json::parse(j.out);
  CHECK(doc["status"] == "ok");
  CHECK(doc["entries"].size() == 107);
  CHECK(doc["entries"][0]["source"]["vertex"] == 750);
  CHECK(doc["entries"][0]["target"]["vertex"] == 3386);
  CHECK(doc["fit"].is_null());

  // Marker 0 (horse 750, the nose region) re-targeted to camel vertex 4 (elsewhere): a mis-pick.
  // The JSON of a flagged file validates too; --strict exits 12, without it 0.
  const fs::path bad = dir / "bad.cons";
  write(bad, cons_with(0, "750, 0"));
  const auto b = run(check_cmd(bad.string(), "--json --no-fit"));
  REQUIRE(b.code == 0);
  write(dir / "bad.json", b.out);
  CHECK(run("python3 " + quote(kSrc + "/tests/schema_check.py") + " " + quote(kSrc + "/schemas/markers-check.schema.json") +
            " " + quote((dir / "bad.json").string()))
            .code == 0);
  const json bd = json::parse(b.out);
  CHECK(bd["status"] == "flagged");
  CHECK(bd["entries"][0]["outlier"] == true);
  const auto s = run(check_cmd(bad.string(), "--no-fit --strict"));
  CHECK(s.code == 12);
  CHECK_THAT(s.out, Contains("OUTLIER"));

  // and the schema refuses what breaks it
  write(dir / "broken.json", "{\"format\": \"dtx-markers-check\"}");
  CHECK(run("python3 " + quote(kSrc + "/tests/schema_check.py") + " " + quote(kSrc + "/schemas/markers-check.schema.json") +
            " " + quote((dir / "broken.json").string()))
            .code != 0);
}

TEST_CASE("markers check: bad input exits with its code, naming the file") {
  const fs::path dir = dtx::test::fresh_dir("markers-check-bad");
  write(dir / "m.yaml", "markers:\n  - 1:2\n");
  const auto y = run(check_cmd((dir / "m.yaml").string()));
  CHECK(y.code == 3);
  CHECK_THAT(y.err, Contains("m.yaml:2") && Contains("quote it"));
  write(dir / "few.cons", "2\n1, 2\n3, 4\n");
  const auto f = run(check_cmd((dir / "few.cons").string(), "--no-fit"));
  CHECK(f.code == 5);
  CHECK_THAT(f.err, Contains("few.cons"));
  CHECK(run(check_cmd((dir / "missing.cons").string())).code == 3);
  CHECK(run(dtx_exe() + " markers").code == 2);
  CHECK(run(dtx_exe() + " markers check a.obj b.obj").code == 2);  // --markers missing
}

TEST_CASE("markers convert: YAML to .cons and JSON, refusals leave no output") {
  const fs::path dir = dtx::test::fresh_dir("markers-convert");
  write(dir / "m.yaml", "# public implementation\nmarkers:\n  - \"750:3386\"\n  - \"524:3737\"\n  - \"1409:3060\"\n");
  const auto c = run(dtx_exe() + " markers convert " + quote((dir / "m.yaml").string()) + " -o " +
                     quote((dir / "m.cons").string()));
  INFO(c.err);
  REQUIRE(c.code == 0);
  CHECK(dtx::test::slurp((dir / "m.cons").string()) == "3\n750, 3386\n524, 3737\n1409, 3060\n");
  REQUIRE(run(dtx_exe() + " markers convert " + quote((dir / "m.cons").string()) + " -o " +
              quote((dir / "m.json").string()))
              .code == 0);
  const json j = json::parse(dtx::test::slurp((dir / "m.json").string()));
  CHECK(j["format"] == "dtx-markers");
  CHECK(j["markers"][2]["source"] == 1409);
  CHECK(j["markers"][2]["target"] == 3060);
  CHECK(run("python3 " + quote(kSrc + "/tests/schema_check.py") + " " + quote(kSrc + "/schemas/markers.schema.json") +
            " " + quote((dir / "m.json").string()))
            .code == 0);

  // positions cannot go to .cons; an unknown extension; the input as output
  write(dir / "p.json", R"({"markers": [{"source": [0, 0, 0], "target": 1}]})");
  const auto p = run(dtx_exe() + " markers convert " + quote((dir / "p.json").string()) + " -o " +
                     quote((dir / "p.cons").string()));
  CHECK(p.code == 2);
  CHECK_THAT(p.err, Contains("p.json") && Contains("vertex indices only"));
  CHECK_FALSE(fs::exists(dir / "p.cons"));
  CHECK(run(dtx_exe() + " markers convert " + quote((dir / "m.yaml").string()) + " -o " + quote((dir / "m.txt").string()))
            .code == 2);
  CHECK_FALSE(fs::exists(dir / "m.txt"));
  CHECK(run(dtx_exe() + " markers convert " + quote((dir / "m.json").string()) + " -o " + quote((dir / "m.json").string()))
            .code == 2);
  const auto bad = run(dtx_exe() + " markers convert " + quote((dir / "p.cons").string()) + " -o " +
                       quote((dir / "q.json").string()));
  CHECK(bad.code == 3);
  CHECK_FALSE(fs::exists(dir / "q.json"));
}

TEST_CASE("markers convert: position markers to .cons through the meshes give the same solver vertices",
          "[sumner]") {
  const fs::path dir = dtx::test::fresh_dir("markers-convert-positions");
  dtx::Diagnostics diag;
  const dtx::WeldedMesh horse = dtx::weld(dtx::read_mesh(kSumner + "horse-reference.obj", diag));
  const dtx::WeldedMesh camel = dtx::weld(dtx::read_mesh(kSumner + "camel-reference.obj", diag));
  // Sumner's markers as positions, each moved off its vertex by a small offset
  // (a click on the surface near the vertex, as the editor saves them)
  const dtx::MarkerFile cons = dtx::read_markers(kSumner + "horse-camel.cons");
  json doc = {{"format", "dtx-markers"}, {"version", 1}, {"markers", json::array()}};
  auto at = [](const dtx::WeldedMesh& m, int original) {
    const Eigen::Vector3d p = m.mesh.V.row(m.to_welded[std::size_t(original)]).transpose();
    return json::array({p.x() + 1e-5, p.y() - 1e-5, p.z()});
  };
  for (const dtx::MarkerSpec& m : cons.markers)
    doc["markers"].push_back({{"source", at(horse, m.source.vertex)}, {"target", at(camel, m.target.vertex)}});
  write(dir / "positions.json", doc.dump());
  const std::string meshes =
      " --source " + quote(kSumner + "horse-reference.obj") + " --target " + quote(kSumner + "camel-reference.obj");

  // without the meshes: refused, pointing to --source/--target, nothing written
  const auto refused = run(dtx_exe() + " markers convert " + quote((dir / "positions.json").string()) + " -o " +
                           quote((dir / "out.cons").string()));
  CHECK(refused.code == 2);
  CHECK_THAT(refused.err, Contains("positions.json") && Contains("--source and --target"));
  CHECK_FALSE(fs::exists(dir / "out.cons"));
  CHECK(run(dtx_exe() + " markers convert " + quote((dir / "positions.json").string()) + " -o " +
            quote((dir / "out.cons").string()) + " --source " + quote(kSumner + "horse-reference.obj"))
            .code == 2);

  const auto c = run(dtx_exe() + " markers convert " + quote((dir / "positions.json").string()) + " -o " +
                     quote((dir / "out.cons").string()) + meshes);
  INFO(c.err);
  REQUIRE(c.code == 0);
  CHECK_THAT(c.out, Contains("107 markers written") && Contains("snapped"));
  const dtx::MarkerFile back = dtx::read_markers((dir / "out.cons").string());
  REQUIRE(back.markers.size() == cons.markers.size());
  CHECK(dtx::resolve_markers(back, horse, camel) == dtx::resolve_markers(cons, horse, camel));
  for (const dtx::MarkerSpec& m : back.markers) CHECK((m.source.vertex >= 0 && m.target.vertex >= 0));
}
