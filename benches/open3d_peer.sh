#!/usr/bin/env bash
# Peer benchmark: graspsim's planner beside the same steps in Open3D, on the same cloud files.
# Not part of CI and not a cargo bench; run it by hand from anywhere:  benches/open3d_peer.sh
#
# What it does:
#   1. once, a virtual environment target/open3d-venv with open3d-cpu 0.20 (PyPI);
#   2. `cargo build --release`;
#   3. input clouds made by graspsim itself (`graspsim scan SCENE --sensor both`), plus the real
#      HAF table cloud from ../shared/data/real/haf_grasping/ when it is there;
#   4. per cloud: graspsim's time is the planner's own `timings_ms.overall` (what `graspsim plan`
#      reports in PLAN.json), median of GRASPSIM_RUNS runs after one warm-up, all in one process
#      (benches/plan_files.rs; reading the cloud is not timed); Open3D's time is the sum of the
#      steps timed by benches/open3d_peer.py in one process (reading the file not included
#      either), median of RUNS runs; all clouds so timed ROUNDS times;
#   5. a table: cloud, points, graspsim ms, open3d ms (each the median over the rounds), ratio =
#      open3d / graspsim (> 1: graspsim is faster) and each round's ratio, then the per-step
#      figures of both.
#
# Threads: nothing is pinned. Open3D uses its TBB pool (the open3d-cpu 0.20 wheel links libtbb, not
# OpenMP: `ldd libOpen3D.so`), all cores;
# graspsim uses rayon's default pool (all cores unless RAYON_NUM_THREADS is set): the filter and
# the smoothing run by chunks of grid cells, stages 3 and 4 by object and by centre shift.
# Open3D does less than graspsim here (no grasp-angle sweep, no gripper checks, no MLS
# projection): see the docstring of benches/open3d_peer.py for what each step stands in for.
#
# Environment (all optional):
#   RUNS=5                      Open3D's timed runs per cloud
#   ROUNDS=3                    rounds over all clouds; each round times every cloud on both
#                               sides (graspsim, then Open3D), and each side's figure is the
#                               median of its rounds' medians: a burst of the host's load that
#                               hits one round of one cloud does not decide its ratio
#   GRASPSIM_RUNS=6*RUNS        graspsim's timed runs per cloud: a graspsim plan takes about a
#                               sixth of Open3D's time, so its runs then span about the same wall
#                               time as Open3D's, and a burst of the host's load (which on a shared
#                               VM can double every timing for a few hundred milliseconds) weighs
#                               on both medians alike instead of on a short window of one side
#   PEER_SCENES="s01 s05 s12"   paper scenes (scenes/paper/NAME.toml) to scan with --sensor both
#   OPEN3D_VENV=DIR             use this virtual environment instead of target/open3d-venv
#   PEER_OUT=DIR                where clouds and plans go (default target/peer)
#   CARGO_TARGET_DIR            honoured as cargo does (the binary is taken from there)
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

RUNS="${RUNS:-5}"
PEER_SCENES="${PEER_SCENES:-s01 s05 s12}"
VENV="${OPEN3D_VENV:-target/open3d-venv}"
OUT="${PEER_OUT:-target/peer}"
TARGET_DIR="${CARGO_TARGET_DIR:-target}"
BIN="$TARGET_DIR/release/graspsim"
REAL_CLOUD="../shared/data/real/haf_grasping/table1_mult_obj_rcs_1428580506606673.pcd"

die() {
    echo "open3d_peer.sh: $*" >&2
    exit 1
}

case "$RUNS" in
'' | *[!0-9]* | 0) die "RUNS: expected a positive integer, found '$RUNS'" ;;
esac
GRASPSIM_RUNS="${GRASPSIM_RUNS:-$((6 * RUNS))}"
ROUNDS="${ROUNDS:-3}"
case "$ROUNDS" in
'' | *[!0-9]* | 0) die "ROUNDS: expected a positive integer, found '$ROUNDS'" ;;
esac
case "$GRASPSIM_RUNS" in
'' | *[!0-9]* | 0) die "GRASPSIM_RUNS: expected a positive integer, found '$GRASPSIM_RUNS'" ;;
esac

