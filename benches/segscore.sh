#!/usr/bin/env bash
# Segmentation benchmark (issue 25): the planner's segmentation (`paper`), the crate's classic
# baseline (`baseline`, segment::baseline) and the classic pipeline in Open3D 0.20 (`open3d`,
# benches/osd_classic.py) scored on EVERY labelled scene of the mOSD learn set, per category.
# Not part of CI and not a cargo bench (it reads ../shared); run it by hand from anywhere:
#     benches/segscore.sh
# The table in docs/segmentation.md is its output.
#
# Data: ../shared/data/real/osd/learn0.pcd ... learn44.pcd (the 45 mOSD learn scenes; categories
# from ../shared/data/real/README.md: learn0-16 boxes, learn17-24 stacked boxes, learn25-32
# occluded objects, learn33-44 cylindrical objects). Missing data is an error (exit 1), never a
# silent skip.
#
# What it does:
#   1. once, a virtual environment target/open3d-venv with open3d-cpu 0.20 (PyPI), as
#      benches/open3d_peer.sh makes it (the same directory; it needs libusb-1.0);
#   2. `cargo build --release`;
#   3. Open3D's labels of every scene into $SEGSCORE_OUT/open3d/<scene>.open3d.pcd;
#   4. `graspsim segscore` on all 45 scenes with the segmenters paper and baseline, the Open3D
#      labels (`--pred-from open3d=...`) and the four categories (`--category`); the per-scene
#      rows, the pooled rows and the per-category table on stdout, everything as JSON in
#      $SEGSCORE_OUT/score.json.
#
# Environment (all optional):
#   OSD_DIR=DIR        the scenes (default ../shared/data/real/osd beside the repository)
#   OPEN3D_VENV=DIR    a virtual environment with open3d 0.20 (default target/open3d-venv)
#   SEGSCORE_OUT=DIR   outputs (default target/segscore)
#   NO_OPEN3D=1        score graspsim's two segmenters only (no Python needed)
#   CARGO_TARGET_DIR   honoured as cargo does (the binary is taken from there)
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
OSD="${OSD_DIR:-../shared/data/real/osd}"
VENV="${OPEN3D_VENV:-target/open3d-venv}"
OUT="${SEGSCORE_OUT:-target/segscore}"
BIN="${CARGO_TARGET_DIR:-target}/release/graspsim"

die() {
    echo "segscore.sh: $*" >&2
    exit 1
}

# --- data --------------------------------------------------------------------------------------
[ -d "$OSD" ] || die "no directory $OSD: this benchmark needs the 45 mOSD learn scenes (learn0.pcd ... learn44.pcd, see ../shared/data/real/README.md); set OSD_DIR to where they are"
files=()
for i in $(seq 0 44); do
    f="$OSD/learn$i.pcd"
    [ -f "$f" ] || die "$f is missing: the benchmark scores every learn scene (learn0 ... learn44), not a subset"
    files+=("$f")
done
# The categories of ../shared/data/real/README.md.
range() {
    local s=() i
    for ((i = $2; i <= $3; i++)); do s+=("$1$i"); done
    local IFS=,
    echo "${s[*]}"
}
categories=(
    --category "boxes=$(range learn 0 16)"
    --category "stacked=$(range learn 17 24)"
    --category "occluded=$(range learn 25 32)"
    --category "cylinders=$(range learn 33 44)"
)

# --- Open3D ------------------------------------------------------------------------------------
pred=()
if [ "${NO_OPEN3D:-}" != 1 ]; then
    if [ ! -x "$VENV/bin/python" ] || ! "$VENV/bin/python" -c 'import open3d' 2>/dev/null; then
        if [ -x "$VENV/bin/python" ] && "$VENV/bin/python" -c 'import open3d' 2>&1 | grep -q libusb; then
            die "Open3D needs the system library libusb-1.0 (on Debian/Ubuntu: sudo apt-get install libusb-1.0-0)"
        fi
        echo "creating $VENV with open3d-cpu 0.20 (once)" >&2
        python3 -m venv "$VENV" || die "python3 -m venv failed (on Debian: sudo apt-get install python3-venv)"
        "$VENV/bin/python" -m pip install --quiet --upgrade pip
        "$VENV/bin/python" -m pip install --quiet 'open3d-cpu==0.20.*' || die "pip install open3d-cpu==0.20.* failed"
        "$VENV/bin/python" -c 'import open3d' || die "open3d installed into $VENV but does not import (see above)"
    fi
    mkdir -p "$OUT/open3d"
    "$VENV/bin/python" benches/osd_classic.py "${files[@]}" --out "$OUT/open3d" 2>"$OUT/open3d.log" ||
        die "benches/osd_classic.py failed (see $OUT/open3d.log)"
    pred=(--pred-from "open3d=$OUT/open3d")
fi

# --- graspsim ----------------------------------------------------------------------------------
cargo build --release
[ -x "$BIN" ] || die "cargo build --release gave no $BIN"
mkdir -p "$OUT"
"$BIN" segscore "${files[@]}" --truth-labels osd --segmenter paper --segmenter baseline \
    "${pred[@]}" "${categories[@]}" --out "$OUT/score.json"
