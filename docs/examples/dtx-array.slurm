#!/bin/bash
# Slurm job array: each array task runs a deterministic 1/N of the manifest's
# jobs, N being the array's size (--shard auto reads SLURM_ARRAY_TASK_ID,
# SLURM_ARRAY_TASK_MIN and SLURM_ARRAY_TASK_COUNT). All tasks share the
# manifest's correspondence cache folder on the shared file system: a lock file
# there makes one task compute each correspondence while the others wait.
#
#   sbatch docs/examples/dtx-array.slurm               # 8 tasks
#   sbatch --array=0-3 docs/examples/dtx-array.slurm   # 4 tasks
#   scontrol requeue JOBID_TASK                        # rerun a failed or cancelled
#                                                      # task: the same shard; --resume
#                                                      # redoes only what is missing
#   dtx batch MANIFEST --merge-reports REPORTS --report all.json   # one report
#
# Paths: export DTX, DTX_MANIFEST or DTX_REPORTS before sbatch to change them
# (sbatch passes the environment on). The log folder must exist.
#SBATCH --job-name=dtx-retarget
#SBATCH --array=0-7
#SBATCH --cpus-per-task=4
#SBATCH --mem=8G
#SBATCH --time=01:00:00
#SBATCH --output=logs/dtx-%A_%a.log
#SBATCH --open-mode=append
set -euo pipefail
dtx=${DTX:-dtx}
manifest=${DTX_MANIFEST:-/shared/pipeline/retarget-jobs.json}
reports=${DTX_REPORTS:-/shared/pipeline/reports}
mkdir -p "$reports"
# exec: scancel's SIGTERM reaches dtx itself, which removes its temporary files.
# Not -q: warnings (and waits for another task's correspondence) go to the log.
exec "$dtx" batch "$manifest" --shard auto --jobs "${SLURM_CPUS_PER_TASK:-1}" \
    --resume --report "$reports/shard-${SLURM_ARRAY_TASK_ID}.json"
