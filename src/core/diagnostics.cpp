#include "dtx/diagnostics.h"

#include <atomic>

#include "dtx/error.h"

namespace dtx {

namespace {
std::atomic<bool> g_stop{false};
}

void Diagnostics::warn(const std::string& message) {
  {
    std::lock_guard lock(mutex_);
    warnings_.push_back(message);
  }
  if (on_warning_) on_warning_(message);
}

void Diagnostics::progress(std::string_view phase, long done, long total) const {
  if (on_progress_) on_progress_(phase, done, total);
}

std::vector<std::string> Diagnostics::warnings() const {
  std::lock_guard lock(mutex_);
  return warnings_;
}

void Diagnostics::request_stop() noexcept { g_stop.store(true); }
bool Diagnostics::stop_requested() noexcept { return g_stop.load(); }
void Diagnostics::check_interrupt() {
  if (g_stop.load()) throw InterruptedError("interrupted by signal");
}

}  // namespace dtx
