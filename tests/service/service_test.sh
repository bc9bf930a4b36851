#!/usr/bin/env bash
# The service with real processes on loopback: knitd, knitd-worker and
# knitctl, killed and restarted.
#   service_test.sh BIN_DIR EXAMPLES_DIR [TEST...]
# Tests: basic auth limits idempotency kill_server kill_worker cancel shop profiles http slow drain tls
# (default: all). Prints one line per check; exit 1 if any failed.
set -u
BIN=$1
EX=$2
shift 2
TESTS=${*:-"basic auth limits idempotency kill_server kill_worker cancel shop profiles http slow drain tls"}
KNITD=$BIN/knitd
WORKER=$BIN/knitd-worker
CTL=$BIN/knitctl
T=$(mktemp -d /tmp/knitd-service-test.XXXXXX)
FAILS=0
PIDS=()
cleanup() {
  for p in "${PIDS[@]}"; do kill -9 "$p" 2>/dev/null; done
  if [ "$FAILS" -eq 0 ]; then rm -rf "$T"; else echo "service_test: logs kept in $T"; fi
}
trap cleanup EXIT

ok() { echo "ok   $*"; }
bad() { echo "FAIL $*"; FAILS=$((FAILS + 1)); }
check() {  # check "what" command...
  local what=$1
  shift
  if "$@"; then ok "$what"; else bad "$what"; fi
}
sha() { sha256sum "$1" | cut -d' ' -f1; }
quiet() { "$@" >/dev/null 2>&1; }
not() { ! "$@"; }

# start_knitd DIR [flags...]: starts knitd on DIR/k.db, on the ports of an
# earlier start in DIR if there was one; sets KPID, GRPC, HTTP.
start_knitd() {
  local d=$1
  shift
  local gp=0 hp=0
  if [ -f "$d/ports" ]; then read -r gp hp <"$d/ports"; fi
  : >"$d/out"
  "$KNITD" --db "$d/k.db" --grpc 127.0.0.1:$gp --http 127.0.0.1:$hp --task-lease-ms 2000 "$@" >"$d/out" 2>>"$d/log" &
  KPID=$!
  PIDS+=("$KPID")
  for _ in $(seq 100); do
    if grep -q grpc_port "$d/out" 2>/dev/null; then break; fi
    sleep 0.1
  done
  gp=$(sed -n 's/.*grpc_port=\([0-9]*\).*/\1/p' "$d/out")
  hp=$(sed -n 's/.*http_port=\([0-9]*\).*/\1/p' "$d/out")
  if [ -z "$gp" ]; then echo "knitd did not start:"; tail -5 "$d/log"; return 1; fi
  echo "$gp $hp" >"$d/ports"
  GRPC=127.0.0.1:$gp
  HTTP=127.0.0.1:$hp
}

key() { "$KNITD" keys create --role "$2" --db "$1/k.db" 2>/dev/null; }

# wait_state DIR KEY JOB STATE SECONDS
wait_state() {
  local end=$((SECONDS + $5)) s
  while [ $SECONDS -lt $end ]; do
    s=$("$CTL" status "$3" --server "$GRPC" --key "$2" --json 2>/dev/null | python3 -c 'import json,sys; print(json.load(sys.stdin)["state"])' 2>/dev/null)
    if [ "$s" = "$4" ]; then return 0; fi
    case "$s" in failed|cancelled) [ "$4" != "$s" ] && return 1 ;; esac
    sleep 0.2
  done
  return 1
}

job_id() { python3 -c 'import json,sys; print(json.load(sys.stdin)["id"])'; }

# The local pipeline's program for a size, for comparing with the service's.
local_program() {
  if [ ! -f "$T/local-$1/program.k" ]; then
    "$CTL" run "$EX/sleeve.obj" --size "$1" -o "$T/local-$1" >/dev/null 2>&1
  fi
  sha "$T/local-$1/program.k"
}

# Counts a job's "state <name>" events (watch, cut off after a moment since
# ready is not terminal).
count_state_events() {  # KEY JOB STATE
  timeout 3 "$CTL" watch "$2" --server "$GRPC" --key "$1" --json 2>/dev/null |
    python3 -c 'import json,sys
n=0
for l in sys.stdin:
    e=json.loads(l)
    if e.get("kind")=="state" and e.get("state")==sys.argv[1]: n+=1
print(n)' "$3"
}

