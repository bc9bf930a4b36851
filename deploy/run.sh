#!/usr/bin/env bash
# Quick start, the main job: installs what knitd needs, builds it, and runs the
# local pipeline as far as it exists today on the bundled example, leaving the
# results in out/ (or the folder given as the first argument).
#
# Today the pipeline runs from a mesh to its knit graph (issue 3, in
# progress) and, separately, validates knitout: the bundled sleeve mesh
# becomes out/knitgraph.json with out/remesh.json (stage times, quality,
# property checks), and the bundled program is validated for the
# SWG091N2-like machine with its statistics written beside it. Tracing,
# scheduling (issues 4-5) and the service (issue 6) will join them.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-$root/out}
"$root/deploy/install-deps.sh"
"$root/deploy/build.sh"
mkdir -p "$out"
knitctl="$root/build/bin/knitctl"
"$knitctl" remesh "$root/examples/sleeve.obj" --size 150 -o "$out/knitgraph.json" --traced "$out/traced.st" --json \
  | tee "$out/remesh.json"
cp "$root/examples/tube.k" "$out/program.k"
"$knitctl" validate "$out/program.k" --machine swg091n2 | tee "$out/validate.txt"
"$knitctl" validate "$out/program.k" --machine swg091n2 --json >"$out/validate.json"
"$knitctl" stats "$out/program.k" --machine swg091n2 | tee "$out/stats.txt"
"$knitctl" stats "$out/program.k" --machine swg091n2 --json >"$out/stats.json"
echo "run: results in $out"
