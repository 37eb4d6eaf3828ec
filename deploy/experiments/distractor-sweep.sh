#!/bin/bash
# The distractor-strength curve of issue 19: for one task, one dataset per distractor count
# (the same seed and episodes, only --distractors changes), every method on each, then
# `laof report sweep` prints the table and plots the held-out probe (LAPO, LAOF, ...), the
# ceiling (method supervised), the floor (random-init IDM) and chance against the count.
#
#   deploy/experiments/distractor-sweep.sh --task fish|chase|leap|heist
#       [--counts "0 2 4 8"] [--methods "supervised lapo laof"] [--seeds "1"] [--jobs 2]
#       [--laof BIN] [--out DIR] [--size 32|16] [--smoke] [key=value ...]
#
# Every (count, method, seed) is one reproduce.sh run: DIR/d<count>/<method>-r<ratio>-s<seed>/,
# data in DIR/data-d<count>. Resumable like reproduce.sh (finished runs are skipped), so a
# sweep cut short is continued by running the same command again; the table and the plot
# (DIR/curve.md, DIR/curve.png) use the finished runs only and list the unfinished ones.
# key=value overrides go to every run (e.g. steps=9000 probe.every=3000 for the long schedule).
# --smoke: reproduce.sh's tiny CI runs (8 short episodes, 20 steps) at counts "0 2".
set -euo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)
task=fish
counts="0 2 4 8"
methods="supervised lapo laof"
seeds="1"
jobs=2
laof="$here/build/release/client/laof"
out=""
size=32
smoke=0
overrides=()
while [ $# -gt 0 ]; do
  case "$1" in
    --task) task=$2; shift 2 ;;
    --counts) counts=$2; shift 2 ;;
    --methods) methods=$2; shift 2 ;;
    --seeds) seeds=$2; shift 2 ;;
    --jobs) jobs=$2; shift 2 ;;
    --laof) laof=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --size) size=$2; shift 2 ;;
    --smoke) smoke=1; shift ;;
    --help|-h) sed -n '2,16p' "$0"; exit 0 ;;
    *=*) overrides+=("$1"); shift ;;
    *) echo "distractor-sweep.sh: unknown argument '$1' (--help)" >&2; exit 2 ;;
  esac
done
out=${out:-runs/sweep/$task$size}
smoke_args=()
if [ $smoke = 1 ]; then
  counts="0 2"
  smoke_args=(--smoke)
fi
mkdir -p "$out"
fail=0
points=()
for n in $counts; do
  bash "$here/deploy/experiments/reproduce.sh" --task "$task" --size "$size" --methods "$methods" \
    --seeds "$seeds" --jobs "$jobs" --laof "$laof" --out "$out/d$n" --data "$out/data-d$n" \
    --gen-args "--distractors $n" "${smoke_args[@]}" "${overrides[@]}" || fail=1
  points+=("$n=$out/d$n")
done
"$laof" report sweep --x-label "moving distractors ($task)" \
  --title "$task $size px: held-out probe against distractors" \
  --md "$out/curve.md" --png "$out/curve.png" "${points[@]}" || fail=1
exit $fail
