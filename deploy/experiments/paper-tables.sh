#!/bin/bash
# Every table of issue 7's reproduction in one go, in priority order (docs/RESULTS.md):
#   1. Table-2-like: lapo, como, como_flow, laof, laom_action, laof_action (1 % labels) on
#      chase, leap, heist and fish;
#   2. the action-ratio sweep (Fig. 6) for laom_action vs laof_action on fish;
#   3. the Table-1-like reach table (continuous: probe MSE, success rate).
#   deploy/experiments/paper-tables.sh [--out DIR] [--seeds "1 2 3"] [--jobs 2] [--laof BIN]
# Resumable: rerun the same command and finished runs are skipped (reproduce.sh). Each table
# is printed and written to DIR/<task>/<table>.md.
set -euo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)
out=runs/repro
seeds="1 2 3"
jobs=2
laof="$here/build/release/client/laof"
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out=$2; shift 2 ;;
    --seeds) seeds=$2; shift 2 ;;
    --jobs) jobs=$2; shift 2 ;;
    --laof) laof=$2; shift 2 ;;
    *) echo "paper-tables.sh: unknown argument '$1'" >&2; exit 2 ;;
  esac
done
# Run a copy of reproduce.sh: bash reads a script as it goes, so editing the checked-out file
# during a long sweep would otherwise change (or break) the invocation in flight.
mkdir -p "$out"
cp "$here/deploy/experiments/reproduce.sh" "$out/.reproduce.sh"
repro() { LAOF_REPO=$here bash "$out/.reproduce.sh" --seeds "$seeds" --jobs "$jobs" --laof "$laof" "$@"; }
fail=0
all="lapo como como_flow laof laom_action laof_action"
# 1. Table 2 (the fish row's lapo / laof / *_action runs double as the sweep's 1 % point).
for t in chase leap heist fish; do
  repro --task "$t" --out "$out/$t" --methods "$all" --table table2 || fail=1
done
# 2. The action-ratio sweep on fish; lapo / laof (no labels in stage 1) are the 0 % point.
repro --task fish --out "$out/fish" --methods "laom_action laof_action" \
  --ratios "0.01 0.02 0.05 0.1 1" --table ratio-sweep || fail=1
# 3. reach (continuous).
repro --task reach --out "$out/reach" --methods "$all" --table table1 || fail=1
exit $fail
