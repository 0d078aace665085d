#pragma once
// Internal library (src/json): JSON parsing for every JSON input dtx reads (glTF, manifests,
// markers, correspondence headers). nlohmann keeps the last of two equal keys,
// so `{"jobs": [...], "jobs": []}` would silently run no job: refused here.

#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace dtx::detail {

//! Parses text as JSON; throws InputError "<name>: duplicate key 'k' in one
//! object" for a repeated key, and nlohmann::json::exception for bad syntax.
nlohmann::json parse_json_unique(std::string_view text, const std::string& name);

}  // namespace dtx::detail
