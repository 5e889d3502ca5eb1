#!/usr/bin/env bash
# Submits a graspsim campaign to Slurm as N shards and a merge:
#   examples/slurm/submit.sh CAMPAIGN N [OUT]
# CAMPAIGN: the campaign file; N: the number of shards (array tasks); OUT: the results root
# (default results/<campaign file stem>-slurm). The array's tasks write OUT/shards/1..N, the merge
# job (started only when every task succeeded) writes OUT/merged; logs go to OUT/logs/.
# Environment: GRASPSIM (the binary; default graspsim on PATH, else target/release/graspsim of
# this repository), CPUS (CPUs per task, default 4), and anything sbatch reads itself
# (SBATCH_PARTITION, SBATCH_ACCOUNT, SBATCH_TIMELIMIT, ...). Prints the two job ids.
set -euo pipefail
if (($# < 2)) || ! [[ $2 =~ ^[1-9][0-9]*$ ]]; then
  echo "usage: $0 CAMPAIGN N [OUT]   (N: shards, a whole number >= 1)" >&2
  exit 2
fi
here="$(cd "$(dirname "$0")" && pwd)"
campaign="$(realpath "$1")"
[[ -f $campaign ]] || { echo "$1: no such campaign file" >&2; exit 2; }
n=$2
out="$(realpath -m "${3:-results/$(basename "${campaign%.toml}")-slurm}")"
graspsim=${GRASPSIM:-$(command -v graspsim || echo "$here/../../target/release/graspsim")}
graspsim="$(realpath "$graspsim")"
[[ -x $graspsim ]] || { echo "$graspsim: no graspsim binary (build it: cargo build --release)" >&2; exit 2; }
mkdir -p "$out/logs"
env="ALL,CAMPAIGN=$campaign,OUT=$out,GRASPSIM=$graspsim,SHARDS=$n"
array=$(sbatch --parsable --array="1-$n" --cpus-per-task="${CPUS:-4}" --export="$env" \
  --output="$out/logs/shard-%A_%a.out" "$here/campaign.sbatch")
array=${array%%;*}
merge=$(sbatch --parsable --dependency="afterok:$array" --export="$env" \
  --output="$out/logs/merge-%j.out" "$here/merge.sbatch")
merge=${merge%%;*}
echo "array job $array ($n shards), merge job $merge; merged results in $out/merged"
