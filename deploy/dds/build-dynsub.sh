#!/usr/bin/env bash
# Builds Cyclone DDS's `dynsub` example (package cyclonedds-doc) into OUT_DIR:
#   deploy/dds/build-dynsub.sh [OUT_DIR]      (default /tmp/laof-dynsub)
# dynsub knows nothing of laof: it discovers a topic's type (XTypes type lookup) and prints
# every sample as JSON-like text. Debian ships the example gzipped under
# /usr/share/doc/cyclonedds-dev/examples/dynsub, and its CMakeLists.txt also builds a
# `variouspub` whose sources the package lacks, so it is compiled here directly.
set -euo pipefail
out="${1:-/tmp/laof-dynsub}"
src=/usr/share/doc/cyclonedds-dev/examples/dynsub/dynsub.c.gz
if [[ ! -f $src ]]; then
  echo "build-dynsub: $src not found; install it with: apt-get install cyclonedds-doc" >&2
  exit 1
fi
mkdir -p "$out"
gzip -dc "$src" >"$out/dynsub.c"
cc -O2 -o "$out/dynsub" "$out/dynsub.c" -lddsc
echo "$out/dynsub"