t_basic() {
  local d=$T/basic
  mkdir -p "$d"
  local sk
  sk=$(key "$d" storefront)
  start_knitd "$d" --workers 1 || return
  check "basic: gRPC health says SERVING" quiet "$CTL" health --server "$GRPC"
  if [ -x "$BIN/reflection_probe" ]; then
    check "basic: server reflection lists knitd.v1.JobService and the health service" quiet "$BIN/reflection_probe" "$GRPC"
  fi
  "$CTL" submit "$EX/sleeve.obj" --size 150 --wait -o "$d/got" --server "$GRPC" --key "$sk" --customer-ref order-1 >"$d/submit.txt" 2>&1
  check "basic: submit --wait -o exits 0" [ $? -eq 0 ]
  { [ -s "$d/got/program.k" ] && [ -s "$d/got/asm.json" ] && [ -s "$d/got/report.json" ]; }; check "basic: program.k, asm.json, report.json downloaded" [ $? -eq 0 ]
  check "basic: the service's program.k equals knitctl run's" [ "$(sha "$d/got/program.k")" = "$(local_program 150)" ]
  check "basic: the service's asm.json equals knitctl run's" [ "$(sha "$d/got/asm.json")" = "$(sha "$T/local-150/asm.json")" ]
  "$CTL" quote 1 --server "$GRPC" --key "$sk" --json >"$d/quote.json" 2>&1
  check "basic: quote gives yarn and machine time" grep -q '"machine_seconds"' "$d/quote.json"
  "$CTL" quote 1 --machine kniterate --server "$GRPC" --key "$sk" >/dev/null 2>"$d/err"
  check "basic: a quote for another machine queues its compile" grep -q "a compile for kniterate is queued" "$d/err"
  local end=$((SECONDS + 60))
  until "$CTL" quote 1 --machine kniterate --server "$GRPC" --key "$sk" --json >"$d/quote-k.json" 2>/dev/null || [ $SECONDS -gt $end ]; do sleep 0.3; done
  check "basic: ... and then answers for it" grep -q '"machine":"kniterate"' "$d/quote-k.json"
  # The same mesh and parameters again: the design is reused.
  "$CTL" submit "$EX/sleeve.obj" --size 150 --wait --server "$GRPC" --key "$sk" >/dev/null 2>&1
  check "basic: an identical second order reuses the design" grep -q "reused an identical design" "$d/log"
  "$CTL" list --server "$GRPC" --key "$sk" --json >"$d/list.json"
  check "basic: list shows both jobs" [ "$(python3 -c 'import json; print(len(json.load(open("'"$d/list.json"'"))["jobs"]))')" = 2 ]
  kill "$KPID"; wait "$KPID" 2>/dev/null
}

t_auth() {
  local d=$T/auth
  mkdir -p "$d"
  local a b shop
  a=$(key "$d" storefront)
  b=$(key "$d" storefront)
  shop=$(key "$d" shop)
  start_knitd "$d" --workers 0 || return
  local id
  id=$("$CTL" submit "$EX/sleeve.obj" --size 150 --server "$GRPC" --key "$a" --json | job_id)
  "$CTL" status "$id" --server "$GRPC" --key "$b" >/dev/null 2>"$d/err"
  check "auth: another storefront's job is NOT_FOUND (exit 5)" [ $? -eq 5 ]
  check "auth: ... with the message saying so" grep -q NOT_FOUND "$d/err"
  "$CTL" submit "$EX/sleeve.obj" --server "$GRPC" --key "$shop" >/dev/null 2>"$d/err"
  { [ $? -eq 4 ] && grep -q PERMISSION_DENIED "$d/err"; }; check "auth: a shop key cannot submit (PERMISSION_DENIED, exit 4)" [ $? -eq 0 ]
  "$CTL" status "$id" --server "$GRPC" --key "" >/dev/null 2>"$d/err"
  check "auth: no key is UNAUTHENTICATED" grep -q UNAUTHENTICATED "$d/err"
  "$CTL" status "$id" --server "$GRPC" --key knitd_0000 >/dev/null 2>"$d/err"
  check "auth: an unknown key is UNAUTHENTICATED" grep -q UNAUTHENTICATED "$d/err"
  local kid
  kid=$("$KNITD" keys list --db "$d/k.db" | awk -v p="${a:0:12}" '$3==p {print $1}')
  "$KNITD" keys revoke "$kid" --db "$d/k.db" 2>/dev/null
  "$CTL" status "$id" --server "$GRPC" --key "$a" >/dev/null 2>"$d/err"
  check "auth: a revoked key is refused (PERMISSION_DENIED)" grep -q "revoked" "$d/err"
  curl -s -o /dev/null -w '%{http_code}' -H "authorization: Bearer $b" "http://$HTTP/v1/jobs/$id" >"$d/code"
  check "auth: HTTP: another storefront's job is 404" [ "$(cat "$d/code")" = 404 ]
  kill "$KPID"; wait "$KPID" 2>/dev/null
  # Keys over the API (admin only).
  local adm newk
  adm=$(key "$d" admin)
  start_knitd "$d" --workers 0 || return
  newk=$("$CTL" keys create --role storefront --name web2 --server "$GRPC" --key "$adm" 2>/dev/null)
  check "auth: knitctl keys create (admin) makes a working key" quiet "$CTL" list --server "$GRPC" --key "$newk"
  "$CTL" keys create --role admin --server "$GRPC" --key "$b" >/dev/null 2>"$d/err"
  check "auth: a storefront cannot create keys" grep -q PERMISSION_DENIED "$d/err"
  kid=$("$CTL" keys list --server "$GRPC" --key "$adm" | awk '$4=="web2" {print $1}')
  "$CTL" keys revoke "$kid" --server "$GRPC" --key "$adm" >/dev/null
  "$CTL" list --server "$GRPC" --key "$newk" >/dev/null 2>"$d/err"
  check "auth: knitctl keys revoke refuses the key at once" grep -q revoked "$d/err"
  kill "$KPID"; wait "$KPID" 2>/dev/null
  # Requests per second per key: 2/s with a burst of 4.
  start_knitd "$d" --workers 0 --rate 2 || return
  local codes=""
  for _ in $(seq 8); do
    "$CTL" status "$id" --server "$GRPC" --key "$b" >/dev/null 2>>"$d/rate.err"
    codes="$codes $?"
  done
  check "auth: over 2 requests/s a key gets RESOURCE_EXHAUSTED ($codes)" grep -q "RESOURCE_EXHAUSTED: rate limit" "$d/rate.err"
  kill "$KPID"; wait "$KPID" 2>/dev/null
}

