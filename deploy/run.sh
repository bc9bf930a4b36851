#!/usr/bin/env bash
# Quick start, the main job: installs what knitd needs, builds it, and runs the
# whole local pipeline on the bundled example, leaving the results in out/ (or
# the folder given as the first argument).
#
# The bundled sleeve mesh goes all the way with `knitctl run`: knit graph,
# traced yarn, augmented stitch mesh, a knitout program for the SWG091N2-like
# machine (proven by simulation before it is written), report.json and the
# previews (pattern.svg/png, timeline.svg, yarn.glb). The program is then
# validated again and its statistics written beside it. The service (issue 6)
# will put knitd and a job queue in front of the same pipeline.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-$root/out}
"$root/deploy/install-deps.sh"
"$root/deploy/build.sh"
mkdir -p "$out"
knitctl="$root/build/bin/knitctl"
"$knitctl" run "$root/examples/sleeve.obj" --size 150 --machine swg091n2 -o "$out"
"$knitctl" validate "$out/program.k" --machine swg091n2 | tee "$out/validate.txt"
"$knitctl" validate "$out/program.k" --machine swg091n2 --json >"$out/validate.json"
"$knitctl" stats "$out/program.k" --machine swg091n2 | tee "$out/stats.txt"
"$knitctl" stats "$out/program.k" --machine swg091n2 --json >"$out/stats.json"
echo "run: results in $out"
