#!/bin/bash
# Two checks of what the datasets can show (issue 19, items 3 and 4), as markdown tables:
#
#   deploy/experiments/data-checks.sh visibility [--episodes 20] [--seed 1] [--laof BIN]
#       action visibility (laof dataset info; compute/data/visibility.h) of every task with its
#       default knobs at 16 px (render scale 1), 32 px rendered at 64 (render scale 2) and
#       64 px: overall, the share of windows with a non-zero ground-truth flow at the agent,
#       the visible share of those, and the lowest visible share of a moving action
#   deploy/experiments/data-checks.sh sticky [--episodes 20] [--seed 1] [--laof BIN]
#       action shares with sticky random actions (--sticky-p / --sticky-mean) on fish, chase,
#       leap and heist without distractors (leap: 1 per lane, its minimum): the most and
#       least common action's share and the data's normalised return
#
# Datasets are made in a temporary directory and removed; nothing is trained.
set -euo pipefail
what=${1:-}
[ "$what" = visibility ] || [ "$what" = sticky ] || {
  sed -n '2,16p' "$0"
  exit 2
}
shift
episodes=20 seed=1
laof=$(dirname "$0")/../../build/release/client/laof
while [ $# -gt 0 ]; do
  case $1 in
    --episodes) episodes=$2; shift 2 ;;
    --seed) seed=$2; shift 2 ;;
    --laof) laof=$2; shift 2 ;;
    *) echo "data-checks.sh: unknown argument '$1'" >&2; exit 2 ;;
  esac
done
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
gen() { "$laof" dataset generate --episodes "$episodes" --seed "$seed" --out "$tmp/d" --overwrite "$@" > /dev/null 2>&1; }

if [ "$what" = visibility ]; then
  echo "| task | stored px | render scale | visibility | gt flow non-zero | visible of those | lowest moving action | windows |"
  echo "|---|---|---|---|---|---|---|---|"
  for task in fish chase leap heist reach; do
    for cfg in "16 1" "32 2" "64 1"; do
      set -- $cfg
      gen --env "$task" --obs-size "$1" --render-scale "$2" --levels 0
      "$laof" dataset info "$tmp/d" --visibility-trajectories 0 | awk -v t="$task" -v s="$1" -v k="$2" '
        /^action visibility/ {
          vis = $3; sub(":", "", vis)
          for (i = 1; i <= NF; ++i) {
            if ($i == "in" && $(i + 2) == "of" && $(i + 4) == "windows") { n = $(i + 3) }
            if ($i == "non-zero" && $(i + 1) == "in") { mv = $(i + 2); sub(",", "", mv) }
            if ($i == "those" && $(i + 1) == "visible") { vm = $(i + 2) }
          }
        }
        /^  visible per action:/ {
          low = ""
          for (i = 4; i < NF; i += 2) if ($i != "noop" && (low == "" || $(i + 1) + 0 < low + 0)) low = $(i + 1)
        }
        END { printf "| %s | %s | %s | %s | %s | %s | %s | %s |\n", t, s, k, vis, mv, vm, (low == "" ? "-" : low), n }'
    done
  done
else
  echo "| task | sticky p | mean hold | frames | most common | least common | normalised return |"
  echo "|---|---|---|---|---|---|---|"
  for task in fish chase leap heist; do
    nd=0; [ "$task" = leap ] && nd=1
    for pm in "0 8" "0.1 8" "0.3 8" "0.1 2" "0.3 2"; do
      set -- $pm
      gen --env "$task" --obs-size 16 --distractors "$nd" --no-gt --levels 16 --sticky-p "$1" --sticky-mean "$2"
      "$laof" dataset info "$tmp/d" | awk -v t="$task" -v p="$1" -v m="$2" '
        $1 == "train" || $1 == "test" { frames += $4 }
        /^action histogram/ { h = 1; next }
        /never taken|^most common/ { h = 0 }
        h { v = $NF; sub("%", "", v); v += 0; if (v > hi) hi = v; if (lo == "" || v < lo) lo = v }
        /normalised mean return of the data/ { r = $NF }
        END { printf "| %s | %s | %s | %d | %.1f %% | %.1f %% | %s |\n", t, p, m, frames, hi, lo, (r == "" ? "n/a" : r) }'
    done
  done
fi
