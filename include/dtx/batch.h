#pragma once
//! \file batch.h
//! `dtx batch`: many retarget jobs from a JSON manifest, in parallel, sharing
//! correspondences and factorizations, resumable, shardable.

#include <map>
#include <string>
#include <vector>

#include "dtx/diagnostics.h"
#include "dtx/pipeline.h"

namespace dtx {

struct BatchJob {
  std::string name;  //!< "name" from the manifest, else "job-<index>"
  int index = 0;     //!< position in the manifest
  RetargetSettings settings;
};

//! Reads a manifest (schemas/manifest.schema.json); relative paths are
//! relative to the manifest's folder. \throw InputError, UsageError
std::vector<BatchJob> read_manifest(const std::string& path);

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
};

//! Runs the jobs of this shard; never throws for a failing job. After
//! Diagnostics::request_stop() (a signal) the running jobs stop at their next
//! check, the rest are not started, all of them are "interrupted", and the
//! report is still written with status "interrupted".
std::vector<JobResult> run_batch(const std::string& manifest_path, const std::vector<BatchJob>& jobs,
                                 const BatchOptions& options, Diagnostics& diag);

}  // namespace dtx
