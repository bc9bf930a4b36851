#!/usr/bin/env bash
# Quick start, the main job: installs what knitd needs, builds it, starts the
# knitd service on a local SQLite file (out/knitd.db, loopback only), submits
# the bundled mesh examples/sleeve.obj with knitctl, waits with progress, and
# leaves the results in out/ (or the folder given as the first argument):
#   program.k     the proven knitout program for the SWG091N2-like machine
#   report.json   its statistics (passes, transfers, machine time, yarn length)
#   design.json   the design's sizes, quality and property checks
#   asm.json, knitgraph.json, traced.st   the stitch mesh, knit graph, traced yarn
#   yarn.obj      the yarn geometry in 3D (OBJ polylines)
#   pattern.svg, pattern.png, timeline.svg, yarn.glb   the previews (stitch
#                 pattern in three views, needle-bed timeline, yarn in 3D)
#   validate.txt, stats.txt   knitctl validate/stats of program.k
#   knitd.log     the server's log
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
out=${1:-$root/out}
"$root/deploy/install-deps.sh"
"$root/deploy/build.sh"
mkdir -p "$out"
bin="$root/build/bin"
db="$out/knitd.db"
key=$("$bin/knitd" keys create --role storefront --name quickstart --db "$db" 2>/dev/null)
"$bin/knitd" --db "$db" --grpc 127.0.0.1:0 --http 127.0.0.1:0 >"$out/knitd.ports" 2>"$out/knitd.log" &
pid=$!
trap 'kill $pid 2>/dev/null || true' EXIT
for _ in $(seq 100); do grep -q grpc_port "$out/knitd.ports" 2>/dev/null && break; sleep 0.1; done
port=$(sed -n 's/.*grpc_port=\([0-9]*\).*/\1/p' "$out/knitd.ports")
echo "run: knitd serving on 127.0.0.1:$port (database $db)"
"$bin/knitctl" submit "$root/examples/sleeve.obj" --size 150 --wait -o "$out" \
  --server "127.0.0.1:$port" --key "$key" --customer-ref quickstart
"$bin/knitctl" validate "$out/program.k" --machine swg091n2 | tee "$out/validate.txt"
"$bin/knitctl" stats "$out/program.k" --machine swg091n2 | tee "$out/stats.txt"
kill -TERM $pid
wait $pid || true
trap - EXIT
echo "run: results in $out"
