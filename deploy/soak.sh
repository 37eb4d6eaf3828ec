#!/usr/bin/env bash
# Soak under faults: trains jobs on a local pool (coordinator + N workers on loopback) while
# injecting faults at random moments, then checks every job against an undisturbed run of the
# same spec. The faults (--faults, a comma-separated subset; default all):
#   kill      kill -9 a random worker (keeping one healthy) on every other status poll on
#             average; it is restarted 0-3 s later
#   coord     kill -9 the coordinator once, at a random moment of the first job, and restart it
#   flood     laof_rogue flood (tests/security/rogue.cpp) for 2-4 s against the running job:
#             malformed and oversized samples of every type the coordinator reads; every 8-25 s
#   stop      SIGSTOP a random worker for 1-3 s longer than the worker timeout (the coordinator
#             loses it and reassigns its tasks), then SIGCONT it; every 10-30 s
#   drop      restart a random worker with LAOF_TEST_FAULT=no_params --params-timeout 0.5 (it
#             drops every assignment and reports it) for 4-9 s, then restart it normally; every
#             10-30 s
#   dispatch  the coordinator runs with LAOF_TEST_COORDINATOR_FAULT=fail_send:N
#             (server/coordinator/test_faults.h): every N-th assignment it sends fails
# Kill, stop and drop only pick a healthy worker (running, not stopped, not dropping) and
# always leave one healthy worker.
#
#   deploy/soak.sh [--duration S] [--workers N] [--steps N] [--seed N] [--domain N]
#                  [--worker-timeout S] [--fail-send-every N] [--faults LIST] [--build DIR]
#                  [--set KEY=VALUE]... [--keep]
#
# --set adds an override to every job, the undisturbed one too (e.g. --set reduce_ranges=3:
# the sharded reduction, whose killed or stopped range owners roll the job back to its last
# checkpoint, tiny.textproto's checkpoint_every 5).
#
# Defaults: 300 s, 3 workers, jobs of tests/service/jobs/tiny.textproto with steps=300, seed 1,
# domain 60, the coordinator's worker timeout (5 s), fail_send:257. Everything runs on
# 127.0.0.1 (deploy/dds/loopback.xml) and every process it starts is stopped at the end. Per
# job it checks:
#   - the final parameters' SHA-256 equals the undisturbed run's (mismatches)
#   - every step 1..steps has a "step" record in the job's journal (lost)
#   - no step is recorded twice by one coordinator incarnation (duplicated); steps redone
#     after the coordinator restart (steps after its last checkpoint) or after a rollback (a
#     lost range owner of --set reduce_ranges=R, journalled as "rollback <step>") are counted
#     apart
# and it counts processes that exited without being killed (unexpected exits; they are
# restarted). It prints one summary line:
#   soak: <s> s, faults <n> (worker kills <k>, coordinator kills <c>, floods <f>, worker
#         stops <p>, dropping workers <q> (assignments dropped <a>), dispatch failures <d>),
#         jobs <done>/<submitted>, mismatches <m>, lost steps <l>, duplicated steps <u>,
#         redone after restart <r>, failed jobs <j>, unexpected exits <e>
# Exit status 0 only when every job finished with no mismatch, no lost and no duplicated step,
# no process exited unexpectedly, and every fault kind asked for happened at least once.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
duration=300 workers=3 steps=300 seed=1 domain=60 build="" keep=0 sets=()
worker_timeout=5 fail_send=257 faults="kill,coord,flood,stop,drop,dispatch"
while (($#)); do
  case "$1" in
    --duration) duration="$2"; shift 2 ;;
    --workers) workers="$2"; shift 2 ;;
    --steps) steps="$2"; shift 2 ;;
    --seed) seed="$2"; shift 2 ;;
    --domain) domain="$2"; shift 2 ;;
    --worker-timeout) worker_timeout="$2"; shift 2 ;;
    --fail-send-every) fail_send="$2"; shift 2 ;;
    --faults) faults="$2"; shift 2 ;;
    --build) build="$2"; shift 2 ;;
    --keep) keep=1; shift ;;
    --set) sets+=("$2"); shift 2 ;;
    -h | --help) sed -n '2,43p' "$0"; exit 0 ;;
    *) echo "soak.sh: unknown option '$1'" >&2; exit 2 ;;
  esac
