#!/usr/bin/env bash
# Quick start, the main job: installs what knitd needs, builds it, and runs the
# local pipeline as far as it exists today on the bundled example, leaving the
# results in out/ (or the folder given as the first argument).
#
# Today the pipeline is the knitout layer: the bundled program is validated
# for the SWG091N2-like machine and its statistics (passes, transfers, racks,
# yarn length, machine time) are written beside it. Mesh-to-program stages
# (issues 3-5) and the service (issue 6) will take this script over.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-$root/out}
"$root/deploy/install-deps.sh"
"$root/deploy/build.sh"
mkdir -p "$out"
knitctl="$root/build/bin/knitctl"
cp "$root/examples/tube.k" "$out/program.k"
"$knitctl" validate "$out/program.k" --machine swg091n2 | tee "$out/validate.txt"
"$knitctl" validate "$out/program.k" --machine swg091n2 --json >"$out/validate.json"
"$knitctl" stats "$out/program.k" --machine swg091n2 | tee "$out/stats.txt"
"$knitctl" stats "$out/program.k" --machine swg091n2 --json >"$out/stats.json"
echo "run: results in $out"
