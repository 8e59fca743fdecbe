#!/bin/bash
# A radloc study as a Slurm job array: each array task runs one disjoint
# shard of the same study; a final job merges them into the table an
# unsharded run gives.
#
#   sbatch --array=1-16 docs/slurm/radloc-study.sbatch
#   # when all tasks are done:
#   radloc study merge study-shards/shard-* --out study
#
# Every task must use the same --seed, --runs, --planners, --scenario and
# --set options: the shards of one study share its settings (spec.json),
# and `merge` refuses shards whose settings differ.
#SBATCH --job-name=radloc-study
#SBATCH --cpus-per-task=4
#SBATCH --mem=2G
#SBATCH --time=01:00:00
#SBATCH --output=study-shards/slurm-%A_%a.out

set -euo pipefail
N=${SLURM_ARRAY_TASK_COUNT:?run as a job array, e.g. sbatch --array=1-16}
K=${SLURM_ARRAY_TASK_ID:?}
mkdir -p study-shards
OUT=study-shards/shard-$K
if [ -f "$OUT/runs.jsonl" ]; then
  # A requeued task continues where it stopped.
  exec radloc study --resume "$OUT" --shard "$K/$N" --threads "$SLURM_CPUS_PER_TASK"
fi
exec radloc study --seed 1 --runs 500 --shard "$K/$N" \
  --threads "$SLURM_CPUS_PER_TASK" --out "$OUT"
