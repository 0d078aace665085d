#include "dtx/asset.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace dtx {

double Animation::start() const {
  double t = std::numeric_limits<double>::infinity();
  for (const Channel& c : channels)
    if (!c.input.empty()) t = std::min(t, c.input.front());
  return std::isfinite(t) ? t : 0.0;
}

double Animation::end() const {
  double t = -std::numeric_limits<double>::infinity();
  for (const Channel& c : channels)
    if (!c.input.empty()) t = std::max(t, c.input.back());
  return std::isfinite(t) ? t : 0.0;
}

}  // namespace dtx
