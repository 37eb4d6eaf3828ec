#!/bin/bash
# A PPO job in one process and on the service, on this host (issue 15 item 5):
#
#   deploy/experiments/ppo-service-timing.sh [--data DIR] [--steps N] [--build DIR]
#
# Runs deploy/jobs/chase32-ppo.textproto (seed 4, N environment steps, default 16384 = 4
# iterations, 32 greedy episodes before and after) with `laof train --threads 2`, then on a
# local pool (deploy/local-cluster, loopback DDS) of 2 workers x 1 thread and of 1 worker x 2
# threads, and prints each wall time, the coordinator's parts (rollouts, updates,
# evaluations) and each params_sha256: the three must be equal. DIR defaults to
# data/chase32-d3 (its manifest names the environment). Outputs in a temporary directory.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
data="$here/data/chase32-d3" steps=16384 build="$here/build/release"
while [ $# -gt 0 ]; do
  case "$1" in
    --data) data="$(cd "$2" && pwd)"; shift 2 ;;
    --steps) steps="$2"; shift 2 ;;
    --build) build="$(cd "$2" && pwd)"; shift 2 ;;
    *) sed -n '2,11p' "$0"; exit 2 ;;
  esac
done
laof="$build/client/laof"
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
ov=("training.data.dataset_dir=$data" "env_steps=$steps" "training.decoder.episodes=32"
    "training.seed=4")
spec="$here/deploy/jobs/chase32-ppo.textproto"
t0=$(date +%s.%N)
"$laof" train "$spec" "${ov[@]}" --out "$out/inproc" --threads 2 > "$out/inproc.log" 2>&1
t1=$(date +%s.%N)
printf 'in process, 2 threads: %.1f s, %s\n' "$(echo "$t1 - $t0" | bc)" \
  "$(grep -o 'params_sha256: "[0-9a-f]*"' "$out/inproc/summary.textproto")"
for cfg in "2 1" "1 2"; do
  set -- $cfg
  d="$out/svc-$1x$2"
  mkdir -p "$d"
  "$here/deploy/local-cluster" -n "$1" -t "$2" -b "$build" -s "$d/state" -l "$d/logs" \
    -d 37 -p "ppotiming$1" > "$d/cluster.log" 2>&1 &
  pool=$!
  sleep 4
  read -r -a opts <<< "$(grep -o -- '--dds-config [^ ]* --domain [0-9]* --partition [^ ]*' \
    "$d/cluster.log" | head -1)"
  t0=$(date +%s.%N)
  "$laof" submit "$spec" "${ov[@]}" "training.out_dir=$d/out" --wait "${opts[@]}" \
    > "$d/submit.log" 2>&1
  t1=$(date +%s.%N)
  printf 'service, %s worker(s) x %s thread(s): %.1f s, %s\n' "$1" "$2" \
    "$(echo "$t1 - $t0" | bc)" \
    "$(grep -o 'params_sha256: "[0-9a-f]*"' "$d/out/summary.textproto")"
  tr ',' '\n' < "$d"/state/jobs/*/result.json | grep -E 'rollout_s|update_s|eval_s' | tr '\n' ' '
  echo
  kill -TERM "$pool"
  wait "$pool" 2>/dev/null || true
done
