#!/bin/bash
# The paper's tables at our scale (issue 7): for one task, generate the 16 px dataset with the
# task's default distractors, extract DIS flow with the task's colour mask once, train every
# (method, action ratio, seed) with `laof train` (all three stages), and print a markdown table
# of mean +- std over seeds: held-out probe accuracy (probe MSE for the continuous `reach`) and
# normalised return (success rate for `reach`), with the wall time per run.
#
#   deploy/experiments/reproduce.sh --task fish|chase|leap|heist|reach
#       [--methods "lapo como como_flow laof laom_action laof_action"] [--seeds "1 2 3"]
#       [--ratios "0.01 0.02 ..."] [--jobs 2] [--laof BIN] [--out DIR] [--table NAME]
#       [--episodes N] [--data DIR] [--gen-args "..."] [--flow-args "..."] [--tag T]
#       [--table-only] [--smoke] [--size 16|32] [key=value ...]
#
# Specs: one per task and size, deploy/jobs/<task><size>.textproto (--size 16, the default, or
#   32), the method set by model.method=<method>; a method "<m>-pool" (fish-table.sh) is <m>
#   with the pooled flow target, model.flow_pool=1. At 32 px frames are stored at 32 px and
#   rendered at 64 (--obs-size 32 --render-scale 2 --store-render), so the flow is computed on
#   the renders and resized (issue 19: at 16 px the agent's motion is below the pixel grid). Method `supervised` is the ceiling (the IDM trained on every true
#   action); every run probes its random-init IDM first (the floor), and the table prints both.
#   key=value overrides go to every run.
# --ratios: the action-ratio sweep; each ratio becomes action_ratio=R (the labelled share for
#   *_action in stage 1 and for every method's stage-3 decoder). Without it, the spec's ratio.
#   Ratio 0 is an error for *_action in `laof train`; those cells are skipped and reported
#   (the 0 % point of the paper's Fig. 6 is LAPO / LAOF, which use no labels in stage 1).
# Runs go to DIR/<method>-r<ratio>[-<tag>]-s<seed>/ and run side by side (--jobs), each on one
#   thread (results do not depend on the thread count). A run with a summary.textproto is
#   skipped (resume), but only if it was made with the same arguments (DIR/<run>.args); a
#   different override set needs another --out or a --tag.
# The table goes to stdout and DIR/<table>.md (default "table"); rows use the finished seeds
#   only and list them, so a partial sweep still prints what it has. Exit status 1 if a run
#   failed (the others still run). Under the table: the paired per-seed differences
#   laof - lapo, como_flow - como, laof_action - laom_action for the methods run. A seed whose
#   codebook collapsed (summary codebook_collapsed_at: one latent over every scored window) is
#   marked "(collapsed)" in the per-seed column.
# --smoke: a tiny end-to-end check (8 short episodes, 20 steps, one seed; ~3-10 s) for CI.
# LAOF_REPO: the checkout whose deploy/jobs specs to use (set when running a copy of this file,
#   as paper-tables.sh does).
set -euo pipefail
here=${LAOF_REPO:-$(cd "$(dirname "$0")/../.." && pwd)}
task=""
methods="lapo como como_flow laof laom_action laof_action"
methods_set=0
seeds="1 2 3"
ratios=""
jobs=2
laof="$here/build/release/client/laof"
out=""
table=table
episodes=""
data=""
gen_args=""
flow_args=""
tag=""
table_only=0
smoke=0
overrides=()
size=16
while [ $# -gt 0 ]; do
  case "$1" in
    --task) task=$2; shift 2 ;;
    --methods) methods=$2; methods_set=1; shift 2 ;;
    --seeds) seeds=$2; shift 2 ;;
    --ratios) ratios=$2; shift 2 ;;
    --jobs) jobs=$2; shift 2 ;;
    --laof) laof=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --table) table=$2; shift 2 ;;
    --episodes) episodes=$2; shift 2 ;;
    --data) data=$2; shift 2 ;;
    --gen-args) gen_args=$2; shift 2 ;;
    --flow-args) flow_args=$2; shift 2 ;;
    --tag) tag=$2; shift 2 ;;
    --table-only) table_only=1; shift ;;
    --smoke) smoke=1; shift ;;
    --size) size=$2; shift 2 ;;
    -h|--help) awk 'NR > 1 && /^set -euo/ { exit } NR > 1' "$0"; exit 0 ;;
    *=*) overrides+=("$1"); shift ;;
    *) echo "reproduce.sh: unknown argument '$1' (--help)" >&2; exit 2 ;;
  esac
