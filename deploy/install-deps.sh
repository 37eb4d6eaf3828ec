#!/usr/bin/env bash
# Installs every Debian 12 package laof needs to build, test and run.
#
# Idempotent: when all packages are already installed it does not touch apt at all, so reruns
# take well under a second. Otherwise it runs `apt-get update` once and installs only what is
# missing. Needs root (uses sudo only when not root and sudo exists). The only network it uses
# is the configured Debian archive.
set -euo pipefail

PACKAGES=(
  # toolchain
  build-essential cmake ninja-build pkg-config git clang-format
  # compute
  libeigen3-dev
  libopencv-dev libopencv-contrib-dev
  # the ONNX format's protobuf schema (compute/features: the project writes its own small encoders)
  libonnx-dev
  libprotobuf-dev protobuf-compiler
  libspdlog-dev libfmt-dev
  libhdf5-dev
  nlohmann-json3-dev
  # command-line options (client, coordinator, worker)
  libcli11-dev
  # tests and benchmarks
  libgtest-dev libgmock-dev libbenchmark-dev
  python3
  # DDS service
  cyclonedds-dev cyclonedds-tools libddsc0debian
  libssl-dev openssl
  iproute2
  # fuzzing (tests/fuzz: clang's libFuzzer, ASan, UBSan) and DDS Security (deploy/security)
  clang libclang-rt-dev
)

die() {
  echo "install-deps.sh: ERROR: $*" >&2
  exit 1
}

is_installed() {
  # "install ok installed" is the only status that means the package is fully installed.
  [[ "$(dpkg-query -W -f='${Status}' "$1" 2>/dev/null || true)" == "install ok installed" ]]
}

command -v dpkg-query >/dev/null 2>&1 || die "dpkg-query not found: this script is for Debian 12"

missing=()
for pkg in "${PACKAGES[@]}"; do
  is_installed "$pkg" || missing+=("$pkg")
done

if ((${#missing[@]} == 0)); then
  echo "install-deps.sh: all ${#PACKAGES[@]} packages already installed"
  exit 0
fi

echo "install-deps.sh: missing packages: ${missing[*]}"

SUDO=()
if [[ "$(id -u)" -ne 0 ]]; then
  if command -v sudo >/dev/null 2>&1; then
    SUDO=(sudo)
  else
    die "not root and sudo is not available; rerun as root to install: ${missing[*]}"
  fi
fi

export DEBIAN_FRONTEND=noninteractive
"${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update \
  || die "apt-get update failed (is the Debian archive reachable?)"
"${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
  "${missing[@]}" \
  || die "apt-get install failed for: ${missing[*]}"

still_missing=()
for pkg in "${missing[@]}"; do
  is_installed "$pkg" || still_missing+=("$pkg")
done
((${#still_missing[@]} == 0)) || die "packages still not installed: ${still_missing[*]}"

echo "install-deps.sh: installed ${#missing[@]} packages"
