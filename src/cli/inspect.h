#pragma once
#include <nlohmann/json.hpp>

#include "dtx/asset.h"

namespace dtx::cli {
//! The `dtx inspect --json` document of an asset.
nlohmann::json inspect_json(const Asset& asset);
//! Human-readable summary of an asset.
std::string inspect_text(const Asset& asset);
}  // namespace dtx::cli
