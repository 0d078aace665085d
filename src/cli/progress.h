#pragma once
// Terminal progress: a redrawn bar on a TTY, plain throttled lines otherwise.

#include <chrono>
#include <mutex>
#include <string>
#include <string_view>

namespace dtx::cli {

class Progress {
 public:
  Progress(bool quiet, bool verbose);
  void warn(const std::string& message);
  void update(std::string_view phase, long done, long total);
  void finish();
  bool verbose() const { return verbose_; }

 private:
  bool quiet_, verbose_, tty_;
  std::mutex mutex_;
  std::string last_phase_;
  int last_decile_ = -1;
  bool bar_drawn_ = false;
  std::chrono::steady_clock::time_point last_draw_{};
};

}  // namespace dtx::cli
