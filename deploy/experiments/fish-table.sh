#!/bin/bash
# The fish table of issue 5: held-out probe accuracy (and rollouts) of several methods on fish
# at 16 px with its 8 moving distractors, over seeds, from real `laof train` runs.
#
#   deploy/experiments/fish-table.sh [--out DIR] [--seeds "1 2 3"] [--jobs N] [--laof BIN]
#                                    [--methods "lapo laof ..."] [key=value ...]
# A thin wrapper since issue 7: the work (data, flow, runs side by side, resume, the markdown
# table in DIR/table.md) is deploy/experiments/reproduce.sh --task fish, which also takes the
# other tasks and the action-ratio sweep. Runs are now named DIR/<method>-r<ratio>-s<seed>.
set -euo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)
out=runs/fish-table
methods="lapo laof laof-pool laom_action laof_action laof_action-pool"
args=()
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out=$2; shift 2 ;;
    --methods) methods=$2; shift 2 ;;
    --seeds|--jobs|--laof) args+=("$1" "$2"); shift 2 ;;
    *=*) args+=("$1"); shift ;;
    *) echo "fish-table.sh: unknown argument '$1'" >&2; exit 2 ;;
  esac
done
exec "$here/deploy/experiments/reproduce.sh" --task fish --out "$out" --methods "$methods" \
  "${args[@]}"
