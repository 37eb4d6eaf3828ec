#!/usr/bin/env bash
# Runs one libFuzzer binary for a bounded time from the checked-in corpus.
#   run-fuzz.sh BINARY CORPUS_DIR SECONDS [CRASH_DIR]
# New interesting inputs go to a scratch corpus (the checked-in one is only read); a crash,
# leak, timeout (> 10 s on one input) or out-of-memory (> 2 GiB) fails with the input saved
# in CRASH_DIR: copy it to CORPUS_DIR as crash-<what> once fixed, and the GoogleTest replay
# (laof_fuzz_regression_tests) keeps it fixed. A longer run: SECONDS=3600, or -jobs=N via
# LAOF_FUZZ_ARGS.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
bin="$(realpath "$1")" corpus="$(realpath "$2")" secs="$3"
crashes="$(realpath -m "${4:-crashes}")"
[[ -x "$bin" ]] || { echo "run-fuzz.sh: $bin not built" >&2; exit 1; }
work="$(mktemp -d "${TMPDIR:-/tmp}/laof-fuzz.XXXXXX")"
trap 'rm -rf "$work"' EXIT
mkdir -p "$crashes" "$work/corpus"
cd "$work"  # libFuzzer may write files (fuzz-*.log) into the working directory
export LSAN_OPTIONS="suppressions=$here/lsan.supp:print_suppressions=0"
# malloc failing returns NULL (and new throws std::bad_alloc) as it does outside ASan: libhdf5
# checks for that on corrupt sizes instead of aborting.
export ASAN_OPTIONS="allocator_may_return_null=1:${ASAN_OPTIONS:-}"
set +e
# shellcheck disable=SC2086
"$bin" -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 -max_len=65536 \
  -print_final_stats=1 -artifact_prefix="$crashes/" ${LAOF_FUZZ_ARGS:-} \
  "$work/corpus" "$corpus" >"$work/log" 2>&1
status=$?
set -e
grep -v '^#[0-9]*.*\(NEW\|REDUCE\|pulse\)\|# Uses:\|^\[libprotobuf' "$work/log" | tail -n 60
echo "run-fuzz.sh: $(basename "$bin"): exit $status after ${secs} s; corpus grew to $(ls "$work/corpus" | wc -l) inputs"
exit "$status"