t_limits() {
  local d=$T/limits
  mkdir -p "$d"
  local sk
  sk=$(key "$d" storefront)
  start_knitd "$d" --workers 1 --max-upload-bytes 1000000 --max-mesh-faces 500000 || return
  python3 -c '
import sys
with open(sys.argv[1],"w") as f:
    for i in range(150000): f.write("v %d 0 0\n" % i)
' "$d/big.obj"
  "$CTL" submit "$d/big.obj" --server "$GRPC" --key "$sk" >/dev/null 2>"$d/err"
  { [ $? -eq 6 ] && grep -q "RESOURCE_EXHAUSTED.*over the limit" "$d/err"; }; check "limits: an upload over the limit is RESOURCE_EXHAUSTED" [ $? -eq 0 ]
  head -c 5000 /dev/urandom >"$d/garbage.obj"
  "$CTL" submit "$d/garbage.obj" --server "$GRPC" --key "$sk" >/dev/null 2>"$d/err"
  { [ $? -eq 6 ] && grep -q "INVALID_ARGUMENT" "$d/err"; }; check "limits: garbage bytes are INVALID_ARGUMENT" [ $? -eq 0 ]
  printf 'v 0 0 0\nv 1 0 0\nv 0 nan 0\nf 1 2 3\n' >"$d/nan.obj"
  "$CTL" submit "$d/nan.obj" --server "$GRPC" --key "$sk" >/dev/null 2>"$d/err"
  check "limits: a NaN vertex is INVALID_ARGUMENT naming line and vertex" grep -q "nan.obj:3.*vertex 2 has a NaN" "$d/err"
  "$CTL" submit "$EX/sleeve.obj" --params '{"stitch_width": -1}' --server "$GRPC" --key "$sk" >/dev/null 2>"$d/err"
  check "limits: a bad parameter is INVALID_ARGUMENT naming it" grep -q "stitch_width" "$d/err"
  # Truncated uploads: an HTTP body shorter than its Content-Length, cut off.
  python3 - "$HTTP" "$sk" <<'EOF'
import socket, sys
host, port = sys.argv[1].split(":")
s = socket.create_connection((host, int(port)))
s.sendall(("POST /v1/jobs?file_name=t.obj HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer %s\r\n"
           "Content-Length: 100000\r\n\r\nv 0 0 0\nv 1 0" % sys.argv[2]).encode())
s.close()
EOF
  # ... and a gRPC upload killed mid-stream.
  python3 -c '
import sys
with open(sys.argv[1],"w") as f:
    f.write("v 0 0 0\n" * 100000)
' "$d/slow.obj"
  (timeout -s INT 0.05 "$CTL" submit "$d/slow.obj" --server "$GRPC" --key "$sk" >/dev/null 2>&1) 2>/dev/null
  sleep 0.5
  "$CTL" list --server "$GRPC" --key "$sk" --json >"$d/list.json"
  check "limits: no job was made by any rejected or truncated upload" [ "$(python3 -c 'import json; print(len(json.load(open("'"$d/list.json"'"))["jobs"]))')" = 0 ]
  "$CTL" submit "$EX/sleeve.obj" --size 150 --wait --server "$GRPC" --key "$sk" >/dev/null 2>&1
  check "limits: the server still serves a good order" [ $? -eq 0 ]
  kill "$KPID"; wait "$KPID" 2>/dev/null
}

