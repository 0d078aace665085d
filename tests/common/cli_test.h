#pragma once
// The preamble of the tests that run dtx (tests/cli, tests/batch): the
// command runner, where the samples and the test data are, and the names
// every such test uses.

#include <catch2/catch.hpp>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>

#include "common/run_command.h"
#include "dtx/atomic_file.h"

namespace dtx::test {

inline const std::string kSrc = DTX_SOURCE_DIR;                               //!< the repository
inline const std::string kSamples = std::string(DTX_SOURCE_DIR) + "/samples/";  //!< samples/, with the slash
inline const std::string kData = DTX_TEST_DATA;                               //!< tests/data

}  // namespace dtx::test

namespace fs = std::filesystem;
using Catch::Matchers::Contains;
using dtx::test::dtx_exe;
using dtx::test::kData;
using dtx::test::kSamples;
using dtx::test::kSrc;
using dtx::test::quote;
using dtx::test::run;
using nlohmann::json;
