#include <dlfcn.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <thread>

#include <nlohmann/json.hpp>

#include "batch/report_json.h"
#include "dtx/atomic_file.h"
#include "dtx/batch.h"
#include "dtx/error.h"
#include "dtx/hash.h"
#include "dtx/version.h"

namespace dtx {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

int parse_int(const std::string& s, const std::string& what) {
  try {
    std::size_t used = 0;
    const int v = std::stoi(s, &used);
    if (used != s.size()) throw std::invalid_argument(s);
    return v;
  } catch (const std::exception&) {
    throw UsageError("--shard: " + what + " '" + s + "' is not an integer");
  }
}

// Limits OpenBLAS's own threads so parallel jobs don't oversubscribe cores.
void set_blas_threads(int n) {
  using Fn = void (*)(int);
  if (auto fn = reinterpret_cast<Fn>(::dlsym(RTLD_DEFAULT, "openblas_set_num_threads"))) fn(n);
}

std::string hash_or_missing(const std::string& path) {
  if (path.empty()) return "";
  std::error_code ec;
  if (!fs::exists(path, ec)) return "missing";
  try {
    return hash_file(path);
  } catch (const Error&) {
    return "unreadable";
  }
}

// Content hash of everything a job's output depends on.
std::string job_hash(const RetargetSettings& s) {
  json j = {{"version", version()},
            {"source", hash_or_missing(s.source)},
            {"target", hash_or_missing(s.target)},
            {"markers", hash_or_missing(s.markers)},
            {"correspondence", hash_or_missing(s.correspondence)},
            {"pin", hash_or_missing(s.pins)},
            {"animation", s.animations},
            {"source-node", s.source_nodes},
            {"target-node", s.target_nodes},
            {"fps", s.fps},
            {"mode", s.mode},
            {"interpolation", s.interpolation},
            {"quantize", s.quantize},
            {"max-error", s.max_error},
            {"keep-target-rig", s.keep_target_rig},
            {"threshold", s.threshold},
            {"output", fs::path(s.output).filename().string()}};
  json frames = json::array();
  for (const auto& f : s.source_frames) frames.push_back(hash_or_missing(f));
  j["source-frames"] = frames;
  return hash_bytes(j.dump());
}

std::string stamp_path(const std::string& output) { return output + ".dtx-job"; }

bool up_to_date(const RetargetSettings& s, const std::string& hash) {
  std::error_code ec;
  if (!fs::exists(s.output, ec) || !fs::exists(stamp_path(s.output), ec)) return false;
  try {
    const json stamp = json::parse(read_file(stamp_path(s.output)));
    return stamp.value("job", "") == hash && stamp.value("output", "") == hash_file(s.output);
  } catch (const std::exception&) {
    return false;
  }
}

}  // namespace

void parse_shard(const std::string& spec, int count_hint, BatchOptions& o) {
  if (spec == "auto") {
    if (const char* id = std::getenv("SLURM_ARRAY_TASK_ID")) {
      const char* count = std::getenv("SLURM_ARRAY_TASK_COUNT");
      if (!count) throw UsageError("--shard auto: SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not");
      const char* min = std::getenv("SLURM_ARRAY_TASK_MIN");
      o.shard_index = parse_int(id, "SLURM_ARRAY_TASK_ID") - (min ? parse_int(min, "SLURM_ARRAY_TASK_MIN") : 0);
      o.shard_count = parse_int(count, "SLURM_ARRAY_TASK_COUNT");
    } else if (const char* idx = std::getenv("JOB_COMPLETION_INDEX")) {
      o.shard_index = parse_int(idx, "JOB_COMPLETION_INDEX");
      o.shard_count = count_hint;
      if (count_hint <= 0)
        throw UsageError("--shard auto: JOB_COMPLETION_INDEX is set; give the Job's completions as --shard-count");
    } else {
      throw UsageError("--shard auto: neither SLURM_ARRAY_TASK_ID nor JOB_COMPLETION_INDEX is set");
    }
  } else {
    const auto slash = spec.find('/');
    if (slash == std::string::npos) throw UsageError("--shard: expected I/N (e.g. 0/4) or auto, got '" + spec + "'");
    o.shard_index = parse_int(spec.substr(0, slash), "index");
    o.shard_count = parse_int(spec.substr(slash + 1), "count");
  }
  if (o.shard_count < 1 || o.shard_index < 0 || o.shard_index >= o.shard_count)
    throw UsageError("--shard: index " + std::to_string(o.shard_index) + " is not in 0.." +
                     std::to_string(o.shard_count - 1));
}