t_idempotency() {
  local d=$T/idem
  mkdir -p "$d"
  local sk
  sk=$(key "$d" storefront)
  start_knitd "$d" --workers 0 || return
  local subs=()
  for i in $(seq 100); do
    "$CTL" submit "$EX/sleeve.obj" --size 150 --idempotency-key order-42 --server "$GRPC" --key "$sk" --json >"$d/s$i.json" 2>"$d/e$i" &
    subs+=($!)
  done
  wait "${subs[@]}"
  local ids
  ids=$(cat "$d"/s*.json | python3 -c 'import json,sys; print(" ".join(sorted({str(json.loads(l)["id"]) for l in sys.stdin if l.strip()})))')
  local n
  n=$(cat "$d"/s*.json | grep -c '"id"')
  check "idempotency: 100 concurrent submits all answered ($n)" [ "$n" = 100 ]
  check "idempotency: ... with one job ($ids)" [ "$ids" = 1 ]
  "$CTL" submit "$EX/sleeve.obj" --size 160 --idempotency-key order-42 --server "$GRPC" --key "$sk" >/dev/null 2>"$d/err"
  check "idempotency: the key reused for another order is ABORTED" grep -q ABORTED "$d/err"
  kill "$KPID"; wait "$KPID" 2>/dev/null
}

t_kill_server() {
  local d=$T/killsrv
  mkdir -p "$d"
  local sk
  sk=$(key "$d" storefront)
  start_knitd "$d" --workers 2 || return
  local j1 j2
  j1=$("$CTL" submit "$EX/sleeve.obj" --size 300 --server "$GRPC" --key "$sk" --json | job_id)
  j2=$("$CTL" submit "$EX/sleeve.obj" --size 240 --server "$GRPC" --key "$sk" --json | job_id)
  wait_state "$d" "$sk" "$j1" designing 30
  sleep 1
  kill -9 "$KPID"; wait "$KPID" 2>/dev/null
  ok "kill_server: knitd killed with -9 while job $j1 was designing"
  start_knitd "$d" --workers 2 || return
  check "kill_server: job $j1 becomes ready after the restart" wait_state "$d" "$sk" "$j1" ready 240
  check "kill_server: job $j2 becomes ready after the restart" wait_state "$d" "$sk" "$j2" ready 240
  "$CTL" get "$j1" --name program.k -o "$d/g1" --server "$GRPC" --key "$sk" >/dev/null
  "$CTL" get "$j2" --name program.k -o "$d/g2" --server "$GRPC" --key "$sk" >/dev/null
  check "kill_server: job $j1's program.k sha256 equals an uninterrupted run's" [ "$(sha "$d/g1/program.k")" = "$(local_program 300)" ]
  check "kill_server: job $j2's program.k sha256 equals an uninterrupted run's" [ "$(sha "$d/g2/program.k")" = "$(local_program 240)" ]
  check "kill_server: job $j1 reached ready exactly once" [ "$(count_state_events "$sk" "$j1" ready)" = 1 ]
  check "kill_server: job $j1 was designed exactly once" [ "$(count_state_events "$sk" "$j1" designed)" = 1 ]
  kill "$KPID"; wait "$KPID" 2>/dev/null
}

t_kill_worker() {
  local d=$T/killwrk
  mkdir -p "$d"
  local sk wk
  sk=$(key "$d" storefront)
  wk=$(key "$d" worker)
  start_knitd "$d" --workers -1 || return
  "$WORKER" --server "$GRPC" --key "$wk" --threads 1 --lease-ms 2000 --name w1 2>"$d/w1.log" &
  local w1=$!
  PIDS+=("$w1")
  local j
  j=$("$CTL" submit "$EX/sleeve.obj" --size 300 --server "$GRPC" --key "$sk" --json | job_id)
  wait_state "$d" "$sk" "$j" designing 30
  sleep 1
  kill -9 "$w1"; wait "$w1" 2>/dev/null
  ok "kill_worker: remote worker w1 killed with -9 mid-design"
  "$WORKER" --server "$GRPC" --key "$wk" --threads 1 --lease-ms 2000 --name w2 2>"$d/w2.log" &
  local w2=$!
  PIDS+=("$w2")
  check "kill_worker: the job becomes ready through worker w2" wait_state "$d" "$sk" "$j" ready 240
  timeout 3 "$CTL" watch "$j" --server "$GRPC" --key "$sk" --json >"$d/events.json" 2>/dev/null
  { grep -q "leased to 'remote:w1-0'" "$d/events.json" && grep -q "leased to 'remote:w2-0' (attempt 2" "$d/events.json"; }; check "kill_worker: the design lease went to w1, expired, then to w2" [ $? -eq 0 ]
  "$CTL" get "$j" --name program.k -o "$d/g" --server "$GRPC" --key "$sk" >/dev/null
  check "kill_worker: program.k sha256 equals an uninterrupted run's" [ "$(sha "$d/g/program.k")" = "$(local_program 300)" ]
  "$CTL" get "$j" --previews "$d/p" --server "$GRPC" --key "$sk" >/dev/null
  check "get --previews: the job's pattern, timeline and yarn previews download" \
    [ -s "$d/p/pattern.svg" -a -s "$d/p/pattern.png" -a -s "$d/p/timeline.svg" -a -s "$d/p/yarn.glb" -a ! -e "$d/p/program.k" ]
  kill "$w2"; wait "$w2" 2>/dev/null
  kill "$KPID"; wait "$KPID" 2>/dev/null
}

