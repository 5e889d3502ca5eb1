#!/usr/bin/env bash
# The merge job of a sharded campaign: after every task of the array succeeded
# (`--dependency=afterok:<array job>`, as submit.sh submits it), puts $OUT/shards/1..N together
# into $OUT/merged with `graspsim merge` (which refuses a missing, doubled or foreign shard, or a
# shard that did not finish, exit 2). Environment: OUT, SHARDS (N), GRASPSIM, as campaign.sbatch.
#SBATCH --job-name=graspsim-merge
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
set -euo pipefail
: "${OUT:?set OUT to the results root}" "${SHARDS:?set SHARDS to N}"
GRASPSIM=${GRASPSIM:-graspsim}
dirs=()
for k in $(seq 1 "$SHARDS"); do
  dirs+=("$OUT/shards/$k")
done
exec "$GRASPSIM" merge "$OUT/merged" "${dirs[@]}" --force
