#!/usr/bin/env bash
# The merge of a large campaign (issue 26): ROWS synthetic trial rows (default 100000) in SHARDS
# shard folders (default 10), merged with `graspsim merge`, timed. The rows are results/baseline's
# trials.csv repeated with new trial numbers and scene names (`<scene>~<copy>`), each copy's
# scenes in one shard, each shard's run.json the baseline's (its fingerprint) with `shard`,
# `shard_trials`, `trial_count` and the rows' `planned_trials` (the identity hashes merge checks
# every row against). Not a cargo bench; from the repository root after `cargo build --release`:
#   benches/merge_rows.sh [ROWS] [SHARDS]
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=target/release/graspsim
ROWS=${1:-100000}
SHARDS=${2:-10}
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
[[ -x $BIN ]] || { echo "build first: cargo build --release" >&2; exit 2; }
python3 - "$WORK" "$ROWS" "$SHARDS" <<'PY'
import csv, json, os, sys
work, rows, shards = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
with open("results/baseline/trials.csv", newline="") as f:
    table = list(csv.reader(f))
head, body = table[0], table[1:]
trial, scene = head.index("trial"), head.index("scene")
meta = json.load(open("results/baseline/run.json"))
out = {k: [] for k in range(1, shards + 1)}
n = 0
copy = 0
while n < rows:
    k = copy % shards + 1
    for r in body:
        if n == rows:
            break
        r = list(r)
        r[trial] = str(n)
        r[scene] = f"{r[scene]}~{copy}"
        out[k].append(r)
        n += 1
    copy += 1
import hashlib
ident = [head.index(c) for c in ("trial", "kind", "scene", "object", "modality", "planner", "repetition", "seed")]
every = sorted((r for rs in out.values() for r in rs), key=lambda r: int(r[trial]))
planned = "".join(hashlib.sha256("\t".join(r[i] for i in ident).encode()).hexdigest()[:8] for r in every)
for k, rs in out.items():
    d = os.path.join(work, f"shard{k}")
    os.makedirs(d)
    with open(os.path.join(d, "trials.csv"), "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(head)
        w.writerows(rs)
    m = dict(meta, shard=f"{k}/{shards}", shard_trials=len(rs), trial_count=rows, planned_trials=planned)
    m.pop("baseline_reason", None)
    json.dump(m, open(os.path.join(d, "run.json"), "w"), indent=2)
PY
dirs=()
for k in $(seq 1 "$SHARDS"); do dirs+=("$WORK/shard$k"); done
start=$(date +%s.%N)
/usr/bin/time -f "%e s wall, %U s user + %S s system CPU, %M KB peak RSS" "$BIN" merge "$WORK/merged" "${dirs[@]}"
end=$(date +%s.%N)
echo "merged $ROWS rows from $SHARDS shards in $(python3 -c "print(round($end - $start, 2))") s; $(($(wc -l <"$WORK/merged/trials.csv") - 1)) rows written"
