#include <chrono>
#include <ctime>

#include <nlohmann/json.hpp>

#include "report_json.h"
#include "dtx/atomic_file.h"
#include "dtx/pipeline.h"
#include "dtx/version.h"

namespace dtx {

nlohmann::json detail::counts_json(const std::map<std::string, Figure>& counts) {
  nlohmann::json out = nlohmann::json::object();
  for (const auto& [name, f] : counts) out[name] = f.is_integer() ? nlohmann::json(f.integer()) : nlohmann::json(f.real());
  return out;
}

void write_report(const std::string& path, const std::string& command, const RunReport& r,
                  const std::string& status, const std::string& error) {
  using nlohmann::json;
  json inputs = json::array();
  for (const auto& in : r.inputs) inputs.push_back({{"role", in.role}, {"path", in.path}, {"hash", in.hash}});
  json timings = json::array();
  double total = 0;
  for (const auto& [phase, s] : r.timings) {
    timings.push_back({{"phase", phase}, {"seconds", s}});
    total += s;
  }
  const std::time_t now = std::time(nullptr);
  char stamp[32];
  std::strftime(stamp, sizeof stamp, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
  json doc = {{"tool", "dtx"},
              {"version", version()},
              {"command", command},
              {"created", stamp},
              {"status", status},
              {"inputs", inputs},
              {"outputs", r.outputs},
              {"timings", timings},
              {"total_seconds", total},
              {"counts", detail::counts_json(r.counts)},
              {"choices", r.choices},
              {"warnings", r.warnings}};
  if (!error.empty()) doc["error"] = error;
  write_file_atomic(path, doc.dump(2) + "\n");
}

}  // namespace dtx
