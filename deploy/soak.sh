#!/usr/bin/env bash
# Soak under faults: trains jobs on a local pool (coordinator + N workers on loopback) while
# killing (-9) and restarting workers at random moments, and the coordinator once, then checks
# every job against an undisturbed run of the same spec.
#
#   deploy/soak.sh [--duration S] [--workers N] [--steps N] [--seed N] [--domain N]
#                  [--build DIR] [--keep]
#
# Defaults: 300 s, 3 workers, jobs of tests/service/jobs/tiny.textproto with steps=300, seed 1,
# domain 60. Everything runs on 127.0.0.1 (deploy/dds/loopback.xml) and every process it starts
# is stopped at the end. Per job it checks:
#   - the final parameters' SHA-256 equals the undisturbed run's (mismatches)
#   - every task (step * micro_shards + shard) has a "task" record in the job's journal (lost)
#   - no task is recorded twice by one coordinator incarnation (duplicated); tasks redone
#     after the coordinator restart (steps after its last checkpoint) are counted apart
# and prints one summary line:
#   soak: <s> s, faults <n> (worker kills <k>, coordinator kills <c>), jobs <done>/<submitted>,
#         mismatches <m>, lost tasks <l>, duplicated tasks <d>, redone after restart <r>
# Exit status 0 only when every job finished with no mismatch, no lost and no duplicated task.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
duration=300 workers=3 steps=300 seed=1 domain=60 build="" keep=0
while (($#)); do
  case "$1" in
    --duration) duration="$2"; shift 2 ;;
    --workers) workers="$2"; shift 2 ;;
    --steps) steps="$2"; shift 2 ;;
    --seed) seed="$2"; shift 2 ;;
    --domain) domain="$2"; shift 2 ;;
    --build) build="$2"; shift 2 ;;
    --keep) keep=1; shift ;;
    -h | --help) sed -n '2,22p' "$0"; exit 0 ;;
    *) echo "soak.sh: unknown option '$1'" >&2; exit 2 ;;
  esac
done
if [[ -z "$build" ]]; then
  for b in "$root/build/release" "$root/build" "$root/build-sec"; do
    [[ -x "$b/server/laof-coordinator" ]] && { build="$b"; break; }
  done
fi
for p in server/laof-coordinator workers/laof-worker client/laof; do
  [[ -x "$build/$p" ]] || { echo "soak.sh: $build/$p not built (use --build DIR)" >&2; exit 1; }
done
RANDOM=$seed
dir="$(mktemp -d /tmp/laof-soak.XXXXXX)"
ns="soak$$"
dds=(--dds-config "$here/dds/loopback.xml" --domain "$domain" --partition "$ns")
spec="$root/tests/service/jobs/tiny.textproto"
declare -A wpid=()
cpid=""
log() { echo "soak.sh: $*" >&2; }

start_coordinator() {
  "$build/server/laof-coordinator" --state "$dir/$1" "${dds[@]}" >>"$dir/coordinator-$1.log" 2>&1 &
  cpid=$!
}
start_worker() {
  "$build/workers/laof-worker" --name "w$1" --threads 1 "${dds[@]}" >>"$dir/w$1.log" 2>&1 &
  wpid[$1]=$!
}
stop_all() {
  local pids=("${wpid[@]}" $cpid)
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  for _ in $(seq 50); do
    local alive=0
    for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && alive=1; done
    ((alive == 0)) && break
    sleep 0.1
  done
  for p in "${pids[@]}"; do kill -KILL "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
  wpid=()
  cpid=""
}
cleanup() {
  stop_all
  if ((keep)); then log "logs and state kept in $dir"; else rm -rf "$dir"; fi
}
trap cleanup EXIT
trap 'exit 130' INT TERM

cli() { "$build/client/laof" "$@" "${dds[@]}"; }
field() {  # json key
  sed -n "s/.*\"$2\":\"\\{0,1\\}\\([^,\"}]*\\).*/\\1/p" <<<"$1" | head -n 1
}
submit() {  # prints the job id
  local out
  out="$(cli submit "$spec" "steps=$steps" --json --timeout 30)"
  field "$out" job
}
job_state() {
  local out
  out="$(cli status "$1" --json --timeout 5 2>/dev/null || true)"
  echo "$(field "$out" state) $(field "$out" step)"
}
job_sha() { field "$(cli results "$1" --json --timeout 10)" params_sha256; }