done
declare -A want=()
for f in ${faults//,/ }; do
  case "$f" in
    kill | coord | flood | stop | drop | dispatch) want[$f]=1 ;;
    *) echo "soak.sh: unknown fault '$f' (kill, coord, flood, stop, drop, dispatch)" >&2; exit 2 ;;
  esac
done
[[ "$worker_timeout" =~ ^[1-9][0-9]*$ ]] || { echo "soak.sh: --worker-timeout takes whole seconds" >&2; exit 2; }
[[ "$fail_send" =~ ^[1-9][0-9]*$ ]] || { echo "soak.sh: --fail-send-every takes a positive integer" >&2; exit 2; }
if [[ -z "$build" ]]; then
  for b in "$root/build/release" "$root/build" "$root/build-sec"; do
    [[ -x "$b/server/laof-coordinator" ]] && { build="$b"; break; }
  done
fi
for p in server/laof-coordinator workers/laof-worker client/laof tests/security/laof_rogue; do
  [[ -x "$build/$p" ]] || { echo "soak.sh: $build/$p not built (use --build DIR)" >&2; exit 1; }
done
RANDOM=$seed
dir="$(mktemp -d /tmp/laof-soak.XXXXXX)"
ns="soak$$"
dds=(--dds-config "$here/dds/loopback.xml" --domain "$domain" --partition "$ns")
spec="$root/tests/service/jobs/tiny.textproto"
declare -A wpid=()
cpid="" rpid=""
log() { echo "soak.sh: $*" >&2; }

start_coordinator() {  # state [fault env]
  local fenv=()
  [[ -n "${2:-}" ]] && fenv=("LAOF_TEST_COORDINATOR_FAULT=$2")
  env "${fenv[@]}" "$build/server/laof-coordinator" --state "$dir/$1" "${dds[@]}" \
    --worker-timeout "$worker_timeout" >>"$dir/coordinator-$1.log" 2>&1 &
  cpid=$!
}
start_worker() {  # index [no_params]
  local fenv=() extra=()
  if [[ "${2:-}" == no_params ]]; then
    fenv=(LAOF_TEST_FAULT=no_params)
    extra=(--params-timeout 0.5)
  fi
  env "${fenv[@]}" "$build/workers/laof-worker" --name "w$1" --threads 1 "${dds[@]}" \
    "${extra[@]}" >>"$dir/w$1.log" 2>&1 &
  wpid[$1]=$!
}
stop_all() {
  local pids=("${wpid[@]}" $cpid $rpid)
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; kill -CONT "$p" 2>/dev/null || true; done
  for _ in $(seq 50); do
    local alive=0
    for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && alive=1; done
    ((alive == 0)) && break
    sleep 0.1
  done
  for p in "${pids[@]}"; do kill -KILL "$p" 2>/dev/null || true; done
  wait 2>/dev/null || true
  wpid=()
  cpid="" rpid=""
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
  out="$(cli submit "$spec" "steps=$steps" "${sets[@]}" --json --timeout 30)"
  field "$out" job
}
job_state() {
  local out
  out="$(cli status "$1" --json --timeout 5 2>/dev/null || true)"
  echo "$(field "$out" state) $(field "$out" step)"
}
job_sha() { field "$(cli results "$1" --json --timeout 10)" params_sha256; }

