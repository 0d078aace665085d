// Every JSON file dtx reads or writes validates against its schema in schemas/.

#include "common/cli_test.h"

namespace {

dtx::test::CommandResult check(const std::string& schema, const std::string& doc) {
  return run("python3 " + quote(kSrc + "/tests/schema_check.py") + " " + quote(kSrc + "/schemas/" + schema) + " " +
             quote(doc));
}

}  // namespace

TEST_CASE("shipped JSON files and the reports of every command validate against their schemas") {
  REQUIRE(run("python3 -c 'import jsonschema'").code == 0);  // python3-jsonschema (scripts/deps.sh)
  CHECK(check("markers.schema.json", kSamples + "markers.json").code == 0);
  CHECK(check("manifest.schema.json", kSrc + "/docs/examples/jobs.json").code == 0);

  const fs::path dir = dtx::test::fresh_dir("schemas");
  const std::string out = (dir / "o.glb").string();
  const std::string r1 = (dir / "retarget.json").string(), r2 = (dir / "correspond.json").string(),
                    r3 = (dir / "inspect.json").string(), r4 = (dir / "preview.json").string(),
                    r5 = (dir / "failed.json").string();
  REQUIRE(run(dtx_exe() + " -q retarget " + quote(kSamples + "source.gltf") + " " + quote(kSamples + "target.gltf") +
              " --markers " + quote(kSamples + "markers.json") + " -o " + quote(out) + " --report " + quote(r1))
              .code == 0);
  REQUIRE(run(dtx_exe() + " -q correspond " + quote(kSamples + "source.gltf") + " " + quote(kSamples + "target.gltf") +
              " --markers " + quote(kSamples + "markers.json") + " -o " + quote((dir / "c.dtxcorr").string()) +
              " --report " + quote(r2))
              .code == 0);
  REQUIRE(run(dtx_exe() + " -q inspect " + quote(out) + " --report " + quote(r3)).code == 0);
  REQUIRE(run(dtx_exe() + " -q preview " + quote(out) + " --size 32x32 -o " + quote((dir / "p.png").string()) +
              " --report " + quote(r4))
              .code == 0);
  CHECK(run(dtx_exe() + " -q retarget " + quote((dir / "missing.gltf").string()) + " " + quote(kSamples + "target.gltf") +
            " -o " + quote(out) + " --report " + quote(r5))
            .code == 3);
  for (const std::string& r : {r1, r2, r3, r4, r5}) {
    const auto c = check("report.schema.json", r);
    INFO(r << ": " << c.out << c.err);
    CHECK(c.code == 0);
  }
  CHECK(dtx::read_file(r5).find("\"status\": \"input\"") != std::string::npos);

  // the batch report, and a manifest made from the CLI's own option names
  const std::string manifest = (dir / "jobs.json").string();
  dtx::write_file_atomic(manifest, R"({"defaults": {"markers": ")" + kSamples + R"(markers.json", "fps": 5},
    "jobs": [{"source": ")" + kSamples + R"(source.gltf", "target": ")" + kSamples +
                                       R"(target.gltf", "output": "out/a.glb", "options": {"interpolation": "step"}}]})");
  CHECK(check("manifest.schema.json", manifest).code == 0);
  const std::string rb = (dir / "batch.json").string();
  REQUIRE(run(dtx_exe() + " -q batch " + quote(manifest) + " --report " + quote(rb)).code == 0);
  CHECK(check("report.schema.json", rb).code == 0);

  // and the checker does refuse what breaks a schema
  dtx::write_file_atomic((dir / "bad.json").string(), R"({"jobs": [{"source": "a", "target": "b", "output": "c.fbx"}]})");
  CHECK(check("manifest.schema.json", (dir / "bad.json").string()).code != 0);
}
