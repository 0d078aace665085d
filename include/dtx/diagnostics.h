#pragma once
//! \file diagnostics.h
//! Warning and progress sink passed through the pipeline. The library never
//! prints; it reports here and the caller decides what to show.

#include <functional>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

namespace dtx {

class Diagnostics {
 public:
  using WarningFn = std::function<void(const std::string&)>;
  //! phase: short label ("fit 3/5", "frames"); done/total: units of work.
  using ProgressFn = std::function<void(std::string_view phase, long done, long total)>;

  Diagnostics() = default;
  explicit Diagnostics(WarningFn on_warning, ProgressFn on_progress = {})
      : on_warning_(std::move(on_warning)), on_progress_(std::move(on_progress)) {}

  //! Records a warning (kept for reports) and forwards it to the callback.
  void warn(const std::string& message);
  void progress(std::string_view phase, long done, long total) const;

  std::vector<std::string> warnings() const;
  //! Throws InterruptedError if request_stop() was called (by a signal handler).
  static void check_interrupt();
  static void request_stop() noexcept;
  static bool stop_requested() noexcept;

 private:
  mutable std::mutex mutex_;
  std::vector<std::string> warnings_;
  WarningFn on_warning_;
  ProgressFn on_progress_;
};

}  // namespace dtx
