// dtx: the command line. Parses options into the settings structs of
// dtx/pipeline.h and dtx/batch.h, runs them, maps error kinds to exit codes.

#include <CLI/CLI.hpp>

#include <sys/resource.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <new>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <type_traits>
#include <variant>
#include <unistd.h>

#include "inspect.h"
#include "markers_command.h"
#include "progress.h"
#include "dtx/atomic_file.h"
#include "dtx/batch.h"
#include "dtx/error.h"
#include "dtx/hash.h"
#include "dtx/options.h"
#include "dtx/path_safety.h"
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

// The job options (the table of dtx/options.h) as flags of `c`: every row for
// `retarget`, the rows marked for `convert` for it.
void add_job_options(CLI::App* c, dtx::RetargetSettings& s, bool convert) {
  for (const dtx::OptionSpec& o : dtx::retarget_options()) {
    if (convert && !o.convert) continue;
    std::visit(
        [&](auto member) {
          using V = std::decay_t<decltype(s.*member)>;
          CLI::Option* opt = nullptr;
          if constexpr (std::is_same_v<V, bool>) {
            opt = c->add_flag(o.flag, s.*member, o.help);
          } else if constexpr (std::is_enum_v<V>) {
            opt = c->add_option_function<std::string>(
                       o.flag, [&s, &o](const std::string& v) { dtx::set_choice(s, o, v); }, o.help)
                      ->check(CLI::IsMember(o.choices));
          } else {
            opt = c->add_option(o.flag, s.*member, o.help);
            if constexpr (std::is_arithmetic_v<V>) {
              if (o.minimum >= 0) opt->check(CLI::NonNegativeNumber);
            }
          }
          if (o.required) opt->required();
        },
        o.field);
  }
}

void add_retarget_options(CLI::App* c, dtx::RetargetSettings& s) {
  add_job_options(c, s, false);
  c->add_flag("--force", s.force, "allow an output that is an input (or its buffer) or another output");
}

//! `convert`: self-transfer (the source onto itself) under the name users look
//! for; the output options of `retarget`, the same nodes on both sides.
void add_convert_options(CLI::App* c, dtx::RetargetSettings& s) {
  c->add_option("SOURCE", s.source, "animated FBX, COLLADA or glTF/GLB (skinned, blend shapes, node animation)")
      ->required();
  add_job_options(c, s, true);
  c->add_option("--node", s.source_nodes, "node(s) whose meshes to convert (default: every mesh)");
  c->add_flag("--force", s.force, "allow an output that is an input (or its buffer) or another output");
}

// Bytes from "8G", "512M", "1.5GiB", "100000000"; 0 when absent.
double parse_bytes(const std::string& text) {
  if (text.empty()) return 0;
  std::size_t used = 0;
  double v = 0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    throw dtx::UsageError("--max-memory: '" + text + "' is not a size (e.g. 8G, 512M)");
  }
  std::string unit = text.substr(used);
  for (char& c : unit) c = char(std::toupper((unsigned char)c));
  double mul = 1;
  if (unit == "K" || unit == "KB" || unit == "KIB") mul = 1024.0;
  else if (unit == "M" || unit == "MB" || unit == "MIB") mul = 1024.0 * 1024;
  else if (unit == "G" || unit == "GB" || unit == "GIB") mul = 1024.0 * 1024 * 1024;
  else if (unit == "T" || unit == "TB" || unit == "TIB") mul = 1024.0 * 1024 * 1024 * 1024;
  else if (!unit.empty() && unit != "B") throw dtx::UsageError("--max-memory: unknown unit '" + unit + "' (K, M, G, T)");
  if (!(v > 0)) throw dtx::UsageError("--max-memory must be positive");
  return v * mul;
}

// `--report -` is stdout.
std::string report_target(const std::string& report) { return report == "-" ? std::string("/dev/stdout") : report; }

// An output of inspect/preview that is one of its inputs.
void refuse_overwrite(const std::string& role, const std::string& out, const std::vector<std::string>& inputs, bool force) {
  if (out.empty()) return;
  std::vector<dtx::PathRole> in;
  for (const std::string& i : inputs) {
    in.push_back({"input", i});
    for (const std::string& f : dtx::referenced_files(i)) in.push_back({"input buffer/image", f});
  }
  if (!force) dtx::check_outputs(in, {{role, out}});
  dtx::check_writable(out);
}