# --- 1. Open3D ---------------------------------------------------------------------------------
# Open3D's Linux wheels link libusb-1.0 (for its RealSense support) and fail on import without it.
LIBUSB_HINT="Open3D needs the system library libusb-1.0 (libusb-1.0.so.0), which is missing.
On Debian/Ubuntu install it with:  sudo apt-get install libusb-1.0-0"
ldconfig_bin="$(command -v ldconfig || echo /sbin/ldconfig)"
# (grep reads all of ldconfig's output: with `grep -q` and pipefail, ldconfig could die of SIGPIPE
# after an early match and the check would fail although the library is there.)
if [ -x "$ldconfig_bin" ] && ! "$ldconfig_bin" -p | grep 'libusb-1\.0\.so\.0' >/dev/null; then
    die "$LIBUSB_HINT"
fi
# Imports open3d with the venv's python; on failure prints why (a missing libusb is named).
check_open3d() {
    local err
    err="$("$VENV/bin/python" -c 'import open3d' 2>&1)" && return 0
    case "$err" in *libusb*) die "$LIBUSB_HINT" ;; esac
    [ "${1:-}" = quiet ] || echo "$err" >&2
    return 1
}
if [ ! -x "$VENV/bin/python" ] || ! check_open3d quiet; then
    if [ -n "${OPEN3D_VENV:-}" ] && [ -x "$VENV/bin/python" ]; then
        check_open3d || die "OPEN3D_VENV=$VENV has a python that cannot import open3d"
    fi
    echo "creating $VENV with open3d-cpu 0.20 (once)" >&2
    python3 -m venv "$VENV" || die "python3 -m venv failed (on Debian: sudo apt-get install python3-venv)"
    "$VENV/bin/python" -m pip install --quiet --upgrade pip
    "$VENV/bin/python" -m pip install --quiet 'open3d-cpu==0.20.*' || die "pip install open3d-cpu==0.20.* failed"
    check_open3d || die "open3d installed into $VENV but does not import (see above)"
fi
PY="$VENV/bin/python"

# --- 2. graspsim -------------------------------------------------------------------------------
cargo build --release
[ -x "$BIN" ] || die "cargo build --release gave no $BIN"

# --- 3. clouds ---------------------------------------------------------------------------------
mkdir -p "$OUT"
: >"$OUT/graspsim.log"
clouds=()
for scene in $PEER_SCENES; do
    file="scenes/paper/$scene.toml"
    [ -f "$file" ] || die "PEER_SCENES: no scene file $file"
    cloud="$OUT/${scene}_both.pcd"
    "$BIN" scan "$file" --sensor both --out "$cloud" 2>>"$OUT/graspsim.log" ||
        die "graspsim scan $file failed (see $OUT/graspsim.log)"
    clouds+=("$cloud")
done
if [ -f "$REAL_CLOUD" ]; then
    clouds+=("$REAL_CLOUD")
else
    echo "note: $REAL_CLOUD not found, real cloud skipped" >&2
fi

# --- 4. timing ---------------------------------------------------------------------------------
# graspsim: the plan_files bench binary reads the cloud once and plans it GRASPSIM_RUNS times in one warm
# process (as the Open3D script runs its steps), printing one JSON line with the stage medians.
graspsim_times() {
    RUNS="$GRASPSIM_RUNS" cargo bench --quiet --bench plan_files -- "$1" 2>>"$OUT/graspsim.log" ||
        die "cargo bench --bench plan_files -- $1 failed (see $OUT/graspsim.log)"
}