done
if [ $smoke = 1 ]; then
  # Small enough for CI (~30 s on 2 cores): 8 episodes of at most 40 steps, 20 training steps,
  # a 64-window probe, 10 distillation / decoder steps and 2 short rollouts.
  task=${task:-fish}
  [ -n "$out" ] || out=$(mktemp -d "${TMPDIR:-/tmp}/laof-repro-smoke.XXXXXX")
  episodes=${episodes:-8}
  gen_args="--max-steps 40 --levels 2 $gen_args"
  seeds="1"
  [ $methods_set = 1 ] || methods="lapo laof laof_action"
  overrides=(steps=20 probe.every=0 probe.steps=20 probe.samples=64 distill.steps=10
             decoder.steps=10 decoder.episodes=2 decoder.max_episode_steps=20 "${overrides[@]}")
fi
case "$size" in
  16) size_args="--obs-size 16" ;;
  32) size_args="--obs-size 32 --render-scale 2 --store-render" ;;
  *) echo "reproduce.sh: --size 16|32 (got '$size')" >&2; exit 2 ;;
esac
case "$task" in
  # Episodes per task: ~35-42 k frames each. leap and reach episodes are short (~52 and ~60
  # frames), so 120 of them would leave fewer test windows than the probe's 2,048.
  fish|chase|heist) : "${episodes:=120}" ;;
  leap) : "${episodes:=800}" ;;
  reach) : "${episodes:=700}" ;;
  *) echo "reproduce.sh: --task fish|chase|leap|heist|reach (got '$task')" >&2; exit 2 ;;
esac
continuous=0
[ "$task" = reach ] && continuous=1
out=${out:-runs/repro/$task}
data=${data:-$out/${task}${size}}
mkdir -p "$out"
[ $table_only = 1 ] || [ -x "$laof" ] || { echo "reproduce.sh: no laof binary at $laof (--laof)" >&2; exit 2; }
spec_of() {  # method -> the spec file (one per task and size, every method)
  echo "$here/deploy/jobs/${task}${size}.textproto"
}
method_args() {  # method -> the overrides that select it
  case "$1" in
    *-pool) echo "model.method=${1%-pool} model.flow_pool=1 name=${task}${size}-$1" ;;
    *) echo "model.method=$1" ;;
  esac
}
for m in $methods; do
  [ -f "$(spec_of "$m")" ] || { echo "reproduce.sh: no spec $(spec_of "$m")" >&2; exit 2; }
done
t_start=$(date +%s)

# The data, once per output folder: generation, then flow (resumable: `flow extract` skips
# finished files), each step marked done so that an interrupted run picks up where it stopped.
if [ $table_only = 0 ] && [ ! -f "$data/.flow-done" ]; then
  if [ ! -f "$data/.generated" ]; then
    # shellcheck disable=SC2086  # gen_args are separate options on purpose
    "$laof" dataset generate --env "$task" --episodes "$episodes" --seed 1 $size_args \
      --threads 2 --out "$data" --overwrite $gen_args
    touch "$data/.generated"
  fi
  # Flow with the task's defaults: DIS medium, the task's agent colour mask and flow sigma.
  # shellcheck disable=SC2086
  "$laof" flow extract "$data" --threads 2 $flow_args
  "$laof" dataset info "$data" > "$data/info.txt"
  touch "$data/.flow-done"
fi

