#!/bin/bash
# The paper's Table 2 layout from reproduce.sh's per-task tables: one row per method, one
# column pair per task (held-out probe accuracy mean +- std, normalised return), plus the
# average gain over LAPO as the paper reports it ("Avg. Impr.", here in accuracy points x 100).
#   deploy/experiments/table2.sh [DIR (default runs/repro)] [TABLE (default table2)]
# Reads DIR/<task>/<TABLE>.md for fish chase leap heist; a missing task is left out.
set -euo pipefail
dir=${1:-runs/repro}
name=${2:-table2}
files=()
for t in fish chase leap heist; do
  [ -f "$dir/$t/$name.md" ] && files+=("$dir/$t/$name.md")
done
[ ${#files[@]} -gt 0 ] || { echo "table2.sh: no $dir/<task>/$name.md" >&2; exit 1; }
# Rows of reproduce.sh's table: | method | ratio | mean +- std | per seed | fit | chance |
# ret +- std | wall | seeds |; field 4 is "mean +- std", field 8 "ret +- std", field 10 seeds.
awk -F'|' '
  FNR == 1 { t = FILENAME; sub(/\/[^\/]*$/, "", t); sub(/.*\//, "", t); tasks[++nt] = t }
  $2 ~ /^ [a-z_]+ $/ && $2 != " method " && index($4, "+-") {
    m = $2; gsub(/ /, "", m)
    if (!(m in seen)) { seen[m] = 1; order[++nm] = m }
    split($4, a, "[+]-"); split($8, r, "[+]-"); s = $10; gsub(/^ +| +$/, "", s)
    acc[m, t] = a[1] + 0; sd[m, t] = a[2] + 0; ret[m, t] = r[1]; n[m, t] = split(s, q, " ")
  }
  END {
    hdr = "| method |"; sep = "|---|"
    for (i = 1; i <= nt; i++) { hdr = hdr " " tasks[i] " acc. | " tasks[i] " return |"; sep = sep "---|---|" }
    print hdr " avg. gain over lapo (acc. x 100) |"; print sep "---|"
    for (j = 1; j <= nm; j++) {
      m = order[j]; line = "| " m " |"; g = 0; k = 0
      for (i = 1; i <= nt; i++) {
        t = tasks[i]
        if ((m, t) in acc) {
          line = line sprintf(" %.3f +- %.3f (%d) | %.3f |", acc[m, t], sd[m, t], n[m, t], ret[m, t])
          if (("lapo", t) in acc) { g += acc[m, t] - acc["lapo", t]; k++ }
        } else line = line " | |"
      }
      print line (k ? sprintf(" %+.1f |", 100 * g / k) : " |")
    }
    print ""; print "(n): seeds finished. Accuracy: held-out probe on the IDM latent; return: normalised."
  }' "${files[@]}"