long peak_rss_mib() {
  struct rusage ru {};
  ::getrusage(RUSAGE_SELF, &ru);
  return ru.ru_maxrss / 1024;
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
  retarget->add_option("--report", report_path, "write a JSON report (schemas/report.schema.json); - for stdout");
  std::string max_memory;
  retarget->add_option("--max-memory", max_memory,
                       "memory budget of the decoded work, e.g. 16G (default 8G); above it: exit 11, before allocating");

  dtx::RetargetSettings cvs;
  auto* convert = app.add_subcommand("convert", "convert an animation (FBX, COLLADA, glTF) to glTF morph-target animation")
                      ->footer("Example:\n  dtx convert character.fbx -o character.glb\n"
                               "  dtx convert face.fbx --mode targets -o face.glb   # blend shapes as named morph targets");
  add_convert_options(convert, cvs);
  convert->add_option("--report", report_path, "write a JSON report (schemas/report.schema.json)");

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
  correspond->add_option("--report", report_path, "write a JSON report; - for stdout");
  correspond->add_flag("--force", cs.force, "allow an output that is an input or another output");

  std::string inspect_file;
  bool inspect_as_json = false;
  auto* inspect = app.add_subcommand("inspect", "print the meshes, skins and animations of a file")
                      ->footer("Example:\n  dtx inspect CesiumMan.glb --json");
  inspect->add_option("FILE", inspect_file, "glTF/GLB, FBX, COLLADA or OBJ/PLY/OFF/STL")->required();
  inspect->add_flag("--json", inspect_as_json, "machine-readable output");
  inspect->add_option("--report", report_path, "write a JSON report; - for stdout");
  bool force = false;
  inspect->add_flag("--force", force, "allow --report to be the input");
  inspect->add_option("--max-memory", max_memory, "memory budget of the decoded file (default 8G)");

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
  batch->add_option("--report", report_path, "write a JSON report of every job; - for stdout");
  dtx::ManifestOptions mo;
  batch->add_option("--output-root", mo.output_root,
                    "folder every path the manifest writes must be inside (default: the manifest's folder)");
  batch->add_flag("--allow-outside", mo.allow_outside, "let the manifest write outside the output root");
  batch->add_flag("--force", mo.force, "allow outputs that are inputs or outputs of other jobs");
  batch->add_option("--max-memory", max_memory, "memory budget of each job (default 8G)");
  std::string merge_dir;
  bool list_jobs = false;
  batch->add_option("--merge-reports", merge_dir,
                    "run nothing: merge the shard reports in this folder into one (--report; "
                    "schemas/batch-merged.schema.json) listing every job of the manifest once");
  batch->add_flag("--list", list_jobs, "run nothing: print the index, name and output of this shard's jobs");
  batch->add_flag("--dry-run", bo.dry_run, "list the jobs of this shard, their outputs and whether each would run, without running them");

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
  preview->add_option("--report", report_path, "write a JSON report; - for stdout");
  preview->add_flag("--force", force, "allow -o or --report to be an input");

  const dtx::cli::MarkersCommand markers_command(app);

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
  // A failure report is written only once the --report path itself passed the
  // checks (it may be an input: then writing it would destroy that input).
  bool report_checked = false;
  const auto t_start = std::chrono::steady_clock::now();
  try {
    for (const std::string* p : {&report_path, &inspect_file, &manifest, &ps.file, &ps.source, &ps.output})
      dtx::check_path_characters(*p, command);
    rs.max_memory = parse_bytes(max_memory);
    if (*inspect) {
      refuse_overwrite("--report", report_target(report_path), {inspect_file}, force || report_path == "-");
      report_checked = true;
      dtx::ReadOptions ro;
      if (rs.max_memory > 0) ro.max_memory = rs.max_memory;
      const auto t0 = std::chrono::steady_clock::now();
      const dtx::Asset asset = dtx::read_asset(inspect_file, diag, ro);
      report.time("read", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      if (inspect_as_json)
        std::cout << dtx::cli::inspect_json(asset).dump(2) << "\n";
      else
        std::cout << dtx::cli::inspect_text(asset);
      report.inputs.push_back({"file", inspect_file, dtx::hash_file(inspect_file)});
      report.counts["meshes"] = asset.meshes.size();
      report.counts["animations"] = asset.animations.size();
    } else if (*retarget || *convert) {
      dtx::RetargetSettings& s = *retarget ? rs : cvs;
      if (*convert) {  // the source onto itself
        cvs.target = cvs.source;
        cvs.target_nodes = cvs.source_nodes;
      }
      dtx::validate(s);
      dtx::check_paths(s, report_path);  // before any work: inputs, outputs, writable folders
      report_checked = true;
      // glTF, .bin, fitted and every frame land together when all are written, or not at all.
      dtx::OutputTransaction tx;
      for (const dtx::PathRole& o : dtx::job_outputs(s)) tx.capture(o.path, o.folder);
      {
        dtx::OutputTransaction::Scope scope(tx);
        report = dtx::retarget(s, diag);
      }
      tx.commit();
    } else if (markers_command.parsed()) {
      return markers_command.run(diag);
    } else if (*correspond) {
      dtx::check_paths(cs, report_path);
      report_checked = true;
      report = dtx::correspond(cs, diag);
    } else if (*preview) {
      refuse_overwrite("-o", ps.output, {ps.file, ps.source}, force);
      if (report_path != "-") refuse_overwrite("--report", report_path, {ps.file, ps.source, ps.output}, force);
      report_checked = true;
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
      bo.report = bo.dry_run ? std::string() : report_target(report_path);
      if (!report_path.empty() && report_path != "-") dtx::check_writable(report_path);
      auto jobs = dtx::read_manifest(manifest, mo);
      for (auto& j : jobs)
        if (rs.max_memory > 0) j.settings.max_memory = rs.max_memory;
      if (!merge_dir.empty()) {
        const dtx::MergeSummary m = dtx::merge_reports(manifest, jobs, merge_dir, report_path);
        for (const auto& r : m.results) std::cout << r.status << "\t" << r.name << "\t" << r.output << "\n";
        std::cout << m.reports << " reports, " << m.jobs << " jobs: " << m.ok << " done, " << m.skipped
                  << " skipped, " << m.failed << " failed, " << m.missing << " missing\n";
        return m.status == "ok" ? 0 : kExitBatchFailures;
      }
      if (list_jobs) {
        for (const auto& j : jobs)
          if (dtx::in_shard(j, bo.shard_index, bo.shard_count))
            std::cout << j.index << "\t" << j.name << "\t" << j.settings.output << "\n";
        return 0;
      }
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
    if (!quiet && !*inspect && report_path != "-")
      std::cout << summary_line(report, std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count())
                << "\n";
    report.warnings = diag.warnings();
    if (!report_path.empty()) dtx::write_report(report_target(report_path), command, report, "ok");
    return 0;
  } catch (const dtx::Error& e) {
    progress.finish();
    std::fprintf(stderr, "error: %s\n", e.what());
    if (!report_path.empty() && command != "batch" && report_checked) {
      report.warnings = diag.warnings();
      try {
        dtx::write_report(report_target(report_path), command, report, dtx::error_kind_name(e.kind()), e.what());
      } catch (const std::exception&) {
      }
    }
    return static_cast<int>(e.kind());
  } catch (const std::bad_alloc&) {
    // Out of memory is a resource error, never "internal": name the inputs and the amount.
    progress.finish();
    std::string inputs = *inspect ? inspect_file : *retarget ? rs.source + " onto " + rs.target
                         : *correspond ? cs.source + " onto " + cs.target : *batch ? manifest : ps.file;
    std::fprintf(stderr, "error: %s: out of memory (dtx %s had reached %ld MiB); give it more memory, "
                 "or lower --max-memory so the budget refuses such inputs before allocating\n",
                 inputs.c_str(), command.c_str(), peak_rss_mib());
    return static_cast<int>(dtx::ErrorKind::Resource);
  } catch (const std::exception& e) {
    progress.finish();
    std::fprintf(stderr, "error: internal: %s\n", e.what());
    return kExitInternal;
  }
}
