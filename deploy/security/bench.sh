#!/usr/bin/env bash
# The cost of DDS Security: `laof bench service` (step time, aggregation share, parameter-sync
# MB/s with 1 and 2 workers) without security and with authentication, access control and
# encryption (make-pki.sh --bench; --sign-only: signed, not encrypted), one after the other in
# the same run, on loopback.
#   deploy/security/bench.sh [--build DIR] [--steps N] [--sign-only] [--repeat N]
# (--repeat alternates plain and secure N times: the machine's noise shows in the spread).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$(dirname "$here")")"
build="" steps=15 sign=() repeat=1
while (($#)); do
  case "$1" in
    --build) build="$2"; shift 2 ;;
    --steps) steps="$2"; shift 2 ;;
    --sign-only) sign=(--sign-only); shift ;;
    --repeat) repeat="$2"; shift 2 ;;
    *) sed -n '2,6p' "$0"; exit 2 ;;
  esac
done
if [[ -z "$build" ]]; then
  for b in "$root/build/release" "$root/build" "$root/build-sec"; do
    [[ -x "$b/client/laof" ]] && { build="$b"; break; }
  done
fi
pki="$(mktemp -d /tmp/laof-bench-pki.XXXXXX)"
trap 'rm -rf "$pki"' EXIT
bash "$here/make-pki.sh" --out "$pki" --bench "${sign[@]}" >/dev/null
for ((r = 0; r < repeat; r++)); do for mode in plain secure; do
  cfg="$root/deploy/dds/loopback.xml"
  label=$mode
  [[ $mode == secure ]] && cfg="$pki/bench.xml" && label="secure${sign[*]:+ sign-only}"
  "$build/client/laof" bench service --steps "$steps" --dds-config "$cfg" --domain 228 2>/dev/null |
    sed "s/^{/{\"security\":\"$label\",/"
done; done
