#!/usr/bin/env bash
# Installs dependencies, builds the `release` preset and runs `laof demo` with this script's
# arguments.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

bash deploy/install-deps.sh

cmake --preset release
cmake --build --preset release -j2

exec ./build/release/client/laof demo "$@"
