#include "progress.h"

#include <unistd.h>

#include <cstdio>

namespace dtx::cli {

Progress::Progress(bool quiet, bool verbose)
    : quiet_(quiet), verbose_(verbose), tty_(::isatty(STDERR_FILENO) != 0) {}

void Progress::warn(const std::string& message) {
  if (quiet_) return;
  std::lock_guard lock(mutex_);
  if (bar_drawn_) std::fputs("\r\033[K", stderr), bar_drawn_ = false;
  std::fprintf(stderr, "warning: %s\n", message.c_str());
}

void Progress::update(std::string_view phase, long done, long total) {
  if (quiet_) return;
  std::lock_guard lock(mutex_);
  const double frac = total > 0 ? static_cast<double>(done) / total : 1.0;
  if (tty_) {
    const auto now = std::chrono::steady_clock::now();
    if (done < total && phase == last_phase_ && now - last_draw_ < std::chrono::milliseconds(50)) return;
    last_draw_ = now;
    last_phase_ = phase;
    constexpr int width = 30;
    const int fill = static_cast<int>(frac * width + 0.5);
    std::fprintf(stderr, "\r\033[K%-24.*s [%.*s%*s] %ld/%ld", static_cast<int>(phase.size()), phase.data(),
                 fill, "##############################", width - fill, "", done, total);
    bar_drawn_ = true;
    if (done >= total) std::fputs("\n", stderr), bar_drawn_ = false;
    return;
  }
  // Plain lines: one when a phase starts, then at each further tenth.
  const int decile = static_cast<int>(frac * 10);
  if (phase == last_phase_ && decile == last_decile_) return;
  if (phase == last_phase_ && decile < 10 && !verbose_ && done < total && decile - last_decile_ < 5) return;
  last_phase_ = phase;
  last_decile_ = decile;
  std::fprintf(stderr, "dtx: %.*s %ld/%ld\n", static_cast<int>(phase.size()), phase.data(), done, total);
}

void Progress::finish() {
  std::lock_guard lock(mutex_);
  if (bar_drawn_) std::fputs("\n", stderr), bar_drawn_ = false;
}

}  // namespace dtx::cli
