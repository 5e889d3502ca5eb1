#!/usr/bin/env bash
# CI: a real Slurm cluster of one node runs examples/slurm/ on a small campaign, and the merged
# result must be what a single process gives.
#
#   .ci/slurm.sh [GRASPSIM]     (default target/release/graspsim; .ci/run calls it after the tests)
#
# 1. Installs Debian's slurm-wlm, munge and python3 when missing (as root, or with sudo).
# 2. Starts munged, slurmctld and slurmd of its own, in the foreground and in the background, with
#    a generated slurm.conf (one node: this machine with its cores and memory; free ports; key,
#    state, spool, logs and sockets in a temporary directory), and stops each of them by its pid
#    when the script ends, however it ends (trap on EXIT, INT and TERM).
# 3. Submits the small campaign (4 scenes of the paper) with examples/slurm/submit.sh as an array
#    of 4 tasks and the merge job (`--dependency=afterok`), waits for both (bounded), and runs the
#    same campaign once in a single process.
# 4. Passes when the merge job COMPLETED, `graspsim check --exact` of the merged folder against
#    the single run finds 0 trials changed (a paired comparison), and the two trials.csv are equal
#    outside the timing columns (*_ms), row by row.
#
# It fails when the merged result differs. The script shows it on itself (step 5), with a
# deliberately doubled trial: shard 1's first row appended again to its trials.csv. Submitted
# through the same merge job, the merge refuses the shard (exit 2: "one row per trial, found
# trial T again"), the job ends FAILED, and step 4 would fail on it; and the merged trials.csv with
# a row doubled no longer equals the single run's, which the comparison of step 4 reports. Step 5
# passes only when both are caught; to see the failure itself, put the doubling before step 3's
# merge (append `sed -n 2p "$out/shards/1/trials.csv" >>"$out/shards/1/trials.csv"` after the
# array ends): the script then exits 1 at step 4.
set -euo pipefail
cd "$(dirname "$0")/.."
repo="$PWD"
bin="$(realpath "${1:-target/release/graspsim}")"
[[ -x $bin ]] || { echo "slurm CI: no graspsim binary at $bin (cargo build --release first)" >&2; exit 2; }

