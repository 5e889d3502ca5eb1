#!/usr/bin/env bash
# Sharding on one machine (issue 26): a campaign as 1 shard on 2 threads, then as 2 shards run side
# by side with 1 thread each, merged; prints wall time, trials per second and peak RSS of each,
# the merge time, the acquisitions (scene, modality, repetition) each run senses (a trial's scene
# is sensed in the shard that holds it; the sum over the shards against the single run's is the
# sensing sharding duplicates), and checks that the merged trials.csv equals the single run's
# outside the timing columns; also the scenes each run senses and the load average before and
# after (the host's other work slows every wall time). Not a cargo bench; from the repository root
# after `cargo build --release`:
#   benches/shards.sh [CAMPAIGN] [--set KEY=VALUE ...]      (default scenes/paper.toml;
#                                                            GRASPSIM=binary to use another)
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${GRASPSIM:-target/release/graspsim}
CAMPAIGN=${1:-scenes/paper.toml}
shift || true
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
[[ -x $BIN ]] || { echo "build first: cargo build --release" >&2; exit 2; }
timed() { # NAME COMMAND...: runs it, writes NAME.time (wall s, peak KB)
  local name=$1
  shift
  /usr/bin/time -f "%e %M" -o "$WORK/$name.time" "$@" >/dev/null 2>"$WORK/$name.err"
}
echo "load average before: $(cut -d' ' -f1-3 /proc/loadavg)"
timed one "$BIN" campaign --campaign "$CAMPAIGN" --out "$WORK/one" --threads 2 "$@"
start=$(date +%s.%N)
timed a "$BIN" campaign --campaign "$CAMPAIGN" --out "$WORK/a" --threads 1 --shard 1/2 "$@" &
pa=$!
timed b "$BIN" campaign --campaign "$CAMPAIGN" --out "$WORK/b" --threads 1 --shard 2/2 "$@" &
pb=$!
wait "$pa"
wait "$pb"
end=$(date +%s.%N)
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
timed merge "$BIN" merge "$WORK/merged" "$WORK/a" "$WORK/b"
python3 - "$WORK" "$start" "$end" <<'PY'
import csv, sys
work, start, end = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
def rows(d):
    with open(f"{work}/{d}/trials.csv", newline="") as f:
        return list(csv.DictReader(f))
def t(name):
    wall, kb = open(f"{work}/{name}.time").read().split()
    return float(wall), int(kb) / 1024
def acquisitions(rs):
    return len({(r["scene"], r["modality"], r["repetition"]) for r in rs})
def scenes(rs):
    return {r["scene"] for r in rs}
one, a, b, merged = rows("one"), rows("a"), rows("b"), rows("merged")
w1, m1 = t("one")
wa, ma = t("a")
wb, mb = t("b")
w2 = end - start
print(f"1 shard, 2 threads: {len(one)} trials in {w1:.1f} s ({len(one) / w1:.2f} trials/s), peak RSS {m1:.0f} MB, {acquisitions(one)} acquisitions")
print(f"2 shards side by side, 1 thread each: {len(a)} + {len(b)} trials in {w2:.1f} s wall "
      f"({wa:.1f} s and {wb:.1f} s; {len(one) / w2:.2f} trials/s), peak RSS {ma:.0f} and {mb:.0f} MB, "
      f"{acquisitions(a)} + {acquisitions(b)} acquisitions")
wm, mm = t("merge")
print(f"merge: {wm:.2f} s, peak RSS {mm:.0f} MB")
sa, sb = scenes(a), scenes(b)
print(f"scenes sensed: {len(scenes(one))} single; {len(sa)} + {len(sb)} in the shards, "
      f"{len(sa & sb)} in both (sensing duplicated by sharding)")
strip = lambda rs: [{k: v for k, v in r.items() if not k.endswith("_ms")} for r in rs]
print("merged trials.csv equals the single run's outside the timing columns:", strip(merged) == strip(one))
PY