t_cancel() {
  local d=$T/cancel
  mkdir -p "$d"
  local sk
  sk=$(key "$d" storefront)
  start_knitd "$d" --workers 1 || return
  local j
  j=$("$CTL" submit "$EX/sleeve.obj" --size 500 --server "$GRPC" --key "$sk" --json | job_id)
  wait_state "$d" "$sk" "$j" designing 30
  sleep 1
  "$CTL" cancel "$j" --server "$GRPC" --key "$sk" >/dev/null
  check "cancel: the job is cancelled" wait_state "$d" "$sk" "$j" cancelled 5
  # Stages without progress calls (refine, the Laplacian, the time function)
  # finish their step first; remeshing stops at its next level.
  local end=$((SECONDS + 40))
  while [ $SECONDS -lt $end ] && ! grep -q "job cancelled; stopped" "$d/log"; do sleep 0.2; done
  check "cancel: the running design stopped (at its next progress call)" grep -q "job $j (attempt 1): job cancelled; stopped" "$d/log"
  "$CTL" submit "$EX/sleeve.obj" --size 150 --wait --server "$GRPC" --key "$sk" >/dev/null 2>&1
  check "cancel: the worker takes the next order" [ $? -eq 0 ]
  kill "$KPID"; wait "$KPID" 2>/dev/null
}

t_shop() {
  local d=$T/shop
  mkdir -p "$d"
  local sk shop
  sk=$(key "$d" storefront)
  shop=$(key "$d" shop)
  start_knitd "$d" --workers 1 || return
  local j m c
  j=$("$CTL" submit "$EX/sleeve.obj" --size 150 --server "$GRPC" --key "$sk" --json | job_id)
  wait_state "$d" "$sk" "$j" ready 60
  m=$("$CTL" shop register swg-1 --profile swg091n2 --server "$GRPC" --key "$shop" --json | job_id)
  "$CTL" shop poll --machine "$m" --server "$GRPC" --key "$shop" >"$d/poll"
  check "shop: poll lists the ready job" grep -q "^$j	ready	swg091n2" "$d/poll"
  c=$("$CTL" shop claim "$j" --machine "$m" --server "$GRPC" --key "$shop" --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["claim_id"])')
  check "shop: claimed" wait_state "$d" "$sk" "$j" claimed 2
  "$CTL" shop claim "$j" --machine "$m" --server "$GRPC" --key "$shop" >/dev/null 2>"$d/err"
  check "shop: a second claim is refused (FAILED_PRECONDITION)" grep -q FAILED_PRECONDITION "$d/err"
  "$CTL" get "$j" --name program.k -o "$d/g" --server "$GRPC" --key "$shop" >/dev/null
  check "shop: the shop downloads the program" [ -s "$d/g/program.k" ]
  "$CTL" shop renew "$c" --lease-ms 60000 --server "$GRPC" --key "$shop" >/dev/null
  check "shop: renew" [ $? -eq 0 ]
  "$CTL" shop report "$c" --status knitting --server "$GRPC" --key "$shop" >/dev/null
  check "shop: knitting -> fabricating" wait_state "$d" "$sk" "$j" fabricating 2
  "$CTL" shop report "$c" --status done --server "$GRPC" --key "$shop" >/dev/null
  check "shop: done" wait_state "$d" "$sk" "$j" done 2
  # A second order, compiled for swg091n2, wanted by a Kniterate: the claim
  # queues its compile for kniterate, and then the Kniterate can claim it.
  local j2 mk
  j2=$("$CTL" submit "$EX/sleeve.obj" --size 160 --server "$GRPC" --key "$sk" --json | job_id)
  wait_state "$d" "$sk" "$j2" ready 60
  mk=$("$CTL" shop register kn-1 --profile kniterate --server "$GRPC" --key "$shop" --json | job_id)
  "$CTL" shop poll --machine "$mk" --server "$GRPC" --key "$shop" >"$d/poll2"
  check "shop: a Kniterate's poll does not list a job ready for swg091n2" [ ! -s "$d/poll2" ]
  "$CTL" shop poll --machine "$mk" --all-machines --server "$GRPC" --key "$shop" >"$d/poll3"
  check "shop: ... with --all-machines it does, as needing a compile" grep -q "^$j2	ready	swg091n2	needs compile" "$d/poll3"
  "$CTL" shop claim "$j2" --machine "$mk" --server "$GRPC" --key "$shop" >/dev/null 2>"$d/err"
  check "shop: claiming it queues the compile for kniterate (FAILED_PRECONDITION)" grep -q "a compile for kniterate is queued" "$d/err"
  local end=$((SECONDS + 60))
  until "$CTL" shop poll --machine "$mk" --server "$GRPC" --key "$shop" | grep -q "^$j2	ready	kniterate" || [ $SECONDS -gt $end ]; do sleep 0.3; done
  "$CTL" shop claim "$j2" --machine "$mk" --server "$GRPC" --key "$shop" >/dev/null 2>"$d/err"
  check "shop: once compiled for kniterate the Kniterate claims it" [ $? -eq 0 ]
  "$CTL" get "$j2" --name program.k --machine kniterate -o "$d/k" --server "$GRPC" --key "$shop" >/dev/null
  check "shop: the Kniterate program is there" grep -q "Machine: *Kniterate" "$d/k/program.k"
  "$CTL" watch "$j" --server "$GRPC" --key "$sk" >"$d/watch" 2>&1
  { [ $? -eq 0 ] && grep -q "state    done" "$d/watch"; }; check "shop: watch of a finished job prints its history and exits 0" [ $? -eq 0 ]
  kill "$KPID"; wait "$KPID" 2>/dev/null
}

