#include <dlfcn.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <new>
#include <set>
#include <thread>
#include <type_traits>
#include <variant>

#include <nlohmann/json.hpp>

#include "report_json.h"
#include "dtx/atomic_file.h"
#include "dtx/batch.h"
#include "dtx/error.h"
#include "dtx/hash.h"
#include "dtx/options.h"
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

// Content hash of everything a job's output depends on: the options whose
// row in dtx/options.h says they enter it.
std::string job_hash(const RetargetSettings& s) {
  json j = {{"version", version()}};
  for (const OptionSpec& o : retarget_options()) {
    if (o.hash == HashRole::None) continue;
    std::visit(
        [&](auto member) {
          using V = std::decay_t<decltype(s.*member)>;
          const V& v = s.*member;
          if constexpr (std::is_same_v<V, std::string>) {
            j[o.key] = o.hash == HashRole::Content    ? hash_or_missing(v)
                       : o.hash == HashRole::FileName ? fs::path(v).filename().string()
                                                      : v;
          } else if constexpr (std::is_same_v<V, std::vector<std::string>>) {
            json a = json::array();
            for (const std::string& e : v) a.push_back(o.hash == HashRole::Content ? hash_or_missing(e) : e);
            j[o.key] = a;
          } else if constexpr (std::is_enum_v<V>) {
            j[o.key] = choice_name(s, o);
          } else {
            j[o.key] = v;
          }
        },
        o.field);
  }
  return hash_bytes(j.dump());
}

std::string stamp_path(const std::string& output) { return output + ".dtx-job"; }

