#!/usr/bin/env bash
# Installs dependencies, builds the `release` preset and runs its tests. ctest's summary is the
# last thing printed. With LAOF_TEST_ASAN=1 it then also builds and tests the `asan` preset
# (ASan + UBSan), whose summary is then last. Stops at the first failure.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

bash deploy/install-deps.sh

cmake --preset release
cmake --build --preset release -j2

if [[ "${LAOF_TEST_ASAN:-0}" == "1" ]]; then
  ctest --preset release
  cmake --preset asan
  cmake --build --preset asan -j2
  exec ctest --preset asan
fi

exec ctest --preset release