# A shop defines its own machine profile; workers that take only some task
# kinds; a job's progress in GetJob while it designs.
t_profiles() {
  local d=$T/profiles
  mkdir -p "$d"
  local sk shop wk
  sk=$(key "$d" storefront)
  shop=$(key "$d" shop)
  wk=$(key "$d" worker)
  start_knitd "$d" --workers -1 || return
  local defs
  defs=$(cd "$EX/.." && pwd)/data/machines
  python3 - "$defs/swg091n2.json" "$d" <<'PY'
import json, sys
p = json.load(open(sys.argv[1]))
p["name"] = "shop-swg-6c"
p["description"] = "our SWG with six carriers fitted"
p["carriers"] = [str(i) for i in range(1, 7)]
json.dump(p, open(sys.argv[2] + "/mine.json", "w"))
p["carriers"] = ["1", "2"]
json.dump(p, open(sys.argv[2] + "/clash.json", "w"))
p["name"] = "swg091n2"
json.dump(p, open(sys.argv[2] + "/builtin.json", "w"))
q = dict(p, name="typo", carrierz=["1"])
json.dump(q, open(sys.argv[2] + "/typo.json", "w"))
PY
  local m
  m=$("$CTL" shop register swg-a --profile-file "$d/mine.json" --server "$GRPC" --key "$shop" --json 2>"$d/err" | job_id)
  check "profiles: a shop registers a machine with its own profile" [ -n "$m" ]
  "$CTL" shop register swg-b --profile-file "$d/clash.json" --server "$GRPC" --key "$shop" >/dev/null 2>"$d/err"
  check "profiles: another definition under the same name is refused" grep -q "already defined differently" "$d/err"
  "$CTL" shop register swg-c --profile-file "$d/builtin.json" --server "$GRPC" --key "$shop" >/dev/null 2>"$d/err"
  check "profiles: a definition may not take a built-in name" grep -q "INVALID_ARGUMENT.*built-in" "$d/err"
  "$CTL" shop register swg-d --profile-file "$d/typo.json" --server "$GRPC" --key "$shop" >/dev/null 2>"$d/err"
  check "profiles: a bad definition is INVALID_ARGUMENT naming the key" grep -q "INVALID_ARGUMENT.*carrierz" "$d/err"
  "$CTL" shop register swg-e --profile shop-swg-6c --server "$GRPC" --key "$shop" >/dev/null 2>"$d/err"
  check "profiles: a second machine of the defined profile registers by name" [ $? -eq 0 ]
  "$CTL" submit "$EX/sleeve.obj" --size 150 --machine no-such --server "$GRPC" --key "$sk" >/dev/null 2>"$d/err"
  check "profiles: an order for an unknown profile is refused listing the known ones" grep -q "unknown machine profile 'no-such'.*shop-swg-6c" "$d/err"

  # A worker that only compiles: the order waits for a designer.
  "$WORKER" --server "$GRPC" --key "$wk" --threads 1 --kinds compile --name wc 2>"$d/wc.log" &
  local wc=$!
  PIDS+=("$wc")
  local j
  j=$("$CTL" submit "$EX/sleeve.obj" --size 500 --machine shop-swg-6c --server "$GRPC" --key "$sk" --json | job_id)
  sleep 2
  check "profiles: a compile-only worker leaves the design alone" wait_state "$d" "$sk" "$j" received 1
  "$WORKER" --server "$GRPC" --key "$wk" --threads 1 --kinds design --name wd 2>"$d/wd.log" &
  local wd=$!
  PIDS+=("$wd")
  wait_state "$d" "$sk" "$j" designing 30
  local seen="" end=$((SECONDS + 60))
  while [ $SECONDS -lt $end ] && [ -z "$seen" ]; do
    seen=$(curl -s -H "authorization: Bearer $sk" "http://$HTTP/v1/jobs/$j" |
      python3 -c 'import json,sys; j=json.load(sys.stdin); print(j["progress_stage"] if j["progress"] >= 0 else "")' 2>/dev/null)
    [ -n "$seen" ] || sleep 0.1
  done
  check "profiles: GET /v1/jobs/{id} shows the running stage's progress ($seen)" [ -n "$seen" ]
  seen="" end=$((SECONDS + 60))
  while [ $SECONDS -lt $end ] && [ -z "$seen" ]; do
    seen=$("$CTL" status "$j" --server "$GRPC" --key "$sk" --json |
      python3 -c 'import json,sys; j=json.load(sys.stdin); print(j["progress_message"] if j["progress"] >= 0 else "")' 2>/dev/null)
    [ -n "$seen" ] || sleep 0.1
  done
  check "profiles: gRPC GetJob (knitctl status) shows it too ($seen)" [ -n "$seen" ]
  check "profiles: the job is ready for the shop's profile" wait_state "$d" "$sk" "$j" ready 240
  timeout 3 "$CTL" watch "$j" --server "$GRPC" --key "$sk" --json >"$d/events.json" 2>/dev/null
  { grep -q "design task [0-9]* leased to 'remote:wd-0'" "$d/events.json" && grep -q "compile task [0-9]* leased to 'remote:wc-0'" "$d/events.json"; }
  check "profiles: the design went to the design worker, the compile to the compile worker" [ $? -eq 0 ]
  "$CTL" get "$j" --name program.k --machine shop-swg-6c -o "$d/g" --server "$GRPC" --key "$sk" >/dev/null
  check "profiles: the program names the shop's six carriers" grep -q "^;;Carriers: 1 2 3 4 5 6$" "$d/g/program.k"
  "$CTL" shop poll --machine "$m" --server "$GRPC" --key "$shop" >"$d/poll"
  check "profiles: the shop's machine polls the job" grep -q "^$j	ready	shop-swg-6c" "$d/poll"
  kill "$wc" "$wd"; wait "$wc" "$wd" 2>/dev/null
  kill "$KPID"; wait "$KPID" 2>/dev/null
}

