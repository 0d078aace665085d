#include "json_unique.h"

#include <set>
#include <vector>

#include "dtx/error.h"

namespace dtx::detail {

nlohmann::json parse_json_unique(std::string_view text, const std::string& name) {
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
