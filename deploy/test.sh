#!/usr/bin/env bash
# Installs what knitd needs, builds it, and runs every test (unit, CLI and a
# short fuzzing run) with CTest.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
"$root/deploy/install-deps.sh"
"$root/deploy/build.sh"
cd "$root"
ctest --test-dir build --output-on-failure -j "${KNITD_JOBS:-$(nproc)}"
