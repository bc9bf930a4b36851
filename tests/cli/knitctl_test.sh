#!/usr/bin/env bash
# knitctl end to end: exit codes and output formats.
#   usage: knitctl_test.sh KNITCTL SAMPLES_DIR TEST_DATA_DIR
set -u

if [ $# -ne 3 ]; then
  echo "usage: $0 KNITCTL SAMPLES_DIR TEST_DATA_DIR" >&2
  exit 2
fi
KNITCTL=$1
SAMPLES=$2
DATA=$3

VALID="$SAMPLES/k.knitout"                         # valid on ideal (its default machine)
TUTORIAL="$SAMPLES/Tutorial1_helloworld.k"         # the SWG refuses its Carriers header
SIM_ERROR="$DATA/knitout/invalid/carrier-not-in.k" # an error on line 3
PARSE_ERROR="$DATA/knitout/invalid/bad-direction.k" # a syntax error on line 3, column 6

TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT

failures=0
fail() {
  echo "FAIL: $*"
  failures=$((failures + 1))
}

# run NAME ARGS...: runs knitctl, keeps stdout/stderr in $TMP/NAME.{out,err}, sets $rc.
run() {
  local name=$1
  shift
  "$KNITCTL" "$@" >"$TMP/$name.out" 2>"$TMP/$name.err"
  rc=$?
}

expect_rc() {  # expect_rc NAME WANT
  if [ "$rc" -ne "$2" ]; then
    fail "$1: exit code $rc, want $2"
    sed 's/^/    stdout: /' "$TMP/$1.out" | head -20
    sed 's/^/    stderr: /' "$TMP/$1.err" | head -20
  fi
}

expect_line() {  # expect_line NAME STREAM REGEX: some line of the stream matches
  if ! grep -Eq -- "$3" "$TMP/$1.$2"; then
    fail "$1: no line of $2 matches /$3/"
    sed "s/^/    $2: /" "$TMP/$1.$2" | head -20
  fi
}

no_line() {  # no_line NAME STREAM REGEX
  if grep -Eq -- "$3" "$TMP/$1.$2"; then
    fail "$1: a line of $2 matches /$3/"
    grep -E -- "$3" "$TMP/$1.$2" | sed "s/^/    $2: /" | head -5
  fi
}

# json_check NAME PYTHON-EXPRESSION: stdout is JSON and the expression (over d) is true.
json_check() {
  if ! python3 -c 'import json,sys; json.load(sys.stdin)' <"$TMP/$1.out" 2>/dev/null; then
    fail "$1: stdout is not valid JSON"
    head -5 "$TMP/$1.out" | sed 's/^/    stdout: /'
    return
  fi
  if ! python3 -c "import json,sys; d=json.load(sys.stdin); sys.exit(0 if ($2) else 1)" <"$TMP/$1.out"; then
    fail "$1: JSON check failed: $2"
  fi
}

re_escape() { printf '%s' "$1" | sed 's/[][\.*^$+?(){}|/]/\\&/g'; }

for f in "$KNITCTL" "$VALID" "$TUTORIAL" "$SIM_ERROR" "$PARSE_ERROR"; do
  [ -e "$f" ] || { echo "FAIL: missing $f"; exit 1; }
done

# --- validate: a valid program
run valid validate "$VALID"
expect_rc valid 0
expect_line valid out "^$(re_escape "$VALID"): valid: 0 errors, "
no_line valid out ": error: "

# --- validate: a simulation error
run sim_error validate "$SIM_ERROR"
expect_rc sim_error 1
expect_line sim_error out "^$(re_escape "$SIM_ERROR"):3: error: .*\[carrier-not-in\]$"
expect_line sim_error out "^$(re_escape "$SIM_ERROR"): invalid: 1 error, "

# --- validate: a syntax error (not simulated)
run parse_error validate "$PARSE_ERROR"
expect_rc parse_error 1
expect_line parse_error out "^$(re_escape "$PARSE_ERROR"):3: error: .*\(column 6\) \[bad-direction\]$"
expect_line parse_error out "^$(re_escape "$PARSE_ERROR"): invalid: .*not simulated"

# --- validate: the machine decides
run tutorial_ideal validate "$TUTORIAL" --machine ideal
expect_rc tutorial_ideal 0
run tutorial_swg validate "$TUTORIAL" --machine swg091n2
expect_rc tutorial_swg 1
expect_line tutorial_swg out "^$(re_escape "$TUTORIAL"):4: error: .*\[bad-header\]$"

# --- validate: unreadable input and unknown machines
run missing validate "$TMP/no-such-file.k"
expect_rc missing 2
expect_line missing err "no-such-file\.k"
run bad_machine validate "$VALID" --machine no-such-machine
expect_rc bad_machine 2
expect_line bad_machine err "no-such-machine"
run bad_machine_stats stats "$VALID" --machine no-such-machine
expect_rc bad_machine_stats 2
run no_args validate
expect_rc no_args 2

# --- validate --json
run json_valid validate --json "$VALID"
expect_rc json_valid 0
json_check json_valid 'd["valid"] is True and d["errors"] == 0 and d["machine"] == "ideal" and d["simulated"] is True'
run json_invalid validate --json "$SIM_ERROR"
expect_rc json_invalid 1
json_check json_invalid 'd["valid"] is False and d["errors"] == 1 and any(x["kind"] == "carrier-not-in" and x["line"] == 3 and x["severity"] == "error" for x in d["diagnostics"])'
run json_parse_error validate --json "$PARSE_ERROR"
expect_rc json_parse_error 1
json_check json_parse_error 'd["valid"] is False and d["simulated"] is False and d["diagnostics"][0]["kind"] == "bad-direction" and d["diagnostics"][0]["column"] == 6'

# --- stats
run stats stats "$VALID"
expect_rc stats 0
expect_line stats out "^passes +[0-9]+ \(knit [0-9]+, transfer [0-9]+, drop [0-9]+\)$"
run stats_json stats --json "$VALID"
expect_rc stats_json 0
json_check stats_json 'all(isinstance(d[k], (int, float)) for k in ("passes", "transfers", "racks", "machine_seconds", "yarn_mm"))'
json_check stats_json 'd["passes"] == d["knit_passes"] + d["transfer_passes"] + d["drop_passes"] and d["passes"] > 0 and d["machine_seconds"] > 0 and d["yarn_mm"] > 0'
run stats_parse_error stats --json "$PARSE_ERROR"
expect_rc stats_parse_error 1

# --- a machine profile given as a file
cat >"$TMP/narrow.json" <<'EOF'
{ "name": "narrow", "gauge": 15, "needles": { "min": 1, "max": 5 }, "racking": { "max": 4 },
  "carriers": "any", "hook": true, "sliders": false }
EOF
run profile_file validate --json "$VALID" --machine "$TMP/narrow.json"
expect_rc profile_file 1
json_check profile_file 'd["machine"] == "narrow" and any(x["kind"] == "needle-out-of-range" for x in d["diagnostics"])'
echo '{ "name": "broken", "gauge": 15, "colour": 1 }' >"$TMP/broken.json"
run broken_profile validate "$VALID" --machine "$TMP/broken.json"
expect_rc broken_profile 2
expect_line broken_profile err "colour"

# --- machines
run machines machines
expect_rc machines 0
for m in ideal swg091n2 kniterate; do expect_line machines out "^$m"$'\t'; done

# --- remesh: a knit graph from a shared mesh, and clear failures
MESHES="$SAMPLES/../meshes"
run remesh_ok remesh "$MESHES/gen-open-cylinder.obj" --size 150 -o "$TMP/graph.json" --traced "$TMP/traced.st" --json
expect_rc remesh_ok 0
json_check remesh_ok 'd["nodes"] > 1000 and d["quality"]["row_within_10pct"] >= 0.9 and d["property_violations"] == [] and d["yarns"] == 1'
[ "$(wc -l <"$TMP/traced.st")" -gt 2000 ] || fail "remesh_ok: traced.st missing or short"
python3 -c 'import json,sys; g=json.load(open(sys.argv[1])); assert g["format"]=="knitd-knitgraph" and len(g["nodes"])>1000' "$TMP/graph.json" \
  || fail "remesh_ok: knit graph file not written or malformed"
# --steps autoknit: every row starts one node on (no stitch pulls through the
# loop made just before it, except at a tuck or miss turn); the glove's
# fingers wait beside each other, so there the default steps straight up.
straight_ups() { awk '{ t[NR-1]=$2; i[NR-1]=$4 } END { n=0; for (k=1;k<NR;k++) if (i[k]==k-1 && t[k]!="t" && t[k]!="m" && t[k-1]!="t" && t[k-1]!="m") n++; print n }' "$1"; }
run steps_auto remesh "$MESHES/gen-glove.obj" --size 150 --traced "$TMP/glove-auto.st"
expect_rc steps_auto 0
run steps_autoknit remesh "$MESHES/gen-glove.obj" --size 150 --traced "$TMP/glove-ak.st" --steps autoknit
expect_rc steps_autoknit 0
[ "$(straight_ups "$TMP/glove-auto.st")" -gt 0 ] || fail "steps_auto: the glove's waiting fingers should step straight up"
[ "$(straight_ups "$TMP/glove-ak.st")" -eq 0 ] || fail "steps_autoknit: $(straight_ups "$TMP/glove-ak.st") straight steps up"
[ "$(wc -l <"$TMP/glove-ak.st")" -eq "$(wc -l <"$TMP/glove-auto.st")" ] || fail "steps: the two traces differ in stitch count"
run steps_bad remesh "$MESHES/gen-glove.obj" --size 150 --steps sideways
expect_rc steps_bad 2
run remesh_teapot remesh "$MESHES/teapot.obj" --size 150
expect_rc remesh_teapot 1
expect_line remesh_teapot err "teapot.obj"
run remesh_missing remesh "$TMP/nothing.obj"
expect_rc remesh_missing 2
run remesh_format remesh "$TMP/graph.json"
expect_rc remesh_format 2

# --- asm: the stitch mesh from the traced file above, its JSON read back, broken inputs
run asm_st asm "$TMP/traced.st" -o "$TMP/asm.json" --yarn "$TMP/yarn.obj" --json
expect_rc asm_st 0
json_check asm_st 'd["asm"]["faces"] > 2000 and d["asm"]["yarns"] == 1'
grep -q '^o yarn1$' "$TMP/yarn.obj" || fail "asm_st: yarn OBJ has no yarn1 object"
run asm_json asm "$TMP/asm.json" --json
expect_rc asm_json 0
json_check asm_json 'd["asm"]["faces"] > 2000'
python3 - "$TMP/asm.json" "$TMP/asm_cycle.json" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
# Feed the first loop connection from the last stitch's free top edge: a dependency cycle.
faces = d["faces"]
last = len(faces) - 2
# (edge 0 of a knit face is its loop-in edge, edge 2 its loop-out edge)
loop_conn = next(i for i, c in enumerate(d["connections"]) if faces[c[2]]["code"].startswith("knit") and c[3] == 0)
d["connections"][loop_conn][0] = last
d["connections"][loop_conn][1] = 2
json.dump(d, open(sys.argv[2], "w"))
PY
run asm_cycle asm "$TMP/asm_cycle.json"
expect_rc asm_cycle 1
expect_line asm_cycle err "dependency cycle"
printf '1 k a 5 -1 -1 -1 0 0 0\n' >"$TMP/bad.st"
run asm_bad_st asm "$TMP/bad.st"
expect_rc asm_bad_st 1
expect_line asm_bad_st err "bad.st:1"
# --- compile and run: proven programs, report.json for other tools
run compile_st compile "$TMP/traced.st" -o "$TMP/cyl.k" --machine kniterate --json
expect_rc compile_st 0
json_check compile_st 'd["program"]["passes"] > 100 and d["yarns"] == 1'
run compile_valid validate "$TMP/cyl.k" --machine kniterate
expect_rc compile_valid 0
run compile_bad compile "$TMP/asm_cycle.json"
expect_rc compile_bad 1
expect_line compile_bad err "dependency cycle"
# --- edit: a texture (the skyline of thesis 8.2) on the stitch mesh above, compiled and proven;
# smobj export and import; scripts that name the failing edit
cp "$DATA/textures/skyline.png" "$TMP/skyline.png"
echo '{"format":"knitd-edits","version":1,"edits":[{"op":"texture","image":"skyline.png"}]}' >"$TMP/sky.json"
run edit_texture edit "$TMP/asm.json" "$TMP/sky.json" -o "$TMP/edited.json" --json
expect_rc edit_texture 0
json_check edit_texture 'd["asm"]["purl"] > 500 and d["asm"]["knit"] > 500 and len(d["edits"]) == 1'
run edit_compile compile "$TMP/edited.json" -o "$TMP/edited.k" --json
expect_rc edit_compile 0
json_check edit_compile 'd["program"]["transfers"] > 0'
run edit_smobj edit "$TMP/edited.json" -o "$TMP/edited.smobj" --sf "$TMP/edited.sf"
expect_rc edit_smobj 0
grep -q '^face purl+$' "$TMP/edited.sf" || fail "edit_smobj: no purl+ face in the .sf library"
grep -q '^L purl+ -lX +yX +lX -yX$' "$TMP/edited.smobj" || fail "edit_smobj: no purl+ face type in the .smobj file"
run edit_from_smobj edit "$TMP/edited.smobj" -o "$TMP/back.json"
expect_rc edit_from_smobj 0
python3 - "$TMP/edited.json" "$TMP/back.json" <<'PY' || fail "edit_from_smobj: the smobj round trip changed faces or connections"
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
assert a["connections"] == b["connections"]
assert [f["code"] for f in a["faces"]] == [f["code"] for f in b["faces"]]
assert [f["yarn"] for f in a["faces"]] == [f["yarn"] for f in b["faces"]]
PY
run edit_smobj_compile compile "$TMP/edited.smobj" -o "$TMP/edited2.k"
expect_rc edit_smobj_compile 0
cmp -s "$TMP/edited.k" "$TMP/edited2.k" || fail "edit_smobj_compile: the .smobj compiles to another program than its JSON"
KNIT=$(python3 -c 'import json,sys; print(next(i for i, f in enumerate(json.load(open(sys.argv[1]))["faces"]) if f["code"] == "knit-r"))' "$TMP/asm.json")
echo '{"format":"knitd-edits","version":1,"edits":[{"op":"set-type","faces":['"$KNIT"'],"code":"purl"},{"op":"set-type","faces":[9999999],"code":"purl-r"}]}' >"$TMP/bad_edit.json"
run edit_bad edit "$TMP/asm.json" "$TMP/bad_edit.json" -o "$TMP/never.json"
expect_rc edit_bad 1
expect_line edit_bad err "edit 1 \(set-type\): face 9999999 does not exist"
[ ! -e "$TMP/never.json" ] || fail "edit_bad: wrote an output despite the error"
echo '{"format":"knitd-edits","version":1,"edits":[{"op":"reverse-row","face":'"$KNIT"'}]}' >"$TMP/cycle_edit.json"
run edit_cycle edit "$TMP/asm.json" "$TMP/cycle_edit.json"
expect_rc edit_cycle 1
expect_line edit_cycle err "edit 0 \(reverse-row\): refused: the edit makes a dependency cycle through"
run edit_missing edit "$TMP/nothing.json"
expect_rc edit_missing 2
run run_ok run "$MESHES/gen-open-cylinder.obj" --size 150 -o "$TMP/run"
expect_rc run_ok 0
for f in program.k asm.json knitgraph.json traced.st report.json pattern.svg pattern.png timeline.svg yarn.glb; do
  [ -s "$TMP/run/$f" ] || fail "run_ok: $f missing"
done
python3 - "$TMP/run/report.json" <<'PY' || fail "run_ok: report.json lacks the documented keys"
import json, sys
d = json.load(open(sys.argv[1]))
for k in ["stitches", "yarns", "peak_rss_mb"]:
    assert k in d, k
assert d["time_method"] == "boundary loops" and d["time_reversed"] is False
assert all(s in d["stages"] for s in ["load", "remesh", "trace", "asm", "compile"])
assert 0.9 <= d["quality"]["row_within_10pct"] <= 1 and 0 <= d["quality"]["column_within_10pct"] <= 1
for k in ["lines", "passes", "transfers", "racks", "machine_seconds", "yarn_mm"]:
    assert k in d["program"], k
PY
run run_valid validate "$TMP/run/program.k" --machine swg091n2
expect_rc run_valid 0
# run renders the previews while compile runs; they are the ones preview makes.
run run_preview preview --asm "$TMP/run/asm.json" --program "$TMP/run/program.k" -o "$TMP/run_preview"
expect_rc run_preview 0
for f in pattern.svg pattern.png timeline.svg yarn.glb; do
  cmp -s "$TMP/run/$f" "$TMP/run_preview/$f" || fail "run_ok: $f differs from knitctl preview's"
done
# A lean the library does not have is refused before any work.
run run_lean run "$MESHES/gen-open-cylinder.obj" --size 150 --decrease twisted -o "$TMP/run_lean"
[ "$rc" -ne 0 ] || fail "run_lean: --decrease twisted accepted"
expect_line run_lean err "decrease"
# A design that does not compile (a bed too narrow for it): exit 1 naming the
# face, and the design, its report (with the error) and the pattern previews stay.
python3 - "$DATA/../../data/machines/swg091n2.json" "$TMP/narrow.json" <<'PY'
import json, sys
p = json.load(open(sys.argv[1]))
p["name"] = "narrow"
p["needles"] = {"min": 1, "max": 30}
json.dump(p, open(sys.argv[2], "w"))
PY
cp -r "$TMP/run" "$TMP/run_narrow"
run run_narrow run "$MESHES/gen-open-cylinder.obj" --size 150 --machine "$TMP/narrow.json" -o "$TMP/run_narrow"
expect_rc run_narrow 1
expect_line run_narrow err "face [0-9]+"
for f in asm.json knitgraph.json report.json pattern.svg pattern.png yarn.glb; do
  [ -s "$TMP/run_narrow/$f" ] || fail "run_narrow: $f missing"
done
[ ! -e "$TMP/run_narrow/program.k" ] || fail "run_narrow: an earlier run's program.k was left beside the failed design"
[ ! -e "$TMP/run_narrow/timeline.svg" ] || fail "run_narrow: a timeline without a program"
python3 -c 'import json,sys; e=json.load(open(sys.argv[1]))["error"]; assert e["stage"] == "compile" and e["face"] >= 0, e' \
  "$TMP/run_narrow/report.json" || fail "run_narrow: report.json lacks the compile error"
run run_teapot run "$MESHES/teapot.obj" --size 150 -o "$TMP/run_teapot"
expect_rc run_teapot 1
expect_line run_teapot err "teapot.obj"

run faces_ok faces --json
expect_rc faces_ok 0
json_check faces_ok 'len(d) >= 24 and any(f["key"] == "increase-r" and f["loops_out"] == 2 for f in d)'
mkdir -p "$TMP/faces"
echo '{"format":"knitd-faces","version":1,"code":[{"key":"odd","geometry":"missing","edges":["in loop 0","out loop 0","none"]}]}' >"$TMP/faces/odd.json"
run faces_bad faces --faces "$TMP/faces"
expect_rc faces_bad 1
expect_line faces_bad err "geometry face 'missing' is not in the library"

if [ "$failures" -ne 0 ]; then
  echo "knitctl_test: $failures check(s) failed"
  exit 1
fi
echo "knitctl_test: all checks passed"