# The spec's action ratio (the run name carries it, so the sweep's 1 % point is the default run).
spec_ratio() {  # method (supervised: every label, the ceiling)
  if [ "$1" = supervised ]; then echo 1; return; fi
  awk '$1 == "action_ratio:" { print $2 }' "$(spec_of "$1")"
}
ratios_of() {  # method -> the ratios this invocation runs for it
  if [ -n "$ratios" ]; then echo "$ratios"; else spec_ratio "$1"; fi
}
run_name() {  # method ratio seed
  echo "$1-r$2${tag:+-$tag}-s$3"
}
skip_cell() {  # method ratio -> true if `laof train` would refuse the cell
  case "$1" in *_action) awk -v r="$2" 'BEGIN { exit !(r + 0 == 0) }' ;; *) return 1 ;; esac
}
run_one() {  # method ratio seed
  local dir
  dir="$out/$(run_name "$1" "$2" "$3")"
  local args=("$(spec_of "$1")" "data.dataset_dir=$data" "seed=$3" "action_ratio=$2"
              $(method_args "$1") "${overrides[@]}")
  if [ -f "$dir/summary.textproto" ]; then
    if [ "$(cat "$dir.args" 2>/dev/null)" != "${args[*]}" ]; then
      echo "run $dir exists with other arguments ($dir.args); use another --out or --tag" >&2
      return 1
    fi
    return 0
  fi
  rm -rf "$dir"  # an unfinished run: start it again (stage 1 is not resumable here)
  printf '%s' "${args[*]}" > "$dir.args"
  local t0
  t0=$(date +%s)
  "$laof" train "${args[@]}" --threads 1 --quiet --out "$dir" > "$dir.log" 2>&1 ||
    { echo "run $1 ratio $2 seed $3 failed, see $dir.log" >&2; return 1; }
  echo "done: $1 ratio $2 seed $3 ($(( $(date +%s) - t0 )) s)"
}
fail=0
launched=0
if [ $table_only = 0 ]; then
  pids=()
  for m in $methods; do
    for r in $(ratios_of "$m"); do
      if skip_cell "$m" "$r"; then
        echo "skip: $m at action ratio 0 (no labels for the action head; the 0 % point is lapo/laof)"
        continue
      fi
      for s in $seeds; do
        [ -f "$out/$(run_name "$m" "$r" "$s")/summary.textproto" ] || launched=$((launched + 1))
        run_one "$m" "$r" "$s" &
        pids+=($!)
        while [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do sleep 1; done
      done
    done
  done
  for p in "${pids[@]}"; do wait "$p" || fail=1; done
fi

# The table: one row per (method, ratio), over the seeds that finished.
field() {  # file name default -> last value of "name: v" outside the floor block (the last
  # probe is the final one). Text-format protobuf leaves out fields equal to 0, so a missing
  # field is the default.
  awk -v k="$2:" -v d="$3" 'BEGIN { v = d } /^floor \{/ { skip = 1 } skip && /^\}/ { skip = 0; next }
                            !skip && $1 == k { v = $2 } END { print v }' "$1"
}
floor_field() {  # file name -> the floor's (random-init IDM) held_out
  awk '/^floor \{/ { f = 1 } f && $1 == "held_out:" { print $2; exit }' "$1"
}
rollout_field() {  # file name -> the rollout's value, 0 if left out, nan if no rollouts ran
  if grep -q '^rollout {' "$1"; then field "$1" "$2" 0; else echo nan; fi
}
if [ $continuous = 1 ]; then
  probe_head="probe held-out MSE (mean +- std)" fit_head="floor MSE" ret_head="success rate"
else
  probe_head="probe held-out acc. (mean +- std)" fit_head="floor acc." ret_head="normalised return"
fi
{
  echo "| method | action ratio | $probe_head | per seed | $fit_head | authors' protocol | chance | distinct latents | $ret_head (mean +- std) | wall s / run | seeds |"
  echo "|---|---|---|---|---|---|---|---|---|---|---|"
  for m in $methods; do
    for r in $(ratios_of "$m"); do
      if skip_cell "$m" "$r"; then
        echo "| $m | $r | not allowed (no labels) | | | | | | | | |"
        continue
      fi
      vals="" fits="" ch="" ret="" wall="" auth="" codes="" coll="" done_seeds=""
      for s in $seeds; do
        f="$out/$(run_name "$m" "$r" "$s")/summary.textproto"
        [ -f "$f" ] || continue
        done_seeds+="$s "
        vals+="$(field "$f" held_out 0) "
        fits+="$(floor_field "$f") "
        auth+="$(field "$f" authors 0) "
        codes+="$(field "$f" distinct_latents 0) "
        coll+="$(field "$f" codebook_collapsed_at 0) "
        ch+="$(field "$f" chance 0) "
        if [ $continuous = 1 ]; then ret+="$(rollout_field "$f" success_rate) "
        else ret+="$(rollout_field "$f" normalised_return) "; fi
        wall+="$(field "$f" wall_seconds 0) "
      done
      if [ -z "$done_seeds" ]; then
        echo "| $m | $r | no finished run | | | | | | | | |"
        continue
      fi
      awk -v m="$m" -v rr="$r" -v a="$vals" -v f="$fits" -v c="$ch" -v r="$ret" -v w="$wall" \
          -v s="$done_seeds" -v cont="$continuous" -v au="$auth" -v dl="$codes" -v co="$coll" '
        function stats(str, out,   n, i, x, mu, v, k) {
          n = split(str, x, " "); k = 0; mu = 0
          for (i = 1; i <= n; i++) if (x[i] != "" && x[i] != "nan") { mu += x[i]; k++ }
          if (k == 0) { out["mean"] = "nan"; out["std"] = "nan"; return }
          mu /= k; v = 0
          for (i = 1; i <= n; i++) if (x[i] != "" && x[i] != "nan") v += (x[i] - mu) ^ 2
          out["mean"] = mu; out["std"] = (k > 1 ? sqrt(v / (k - 1)) : 0)
        }
        function num(x, fmt) { return x == "nan" ? "n/a" : sprintf(fmt, x) }
        BEGIN {
          stats(a, A); stats(f, F); stats(c, C); stats(r, R); stats(w, W); stats(au, U); stats(dl, L)
          pf = cont ? "%.4f" : "%.3f"
          n = split(a, x, " "); split(co, cx, " "); per = ""
          for (i = 1; i <= n; i++)
            per = per (i > 1 ? " / " : "") sprintf(pf, x[i]) (cx[i] > 0 ? " (collapsed)" : "")
          printf "| %s | %s | %s +- %s | %s | %s | %s | %s | %s | %s +- %s | %.0f | %s |\n", m, rr,
                 num(A["mean"], pf), num(A["std"], pf), per, num(F["mean"], pf),
                 num(U["mean"], pf), cont ? "-" : num(C["mean"], "%.3f"),
                 m == "supervised" ? "-" : num(L["mean"], "%.0f"), num(R["mean"], "%.3f"),
                 num(R["std"], "%.3f"), W["mean"], s
        }'
    done
  done
  # Floor and ceiling on the same test windows: the random-init IDM (every run's step-0 probe,
  # averaged) and the supervised IDM. Under 0.15 of headroom the methods cannot be compared.
  floors="" ceils=""
  for m in $methods; do
    for r in $(ratios_of "$m"); do
      for s in $seeds; do
        f="$out/$(run_name "$m" "$r" "$s")/summary.textproto"
        [ -f "$f" ] || continue
        floors+="$(floor_field "$f") "
        [ "$m" = supervised ] && ceils+="$(field "$f" held_out 0) "
      done
    done
  done
  echo
  awk -v fl="$floors" -v ce="$ceils" -v cont="$continuous" 'function mean(str,   n, i, x, k, mu) {
      n = split(str, x, " "); k = 0; mu = 0
      for (i = 1; i <= n; i++) if (x[i] != "") { mu += x[i]; k++ }
      return k ? mu / k : "nan"
    }
    BEGIN {
      f = mean(fl); c = mean(ce); pf = cont ? "%.4f" : "%.3f"
      if (f == "nan") exit
      if (c == "nan") { printf "- floor (random-init IDM) " pf "; no ceiling run (method supervised)\n", f; exit }
      h = cont ? f - c : c - f
      printf "- floor (random-init IDM) " pf ", ceiling (supervised IDM) " pf ": headroom " pf "%s\n",
             f, c, h, (!cont && h < 0.15) ? " -- NO HEADROOM: this table compares nothing" : ""
    }'
  # Paired differences: seeds share the common networks' initialisation and the data order, so
  # "with flow - without" per seed says more than two overlapping mean +- std.
  echo
  for pair in "lapo laof" "como como_flow" "laom_action laof_action"; do
    read -r base flow <<< "$pair"
    case " $methods " in *" $base "*) ;; *) continue ;; esac
    case " $methods " in *" $flow "*) ;; *) continue ;; esac
    for r in $(ratios_of "$flow"); do
      skip_cell "$flow" "$r" && continue
      diffs=""
      for s in $seeds; do
        a="$out/$(run_name "$base" "$r" "$s")/summary.textproto"
        b="$out/$(run_name "$flow" "$r" "$s")/summary.textproto"
        if [ ! -f "$a" ] || [ ! -f "$b" ]; then continue; fi
        diffs+="$(field "$b" held_out 0),$(field "$a" held_out 0) "
      done
      [ -n "$diffs" ] || continue
      awk -v d="$diffs" -v a="$base" -v b="$flow" -v r="$r" -v cont="$continuous" 'BEGIN {
        n = split(d, x, " "); sum = 0; ahead = 0; per = ""
        for (i = 1; i <= n; i++) {
          split(x[i], v, ","); e = v[1] - v[2]; sum += e
          if ((cont && e < 0) || (!cont && e > 0)) ahead++
          per = per (i > 1 ? " / " : "") sprintf(cont ? "%+.4f" : "%+.3f", e)
        }
        printf "- paired %s - %s (ratio %s, probe %s): %s, mean %s; %s better on %d of %d seeds\n",
               b, a, r, cont ? "MSE, lower is better" : "accuracy", per,
               sprintf(cont ? "%+.4f" : "%+.3f", sum / n), b, ahead, n
      }'
    done
  done
  echo
  bin_id=$( [ -f "$laof" ] && sha256sum "$laof" | cut -c1-12 || echo none)
  # The episodes the data holds (a --data directory need not have the task's default count).
  if [ -f "$data/dataset.json" ]; then
    episodes=$(python3 -c "import json, sys; m = json.load(open(sys.argv[1])); print(sum(len(f['trajectories']) for f in m['files']))" "$data/dataset.json" 2>/dev/null || echo "$episodes")
  fi
  echo "task $task, data $data ($episodes episodes), laof $laof (sha256 $bin_id...); this invocation: $launched runs" \
       "launched, $(( $(date +%s) - t_start )) s wall, jobs $jobs, $(nproc) cores, $(date -u +%FT%TZ)"
} | tee "$out/$table.md"
# The smoke check also fails when a row has no number (a run that wrote no summary).
if [ $smoke = 1 ] && grep -q "no finished run" "$out/$table.md"; then fail=1; fi
exit $fail
