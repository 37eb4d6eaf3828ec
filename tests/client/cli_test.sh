#!/bin/sh
# The command lines of laof, laof-coordinator and laof-worker (client/options.h,
# server/transport/service_options.h).
#   cli_test.sh help LAOF COORDINATOR WORKER   every command's --help exits 0 and lists its
#                                              options (one the command is known by, each)
#   cli_test.sh errors LAOF COORDINATOR WORKER unknown options and bad values exit non-zero with
#                                              a message naming the option and the value
set -u
mode=$1 laof=$2 coordinator=$3 worker=$4
failed=0
out=$(mktemp)
trap 'rm -f "$out"' EXIT

# help PROGRAM "ARGS" TEXT...: `PROGRAM ARGS --help` exits 0 and prints each TEXT.
help() {
  prog=$1 args=$2
  shift 2
  # shellcheck disable=SC2086  # ARGS are separate words on purpose
  "$prog" $args --help > "$out" 2>&1
  rc=$?
  if [ $rc -ne 0 ]; then
    echo "FAIL: $(basename "$prog") $args --help: exit $rc"; cat "$out"; failed=1; return
  fi
  for text in Options: "$@"; do
    grep -q -e "$text" "$out" || { echo "FAIL: $(basename "$prog") $args --help lacks '$text'"; failed=1; }
  done
}

# error PROGRAM "ARGS" TEXT...: `PROGRAM ARGS` exits non-zero and its output has each TEXT.
error() {
  prog=$1 args=$2
  shift 2
  # shellcheck disable=SC2086
  "$prog" $args > "$out" 2>&1
  rc=$?
  if [ $rc -eq 0 ]; then
    echo "FAIL: $(basename "$prog") $args: exit 0"; failed=1; return
  fi
  for text in "$@"; do
    grep -q -e "$text" "$out" || { echo "FAIL: $(basename "$prog") $args: no '$text' in:"; cat "$out"; failed=1; }
  done
}

case $mode in
  help)
    help "$laof" "" demo bench dataset flow train cca report submit status watch workers cancel \
      results logs
    help "$laof" "bench" nn env flow service
    help "$laof" "bench nn" --quick --threads --only --figures --steps
    help "$laof" "bench env" --tasks --levels
    help "$laof" "bench flow" --estimators --scale --seconds
    help "$laof" "bench service" --workers --model --micro-shards --no-ddsperf --domain
    help "$laof" "demo" --out --task --distractors --local --workers --steps --methods --quick
    help "$laof" "dataset" generate info split
    help "$laof" "dataset generate" --env --episodes --seed --out --test-fraction --epsilon \
      --sticky-p --sticky-mean --threads --episodes-per-file --levels --min-return --gzip \
      --no-gt --store-render --overwrite --obs-size --render-scale --distractors --max-steps
    help "$laof" "dataset info" DIR --visibility-trajectories
    help "$laof" "dataset split" --test-fraction --seed --overwrite
    help "$laof" "flow" extract eval show
    help "$laof" "flow extract" --estimator --mask --sigma --scale --threads --chunk --min-area
    help "$laof" "flow eval" --synthetic --estimators --trajectories --steps --mask
    help "$laof" "flow show" --synthetic --out --traj --t0 --steps --zoom --estimator --sigma
    help "$laof" "train" JOB.textproto key=value --out --threads --quiet --from-checkpoint
    help "$laof" "cca" DIR --split --samples --seed --pca
    help "$laof" "report" sweep curves
    help "$laof" "report curves" NAME=RUN --key --png --every --reference --reference-label \
      --x-label --title
    help "$laof" "report sweep" X=FOLDER --x-label --title --png --md
    for c in submit status watch workers cancel results logs; do
      help "$laof" "$c" --dds-config --domain --partition --public-status --timeout
    done
    help "$laof" "submit" --json --wait
    help "$laof" "logs" --worker
    help "$coordinator" "" --state --step-timeout --worker-timeout --max-jobs --max-task-errors \
      --max-job-errors --numerics-fingerprint --log-level --dds-config --domain --partition
    help "$worker" "" --threads --name --params-timeout --print-fingerprint --log-level \
      --dds-config --domain --partition
    ;;
  errors)
    error "$laof" "frob" frob
    error "$laof" "bench nn --bogus" --bogus
    error "$laof" "bench nn --threads abc" --threads abc
    error "$laof" "bench nn --steps 0" --steps 0
    error "$laof" "dataset generate --env fish --episodes 1 --seed 1 --out /nonexistent --threads abc" \
      --threads abc
    error "$laof" "dataset generate --env fish --episodes 1 --seed 1 --out /nonexistent --obs-size 6x" \
      --obs-size 6x
    error "$laof" "dataset generate --env nosuchtask --episodes 1 --seed 1 --out /nonexistent" \
      --env nosuchtask
    error "$laof" "flow extract /nonexistent --sigma x" --sigma x
    error "$laof" "status --domain 231" --domain 231
    error "$laof" "train spec.textproto notkeyvalue" notkeyvalue
    error "$coordinator" "--state /nonexistent --max-jobs 0" --max-jobs 0
    error "$coordinator" "--state /nonexistent --bogus" --bogus
    error "$worker" "--threads abc" --threads abc
    error "$worker" "--params-timeout 0" --params-timeout 0
    ;;
  *) echo "cli_test.sh: unknown mode '$mode'"; exit 2 ;;
esac
exit $failed