t_http() {
  local d=$T/http
  mkdir -p "$d"
  local sk
  sk=$(key "$d" storefront)
  start_knitd "$d" --workers 1 || return
  check "http: /healthz" curl -sf "http://$HTTP/healthz" -o /dev/null
  curl -s -X POST -H "authorization: Bearer $sk" --data-binary @"$EX/sleeve.obj" \
    "http://$HTTP/v1/jobs?file_name=sleeve.obj&params=%7B%22size_mm%22%3A150%7D&customer_ref=web-7" >"$d/post.json"
  local j
  j=$(job_id <"$d/post.json")
  check "http: POST /v1/jobs accepted job $j" [ -n "$j" ]
  timeout 60 curl -s -N -H "authorization: Bearer $sk" "http://$HTTP/v1/jobs/$j/events" >"$d/sse.txt" &
  local sse=$!
  wait_state "$d" "$sk" "$j" ready 60
  curl -s -H "authorization: Bearer $sk" "http://$HTTP/v1/jobs/$j" >"$d/get.json"
  check "http: GET /v1/jobs/{id} is ready with its customer_ref" grep -q '"state":"ready".*"customer_ref":"web-7"' "$d/get.json"
  curl -s -H "authorization: Bearer $sk" "http://$HTTP/v1/jobs/$j/artifacts/program.k" -o "$d/program.k"
  check "http: GET artifacts/program.k equals knitctl run's" [ "$(sha "$d/program.k")" = "$(local_program 150)" ]
  sleep 0.5
  kill "$sse" 2>/dev/null
  { grep -q "event: state" "$d/sse.txt" && grep -q '"state":"ready"' "$d/sse.txt"; }; check "http: the SSE stream carried the state events" [ $? -eq 0 ]
  curl -s "http://$HTTP/metrics" >"$d/metrics"
  check "http: /metrics in Prometheus text" grep -q '^knitd_submits_total{result="created"} 1' "$d/metrics"
  check "http: DELETE /v1/jobs/{id} cancels" [ "$(curl -s -o /dev/null -w '%{http_code}' -X DELETE -H "authorization: Bearer $sk" "http://$HTTP/v1/jobs/$j")" = 200 ]
  kill "$KPID"; wait "$KPID" 2>/dev/null
}

# Slow or idle HTTP clients cannot hold the front: a connection cap answers
# 503 beyond it, and a request that does not arrive in time is cut off.
t_slow() {
  local d=$T/slow
  mkdir -p "$d"
  start_knitd "$d" --workers -1 --http-max-connections 3 --http-read-timeout-ms 1500 || return
  python3 - "$HTTP" >"$d/slow.txt" 2>&1 <<'PY' &
import socket, sys, time
host, port = sys.argv[1].rsplit(":", 1)
socks = []
for _ in range(3):
    s = socket.create_connection((host, int(port)))
    s.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\n")  # never finished
    socks.append(s)
print("open", flush=True)
time.sleep(4)
closed = 0
for s in socks:
    s.settimeout(1)
    try:
        closed += s.recv(100) == b""
    except OSError:
        closed += 1
print("closed", closed, flush=True)
PY
  local py=$!
  local end=$((SECONDS + 10))
  until grep -q open "$d/slow.txt" 2>/dev/null || [ $SECONDS -gt $end ]; do sleep 0.1; done
  sleep 0.3
  check "slow: with 3 stalled clients holding every connection, a fourth gets 503 at once" \
    [ "$(curl -s -m 2 -o /dev/null -w '%{http_code}' "http://$HTTP/healthz")" = 503 ]
  wait "$py"
  check "slow: the stalled clients are cut off after the read timeout" grep -q "closed 3" "$d/slow.txt"
  check "slow: then the front serves again" curl -sf -m 2 "http://$HTTP/healthz" -o /dev/null
  kill "$KPID"; wait "$KPID" 2>/dev/null
}

t_drain() {
  local d=$T/drain
  mkdir -p "$d"
  local sk
  sk=$(key "$d" storefront)
  start_knitd "$d" --workers 1 --drain-ms 1000 || return
  local j
  j=$("$CTL" submit "$EX/sleeve.obj" --size 500 --server "$GRPC" --key "$sk" --json | job_id)
  wait_state "$d" "$sk" "$j" designing 30
  local t0=$SECONDS
  kill -TERM "$KPID"
  wait "$KPID"
  local rc=$?
  { [ $rc -eq 0 ] && [ $((SECONDS - t0)) -le 5 ]; }; check "drain: SIGTERM exits 0 (rc $rc) within the drain time" [ $? -eq 0 ]
  check "drain: the running design was handed back" grep -q "handed back (worker stopping" "$d/log"
  start_knitd "$d" --workers 1 || return
  check "drain: after the restart the job is designed again" wait_state "$d" "$sk" "$j" designing 30
  kill -9 "$KPID"; wait "$KPID" 2>/dev/null
}

t_tls() {
  local d=$T/tls
  mkdir -p "$d"
  if ! command -v openssl >/dev/null; then echo "SKIP tls: no openssl command"; return; fi
  openssl req -x509 -newkey rsa:2048 -nodes -keyout "$d/key.pem" -out "$d/cert.pem" -days 2 -subj "/CN=localhost" \
    -addext "subjectAltName=IP:127.0.0.1,DNS:localhost" >/dev/null 2>&1
  local sk wk
  sk=$(key "$d" storefront)
  wk=$(key "$d" worker)
  start_knitd "$d" --workers -1 --tls-cert "$d/cert.pem" --tls-key "$d/key.pem" || return
  check "tls: health over TLS says SERVING" quiet "$CTL" health --server "$GRPC" --tls-ca "$d/cert.pem"
  check "tls: a plaintext client is refused" not quiet "$CTL" health --server "$GRPC"
  "$WORKER" --server "$GRPC" --key "$wk" --threads 1 --tls-ca "$d/cert.pem" --name tw 2>"$d/w.log" &
  local w=$!
  PIDS+=("$w")
  "$CTL" submit "$EX/sleeve.obj" --size 150 --wait -o "$d/got" --server "$GRPC" --key "$sk" --tls-ca "$d/cert.pem" >"$d/submit.txt" 2>&1
  check "tls: an order goes through TLS end to end (client and remote worker) and its program is knitctl run's" \
    [ "$(sha "$d/got/program.k" 2>/dev/null)" = "$(local_program 150)" ]
  check "tls: HTTPS /healthz with the CA" curl -sf --cacert "$d/cert.pem" "https://$HTTP/healthz" -o /dev/null
  check "tls: plain HTTP gets no answer" not curl -sf -m 5 "http://$HTTP/healthz" -o /dev/null
  check "tls: a client that does not trust the certificate is refused" not curl -sf -m 5 "https://$HTTP/healthz" -o /dev/null
  local j
  j=$(curl -s --cacert "$d/cert.pem" -X POST -H "authorization: Bearer $sk" --data-binary @"$EX/sleeve.obj" \
    "https://$HTTP/v1/jobs?file_name=sleeve.obj&params=%7B%22size_mm%22%3A150%7D" | job_id)
  check "tls: POST /v1/jobs over HTTPS accepted job $j (the same order: its design reused)" [ -n "$j" ]
  timeout 60 curl -s -N --cacert "$d/cert.pem" -H "authorization: Bearer $sk" "https://$HTTP/v1/jobs/$j/events" >"$d/sse.txt" &
  local sse=$!
  local end=$((SECONDS + 60))
  until grep -q '"state":"ready"' "$d/sse.txt" || [ $SECONDS -gt $end ]; do sleep 0.2; done
  kill "$sse" 2>/dev/null
  check "tls: the SSE stream over HTTPS carried the job to ready" grep -q '"state":"ready"' "$d/sse.txt"
  curl -s --cacert "$d/cert.pem" -H "authorization: Bearer $sk" "https://$HTTP/v1/jobs/$j/artifacts/program.k" -o "$d/https.k"
  check "tls: GET artifacts/program.k over HTTPS is the same program" [ "$(sha "$d/https.k")" = "$(local_program 150)" ]
  kill "$w"; wait "$w" 2>/dev/null
  kill "$KPID"; wait "$KPID" 2>/dev/null
}

for t in $TESTS; do "t_$t"; done
if [ "$FAILS" -eq 0 ]; then echo "service_test: all checks passed"; else echo "service_test: $FAILS check(s) failed"; fi
[ "$FAILS" -eq 0 ]
