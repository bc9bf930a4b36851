#!/usr/bin/env bash
# The service load benchmark: starts knitd on a fresh database in DIR
# (default a temporary directory; use a real disk, fsync matters), then
#  1. without workers (the queue and storage path only): CLIENTS clients
#     submit a small mesh for SECONDS; submits/s, SubmitJob p50/p99;
#  2. on a second database, with 2 in-process workers designing four real
#     orders (the sleeve at 300-330 mm):
#     GetJob paced at 200 requests/s; p50/p99;
# and prints the server's resident memory after each. JSON lines on stdout.
#   bench/service_bench.sh [BIN_DIR] [DIR] [CLIENTS] [SECONDS]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${1:-$root/build/bin}
dir=${2:-$(mktemp -d /tmp/knitd-bench.XXXXXX)}
clients=${3:-16}
seconds=${4:-5}
mkdir -p "$dir"
rm -rf "$dir/b.db"*
key=$("$bin/knitd" keys create --role storefront --db "$dir/b.db" 2>/dev/null)
start() {
  db=$1
  shift
  "$bin/knitd" --db "$dir/$db" --grpc 127.0.0.1:0 --http 127.0.0.1:0 --rate 0 "$@" >"$dir/out" 2>>"$dir/log" &
  pid=$!
  for _ in $(seq 100); do grep -q grpc_port "$dir/out" 2>/dev/null && break; sleep 0.1; done
  grpc=127.0.0.1:$(sed -n 's/.*grpc_port=\([0-9]*\).*/\1/p' "$dir/out")
  http=127.0.0.1:$(sed -n 's/.*http_port=\([0-9]*\).*/\1/p' "$dir/out")
}
start b.db --workers -1
"$bin/service_bench" --server "$grpc" --http "$http" --key "$key" --clients "$clients" --seconds "$seconds" --phase submit
kill "$pid"; wait "$pid" || true
rm -rf "$dir/b2.db"*
key=$("$bin/knitd" keys create --role storefront --db "$dir/b2.db" 2>/dev/null)
start b2.db --workers 2
for s in 300 310 320 330; do
  "$bin/knitctl" submit "$root/examples/sleeve.obj" --size $s --server "$grpc" --key "$key" >/dev/null
done
sleep 1
"$bin/service_bench" --server "$grpc" --http "$http" --key "$key" --seconds "$seconds" --get-rps 200 --phase get
busy=$(curl -s "http://$http/metrics" | sed -n 's/^knitd_workers_busy //p')
echo "{\"bench\":\"note\",\"workers_busy_after_get_phase\":${busy:-0}}"
kill "$pid"; wait "$pid" || true
