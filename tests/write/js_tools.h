#pragma once
// Test helpers: run the Node checks in tests/js (Khronos glTF-Validator,
// three.js GLTFLoader) on files the tests write.

#include <array>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include "common/run_command.h"

namespace dtx::test {

// Node checks with stdout and stderr together (for failure messages).
struct NodeResult {
  int status = -1;
  std::string output;
};

inline NodeResult run_command(const std::string& cmd) {
  const CommandResult r = run(cmd);
  return {r.code, r.out + r.err};
}

//! Fails the test clearly when node or the tests/js packages are missing.
inline void require_node() {
  static int ok = -1;
  if (ok < 0) {
    const std::string mod = std::string(DTX_SOURCE_DIR) + "/tests/js/node_modules";
    ok = run_command("node --version").status == 0 && std::filesystem::exists(mod + "/three") &&
         std::filesystem::exists(mod + "/gltf-validator");
  }
  if (!ok)
    FAIL("node and the packages of tests/js (three, gltf-validator) are needed: install Node.js and run "
         "`npm install` in tests/js");
}

//! Runs the Khronos validator; requires zero errors and zero warnings.
inline void require_valid(const std::string& file) {
  require_node();
  const NodeResult r =
      run_command("node " + quote(std::string(DTX_SOURCE_DIR) + "/tests/js/validate.mjs") + " " + quote(file));
  INFO(r.output);
  REQUIRE(r.status == 0);
}

//! three.js GLTFLoader + AnimationMixer: morphed world positions at times.
inline nlohmann::json morph_check(const std::string& file, int animation, const std::vector<double>& times) {
  require_node();
  std::string cmd = "node " + quote(std::string(DTX_SOURCE_DIR) + "/tests/js/morph_check.mjs") + " " + quote(file) +
                    " " + std::to_string(animation);
  for (double t : times) {
    char b[64];
    std::snprintf(b, sizeof b, " %.17g", t);
    cmd += b;
  }
  const NodeResult r = run_command(cmd);
  INFO(r.output.substr(0, 4000));
  REQUIRE(r.status == 0);
  const auto brace = r.output.find('{');
  REQUIRE(brace != std::string::npos);
  return nlohmann::json::parse(r.output.substr(brace));
}

inline std::string out_dir() {
  const std::filesystem::path d = std::filesystem::path(DTX_BINARY_DIR) / "test-output" / "write";
  std::filesystem::create_directories(d);
  return d.string();
}

}  // namespace dtx::test
