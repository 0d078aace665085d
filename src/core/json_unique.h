#pragma once
// Internal: JSON parsing for every JSON input dtx reads (glTF, manifests,
// markers, correspondence headers). nlohmann keeps the last of two equal keys,
// so `{"jobs": [...], "jobs": []}` would silently run no job: refused here.

#include <set>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "dtx/error.h"

namespace dtx::detail {

//! Parses text as JSON; throws InputError "<name>: duplicate key 'k' in one
//! object" for a repeated key, and nlohmann::json::exception for bad syntax.
inline nlohmann::json parse_json_unique(std::string_view text, const std::string& name) {
  std::vector<std::set<std::string>> open;
  auto cb = [&](int, nlohmann::json::parse_event_t ev, nlohmann::json& parsed) {
    using E = nlohmann::json::parse_event_t;
    if (ev == E::object_start) {
      open.emplace_back();
    } else if (ev == E::object_end) {
      if (!open.empty()) open.pop_back();
    } else if (ev == E::key && !open.empty()) {
      const std::string key = parsed.get<std::string>();
      if (!open.back().insert(key).second)
        throw InputError(name + ": duplicate key \"" + key.substr(0, 64) + "\" in one JSON object (JSON keys must be unique)");
    }
    return true;
  };
  return nlohmann::json::parse(text.begin(), text.end(), cb);
}

}  // namespace dtx::detail
