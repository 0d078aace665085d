// dtx: the command line. Parses options into the settings structs of
// dtx/pipeline.h and dtx/batch.h, runs them, maps error kinds to exit codes.

#include <CLI/CLI.hpp>

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <unistd.h>

#include "cli/inspect.h"
#include "cli/progress.h"
#include "dtx/atomic_file.h"
#include "dtx/batch.h"
#include "dtx/error.h"
#include "dtx/hash.h"
#include "dtx/pipeline.h"
#include "dtx/read.h"
#include "dtx/version.h"

namespace {

constexpr int kExitBatchFailures = 9;
constexpr int kExitInternal = 1;

// Set while `dtx batch` runs: the first signal only asks the jobs to stop, so
// that the batch report is still written (status "interrupted"); a second one
// leaves at once.
volatile std::sig_atomic_t g_soft_stop = 0;
volatile std::sig_atomic_t g_signal = 0;

extern "C" void on_signal(int sig) {
  if (g_soft_stop && g_signal == 0) {
    g_signal = sig;
    dtx::Diagnostics::request_stop();
    const char msg[] = "dtx: interrupted, stopping the jobs and writing the report (again to quit at once)\n";
    [[maybe_unused]] ssize_t n = ::write(STDERR_FILENO, msg, sizeof msg - 1);
    return;
  }
  // Async-signal-safe: remove temporaries (no partial outputs), then leave.
  dtx::remove_pending_temporaries();
  dtx::Diagnostics::request_stop();
  const char msg[] = "dtx: interrupted, partial outputs removed\n";
  [[maybe_unused]] ssize_t n = ::write(STDERR_FILENO, msg, sizeof msg - 1);
  ::_exit(128 + sig);
}

void add_retarget_options(CLI::App* c, dtx::RetargetSettings& s) {
  c->add_option("SOURCE", s.source, "source animation: glTF/GLB (morph or skinned) or reference OBJ/PLY/OFF")
      ->required();
  c->add_option("TARGET", s.target, "target mesh: glTF/GLB or OBJ/PLY/OFF/STL")->required();
  c->add_option("-o,--output", s.output, "output .glb or .gltf")->required();
  c->add_option("--source-frames", s.source_frames, "posed meshes of a static source, in frame order");
  c->add_option("--markers", s.markers, "markers file (JSON or .cons) for a source and target of different topology");
  c->add_option("--correspondence", s.correspondence, "correspondence file made by `dtx correspond`");
  c->add_option("--cache-dir", s.cache_dir, "folder caching correspondences computed from markers");
  c->add_option("--pin", s.pins, "pins file (markers format): target vertices that follow source vertices");
  c->add_option("--frames-obj", s.frames_obj, "also write every transferred frame as an OBJ into this folder");
  c->add_option("--fitted", s.fitted, "write the source fitted onto the target (OBJ), for inspection");
  c->add_option("--animation", s.animations, "clip to transfer, by name or index (repeatable; default all)");
  c->add_option("--source-node", s.source_nodes, "source node(s) to read meshes from (default: animated meshes)");
  c->add_option("--target-node", s.target_nodes, "target node(s) to retarget onto (default: every mesh)");
  c->add_option("--fps", s.fps, "sample clips at this rate instead of at their keyframe times")
      ->check(CLI::NonNegativeNumber);
  c->add_option("--mode", s.mode, "frames: one morph target per frame; targets: one per source morph target")
      ->check(CLI::IsMember({"auto", "frames", "targets"}));
  c->add_option("--interpolation", s.interpolation, "weights interpolation between frames (frames mode)")
      ->check(CLI::IsMember({"linear", "step"}));
  c->add_flag("--quantize", s.quantize, "write KHR_mesh_quantization morph deltas");
  c->add_option("--max-error", s.max_error,
                "replace per-frame targets by a smaller basis reproducing every frame within this fraction "
                "of the bounding-box diagonal")
      ->check(CLI::NonNegativeNumber);
  c->add_flag("--keep-target-rig", s.keep_target_rig, "keep the target's skin and joints (at bind pose)");
  c->add_option("--threshold", s.threshold,
                "compatible-triangle distance threshold, in mean target edge lengths (default 1)")
      ->check(CLI::NonNegativeNumber);
}

std::string human_bytes(double b) {
  char buf[32];
  if (b < 1024)
    std::snprintf(buf, sizeof buf, "%.0f B", b);
  else if (b < 1024 * 1024)
    std::snprintf(buf, sizeof buf, "%.1f KiB", b / 1024);
  else
    std::snprintf(buf, sizeof buf, "%.1f MiB", b / (1024 * 1024));
  return buf;
}

// The one line a successful run prints (unless -q): what was written, its
// size, how many frames, how long it took.
std::string summary_line(const dtx::RunReport& r, double seconds) {
  std::string line = r.outputs.empty() ? std::string("done") : r.outputs.back();
  std::vector<std::string> parts;
  double bytes = -1;
  if (auto it = r.counts.find("output_bytes"); it != r.counts.end()) {
    bytes = it->second.real();
  } else if (!r.outputs.empty()) {
    std::error_code ec;
    const auto size = std::filesystem::file_size(r.outputs.back(), ec);
    if (!ec) bytes = static_cast<double>(size);
  }
  if (bytes >= 0) parts.push_back(human_bytes(bytes));
  auto count = [&](const char* key, const char* one, const char* many) {
    if (auto it = r.counts.find(key); it != r.counts.end()) {
      const long long n = it->second.integer();
      parts.push_back(std::to_string(n) + " " + (n == 1 ? one : many));
    }
  };
  count("frames", "frame", "frames");
  count("clips", "clip", "clips");
  count("pairs", "triangle pair", "triangle pairs");
  char t[32];
  std::snprintf(t, sizeof t, "%.2f s", seconds);
  parts.emplace_back(t);
  line += ":";
  for (std::size_t i = 0; i < parts.size(); ++i) line += (i ? ", " : " ") + parts[i];
  return line;
}

}  // namespace