# Tasks of a journal: "lost duplicated redone" for a job of $steps steps and $shards shards.
check_journal() {  # journal shards
  # A coordinator incarnation ends where the task records go back to an earlier step (the
  # restarted coordinator resumes from its last checkpoint) or at a "state running" record.
  awk -v total=$((steps * $2)) -v shards="$2" '
    /^state running/ { inc++; top = -1 }
    /^task / { t = $3; s = int(t / shards)
               if (s < top) { inc++; top = -1 }
               if (s > top) top = s
               if (seen_in[inc, t]++) dup++; else if (t in ever) redo++
               ever[t] = 1 }
    END { lost = 0; for (i = 0; i < total; i++) if (!(i in ever)) lost++;
          printf "%d %d %d\n", lost, dup + 0, redo + 0 }' "$1"
}
shards="$(sed -n 's/.*micro_shards: *\([0-9]*\).*/\1/p' "$spec")"

# 1. The undisturbed run.
start_coordinator ref
for i in $(seq 1 "$workers"); do start_worker "$i"; done
t0=$(date +%s)
ref_job="$(submit)"
[[ -n "$ref_job" ]] || { log "reference submission failed"; exit 1; }
while :; do
  read -r st step <<<"$(job_state "$ref_job")"
  [[ "$st" == done ]] && break
  [[ "$st" == failed || "$st" == cancelled ]] && { log "reference job $st"; exit 1; }
  (($(date +%s) - t0 > 600)) && { log "reference job did not finish in 600 s"; exit 1; }
  sleep 0.5
done
ref_sha="$(job_sha "$ref_job")"
ref_s=$(($(date +%s) - t0))
log "undisturbed: job $ref_job, $steps steps in ${ref_s} s, sha256 $ref_sha"
stop_all

# 2. The same job again and again under faults, until the duration is spent.
start_coordinator soak
for i in $(seq 1 "$workers"); do start_worker "$i"; done
start=$(date +%s)
worker_kills=0 coord_kills=0 submitted=0 completed=0 mismatches=0 lost=0 dup=0 redone=0 failed=0
# The coordinator is killed once, at a random moment of the first job.
coord_kill_at=$((start + 2 + RANDOM % (ref_s > 4 ? ref_s - 2 : 2)))
declare -A restart_at=()
while (($(date +%s) - start < duration)); do
  job="$(submit)"
  [[ -n "$job" ]] || { log "submission failed"; failed=$((failed + 1)); break; }
  submitted=$((submitted + 1))
  job_start=$(date +%s)
  while :; do
    now=$(date +%s)
    # Faults: on every other poll (0.5-1 s) on average, kill a random running worker (keeping
    # one alive); restart it 0-3 s later.
    for i in "${!restart_at[@]}"; do
      if ((now >= restart_at[$i])); then start_worker "$i"; unset "restart_at[$i]"; fi
    done
    if ((coord_kills == 0 && now >= coord_kill_at)); then
      kill -KILL "$cpid" 2>/dev/null || true
      wait "$cpid" 2>/dev/null || true
      coord_kills=1
      log "killed the coordinator during $job"
      sleep 1
      start_coordinator soak
    elif ((RANDOM % 2 == 0)); then
      live=()
      for i in "${!wpid[@]}"; do [[ -z "${restart_at[$i]:-}" ]] && live+=("$i"); done
      # Keep at least one worker alive so jobs make progress.
      if ((${#live[@]} > 1)); then
        i=${live[RANDOM % ${#live[@]}]}
        kill -KILL "${wpid[$i]}" 2>/dev/null || true
        wait "${wpid[$i]}" 2>/dev/null || true
        worker_kills=$((worker_kills + 1))
        restart_at[$i]=$((now + RANDOM % 4))
      fi
    fi
    read -r st step <<<"$(job_state "$job")"
    [[ "$st" == done || "$st" == failed || "$st" == cancelled ]] && break
    if ((now - job_start > 10 * ref_s + 120)); then st=timeout; break; fi
    sleep "0.$((5 + RANDOM % 5))"
  done
  if [[ "$st" != done ]]; then
    log "job $job ended $st"
    failed=$((failed + 1))
    continue
  fi
  completed=$((completed + 1))
  sha="$(job_sha "$job")"
  [[ "$sha" == "$ref_sha" ]] || { mismatches=$((mismatches + 1)); log "job $job: sha256 $sha, expected $ref_sha"; }
  read -r l d r <<<"$(check_journal "$dir/soak/jobs/$job/journal.log" "$shards")"
  lost=$((lost + l)) dup=$((dup + d)) redone=$((redone + r))
  log "job $job done in $(($(date +%s) - job_start)) s: sha256 $([[ $sha == "$ref_sha" ]] && echo ok || echo MISMATCH), lost $l, duplicated $d, redone $r; faults so far $((worker_kills + coord_kills))"
done
elapsed=$(($(date +%s) - start))
echo "soak: ${elapsed} s, faults $((worker_kills + coord_kills)) (worker kills $worker_kills, coordinator kills $coord_kills), jobs $completed/$submitted, mismatches $mismatches, lost tasks $lost, duplicated tasks $dup, redone after restart $redone, failed jobs $failed"
((mismatches == 0 && lost == 0 && dup == 0 && failed == 0 && completed > 0))
