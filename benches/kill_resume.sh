#!/usr/bin/env bash
# Reliability run (issue 17): campaigns killed with SIGKILL at spread-out moments and resumed, and
# two processes started on one results directory at once. Not part of CI and not a cargo bench;
# run it by hand from the repository root after `cargo build --release`:
#   benches/kill_resume.sh [KILLS] [PAIRS] [SHARDS]
# (defaults 12, 6 and 3; 0 skips that part). Results go to docs/reliability.md by hand; this script prints them.
#
# Kill/resume: one reference run of the campaign (CAMPAIGN, default scenes/paper.toml) into a fresh
# directory, then KILLS runs, each killed with SIGKILL after a delay spread evenly over the
# reference's wall time, then `--resume` until it completes (a resume may itself be killed: the
# delays of the second half are applied to the first resume too). A run passes when its
# trials.csv equals the reference's outside the timing columns (*_ms) and has each trial id once.
#
# Shards (issue 26): each of SHARDS shards of the campaign (`--shard K/SHARDS`, default 3) killed
# with SIGKILL partway (the delay spread over the shards' share of the reference's wall time, the
# last shard killed a second time during its first resume), resumed with `--shard K/SHARDS
# --resume` until complete, then merged with `graspsim merge`; passes when the merged trials.csv
# equals the reference's outside the timing columns with each trial id once, and every shard's
# trials.csv holds each of its trials once.
#
# Concurrency: PAIRS times, two `campaign --resume` started at the same moment on one killed
# directory; passes when exactly one of them runs (the other exits 2 naming the lock holder) and
# the result equals the reference; plus one pair of fresh `campaign` runs into one new directory
# and one `report` started beside a running campaign.
set -uo pipefail
cd "$(dirname "$0")/.."
BIN=target/release/graspsim
CAMPAIGN=${CAMPAIGN:-scenes/paper.toml}
KILLS=${1:-12}
PAIRS=${2:-6}
SHARDS=${3:-3}
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
[[ -x $BIN ]] || { echo "build first: cargo build --release" >&2; exit 2; }

# trials.csv without the timing columns, rows sorted by trial id.
strip() {
  python3 - "$1" <<'EOF'
import csv, sys
rows = list(csv.reader(open(sys.argv[1], newline="")))
head = rows[0]
keep = [i for i, h in enumerate(head) if not h.endswith("_ms")]
ids = [r[0] for r in rows[1:]]
dup = len(ids) - len(set(ids))
body = sorted((tuple(r[i] for i in keep) for r in rows[1:]), key=lambda r: int(r[0]))
print("dup", dup)
for r in [tuple(head[i] for i in keep)] + body:
    print(",".join(r))
EOF
}

t0=$(date +%s.%N)
$BIN campaign --campaign "$CAMPAIGN" --out "$WORK/ref" --threads 2 >/dev/null 2>&1 || { echo "reference run failed" >&2; exit 1; }
t1=$(date +%s.%N)
REF_S=$(python3 -c "print(round($t1 - $t0, 1))")
strip "$WORK/ref/trials.csv" >"$WORK/ref.txt"
echo "reference: $(($(wc -l <"$WORK/ref/trials.csv") - 1)) trials in ${REF_S} s"

pass=0
fail=0
resumes=0
for k in $(seq 1 "$KILLS"); do
  d="$WORK/kill$k"
  delay=$(python3 -c "print(round($REF_S * $k / ($KILLS + 1), 2))")
  $BIN campaign --campaign "$CAMPAIGN" --out "$d" --threads 2 >/dev/null 2>&1 &
  pid=$!
  sleep "$delay"
  kill -9 "$pid" 2>/dev/null
  wait "$pid" 2>/dev/null
  rows_at_kill=0
  [[ -f "$d/trials.csv" ]] && rows_at_kill=$(($(wc -l <"$d/trials.csv") - 1))
  # The second half also kills the first resume, halfway through what is left.
  if ((k > KILLS / 2)); then
    $BIN campaign --campaign "$CAMPAIGN" --out "$d" --threads 2 --resume >/dev/null 2>&1 &
    pid=$!
    sleep "$(python3 -c "print(round(($REF_S - $delay) / 2, 2))")"
    kill -9 "$pid" 2>/dev/null
    wait "$pid" 2>/dev/null
    resumes=$((resumes + 1))
  fi
  if [[ -f "$d/trials.csv" ]]; then
    $BIN campaign --campaign "$CAMPAIGN" --out "$d" --threads 2 --resume >/dev/null 2>"$d.err"
  else
    # Killed before the first row: nothing to resume, a plain run (the directory may hold a lock
    # file and a run.json only).
    $BIN campaign --campaign "$CAMPAIGN" --out "$d" --threads 2 --force >/dev/null 2>"$d.err"
  fi
  rc=$?
  resumes=$((resumes + 1))
  if ((rc == 0)) && strip "$d/trials.csv" | cmp -s - "$WORK/ref.txt"; then
    pass=$((pass + 1))
    echo "kill $k at ${delay} s ($rows_at_kill rows written): resumed, identical"
  else
    fail=$((fail + 1))
    echo "kill $k at ${delay} s ($rows_at_kill rows written): FAILED rc=$rc $(head -c 300 "$d.err")"
  fi
