#!/bin/bash
# The fish table of issue 5: held-out probe accuracy (and rollouts) of several methods on fish
# at 16 px with its 8 moving distractors, over seeds, from real `laof train` runs.
#
#   deploy/experiments/fish-table.sh [--out DIR] [--seeds "1 2 3"] [--jobs N] [--laof BIN]
#                                    [--methods "lapo laof ..."] [key=value ...]
# Methods name the specs deploy/jobs/fish16-<method>.textproto. key=value overrides go to every
# run. Runs go side by side (--jobs, each single-threaded: results do not depend on threads).
# Prints a markdown table (mean +- std over seeds) and writes it to DIR/table.md.
set -euo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)
out=runs/fish-table
seeds="1 2 3"
jobs=2
laof="$here/build/release/client/laof"
methods="lapo laof laof-pool laom_action laof_action laof_action-pool"
overrides=()
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out=$2; shift 2 ;;
    --seeds) seeds=$2; shift 2 ;;
    --jobs) jobs=$2; shift 2 ;;
    --laof) laof=$2; shift 2 ;;
    --methods) methods=$2; shift 2 ;;
    *=*) overrides+=("$1"); shift ;;
    *) echo "fish-table.sh: unknown argument '$1'" >&2; exit 2 ;;
  esac
done
data="$out/fish16"
mkdir -p "$out"
if [ ! -f "$data/.flow-done" ]; then
  "$laof" dataset generate --env fish --episodes 120 --seed 1 --obs-size 16 --threads 2 \
    --out "$data" --overwrite
  "$laof" flow extract "$data" --threads 2
  touch "$data/.flow-done"
fi
run_one() {  # method seed
  local dir="$out/$1-s$2"
  if [ -f "$dir/summary.textproto" ]; then return 0; fi
  "$laof" train "$here/deploy/jobs/fish16-$1.textproto" "data.dataset_dir=$data" "seed=$2" \
    "${overrides[@]}" --threads 1 --quiet --out "$dir" > "$dir.log" 2>&1 ||
    { echo "run $1 seed $2 failed, see $dir.log" >&2; return 1; }
  echo "done: $1 seed $2"
}
pids=()
for m in $methods; do
  for s in $seeds; do
    run_one "$m" "$s" &
    pids+=($!)
    while [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do sleep 1; done
  done
done
fail=0
for p in "${pids[@]}"; do wait "$p" || fail=1; done
[ $fail = 0 ] || exit 1
# One row per method: last probe's held-out accuracy, chance, normalised return, wall time.
field() {  # file name -> last value of "name: v"
  awk -v k="$2:" '$1 == k { v = $2 } END { print v }' "$1"
}
{
  echo "| method | probe held-out acc. (mean +- std) | fit-part acc. | chance | normalised return | wall s / run | seeds |"
  echo "|---|---|---|---|---|---|---|"
  for m in $methods; do
    vals="" fits="" ch="" ret="" wall=""
    for s in $seeds; do
      f="$out/$m-s$s/summary.textproto"
      vals+="$(field "$f" held_out) "
      fits+="$(field "$f" fit) "
      ch+="$(field "$f" chance) "
      ret+="$(field "$f" normalised_return) "
      wall+="$(field "$f" wall_seconds) "
    done
    awk -v m="$m" -v a="$vals" -v f="$fits" -v c="$ch" -v r="$ret" -v w="$wall" -v s="$seeds" '
      function stats(str, out,   n, i, x, mu, v) {
        n = split(str, x, " "); mu = 0; for (i = 1; i <= n; i++) mu += x[i]
        if (n == 0) { out["mean"] = "nan"; out["std"] = "nan"; return }
        mu /= n
        v = 0; for (i = 1; i <= n; i++) v += (x[i] - mu) ^ 2
        out["mean"] = mu; out["std"] = (n > 1 ? sqrt(v / (n - 1)) : 0)
      }
      BEGIN {
        stats(a, A); stats(f, F); stats(c, C); stats(r, R); stats(w, W)
        printf "| %s | %.3f +- %.3f | %.3f | %.3f | %.3f +- %.3f | %.0f | %s |\n", m, A["mean"],
               A["std"], F["mean"], C["mean"], R["mean"], R["std"], W["mean"], s
      }'
  done
} | tee "$out/table.md"