# Steps of a training job's journal: "lost duplicated redone" for a job of $steps steps. Each
# coordinator incarnation that runs the job starts with a "state running" record (a restarted
# coordinator resumes from the last checkpoint and redoes the steps after it); every completed
# step is one "step <steps done> <loss>" record (the coordinator journals no per-shard records
# for training steps).
check_journal() {  # journal
  awk -v total="$steps" '
    /^state running/ || /^rollback / { inc++ }
    /^step / { s = $2 + 0
               if (seen_in[inc, s]++) dup++; else if (s in ever) redo++
               ever[s] = 1 }
    END { lost = 0; for (i = 1; i <= total; i++) if (!(i in ever)) lost++;
          printf "%d %d %d\n", lost, dup + 0, redo + 0 }' "$1"
}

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
coord_fault=""
[[ -n "${want[dispatch]:-}" ]] && coord_fault="fail_send:$fail_send"
start_coordinator soak "$coord_fault"
for i in $(seq 1 "$workers"); do start_worker "$i"; done
start=$(date +%s)
worker_kills=0 coord_kills=0 floods=0 stops=0 drops=0 unexpected=0
submitted=0 completed=0 mismatches=0 lost=0 dup=0 redone=0 failed=0
# The coordinator is killed once, at a random moment of the first job.
coord_kill_at=$((start + 2 + RANDOM % (ref_s > 4 ? ref_s - 2 : 2)))
next_flood=$((start + 3 + RANDOM % 8)) next_stop=$((start + 3 + RANDOM % 8))
next_drop=$((start + 3 + RANDOM % 8))
declare -A restart_at=() cont_at=() normal_at=()
# Sets `picked` to a random healthy worker (running, not being restarted, stopped or dropping
# assignments) when more than one is healthy, so that one always stays healthy; else to "".
# (No subshell: it draws from the seeded $RANDOM.)
pick_worker() {
  local i h=()
  for i in "${!wpid[@]}"; do
    [[ -z "${restart_at[$i]:-}${cont_at[$i]:-}${normal_at[$i]:-}" ]] && h+=("$i")
  done
  picked=""
  ((${#h[@]} > 1)) && picked="${h[RANDOM % ${#h[@]}]}"
  return 0
}
kill_worker() {  # index
  kill -KILL "${wpid[$1]}" 2>/dev/null || true
  wait "${wpid[$1]}" 2>/dev/null || true
}
while (($(date +%s) - start < duration)); do
  job="$(submit)"
  [[ -n "$job" ]] || { log "submission failed"; failed=$((failed + 1)); break; }
  submitted=$((submitted + 1))
  job_start=$(date +%s)
  while :; do
    now=$(date +%s)
    # Processes that ended without being killed are counted and started again.
    if ! kill -0 "$cpid" 2>/dev/null; then
      wait "$cpid" 2>/dev/null || true
      unexpected=$((unexpected + 1))
      log "the coordinator exited unexpectedly during $job; restarting it"
      start_coordinator soak "$coord_fault"
    fi
    for i in "${!wpid[@]}"; do
      [[ -n "${restart_at[$i]:-}" ]] && continue
      if ! kill -0 "${wpid[$i]}" 2>/dev/null; then
        wait "${wpid[$i]}" 2>/dev/null || true
        unexpected=$((unexpected + 1))
        log "worker w$i exited unexpectedly during $job; restarting it"
        unset "cont_at[$i]" "normal_at[$i]"
        start_worker "$i"
      fi
    done
    # Faults that end: restarts after a kill, SIGCONT after a stop, a normal restart after
    # dropping assignments, the end of a flood.
    for i in "${!restart_at[@]}"; do
      if ((now >= restart_at[$i])); then start_worker "$i"; unset "restart_at[$i]"; fi
    done
    for i in "${!cont_at[@]}"; do
      if ((now >= cont_at[$i])); then kill -CONT "${wpid[$i]}" 2>/dev/null || true; unset "cont_at[$i]"; fi
    done
    for i in "${!normal_at[@]}"; do
      if ((now >= normal_at[$i])); then kill_worker "$i"; start_worker "$i"; unset "normal_at[$i]"; fi
    done
    if [[ -n "$rpid" ]] && ! kill -0 "$rpid" 2>/dev/null; then
      wait "$rpid" 2>/dev/null || true
      rpid=""
    fi
    # New faults: the coordinator kill, then one of flood, stop and drop when it is due, else
    # a worker kill on every other poll on average.
    if [[ -n "${want[coord]:-}" ]] && ((coord_kills == 0 && now >= coord_kill_at)); then
      kill -KILL "$cpid" 2>/dev/null || true
      wait "$cpid" 2>/dev/null || true
      coord_kills=1
      log "killed the coordinator during $job"
      sleep 1
      start_coordinator soak "$coord_fault"
    elif [[ -n "${want[flood]:-}" && -z "$rpid" ]] && ((now >= next_flood)); then
      "$build/tests/security/laof_rogue" flood "$((2 + RANDOM % 3))" "$job" "${dds[@]}" \
        >>"$dir/rogue.log" 2>&1 &
      rpid=$!
      floods=$((floods + 1))
      next_flood=$((now + 8 + RANDOM % 18))
    elif [[ -n "${want[stop]:-}" ]] && ((now >= next_stop)) && pick_worker && [[ -n "$picked" ]]; then
      i=$picked
      kill -STOP "${wpid[$i]}" 2>/dev/null || true
      cont_at[$i]=$((now + worker_timeout + 1 + RANDOM % 3))
      stops=$((stops + 1))
      next_stop=$((now + 10 + RANDOM % 21))
    elif [[ -n "${want[drop]:-}" ]] && ((now >= next_drop)) && pick_worker && [[ -n "$picked" ]]; then
      i=$picked
      kill_worker "$i"
      start_worker "$i" no_params
      normal_at[$i]=$((now + 4 + RANDOM % 6))
      drops=$((drops + 1))
      next_drop=$((now + 10 + RANDOM % 21))
    elif [[ -n "${want[kill]:-}" ]] && ((RANDOM % 2 == 0)) && pick_worker && [[ -n "$picked" ]]; then
      i=$picked
      kill_worker "$i"
      worker_kills=$((worker_kills + 1))
      restart_at[$i]=$((now + RANDOM % 4))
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
  read -r l d r <<<"$(check_journal "$dir/soak/jobs/$job/journal.log")"
  lost=$((lost + l)) dup=$((dup + d)) redone=$((redone + r))
  log "job $job done in $(($(date +%s) - job_start)) s: sha256 $([[ $sha == "$ref_sha" ]] && echo ok || echo MISMATCH), lost $l, duplicated $d, redone $r"
done
elapsed=$(($(date +%s) - start))
# What the programs logged of the faults: assignments the dropping workers reported, and the
# coordinator's injected dispatch failures.
dropped="$(cat "$dir"/w*.log | grep -c 'assignment dropped: the parameters' || true)"
dispatch="$(grep -c 'injected dispatch failure' "$dir/coordinator-soak.log" || true)"
total=$((worker_kills + coord_kills + floods + stops + drops + dispatch))
echo "soak: ${elapsed} s, faults $total (worker kills $worker_kills, coordinator kills $coord_kills, floods $floods, worker stops $stops, dropping workers $drops (assignments dropped $dropped), dispatch failures $dispatch), jobs $completed/$submitted, mismatches $mismatches, lost steps $lost, duplicated steps $dup, redone after restart $redone, failed jobs $failed, unexpected exits $unexpected"
missing=""
declare -A count=([kill]=$worker_kills [coord]=$coord_kills [flood]=$floods [stop]=$stops [drop]=$dropped [dispatch]=$dispatch)
for f in "${!want[@]}"; do ((count[$f] > 0)) || missing+=" $f"; done
[[ -z "$missing" ]] || log "fault kinds that never happened:$missing"
((mismatches == 0 && lost == 0 && dup == 0 && failed == 0 && unexpected == 0 && completed > 0)) && [[ -z "$missing" ]]