bool in_shard(const BatchJob& job, int shard_index, int shard_count) {
  return shard_count <= 1 || job.index % shard_count == shard_index;
}

std::vector<JobResult> run_batch(const std::string& manifest_path, const std::vector<BatchJob>& all_jobs,
                                 const BatchOptions& options, Diagnostics& diag) {
  std::vector<const BatchJob*> jobs;
  for (const BatchJob& j : all_jobs)
    if (in_shard(j, options.shard_index, options.shard_count)) jobs.push_back(&j);
  const int cores = std::max(1u, std::thread::hardware_concurrency());
  const int workers = std::clamp(options.jobs > 0 ? options.jobs : cores, 1, std::max<int>(1, jobs.size()));
  set_blas_threads(std::max(1, cores / workers));

  std::vector<JobResult> results(jobs.size());
  std::shared_ptr<SharedWork> shared = make_shared_work();
  std::atomic<std::size_t> next{0};
  std::atomic<long> finished{0};
  const auto t_batch = std::chrono::steady_clock::now();

  auto work = [&]() {
    for (std::size_t i; (i = next.fetch_add(1)) < jobs.size();) {
      const BatchJob& job = *jobs[i];
      JobResult& r = results[i];
      r.name = job.name;
      r.output = job.settings.output;
      const auto t0 = std::chrono::steady_clock::now();
      Diagnostics job_diag([&](const std::string& w) { diag.warn(job.name + ": " + w); });
      try {
        Diagnostics::check_interrupt();
        validate(job.settings);
        const std::string hash = job_hash(job.settings);
        if (options.resume && up_to_date(job.settings, hash)) {
          r.status = "skipped";
        } else if (options.dry_run) {
          r.status = "planned";
        } else {
          r.counts = retarget(job.settings, job_diag, shared.get()).counts;
          const json stamp = {{"job", hash}, {"output", hash_file(job.settings.output)}};
          write_file_atomic(stamp_path(job.settings.output), stamp.dump() + "\n");
          r.status = "ok";
        }
      } catch (const Error& e) {
        r.status = e.kind() == ErrorKind::Interrupted ? "interrupted" : "failed";
        r.error = e.what();
        r.exit_code = static_cast<int>(e.kind());
      } catch (const std::exception& e) {
        r.status = "failed";
        r.error = std::string("internal: ") + e.what();
        r.exit_code = 1;
      }
      r.warnings = job_diag.warnings();
      r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (!options.dry_run) diag.progress("batch jobs", ++finished, static_cast<long>(jobs.size()));
    }
  };
  std::vector<std::thread> pool;
  for (int w = 1; w < workers; ++w) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();

  if (!options.report.empty()) {
    json list = json::array();
    int failed = 0;
    for (const JobResult& r : results) {
      json jr = {{"name", r.name},     {"output", r.output},  {"status", r.status},
                 {"seconds", r.seconds}, {"counts", detail::counts_json(r.counts)}, {"warnings", r.warnings}};
      if (!r.error.empty()) jr["error"] = r.error, jr["exit_code"] = r.exit_code;
      list.push_back(jr);
      failed += r.status == "failed";
    }
    const json doc = {{"tool", "dtx"},
                      {"version", version()},
                      {"command", "batch"},
                      {"manifest", manifest_path},
                      {"manifest_hash", hash_or_missing(manifest_path)},
                      {"shard", {{"index", options.shard_index}, {"count", options.shard_count}}},
                      {"parallel_jobs", workers},
                      {"status", Diagnostics::stop_requested() ? "interrupted" : failed ? "failed" : "ok"},
                      {"total_seconds",
                       std::chrono::duration<double>(std::chrono::steady_clock::now() - t_batch).count()},
                      {"jobs", list},
                      {"warnings", diag.warnings()}};
    write_file_atomic(options.report, doc.dump(2) + "\n");
  }
  return results;
}

}  // namespace dtx
