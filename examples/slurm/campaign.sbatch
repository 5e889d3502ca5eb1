#!/usr/bin/env bash
# One shard of a graspsim campaign: a task of a Slurm job array (`--array=1-N`). Task K runs
#   graspsim campaign --shard K/N --resume
# into $OUT/shards/K, so a task that is requeued, preempted or resubmitted continues from its
# trials.csv without repeating or losing a trial. submit.sh submits it (and the merge after it);
# docs/cluster.md says how to run it and what to do when a task fails.
#
# Environment (submit.sh sets it with --export):
#   CAMPAIGN  the campaign file (absolute path)
#   OUT       the results root: shards in $OUT/shards/K, the merged folder in $OUT/merged
#   GRASPSIM  the graspsim binary (absolute path; default: graspsim on PATH)
#   SHARDS    N (default: the array's SLURM_ARRAY_TASK_COUNT; set it when resubmitting only some
#             tasks, whose own array is then smaller than N)
#   THREADS   worker threads (default: the task's SLURM_CPUS_PER_TASK, else all cores)
#SBATCH --job-name=graspsim-shard
#SBATCH --requeue
#SBATCH --open-mode=append
set -euo pipefail
: "${CAMPAIGN:?set CAMPAIGN to the campaign file}" "${OUT:?set OUT to the results root}"
GRASPSIM=${GRASPSIM:-graspsim}
K=${SLURM_ARRAY_TASK_ID:?run as a task of a job array (sbatch --array=1-N)}
N=${SHARDS:-${SLURM_ARRAY_TASK_COUNT}}
THREADS=${THREADS:-${SLURM_CPUS_PER_TASK:-0}}
mkdir -p "$OUT/shards"
echo "graspsim shard $K/$N of $CAMPAIGN on $(hostname) (job ${SLURM_ARRAY_JOB_ID:-?}_${K})"
exec "$GRASPSIM" campaign --campaign "$CAMPAIGN" --out "$OUT/shards/$K" \
  --shard "${K}/${N}" --resume --threads "$THREADS"
