// The option table (dtx/options.h) is the one place options are spelled: the
// schema, the manifest reader, the checks and the CLI all follow it.

#include <filesystem>
#include <set>

#include "common/cli_test.h"
#include "dtx/batch.h"
#include "dtx/error.h"
#include "dtx/options.h"

namespace {

json committed_schema() {
  return json::parse(dtx::read_file(std::string(DTX_SOURCE_DIR) + "/schemas/manifest.schema.json"));
}

// A valid manifest value of each row, and what the settings then hold.
json sample_value(const dtx::OptionSpec& o) {
  switch (o.type) {
    case dtx::OptionType::Path: return o.extensions.empty() ? "x/" + o.key : "x/" + o.key + "." + o.extensions.back();
    case dtx::OptionType::Paths: return json::array({"x/" + o.key + "-0.obj", "x/" + o.key + "-1.obj"});
    case dtx::OptionType::Strings: return json::array({"Walk", 2});
    case dtx::OptionType::Number: return 0.25;
    case dtx::OptionType::Integer: return 7;
    case dtx::OptionType::Flag: return true;
    case dtx::OptionType::Choice: return o.choices.back();
  }
  return nullptr;
}

}  // namespace

TEST_CASE("options: schemas/manifest.schema.json lists exactly the table's options, types and choices") {
  const json committed = committed_schema();
  const json generated = json::parse(dtx::manifest_options_schema());
  // On a difference the table's version is written beside the test's files, to copy into the schema.
  const std::string mine = (dtx::test::fresh_dir("options-schema") / "options.json").string();
  dtx::write_file_atomic(mine, generated.dump(2) + "\n");
  INFO("the options of schemas/manifest.schema.json ($defs/options) differ from the table (src/batch/options.cpp), "
       "which gives " << mine);
  CHECK(committed["$defs"]["options"] == generated);
  // and a job requires exactly the table's required options
  std::set<std::string> required, listed;
  for (const auto& o : dtx::retarget_options())
    if (o.required) required.insert(o.key);
  for (const auto& k : committed["properties"]["jobs"]["items"]["required"]) listed.insert(k.get<std::string>());
  CHECK(listed == required);
  // keys are unique, each named as its flag without the dashes
  std::set<std::string> keys;
  for (const auto& o : dtx::retarget_options()) {
    CHECK(keys.insert(o.key).second);
    const std::string name = dtx::option_name(o);
    if (name.rfind("--", 0) == 0)
      CHECK(name == "--" + o.key);
    else if (o.flag.find(",--") != std::string::npos)
      CHECK(o.flag.substr(o.flag.find(",--") + 3) == o.key);
    CHECK(dtx::find_option(o.key) == &o);
    if (o.type == dtx::OptionType::Choice) CHECK(!o.choices.empty());
  }
  CHECK(dtx::find_option("maxerror") == nullptr);
}

TEST_CASE("options: the manifest reader takes every option of the table, with its type") {
  const fs::path dir = dtx::test::fresh_dir("options-manifest");
  json job = {{"source", "a.glb"}, {"target", "b.glb"}, {"output", "out/a.glb"}};
  // Path lists expand glob patterns: make the files they name.
  fs::create_directories(dir / "x");
  json opts = json::object();
  for (const auto& o : dtx::retarget_options()) {
    if (o.required) continue;
    opts[o.key] = sample_value(o);
    if (o.type == dtx::OptionType::Paths)
      for (const auto& f : opts[o.key]) dtx::write_file_atomic((dir / f.get<std::string>()).string(), "v 0 0 0\n");
  }
  job["options"] = opts;
  const std::string m = (dir / "jobs.json").string();
  dtx::write_file_atomic(m, json{{"jobs", json::array({job})}}.dump());
  const auto jobs = dtx::read_manifest(m, {.output_root = "", .allow_outside = true});
  REQUIRE(jobs.size() == 1);
  const dtx::RetargetSettings& s = jobs[0].settings;
  const dtx::RetargetSettings defaults;
  for (const auto& o : dtx::retarget_options()) {
    INFO(o.key);
    std::visit(
        [&](auto member) {
          using V = std::decay_t<decltype(s.*member)>;
          if (!o.required) CHECK_FALSE(s.*member == defaults.*member);  // each key reached its field
          if constexpr (std::is_enum_v<V>) CHECK(dtx::choice_name(s, o) == o.choices.back());
        },
        o.field);
  }
  CHECK(s.source_frames.size() == 2);
  CHECK(s.animations == std::vector<std::string>{"Walk", "2"});

  // A choice outside the table's, a wrong type, a negative number: refused before any job runs.
  for (const auto& [key, value] : std::vector<std::pair<std::string, json>>{
           {"mode", "sideways"}, {"orientation", 3}, {"fps", -1}, {"max-folds", 1.5}, {"quantize", "yes"}}) {
    json bad = job;
    bad["options"] = {{key, value}};
    dtx::write_file_atomic(m, json{{"jobs", json::array({bad})}}.dump());
    INFO(key);
    CHECK_THROWS_AS(dtx::read_manifest(m, {.output_root = "", .allow_outside = true}), dtx::InputError);
  }
}