int main(int argc, char** argv) {
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);

  CLI::App app{"dtx: retarget animation between meshes with Deformation Transfer (Sumner & Popovic 2004).\n"
               "Example:\n"
               "  dtx retarget horse.obj camel.obj --source-frames horse-*.obj --markers horse-camel.cons -o camel.glb"};
  app.set_version_flag("--version", std::string("dtx ") + dtx::version());
  app.require_subcommand(1);
  // Global flags are accepted after the subcommand too (`dtx retarget ... -q`).
  app.fallthrough();
  bool quiet = false, verbose = false;
  app.add_flag("-q,--quiet", quiet, "no progress or warnings on stderr");
  app.add_flag("-v,--verbose", verbose, "more detail on stderr");
  std::string report_path;

  dtx::RetargetSettings rs;
  auto* retarget = app.add_subcommand("retarget", "transfer a source animation onto a target mesh")
                       ->footer("Example:\n  dtx retarget CesiumMan.glb camel.obj --markers m.json -o camel.glb\n"
                                "  dtx retarget horse.obj horse.obj --source-frames poses/*.obj -o self.glb");
  add_retarget_options(retarget, rs);
  retarget->add_option("--report", report_path, "write a JSON report (schemas/report.schema.json)");

  dtx::CorrespondSettings cs;
  auto* correspond = app.add_subcommand("correspond", "compute a triangle correspondence from markers")
                         ->footer("Example:\n  dtx correspond horse.obj camel.obj --markers horse-camel.cons -o horse-camel.dtxcorr");
  correspond->add_option("SOURCE", cs.source, "source reference mesh")->required();
  correspond->add_option("TARGET", cs.target, "target reference mesh")->required();
  correspond->add_option("--markers", cs.markers, "markers file (JSON or .cons)")->required();
  correspond->add_option("-o,--output", cs.output, "correspondence file to write")->required();
  correspond->add_option("--fitted", cs.fitted, "write the fitted source mesh (OBJ)");
  correspond->add_option("--source-node", cs.source_nodes, "source node(s)");
  correspond->add_option("--target-node", cs.target_nodes, "target node(s)");
  correspond->add_option("--threshold", cs.threshold, "compatible-triangle distance threshold, in mean target edge lengths (default 1)")
      ->check(CLI::NonNegativeNumber);
  correspond->add_option("--report", report_path, "write a JSON report");

  std::string inspect_file;
  bool inspect_as_json = false;
  auto* inspect = app.add_subcommand("inspect", "print the meshes, skins and animations of a file")
                      ->footer("Example:\n  dtx inspect CesiumMan.glb --json");
  inspect->add_option("FILE", inspect_file, "glTF/GLB or OBJ/PLY/OFF/STL")->required();
  inspect->add_flag("--json", inspect_as_json, "machine-readable output");
  inspect->add_option("--report", report_path, "write a JSON report");

  std::string manifest;
  dtx::BatchOptions bo;
  std::string shard;
  int shard_count_hint = 0;
  auto* batch = app.add_subcommand("batch", "run the retarget jobs of a manifest")
                    ->footer("Example:\n  dtx batch jobs.json --jobs 2 --resume --report batch-report.json\n"
                             "  dtx batch jobs.json --shard auto   # in a Slurm array or Kubernetes Indexed Job");
  batch->add_option("MANIFEST", manifest, "manifest JSON (schemas/manifest.schema.json)")->required();
  batch->add_option("--jobs", bo.jobs, "jobs run in parallel (default: number of cores)")->check(CLI::NonNegativeNumber);
  batch->add_flag("--resume", bo.resume, "skip jobs whose output is up to date for the same inputs and options");
  batch->add_option("--shard", shard, "run shard I/N of the jobs, or 'auto' from SLURM_ARRAY_TASK_ID/COUNT or JOB_COMPLETION_INDEX");
  batch->add_option("--shard-count", shard_count_hint, "shard count for --shard auto with JOB_COMPLETION_INDEX (Kubernetes)");
  batch->add_option("--report", report_path, "write a JSON report of every job");
  batch->add_flag("--dry-run", bo.dry_run, "list the jobs of this shard and their outputs without running them");

  dtx::PreviewSettings ps;
  std::string frames_list, size;
  auto* preview = app.add_subcommand("preview", "render animation frames into a PNG contact sheet")
                      ->footer("Example:\n  dtx preview camel.glb --source horse.glb --frames 0,3,6,9 --size 320x240 -o sheet.png");
  preview->add_option("FILE", ps.file, "animated glTF (e.g. a dtx output)")->required();
  preview->add_option("-o,--output", ps.output, "PNG to write")->required();
  preview->add_option("--source", ps.source, "source drawn beside each frame: an animated glTF, or a reference mesh with --source-frames");
  preview->add_option("--source-frames", ps.source_frames, "posed meshes of a static --source, in frame order");
  preview->add_option("--frames", frames_list, "comma-separated frame indices (default: up to 12 spread evenly)");
  preview->add_option("--size", size, "panel size WxH (default 320x240)");
  preview->add_option("--animation", ps.animation, "clip by name or index, in FILE and in a glTF --source (default: first)");
  preview->add_option("--report", report_path, "write a JSON report");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : static_cast<int>(dtx::ErrorKind::Usage);
  }

  dtx::cli::Progress progress(quiet, verbose);
  dtx::Diagnostics diag([&](const std::string& w) { progress.warn(w); },
                        [&](std::string_view phase, long done, long total) { progress.update(phase, done, total); });
  std::string command = app.get_subcommands().front()->get_name();
  dtx::RunReport report;
  const auto t_start = std::chrono::steady_clock::now();
  try {
    if (*inspect) {
      const auto t0 = std::chrono::steady_clock::now();
      const dtx::Asset asset = dtx::read_asset(inspect_file, diag);
      report.time("read", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      if (inspect_as_json)
        std::cout << dtx::cli::inspect_json(asset).dump(2) << "\n";
      else
        std::cout << dtx::cli::inspect_text(asset);
      report.inputs.push_back({"file", inspect_file, dtx::hash_file(inspect_file)});
      report.counts["meshes"] = asset.meshes.size();
      report.counts["animations"] = asset.animations.size();
    } else if (*retarget) {
      report = dtx::retarget(rs, diag);
    } else if (*correspond) {
      report = dtx::correspond(cs, diag);
    } else if (*preview) {
      if (!frames_list.empty()) {
        std::stringstream ss(frames_list);
        std::string item;
        while (std::getline(ss, item, ','))
          try {
            ps.frames.push_back(std::stoi(item));
          } catch (const std::exception&) {
            throw dtx::UsageError("--frames: '" + item + "' is not a frame index");
          }
      }
      if (!size.empty() && std::sscanf(size.c_str(), "%dx%d", &ps.width, &ps.height) != 2)
        throw dtx::UsageError("--size: expected WxH, e.g. 320x240, got '" + size + "'");
      report = dtx::preview(ps, diag);
    } else if (*batch) {
      if (!shard.empty()) dtx::parse_shard(shard, shard_count_hint, bo);
      bo.report = bo.dry_run ? std::string() : report_path;
      const auto jobs = dtx::read_manifest(manifest);
      g_soft_stop = 1;
      const auto results = dtx::run_batch(manifest, jobs, bo, diag);
      g_soft_stop = 0;
      progress.finish();
      int failed = 0, done = 0, skipped = 0, planned = 0, interrupted = 0;
      for (const auto& r : results) {
        std::cout << r.status << "\t" << r.name << "\t" << r.output;
        if (!r.error.empty()) std::cout << "\t" << r.error;
        std::cout << "\n";
        failed += r.status == "failed";
        done += r.status == "ok";
        skipped += r.status == "skipped";
        planned += r.status == "planned";
        interrupted += r.status == "interrupted";
      }
      if (bo.dry_run)
        std::cout << planned << " to run, " << skipped << " up to date, " << failed << " invalid (dry run)\n";
      else
        std::cout << done << " done, " << skipped << " skipped, " << failed << " failed"
                  << (interrupted ? ", " + std::to_string(interrupted) + " interrupted" : std::string()) << "\n";
      if (g_signal) return 128 + g_signal;
      return failed ? kExitBatchFailures : 0;
    }
    progress.finish();
    if (!quiet && !*inspect)
      std::cout << summary_line(report, std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count())
                << "\n";
    report.warnings = diag.warnings();
    if (!report_path.empty()) dtx::write_report(report_path, command, report, "ok");
    return 0;
  } catch (const dtx::Error& e) {
    progress.finish();
    std::fprintf(stderr, "error: %s\n", e.what());
    if (!report_path.empty() && command != "batch") {
      report.warnings = diag.warnings();
      try {
        dtx::write_report(report_path, command, report, dtx::error_kind_name(e.kind()), e.what());
      } catch (const std::exception&) {
      }
    }
    return static_cast<int>(e.kind());
  } catch (const std::exception& e) {
    progress.finish();
    std::fprintf(stderr, "error: internal: %s\n", e.what());
    return kExitInternal;
  }
}