results="$OUT/results.jsonl"
: >"$results"
for round in $(seq "$ROUNDS"); do
    for cloud in "${clouds[@]}"; do
        name="$(basename "$cloud" .pcd)"
        echo "round $round/$ROUNDS: timing $name ($GRASPSIM_RUNS graspsim runs, $RUNS Open3D runs)" >&2
        gs="$(graspsim_times "$cloud" "$name")"
        o3="$("$PY" benches/open3d_peer.py "$cloud" --runs "$RUNS")" || die "open3d_peer.py $cloud failed"
        printf '{"cloud": "%s", "round": %s, "graspsim": %s, "open3d": %s}\n' "$name" "$round" "$gs" "$o3" >>"$results"
    done
done

# --- 5. table ----------------------------------------------------------------------------------
"$PY" - "$results" "$(nproc)" "$RUNS" "$GRASPSIM_RUNS" "$ROUNDS" <<'EOF'
import json, statistics, sys
cores, runs, gs_runs, n_rounds = sys.argv[2], sys.argv[3], sys.argv[4], sys.argv[5]
by_cloud = {}
for line in open(sys.argv[1]):
    r = json.loads(line)
    by_cloud.setdefault(r["cloud"], []).append(r)

def median_of(records, pick):
    return statistics.median(pick(x) for x in records)

# One row per cloud: each number the median over the rounds of that round's median.
rows = []
for cloud, rounds in by_cloud.items():
    gs_keys = ["overall", "filter", "smooth", "mesh", "segmentation", "grasp_points", "grasp_angle"]
    g = {k: median_of(rounds, lambda x: x["graspsim"][k]) for k in gs_keys}
    g["objects"] = rounds[0]["graspsim"]["objects"]
    steps = rounds[0]["open3d"]["steps_ms"].keys()
    o = dict(rounds[0]["open3d"])
    o["overall_ms"] = median_of(rounds, lambda x: x["open3d"]["overall_ms"])
    o["steps_ms"] = {k: median_of(rounds, lambda x: x["open3d"]["steps_ms"][k]) for k in steps}
    per_round = [x["open3d"]["overall_ms"] / x["graspsim"]["overall"] for x in rounds]
    rows.append({"cloud": cloud, "graspsim": g, "open3d": o, "per_round": per_round})
print(f"graspsim plan vs Open3D {rows[0]['open3d']['open3d']}, {cores} cores, medians over {n_rounds} "
      f"rounds of the medians of {gs_runs} graspsim and {runs} Open3D runs, file reading excluded on "
      "both sides")
print()
print(f"{'cloud':<44} {'points':>8} {'graspsim ms':>12} {'open3d ms':>10} {'ratio':>7}")
for r in rows:
    g, o = r["graspsim"]["overall"], r["open3d"]["overall_ms"]
    ratio = o / g if g > 0 else float("inf")
    rounds = " ".join(f"{x:.2f}" for x in r["per_round"])
    print(f"{r['cloud']:<44} {r['open3d']['points']:>8} {g:>12.1f} {o:>10.1f} {ratio:>7.2f}   rounds: {rounds}")
print()
print("ratio = open3d ms / graspsim ms (> 1: graspsim faster). Per step, ms:")
for r in rows:
    g, o = r["graspsim"], r["open3d"]
    s = o["steps_ms"]
    c = o["counts"]
    print(f"  {r['cloud']}")
    print(f"    graspsim  filter {g['filter']:.1f}  smooth {g['smooth']:.1f}  mesh {g['mesh']:.1f}  "
          f"segmentation {g['segmentation']:.1f}  grasp_points {g['grasp_points']:.1f}  "
          f"grasp_angle {g['grasp_angle']:.1f}  ({g['objects']} objects)")
    print(f"    open3d    crop+voxel+outlier {s['crop'] + s['voxel'] + s['outlier']:.1f}  "
          f"normals {s['normals']:.1f}  plane+remove+cluster {s['plane'] + s['remove'] + s['cluster']:.1f}  "
          f"objects {s['objects']:.1f}  ({c['after_outlier']} points filtered, {c['clusters']} clusters)")
EOF
echo "raw results: $results" >&2