TEST_CASE("options: choices map to the library enums, values are checked by the table") {
  dtx::RetargetSettings s;
  const dtx::OptionSpec& mode = *dtx::find_option("mode");
  const dtx::OptionSpec& orientation = *dtx::find_option("orientation");
  const dtx::OptionSpec& interpolation = *dtx::find_option("interpolation");
  CHECK(dtx::choice_name(s, mode) == "auto");
  dtx::set_choice(s, mode, "targets");
  CHECK(s.mode == dtx::OutputMode::Targets);
  dtx::set_choice(s, orientation, "fitted");
  CHECK(s.orientation == dtx::Orientation::Fitted);
  dtx::set_choice(s, interpolation, "step");
  CHECK(s.interpolation == dtx::Interpolation::Step);
  CHECK_THROWS_WITH(dtx::set_choice(s, interpolation, "cubic"),
                    Contains("--interpolation") && Contains("linear or step") && Contains("'cubic'"));

  auto refusal = [](const dtx::RetargetSettings& bad) {
    try {
      dtx::check_option_values(bad);
    } catch (const dtx::UsageError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  dtx::RetargetSettings ok;
  ok.output = "a.GLB";
  CHECK(refusal(ok) == "accepted");
  ok.max_fit_distance = -1;  // the default: no limit
  CHECK(refusal(ok) == "accepted");
  dtx::RetargetSettings b = ok;
  b.fps = -2;
  CHECK_THAT(refusal(b), Contains("--fps must be >= 0"));
  b = ok;
  b.max_folds = -3;  // below 0, not the default -1
  CHECK_THAT(refusal(b), Contains("--max-folds"));
  b = ok;
  b.interpolation = dtx::Interpolation::CubicSpline;  // an enum value that is no choice
  CHECK_THAT(refusal(b), Contains("--interpolation"));
  b = ok;
  b.output = "a.obj";
  CHECK_THAT(refusal(b), Contains("-o a.obj") && Contains(".glb or .gltf"));
  b = ok;
  b.fitted = "f.ply";
  CHECK_THAT(refusal(b), Contains("--fitted f.ply") && Contains(".obj"));
}

TEST_CASE("options: dtx retarget and dtx convert offer the table's flags") {
  const auto r = dtx::test::run(dtx::test::dtx_exe() + " retarget --help");
  const auto c = dtx::test::run(dtx::test::dtx_exe() + " convert --help");
  REQUIRE(r.code == 0);
  REQUIRE(c.code == 0);
  for (const auto& o : dtx::retarget_options()) {
    INFO(o.flag);
    CHECK_THAT(r.out, Contains(o.flag) && Contains(o.help));
    if (o.convert)
      CHECK_THAT(c.out, Contains(o.flag));
    else if (o.flag[0] == '-')
      CHECK_THAT(c.out, !Contains(" " + o.flag + " "));
    for (const auto& choice : o.choices) CHECK_THAT(r.out, Contains(choice));
  }
}