done
echo "kill/resume: $pass passed, $fail failed, $resumes resumes"

spass=0
sfail=0
if ((SHARDS > 0)); then
  dirs=()
  share=$(python3 -c "print($REF_S / $SHARDS)")
  for k in $(seq 1 "$SHARDS"); do
    d="$WORK/shard$k"
    dirs+=("$d")
    delay=$(python3 -c "print(round($share * (0.2 + 0.6 * $k / ($SHARDS + 1)), 2))")
    $BIN campaign --campaign "$CAMPAIGN" --out "$d" --threads 2 --shard "$k/$SHARDS" >/dev/null 2>&1 &
    pid=$!
    sleep "$delay"
    kill -9 "$pid" 2>/dev/null
    wait "$pid" 2>/dev/null
    rows_at_kill=0
    [[ -f "$d/trials.csv" ]] && rows_at_kill=$(($(wc -l <"$d/trials.csv") - 1))
    if ((k == SHARDS)); then
      $BIN campaign --campaign "$CAMPAIGN" --out "$d" --threads 2 --shard "$k/$SHARDS" --resume >/dev/null 2>&1 &
      pid=$!
      sleep "$(python3 -c "print(round(($share - $delay) / 2, 2))")"
      kill -9 "$pid" 2>/dev/null
      wait "$pid" 2>/dev/null
    fi
    $BIN campaign --campaign "$CAMPAIGN" --out "$d" --threads 2 --shard "$k/$SHARDS" --resume >/dev/null 2>"$d.err"
    rc=$?
    dup=$(strip "$d/trials.csv" | head -n 1)
    if ((rc == 0)) && [[ $dup == "dup 0" ]]; then
      echo "shard $k/$SHARDS killed at ${delay} s ($rows_at_kill rows written): resumed, $dup"
    else
      sfail=$((sfail + 1))
      echo "shard $k/$SHARDS killed at ${delay} s: FAILED rc=$rc $dup $(head -c 300 "$d.err")"
    fi
  done
  if $BIN merge "$WORK/shards-merged" "${dirs[@]}" >/dev/null 2>"$WORK/merge.err" \
    && strip "$WORK/shards-merged/trials.csv" | cmp -s - "$WORK/ref.txt"; then
    spass=$((spass + 1))
    echo "shards merged: identical to the reference, each trial once"
  else
    sfail=$((sfail + 1))
    echo "shards merged: FAILED $(head -c 300 "$WORK/merge.err")"
  fi
  echo "shards: $spass passed, $sfail failed"
fi

cpass=0
cfail=0
for k in $(seq 1 "$PAIRS"); do
  d="$WORK/pair$k"
  $BIN campaign --campaign "$CAMPAIGN" --out "$d" --threads 2 >/dev/null 2>&1 &
  pid=$!
  # Killed in the second half of the run, when trials.csv has rows (sensing comes first).
  sleep "$(python3 -c "print(round($REF_S * (0.55 + 0.4 * $k / $PAIRS), 2))")"
  kill -9 "$pid" 2>/dev/null
  wait "$pid" 2>/dev/null
  [[ -f "$d/trials.csv" ]] || { echo "pair $k: killed before the first row, skipped"; continue; }
  $BIN campaign --campaign "$CAMPAIGN" --out "$d" --threads 2 --resume >/dev/null 2>"$d.a" &
  a=$!
  $BIN campaign --campaign "$CAMPAIGN" --out "$d" --threads 2 --resume >/dev/null 2>"$d.b" &
  b=$!
  wait "$a"
  ra=$?
  wait "$b"
  rb=$?
  codes=$(printf '%s\n' "$ra" "$rb" | sort | tr '\n' ' ')
  if [[ $codes == "0 2 " ]] && strip "$d/trials.csv" | cmp -s - "$WORK/ref.txt"; then
    cpass=$((cpass + 1))
    echo "pair $k: exit codes $codes, the loser said: $(cat "$d.a" "$d.b" | grep -m1 -i lock | head -c 200)"
  else
    cfail=$((cfail + 1))
    echo "pair $k: FAILED exit codes $codes"
  fi
done
# Two fresh runs into one new directory, and a report beside a running campaign (skipped when
# PAIRS is 0).
((PAIRS > 0)) || exit $((fail + sfail > 0))
d="$WORK/fresh"
$BIN campaign --campaign "$CAMPAIGN" --out "$d" --threads 2 >/dev/null 2>"$d.a" &
a=$!
$BIN campaign --campaign "$CAMPAIGN" --out "$d" --threads 2 >/dev/null 2>"$d.b" &
b=$!
sleep 1
$BIN report "$d" >/dev/null 2>"$d.r"
rr=$?
wait "$a"
ra=$?
wait "$b"
rb=$?
codes=$(printf '%s\n' "$ra" "$rb" | sort | tr '\n' ' ')
if [[ $codes == "0 2 " ]] && ((rr == 2)) && strip "$d/trials.csv" | cmp -s - "$WORK/ref.txt"; then
  cpass=$((cpass + 1))
  echo "fresh pair + report: exit codes $codes, report $rr, result identical"
else
  cfail=$((cfail + 1))
  echo "fresh pair + report: FAILED exit codes $codes, report $rr"
fi
echo "concurrent: $cpass passed, $cfail failed"
