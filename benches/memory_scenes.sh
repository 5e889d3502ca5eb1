#!/usr/bin/env bash
# Peak memory against the number of scenes (issue 26 item 5): scenes/random.toml's scenes (its
# seed, objects, neighbours and placement distribution) at PLACEMENTS placements per object, with
# a reduced trial mix that keeps every kind of trial that holds memory: grasp points on all three
# modalities (laser, stereo, both: every acquisition a scene can hold) with planner `paper`, and
# one robot trial (`both`, `paper`: the compiled model stepped, the robot's caches) per scene; 4
# trials per scene instead of the committed 8 (the second planner only adds plans). `--mix full`
# keeps the committed mix. Prints the trials, the scenes, wall time and peak RSS (`/usr/bin/time
# -v`, `--threads 2`). `--limit-s S` stops the campaign after S seconds (SIGTERM) and reports the
# peak RSS of the part that ran, with how many trials and scenes finished: for a host too slow or
# too busy to run the whole campaign. Not a cargo bench; from the repository root after
# `cargo build --release`:
#   benches/memory_scenes.sh PLACEMENTS [--mix reduced|full] [--limit-s S]
#   (GRASPSIM=binary to use another)
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${GRASPSIM:-target/release/graspsim}
PLACEMENTS=${1:?placements per object}
shift
MIX=reduced
LIMIT=0
while [[ $# -gt 0 ]]; do
    case $1 in
        --mix) MIX=${2:?reduced or full}; shift 2 ;;
        --limit-s) LIMIT=${2:?seconds}; shift 2 ;;
        *) echo "unknown argument $1" >&2; exit 2 ;;
    esac
done
[[ -x $BIN ]] || { echo "build first: cargo build --release" >&2; exit 2; }
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
python3 - "$WORK/memory.toml" "$PLACEMENTS" "$MIX" <<'PY'
import re, sys
out, placements, mix = sys.argv[1], sys.argv[2], sys.argv[3]
text = open("scenes/random.toml").read()
text = re.sub(r"(?m)^placements_per_object = \d+", f"placements_per_object = {placements}", text)
if mix == "reduced":
    text = re.sub(r'(?m)^planners = \["paper", "centroid_axis"\]', 'planners = ["paper"]', text)
elif mix != "full":
    sys.exit(f"--mix: expected reduced or full, found {mix}")
open(out, "w").write(text)
PY
if [[ $LIMIT == 0 ]]; then
    /usr/bin/time -v "$BIN" campaign --campaign "$WORK/memory.toml" --models models --out "$WORK/out" \
        --threads 2 >"$WORK/stdout" 2>"$WORK/stderr" || { tail -20 "$WORK/stderr" >&2; exit 1; }
else
    # time measures timeout, whose waited-for child is graspsim: its peak RSS is the largest.
    /usr/bin/time -v timeout -s TERM "$LIMIT" "$BIN" campaign --campaign "$WORK/memory.toml" \
        --models models --out "$WORK/out" --threads 2 >"$WORK/stdout" 2>"$WORK/stderr" || true
fi
planned=$(python3 -c "import json; print(json.load(open('$WORK/out/run.json'))['trial_count'])")
python3 - "$WORK" "$PLACEMENTS" "$MIX" "$LIMIT" "$planned" <<'PY'
import csv, re, sys
work, placements, mix, limit, planned = sys.argv[1:6]
text = open(f"{work}/out/trials.csv", newline="").read()
if not text.endswith("\n"):
    text = text[: text.rfind("\n") + 1]  # a torn last line (stopped while writing it)
rows = list(csv.DictReader(text.splitlines(keepends=True)))
err = open(f"{work}/stderr").read()
kb = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", err).group(1))
wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): (\S+)", err).group(1)
kinds = sorted({(r["kind"], r["modality"], r["planner"]) for r in rows})
part = f" of {planned} planned (stopped after {limit} s)" if len(rows) < int(planned) else ""
print(f"{placements} placements per object, {mix} mix: {len(rows)} trials{part}, "
      f"{len({r['scene'] for r in rows})} scenes, wall {wall}, peak RSS {kb / 1024:.0f} MB ({kb} KB)")
print("trial kinds:", ", ".join("/".join(k) for k in kinds))
PY