// The completion record lists every file the job committed with its hash:
// the job is up to date only if each is still there, unchanged, and the
// record covers every output the settings ask for (a deleted frames folder
// or fitted file makes the job run again).
bool up_to_date(const RetargetSettings& s, const std::string& hash) {
  std::error_code ec;
  if (!fs::exists(s.output, ec) || !fs::exists(stamp_path(s.output), ec)) return false;
  try {
    const json stamp = json::parse(read_file(stamp_path(s.output)));
    if (stamp.value("job", "") != hash || !stamp.contains("outputs") || !stamp["outputs"].is_array()) return false;
    std::set<std::string> files;
    bool frames = false;
    for (const json& o : stamp["outputs"]) {
      const std::string p = o.at("path").get<std::string>();
      if (hash_or_missing(p) != o.at("hash").get<std::string>()) return false;
      files.insert(p);
      frames = frames || (!s.frames_obj.empty() && fs::path(p).parent_path() == fs::path(s.frames_obj));
    }
    for (const PathRole& o : job_outputs(s))
      if (o.path != stamp_path(s.output) && !o.folder && !files.count(o.path)) return false;
    return s.frames_obj.empty() || frames;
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
      r.index = job.index;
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
          // Every output goes to a temporary; they are renamed together, in
          // the order written, the completion record last, or not at all.
          OutputTransaction tx;
          for (const PathRole& o : job_outputs(job.settings)) tx.capture(o.path, o.folder);
          {
            OutputTransaction::Scope scope(tx);
            const RunReport run = retarget(job.settings, job_diag, shared.get());
            if (const auto c = run.counts.find("correspondence_from_cache"); c != run.counts.end())
              r.correspondence = c->second.integer() != 0 ? "cache" : "computed";
            r.counts = run.counts;
            json outputs = json::array();
            for (const auto& p : tx.pending()) outputs.push_back({{"path", p.path}, {"hash", hash_file(p.temp)}});
            const json stamp = {{"job", hash}, {"outputs", outputs}};
            write_file_atomic(stamp_path(job.settings.output), stamp.dump() + "\n");
          }
          tx.commit();
          r.status = "ok";
        }
      } catch (const Error& e) {
        r.status = e.kind() == ErrorKind::Interrupted ? "interrupted" : "failed";
        r.error = e.what();
        r.exit_code = static_cast<int>(e.kind());
      } catch (const std::bad_alloc&) {
        r.status = "failed";
        r.error = job.settings.source + " onto " + job.settings.target + ": out of memory";
        r.exit_code = static_cast<int>(ErrorKind::Resource);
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
      json jr = {{"index", r.index},     {"name", r.name},   {"output", r.output},
                 {"status", r.status},   {"seconds", r.seconds}, {"counts", detail::counts_json(r.counts)},
                 {"warnings", r.warnings}};
      if (!r.error.empty()) jr["error"] = r.error, jr["exit_code"] = r.exit_code;
      if (!r.correspondence.empty()) jr["correspondence"] = r.correspondence;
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

namespace {

int status_rank(const std::string& status) {
  return status == "ok" ? 3 : status == "skipped" ? 2 : status == "failed" ? 1 : 0;
}

}  // namespace

MergeSummary merge_reports(const std::string& manifest_path, const std::vector<BatchJob>& jobs,
                           const std::string& report_dir, const std::string& out_path) {
  std::error_code ec;
  if (!fs::is_directory(report_dir, ec)) throw InputError(report_dir + ": not a folder of batch reports");
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(report_dir, ec))
    if (e.is_regular_file(ec) && e.path().extension() == ".json") files.push_back(e.path().string());
  if (ec) throw InputError(report_dir + ": cannot list the folder: " + ec.message());
  std::sort(files.begin(), files.end());
  const std::string manifest_hash = hash_or_missing(manifest_path);

  MergeSummary m;
  m.results.resize(jobs.size());
  std::vector<json> entries(jobs.size());
  std::vector<int> seen(jobs.size(), 0);
  json warnings = json::array(), sources = json::array();
  for (const std::string& file : files) {
    if (fs::equivalent(file, out_path, ec)) continue;  // an earlier merge into this folder
    json doc;
    try {
      doc = json::parse(read_file(file));
    } catch (const json::exception& e) {
      throw InputError(file + ": not valid JSON: " + e.what());
    }
    if (!doc.is_object() || doc.value("command", "") != "batch") continue;  // not a shard report
    auto bad = [&](const std::string& what) { return InputError(file + ": malformed batch report: " + what); };
    if (doc.value("manifest_hash", "") != manifest_hash)
      throw InputError(file + ": a report of another manifest than " + manifest_path +
                       " (or of an earlier version of it: manifest_hash differs)");
    if (doc.value("version", "") != version())
      throw InputError(file + ": written by dtx " + doc.value("version", "?") + ", this is dtx " + version());
    if (!doc.contains("jobs") || !doc["jobs"].is_array()) throw bad("no \"jobs\" array");
    int shard_index = 0, shard_count = 1;
    if (doc.contains("shard") && doc["shard"].is_object()) {
      shard_index = doc["shard"].value("index", 0);
      shard_count = doc["shard"].value("count", 1);
    }
    ++m.reports;
    sources.push_back({{"path", file}, {"shard", {{"index", shard_index}, {"count", shard_count}}},
                       {"status", doc.value("status", "")}});
    if (doc.contains("warnings") && doc["warnings"].is_array())
      for (const json& w : doc["warnings"])
        if (w.is_string()) warnings.push_back(fs::path(file).filename().string() + ": " + w.get<std::string>());
    for (const json& j : doc["jobs"]) {
      if (!j.is_object() || !j.contains("index") || !j["index"].is_number_integer()) throw bad("a job without an \"index\"");
      const long long i = j["index"].get<long long>();
      if (i < 0 || i >= static_cast<long long>(jobs.size()))
        throw InputError(file + ": job index " + std::to_string(i) + " is not in the manifest (" +
                         std::to_string(jobs.size()) + " jobs)");
      const std::string name = j.value("name", "");
      if (name != jobs[i].name)
        throw InputError(file + ": job " + std::to_string(i) + " is named '" + name + "' but the manifest's is '" +
                         jobs[i].name + "'");
      const std::string status = j.value("status", "");
      if (status_rank(status) == 0) throw bad("job " + std::to_string(i) + " has status '" + status + "'");
      ++seen[i];
      if (!entries[i].is_null() && status_rank(entries[i].value("status", "")) >= status_rank(status)) continue;
      json e = j;
      e["shard"] = {{"index", shard_index}, {"count", shard_count}};
      e["report"] = file;
      entries[i] = e;
    }
  }
  if (m.reports == 0) throw InputError(report_dir + ": no batch report (a JSON file written by dtx batch --report)");

  json list = json::array();
  for (std::size_t i = 0; i < jobs.size(); ++i) {
    JobResult& r = m.results[i];
    r.index = static_cast<int>(i);
    r.name = jobs[i].name;
    r.output = jobs[i].settings.output;
    if (entries[i].is_null()) {
      r.status = "missing";
      entries[i] = {{"index", i}, {"name", r.name}, {"output", r.output}, {"status", "missing"}};
    } else {
      r.status = entries[i]["status"].get<std::string>();
      r.seconds = entries[i].value("seconds", 0.0);
      r.error = entries[i].value("error", "");
      r.exit_code = entries[i].value("exit_code", 0);
      r.correspondence = entries[i].value("correspondence", "");
    }
    entries[i]["reports"] = seen[i];
    list.push_back(entries[i]);
    m.ok += r.status == "ok";
    m.skipped += r.status == "skipped";
    m.failed += r.status == "failed";
    m.missing += r.status == "missing";
  }
  m.jobs = static_cast<int>(jobs.size());
  m.status = m.failed ? "failed" : m.missing ? "incomplete" : "ok";
  if (!out_path.empty()) {
    const json doc = {{"tool", "dtx"},
                      {"version", version()},
                      {"command", "batch-merge"},
                      {"manifest", manifest_path},
                      {"manifest_hash", manifest_hash},
                      {"status", m.status},
                      {"counts",
                       {{"jobs", m.jobs}, {"ok", m.ok}, {"skipped", m.skipped}, {"failed", m.failed}, {"missing", m.missing}}},
                      {"reports", sources},
                      {"jobs", list},
                      {"warnings", warnings}};
    write_file_atomic(out_path, doc.dump(2) + "\n");
  }
  return m;
}

}  // namespace dtx
