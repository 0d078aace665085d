#pragma once
// `dtx markers check`, `auto`, `convert` and `edit` (docs/markers.md).

#include <CLI/CLI.hpp>

#include <string>
#include <vector>

#include "dtx/diagnostics.h"

namespace dtx::cli {

//! Exit code of `dtx markers check --strict` when a marker is flagged.
constexpr int kExitMarkersFlagged = 12;

class MarkersCommand {
 public:
  //! Adds the `markers` subcommand (with `check` and `convert`) to `app`.
  explicit MarkersCommand(CLI::App& app);
  bool parsed() const { return markers_->parsed(); }
  //! Runs the parsed subcommand; returns the exit code. \throw dtx::Error
  int run(Diagnostics& diag) const;

 private:
  int run_check(Diagnostics& diag) const;
  int run_convert(Diagnostics& diag) const;
  int run_auto(Diagnostics& diag) const;
  int run_edit(Diagnostics& diag) const;
  CLI::App* markers_ = nullptr;
  CLI::App* check_ = nullptr;
  CLI::App* convert_ = nullptr;
  CLI::App* auto_ = nullptr;
  CLI::App* edit_ = nullptr;
  std::string source_, target_, markers_file_, input_, output_, joint_map_;
  std::vector<std::string> source_nodes_, target_nodes_;
  bool json_ = false, strict_ = false, no_fit_ = false, force_ = false;
  double outlier_factor_ = 0, near_ = -1;
  int port_ = 0;
};

}  // namespace dtx::cli
