#pragma once
// JSON of report figures, shared by the run report and the batch report.

#include <map>
#include <string>

#include <nlohmann/json.hpp>

#include "dtx/pipeline.h"

namespace dtx::detail {

//! Integers stay integers ("clips": 1), measures stay reals.
nlohmann::json counts_json(const std::map<std::string, Figure>& counts);

}  // namespace dtx::detail
