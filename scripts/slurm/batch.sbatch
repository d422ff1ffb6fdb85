#!/bin/bash
# A meshgaze dataset batch as a Slurm job array: task i of N runs shard i/N of the manifest
# into one shared output folder. Shards share no state: each item is written whole by its own
# shard (staging folder + rename) and every shard rebuilds index.csv / index.json from the item
# folders when it finishes, so the last one to finish leaves the complete index. A task that is
# killed (time limit, pre-emption) is simply resubmitted: finished items are skipped.
#
#   sbatch --array=0-7 --export=ALL,MANIFEST=dataset.toml,OUT=/shared/dataset scripts/slurm/batch.sbatch
#
# Shard i is the task's index in the array (SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN); N is the array's size (SLURM_ARRAY_TASK_COUNT, or SHARDS to override); MESHGAZE the binary
# (default: meshgaze on the PATH); the job's CPUs become --jobs.
#SBATCH --job-name=meshgaze-batch
#SBATCH --cpus-per-task=2
#SBATCH --mem=8G
#SBATCH --time=02:00:00
#SBATCH --output=meshgaze-batch-%A_%a.out

set -euo pipefail
: "${MANIFEST:?set MANIFEST to the dataset manifest}"
: "${OUT:?set OUT to the dataset folder}"
: "${SLURM_ARRAY_TASK_ID:?run as a job array: sbatch --array=0-(N-1)}"
MESHGAZE="${MESHGAZE:-meshgaze}"
N="${SHARDS:-${SLURM_ARRAY_TASK_COUNT:-1}}"
# Shards count from 0 whatever the array's first index (--array=1-8 works too).
SHARD=$((SLURM_ARRAY_TASK_ID - ${SLURM_ARRAY_TASK_MIN:-0}))
JOBS="${SLURM_CPUS_PER_TASK:-1}"

"$MESHGAZE" batch --manifest "$MANIFEST" --out "$OUT" --jobs "$JOBS" --shard "$SHARD/$N"
