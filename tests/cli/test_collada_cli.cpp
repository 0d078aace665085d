// COLLADA through the CLI (tests/data/collada, hand-written): `dtx inspect`
// shows the declared units and axis, `dtx convert` gives validator-clean GLBs,
// and a .dae is a retarget TARGET (same topology as the .dae source: no markers).
#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include "common/run_command.h"
#include "write/js_tools.h"

namespace fs = std::filesystem;
using dtx::test::dtx_exe;
using dtx::test::quote;
using dtx::test::run;

namespace {

std::string dae(const std::string& name) { return std::string(DTX_TEST_DATA) + "/collada/" + name; }

}  // namespace

TEST_CASE("inspect: COLLADA shows the declared unit and up axis, the skin and the clip", "[cli][collada]") {
  const auto r = run(dtx_exe() + " inspect " + quote(dae("skin_two_joints_cm_zup.dae")));
  INFO(r.err);
  REQUIRE(r.code == 0);
  CHECK(r.out.find("declared: 1 unit = 0.01 m, up +Z, front -Y (read as metres, +Y up)") != std::string::npos);
  CHECK(r.out.find("skinned") != std::string::npos);
  CHECK(r.out.find("2 joints") != std::string::npos);
  CHECK(r.out.find(": 2 s,") != std::string::npos);
  const auto j = run(dtx_exe() + " inspect --json " + quote(dae("node_anim_cm_zup.dae")));
  REQUIRE(j.code == 0);
  const nlohmann::json js = nlohmann::json::parse(j.out);
  CHECK(js["format"] == "dae");
  CHECK(js["declaredUnitMetres"].get<double>() == Approx(0.01));
  CHECK(js["declaredUpAxis"] == "+Z");
  CHECK(js["declaredFrontAxis"] == "-Y");
  CHECK(js["animations"].size() == 1);
}

TEST_CASE("convert: COLLADA node animation and skin give validator-clean GLBs", "[cli][collada]") {
  const fs::path dir = dtx::test::fresh_dir("convert-dae");
  for (const char* f : {"node_anim_cm_zup.dae", "skin_two_joints_cm_zup.dae"}) {
    const std::string out = (dir / (std::string(f) + ".glb")).string();
    const auto r = run(dtx_exe() + " -q convert " + quote(dae(f)) + " -o " + quote(out) + " --fps 8");
    INFO(f << ": " << r.err);
    REQUIRE(r.code == 0);
    dtx::test::require_valid(out);
  }
}

TEST_CASE("retarget: a COLLADA skin onto a static COLLADA target of the same topology", "[cli][collada]") {
  const fs::path dir = dtx::test::fresh_dir("retarget-dae");
  const std::string out = (dir / "onto.glb").string();
  const auto r = run(dtx_exe() + " -q retarget " + quote(dae("skin_two_joints_cm_zup.dae")) + " " +
                     quote(dae("bar_static_cm_zup.dae")) + " -o " + quote(out) + " --fps 8");
  INFO(r.err);
  REQUIRE(r.code == 0);
  dtx::test::require_valid(out);
}