need=()
command -v slurmctld >/dev/null && command -v slurmd >/dev/null && command -v sbatch >/dev/null || need+=(slurm-wlm)
command -v munged >/dev/null || need+=(munge)
command -v python3 >/dev/null || need+=(python3)
if ((${#need[@]})); then
  sudo_cmd=""
  [[ $(id -u) -ne 0 ]] && sudo_cmd="sudo"
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq "${need[@]}" >/dev/null
fi
slurmctld_bin="$(command -v slurmctld)"
slurmd_bin="$(command -v slurmd)"
munged_bin="$(command -v munged)"

work="$(mktemp -d /tmp/graspsim-slurm.XXXXXX)"
chmod 700 "$work"
pids=()
stop_daemons() {
  local rc=$?
  trap - EXIT INT TERM
  for pid in "${pids[@]}"; do
    kill -TERM "$pid" 2>/dev/null || true
  done
  for pid in "${pids[@]}"; do
    for _ in $(seq 50); do
      kill -0 "$pid" 2>/dev/null || break
      sleep 0.1
    done
    kill -KILL "$pid" 2>/dev/null || true
    wait "$pid" 2>/dev/null || true
  done
  if ((rc != 0)); then
    for log in "$work"/*.log "$work"/out/logs/*; do
      [[ -f $log ]] && { echo "--- $log"; tail -n 30 "$log"; }
    done
  fi
  rm -rf "$work"
  exit "$rc"
}
trap stop_daemons EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

# munge: a key of our own and a socket in the work directory.
mkdir -p "$work/munge"
chmod 700 "$work/munge"
dd if=/dev/urandom of="$work/munge/munge.key" bs=1 count=1024 status=none
chmod 400 "$work/munge/munge.key"
"$munged_bin" --foreground --force --socket="$work/munge/socket" --key-file="$work/munge/munge.key" \
  --pid-file="$work/munge/munged.pid" --log-file="$work/munged.log" --seed-file="$work/munge/seed" \
  >"$work/munged.stdout" 2>&1 &
pids+=($!)
for _ in $(seq 100); do [[ -S $work/munge/socket ]] && break; sleep 0.1; done
[[ -S $work/munge/socket ]] || { echo "slurm CI: munged did not start" >&2; exit 1; }

# Two free TCP ports for slurmctld and slurmd.
read -r ctld_port slurmd_port < <(python3 -c '
import socket
socks = [socket.socket() for _ in range(2)]
for s in socks: s.bind(("127.0.0.1", 0))
print(*[s.getsockname()[1] for s in socks])')
host="$(hostname -s)"
cpus="$(nproc)"
mem_mb="$(awk '/MemTotal/ {print int($2 / 1024 * 0.8)}' /proc/meminfo)"
mkdir -p "$work/state" "$work/spool"
export SLURM_CONF="$work/slurm.conf"
cat >"$SLURM_CONF" <<CONF
ClusterName=graspsimci
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
AuthType=auth/munge
AuthInfo=socket=$work/munge/socket
CredType=cred/munge
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
ReturnToService=2
MinJobAge=3600
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=ci Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
"$slurmctld_bin" -D -i -f "$SLURM_CONF" >"$work/slurmctld.stdout" 2>&1 &
pids+=($!)
"$slurmd_bin" -D -N "$host" -f "$SLURM_CONF" >"$work/slurmd.stdout" 2>&1 &
pids+=($!)
for _ in $(seq 150); do
  sinfo -h -N -o '%T' 2>/dev/null | grep -qE '^(idle|mixed|allocated)' && break
  sleep 0.2
done
sinfo -h -N -o '%N %T %c' || true
sinfo -h -N -o '%T' | grep -qE '^(idle|mixed|allocated)' || { echo "slurm CI: the node did not come up" >&2; exit 1; }

# The campaign: four scenes of the paper, every modality's grasp points and the fused robot
# trials with both planners.
mkdir -p "$work/campaign"
cat >"$work/campaign/small.toml" <<TOML
name = "slurm_ci"
seed = 2009
scenes = ["$repo/scenes/paper/s01.toml", "$repo/scenes/paper/s02.toml", "$repo/scenes/paper/s03.toml", "$repo/scenes/paper/s04.toml"]
[points]
modalities = ["laser", "stereo", "both"]
planners = ["paper", "centroid_axis"]
[robot]
modalities = ["both"]
planners = ["paper"]
TOML
out="$work/out"
submitted=$(GRASPSIM="$bin" CPUS=1 "$repo/examples/slurm/submit.sh" "$work/campaign/small.toml" 4 "$out")
echo "$submitted"
array=$(sed -E 's/^array job ([0-9]+).*/\1/' <<<"$submitted")
merge=$(sed -E 's/.*merge job ([0-9]+);.*/\1/' <<<"$submitted")

job_state() { scontrol show job "$1" 2>/dev/null | grep -o 'JobState=[A-Z_]*' | sort -u | sed 's/JobState=//' | tr '\n' ' '; }
wait_for() {
  local job=$1 limit=$2 start=$SECONDS
  while squeue -h -j "$job" 2>/dev/null | grep -q .; do
    if ((SECONDS - start > limit)); then
      echo "slurm CI: job $job still not done after ${limit} s: $(job_state "$job")" >&2
      scancel "$job" || true
      return 1
    fi
    sleep 1
  done
}
wait_for "$array" 900
wait_for "$merge" 120
echo "array job: $(job_state "$array"); merge job: $(job_state "$merge")"
[[ $(job_state "$array") == "COMPLETED " ]] || { echo "slurm CI: an array task did not complete" >&2; exit 1; }
[[ $(job_state "$merge") == "COMPLETED " ]] || { echo "slurm CI: the merge job did not complete" >&2; exit 1; }

"$bin" campaign --campaign "$work/campaign/small.toml" --out "$work/single" --threads "$cpus" 2>"$work/single.log"

# trials.csv equal outside the timing columns, row by row; prints the first difference.
same_trials() {
  python3 - "$1" "$2" <<'PY'
import csv, sys
def rows(path):
    with open(path, newline="") as f:
        table = list(csv.reader(f))
    keep = [i for i, h in enumerate(table[0]) if not h.endswith("_ms")]
    return [[r[i] for i in keep] for r in table]
a, b = rows(sys.argv[1]), rows(sys.argv[2])
for n, (x, y) in enumerate(zip(a, b)):
    if x != y:
        sys.exit(f"line {n + 1} differs:\n  {x}\n  {y}")
if len(a) != len(b):
    sys.exit(f"{len(a)} and {len(b)} lines")
print(f"trials.csv equal outside the timing columns: {len(a) - 1} trials")
PY
}
"$bin" check "$out/merged" --baseline "$work/single" --exact | tee "$work/check.txt"
grep -q '^paired comparison' "$work/check.txt" || { echo "slurm CI: the comparison was not paired" >&2; exit 1; }
same_trials "$out/merged/trials.csv" "$work/single/trials.csv"
grep -q '"shard": "4/4"' "$out/merged/run.json" || { echo "slurm CI: run.json lists no shards" >&2; exit 1; }

# 5. A deliberately doubled trial is caught, by the merge job and by the comparison.
cp -r "$out" "$work/doubled"
rm -rf "$work/doubled/merged"
sed -n 2p "$work/doubled/shards/1/trials.csv" >>"$work/doubled/shards/1/trials.csv"
bad=$(sbatch --parsable --export="ALL,OUT=$work/doubled,SHARDS=4,GRASPSIM=$bin" \
  --output="$work/doubled/logs/merge-%j.out" "$repo/examples/slurm/merge.sbatch")
bad=${bad%%;*}
wait_for "$bad" 120
[[ $(job_state "$bad") == "FAILED " ]] || { echo "slurm CI: the merge of a doubled trial did not fail: $(job_state "$bad")" >&2; exit 1; }
grep -h "found trial" "$work"/doubled/logs/merge-"$bad".out
cp "$out/merged/trials.csv" "$work/doubled.csv"
sed -n 2p "$out/merged/trials.csv" >>"$work/doubled.csv"
if same_trials "$work/doubled.csv" "$work/single/trials.csv" 2>"$work/doubled.txt"; then
  echo "slurm CI: a doubled trial passed the comparison" >&2
  exit 1
fi
echo "a doubled trial is refused: merge job $bad FAILED; comparison: $(tail -n 1 "$work/doubled.txt")"
echo "slurm CI: passed"
