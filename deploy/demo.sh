#!/usr/bin/env bash
# Installs dependencies, builds what the demo runs from the `release` preset (the `laof` CLI,
# the coordinator and the worker: 33 compile steps, most of them unity batches of up to 8
# files, LAOF_UNITY; the tests and fuzzers are built by deploy/test.sh) and runs `laof demo`
# with this script's arguments.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

bash deploy/install-deps.sh

cmake --preset release
cmake --build --preset release -j2 --target laof laof-coordinator laof-worker

exec ./build/release/client/laof demo "$@"
