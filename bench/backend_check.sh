#!/usr/bin/env bash
# Runs the public knitout backends on the programs knitd makes. Per mesh
# (default: every shared mesh but teapot.obj) and per machine whose backend is
# given: `knitctl run MESH --size 150 --machine M`, then the backend on
# program.k. One JSON line each: whether knitctl made a (proven) program, the
# backend's exit code, and how many assertion and warning lines it printed
# (Node's console.assert only prints, so a failed assertion is not an exit
# code). The backends are not part of knitd: pass the paths of your copies of
# knitout-to-dat.js (Shima SWG, textiles-lab/knitout-backend-swg) and
# knitout-to-kcode.js (textiles-lab/knitout-backend-kniterate); node must be
# on the PATH.
#   bench/backend_check.sh [--swg FILE.js] [--kniterate FILE.js] [--rows distance|incremental]
#                          [--bin DIR] [--out DIR] [MESH...]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bin=$root/build/bin
out=""
rows=distance
swg=""
kniterate=""
meshes=()
while [ $# -gt 0 ]; do
  case $1 in
    --swg) swg=$2; shift 2 ;;
    --kniterate) kniterate=$2; shift 2 ;;
    --rows) rows=$2; shift 2 ;;
    --bin) bin=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    -h|--help) sed -n '2,13p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) meshes+=("$1"); shift ;;
  esac
done
if [ -z "$swg" ] && [ -z "$kniterate" ]; then
  echo "backend_check.sh: give --swg or --kniterate (the path of a backend script)" >&2
  exit 2
fi
for f in $swg $kniterate; do
  [ -f "$f" ] || { echo "backend_check.sh: no such backend script: $f" >&2; exit 2; }
done
command -v node >/dev/null || { echo "backend_check.sh: node is not on the PATH" >&2; exit 2; }
if [ ${#meshes[@]} -eq 0 ]; then
  shared=${KNITD_SHARED_DIR:-$root/../shared}
  for f in "$shared"/meshes/*.obj "$shared"/meshes/*.off; do
    [ "$(basename "$f")" = teapot.obj ] || meshes+=("$f")
  done
fi
[ -n "$out" ] || out=$(mktemp -d /tmp/knitd-backends.XXXXXX)
mkdir -p "$out"

json_string() { printf '%s' "$1" | sed 's/\\/\\\\/g; s/"/\\"/g' | tr -d '\n\r\t'; }

check() {  # machine backend-script mesh
  local machine=$1 script=$2 mesh=$3
  local name dir program=false rc=-1 asserts=0 warns=0 first=""
  name=$(basename "$mesh")
  dir=$out/$machine-$rows-${name%.*}
  if "$bin/knitctl" run "$mesh" -o "$dir" --size 150 --machine "$machine" --rows "$rows" >"$dir.run.log" 2>&1; then
    program=true
    set +e
    node "$script" "$dir/program.k" "$dir/program.out" >"$dir.backend.log" 2>&1
    rc=$?
    set -e
    asserts=$(grep -c 'Assertion failed' "$dir.backend.log" || true)
    warns=$(grep -ci 'warn' "$dir.backend.log" || true)
    first=$(grep -i -m1 -e 'assertion failed' -e 'error' -e 'warn' "$dir.backend.log" || true)
  else
    first=$(grep -m1 'knitctl:' "$dir.run.log" || tail -1 "$dir.run.log")
  fi
  printf '{"bench":"backends","mesh":"%s","machine":"%s","rows":"%s","program":%s,"backend":"%s","exit":%d,"assertions":%d,"warnings":%d,"first_message":"%s"}\n' \
    "$name" "$machine" "$rows" "$program" "$(basename "$script")" "$rc" "$asserts" "$warns" "$(json_string "${first:0:300}")"
}

for mesh in "${meshes[@]}"; do
  [ -z "$swg" ] || check swg091n2 "$swg" "$mesh"
  [ -z "$kniterate" ] || check kniterate "$kniterate" "$mesh"
done
