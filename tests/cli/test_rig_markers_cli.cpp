// dtx markers auto on real skinned data (docs/markers.md, "Markers from rigs"):
// CesiumMan against copies of itself whose joints are named differently.
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include <functional>

#include "common/run_command.h"
#include "dtx/atomic_file.h"

namespace fs = std::filesystem;
using Catch::Matchers::Contains;
using dtx::test::dtx_exe;
using dtx::test::quote;
using dtx::test::run;
using nlohmann::json;

namespace {
const std::string kCesium = std::string(DTX_TEST_DATA) + "/gltf/CesiumMan/";

// CesiumMan.gltf with its (unnamed) joints named name(k), beside copies of its buffer and texture.
std::string named_copy(const fs::path& dir, const std::string& file, const std::function<std::string(int)>& name) {
  for (const char* f : {"CesiumMan0.bin", "CesiumMan.jpg"})
    if (!fs::exists(dir / f)) fs::copy_file(kCesium + f, dir / f);
  json d = json::parse(dtx::read_file(kCesium + "CesiumMan.gltf"));
  const json joints = d["skins"][0]["joints"];
  for (std::size_t k = 0; k < joints.size(); ++k) d["nodes"][joints[k].get<int>()]["name"] = name(int(k));
  const std::string p = (dir / file).string();
  dtx::write_file_atomic(p, d.dump());
  return p;
}
}  // namespace

TEST_CASE("markers auto: CesiumMan against a renamed copy pairs every joint on the same points", "[cli][rig]") {
  const fs::path dir = dtx::test::fresh_dir("rig-markers");
  const std::vector<std::string> side = {"", "", "", "Arm_L", "Arm_R", "Foo"};
  const std::vector<std::string> other = {"", "", "", "mixamorig:LeftArm", "mixamorig:RightArm", "Bar"};
  const std::string a = named_copy(dir, "a.gltf", [&](int k) { return k < 6 && !side[k].empty() ? side[k] : "bone" + std::to_string(k); });
  const std::string b = named_copy(dir, "b.gltf", [&](int k) {
    return k < 6 && !other[k].empty() ? other[k] : "mixamorig:Bone" + std::to_string(k);
  });
  const std::string out = (dir / "m.json").string();
  const auto r = run(dtx_exe() + " -q markers auto " + quote(a) + " " + quote(b) + " -o " + quote(out));
  INFO(r.err);
  REQUIRE(r.code == 0);
  CHECK_THAT(r.out, Contains("18 joint pairs") && Contains("unmatched source joints: Foo") &&
                        Contains("unmatched target joints: Bar"));
  const auto v = run("python3 " + quote(std::string(DTX_SOURCE_DIR) + "/tests/schema_check.py") + " " +
                     quote(std::string(DTX_SOURCE_DIR) + "/schemas/markers.schema.json") + " " + quote(out));
  INFO(v.out);
  CHECK(v.code == 0);
  const json m = json::parse(dtx::read_file(out));
  REQUIRE(m["markers"].size() == 18);
  for (const json& e : m["markers"]) CHECK(e["source"] == e["target"]);  // the same mesh: the same points

  // With the joint map, all 19; markers check finds nothing to flag and a perfect fit.
  const std::string map = (dir / "joints.json").string();
  dtx::write_file_atomic(map, R"({"format": "dtx-joint-map", "version": 1, "joints": {"Foo": "Bar"}})");
  const auto r2 = run(dtx_exe() + " -q markers auto " + quote(a) + " " + quote(b) + " --joint-map " + quote(map) +
                      " -o " + quote(out));
  INFO(r2.err);
  REQUIRE(r2.code == 0);
  CHECK_THAT(r2.out, Contains("19 joint pairs") && Contains("unmatched source joints: none"));
  const auto c = run(dtx_exe() + " -q markers check " + quote(a) + " " + quote(b) + " --markers " + quote(out) +
                     " --strict --json");
  INFO(c.err);
  REQUIRE(c.code == 0);
  const json cj = json::parse(c.out);
  CHECK(cj["fit"]["mean_distance"].get<double>() < 1e-6);

  // Joints that do not pair: refused (exit 5), nothing written.
  const std::string z = named_copy(dir, "z.gltf", [](int k) { return "zz" + std::to_string(k) + "_x"; });
  const std::string out3 = (dir / "none.json").string();
  const auto r3 = run(dtx_exe() + " -q markers auto " + quote(a) + " " + quote(z) + " -o " + quote(out3));
  CHECK(r3.code == 5);
  CHECK_THAT(r3.err, Contains("0 joint pairs") && Contains("--joint-map"));
  CHECK(!fs::exists(out3));
  // Not skinned: a usage error naming the file.
  const auto r4 = run(dtx_exe() + " -q markers auto " + quote(a) + " " +
                      quote(std::string(DTX_TEST_DATA) + "/sumner/horse-quarter.obj") + " -o " + quote(out3));
  CHECK(r4.code == 2);
  CHECK_THAT(r4.err, Contains("horse-quarter.obj") && Contains("not skinned"));
}
