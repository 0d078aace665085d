#pragma once
//! \file batch.h
//! `dtx batch`: many retarget jobs from a JSON manifest, in parallel, sharing
//! correspondences and factorizations, resumable, shardable.

#include <map>
#include <string>
#include <vector>

#include "dtx/diagnostics.h"
#include "dtx/path_safety.h"
#include "dtx/pipeline.h"

namespace dtx {

struct BatchJob {
  std::string name;  //!< "name" from the manifest, else "job-<index>"
  int index = 0;     //!< position in the manifest
  RetargetSettings settings;
};

struct ManifestOptions {
  //! Folder every path the manifest writes (output, its .bin, fitted,
  //! frames-obj, cache-dir) must resolve into; empty = the manifest's folder.
  std::string output_root;
  bool allow_outside = false;  //!< --allow-outside: no output-root check
  bool force = false;          //!< --force: outputs may be inputs or other outputs
};

//! Reads a manifest (schemas/manifest.schema.json); relative paths are
//! relative to the manifest's folder. Refused before any job runs: duplicate
//! JSON keys, control characters in paths, written paths outside the output
//! root (symlinks resolved), outputs without the extension their role needs,
//! and, unless options.force, an output that is an input of any job or an
//! output of another (resolved paths and file identity: a symlinked folder or
//! a hard link counts; two jobs sharing a frames folder count).
//! \throw InputError, UsageError
std::vector<BatchJob> read_manifest(const std::string& path, const ManifestOptions& options = {});

//! Every path a job writes: output (and its .bin for .gltf), its completion
//! record `<output>.dtx-job`, fitted, and the frames folder (folder = true).
std::vector<PathRole> job_outputs(const RetargetSettings& settings);

struct BatchOptions {
  int jobs = 0;        //!< parallel jobs; 0 = number of cores
  bool resume = false; //!< skip jobs whose output is up to date (content hashes)
  int shard_index = 0, shard_count = 1;
  std::string report;  //!< JSON report path
  bool dry_run = false; //!< list the jobs (status "planned" or "skipped") without running them
};

//! Parses "I/N" or "auto" (SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT, or
//! JOB_COMPLETION_INDEX with count_hint). \throw UsageError
void parse_shard(const std::string& spec, int count_hint, BatchOptions& options);

//! Deterministic shard membership of a job (by index).
bool in_shard(const BatchJob& job, int shard_index, int shard_count);

struct JobResult {
  std::string name, output, status;  //!< status: ok | skipped | failed | interrupted | planned (dry run)
  std::string error;
  int exit_code = 0;
  double seconds = 0;
  std::map<std::string, Figure> counts;  //!< the job's report counts (fit, folds, frames ...)
  std::vector<std::string> warnings;     //!< the job's warnings
  int index = 0;  //!< the job's position in the manifest
  //! How this job got its correspondence from markers when it was the one in
  //! its process to get it: "computed" or "cache" (the cache folder); empty
  //! otherwise (shared with another job of the process, or none needed).
  std::string correspondence;
};

//! Runs the jobs of this shard; never throws for a failing job. After
//! Diagnostics::request_stop() (a signal) the running jobs stop at their next
//! check, the rest are not started, all of them are "interrupted", and the
//! report is still written with status "interrupted".
std::vector<JobResult> run_batch(const std::string& manifest_path, const std::vector<BatchJob>& jobs,
                                 const BatchOptions& options, Diagnostics& diag);

struct MergeSummary {
  int jobs = 0, ok = 0, skipped = 0, failed = 0, missing = 0;
  int reports = 0;     //!< shard reports read
  std::string status;  //!< ok | failed | incomplete
  std::vector<JobResult> results;  //!< one per manifest job, by index; status "missing" if in no report
};

//! Merges the batch reports (`--report` of each shard) found in report_dir
//! (every *.json file there whose "command" is "batch") into one report of
//! the whole manifest (schemas/batch-merged.schema.json): every job of the
//! manifest once, by index, with the shard that ran it; a job in several
//! reports (a rerun) keeps its best status (ok, then skipped, then failed); a
//! job in none is "missing". Status: ok (every job ok or skipped), failed (a
//! job failed) or incomplete (none failed, some missing). Writes it to
//! out_path atomically unless out_path is empty.
//! \throw InputError naming the file: unreadable or malformed report, a
//! report of another manifest (hash) or another dtx version, a job whose
//! index and name do not match the manifest; or no batch report in the folder
MergeSummary merge_reports(const std::string& manifest_path, const std::vector<BatchJob>& jobs,
                           const std::string& report_dir, const std::string& out_path);

}  // namespace dtx
