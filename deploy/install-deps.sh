#!/usr/bin/env bash
# Installs every Debian package knitd needs to build, test and run.
# Idempotent and non-interactive: packages already present are skipped,
# and a dpkg lock held by another apt run is waited for, not failed on.
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build ccache pkg-config python3
  libeigen3-dev libspectra-dev libopenmesh-dev
  libsqlite3-dev libssl-dev openssl curl
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler
  libboost-dev libboost-system-dev
  libspdlog-dev libfmt-dev
  nlohmann-json3-dev libcli11-dev
  libcairo2-dev libtinygltf-dev libpng-dev
  libxml2-dev librsvg2-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  clang libclang-rt-14-dev
  chromium
)
# node and npm build the web page (web/: npm ci, three.js vendored) and run the
# browser test; a machine that has them (say from NodeSource) keeps its own.
if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then
  PACKAGES+=(nodejs npm)
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi

echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
# Lock::Timeout makes apt wait for another dpkg/apt process instead of failing.
APT_OPTS=(-y -q --no-install-recommends -o DPkg::Lock::Timeout=600 -o Acquire::Retries=3)
for attempt in 1 2 3; do
  if $SUDO apt-get "${APT_OPTS[@]}" update -o DPkg::Lock::Timeout=600 \
     && $SUDO apt-get "${APT_OPTS[@]}" install "${missing[@]}"; then
    echo "install-deps: done"
    exit 0
  fi
  echo "install-deps: attempt $attempt failed; retrying in 10 s" >&2
  sleep 10
done
echo "install-deps: could not install: ${missing[*]}" >&2
exit 1
