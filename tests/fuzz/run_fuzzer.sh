#!/usr/bin/env bash
# Builds the libFuzzer targets with clang in their own folder and runs each
# briefly, seeded with the sample corpus. Usage:
#   run_fuzzer.sh BUILD_DIR SECONDS TARGET SEED_CORPUS_DIR...
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
build=$1; seconds=$2; target=$3; shift 3
command -v clang++ >/dev/null || { echo "run_fuzzer: clang++ not found (deploy/install-deps.sh installs it)" >&2; exit 1; }
cmake -S "$here/project" -B "$build" -G Ninja -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo >"$build.configure.log" 2>&1 \
  || { cat "$build.configure.log"; exit 1; }
cmake --build "$build" --target "$target" >"$build.build.log" 2>&1 || { tail -50 "$build.build.log"; exit 1; }
corpus="$build/corpus-$target"
# A fresh working corpus each run, so every run (here or in CI) starts from
# the committed seeds alone and behaves the same.
rm -rf "$corpus"
mkdir -p "$corpus"
# -max_len keeps single inputs small enough to mutate quickly; crashes abort the run.
"$build/$target" -max_total_time="$seconds" -max_len=16384 -rss_limit_mb=2048 -seed=1 \
  -print_final_stats=1 -artifact_prefix="$build/" "$corpus" "$@" 2>&1 | tail -25
exit "${PIPESTATUS[0]}"
