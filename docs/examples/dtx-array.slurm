#!/bin/bash
# Slurm job array: each array task runs a deterministic 1/N of the manifest's
# jobs. All tasks share the correspondence cache on the shared file system.
#SBATCH --job-name=dtx-retarget
#SBATCH --array=0-7
#SBATCH --cpus-per-task=4
#SBATCH --mem=8G
#SBATCH --time=01:00:00
#SBATCH --output=logs/dtx-%A_%a.log
set -euo pipefail
# SLURM_ARRAY_TASK_ID / SLURM_ARRAY_TASK_COUNT pick the shard.
dtx -q batch /shared/pipeline/retarget-jobs.json --shard auto --jobs "$SLURM_CPUS_PER_TASK" \
    --resume --report "/shared/pipeline/reports/shard-${SLURM_ARRAY_TASK_ID}.json"
