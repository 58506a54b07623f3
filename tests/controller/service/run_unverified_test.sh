#!/usr/bin/env bash
# beamctl's deployment policy on the table's verification (SPEC.md section 8): a table whose
# verification failed (the paper's design, tools/config/beam-paper.toml: 3 modes, pole placement,
# tau 1 ms, N 10, unstable on the full-order beam) and a table without a "verification" object (an
# older beamgen) are
# refused (exit 1) with a message naming the file, and for the failed one the worst case and its
# radius; with --allow-unverified both run, with a warning.
# usage: run_unverified_test.sh BEAMCTL BEAMGEN PAPER_CONFIG
set -u
BEAMCTL=$1 BEAMGEN=$2 PAPER=$3
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fails=0
fail() { echo "FAIL: $*"; fails=$((fails + 1)); }
paper=(-c "$PAPER")

# the configuration really fails its verification: beamgen refuses it on its own
"$BEAMGEN" -q --out "$work/refused" "${paper[@]}" 2> "$work/gen.err"
rc=$?
[ "$rc" -eq 1 ] || fail "beamgen accepted the paper's design (exit $rc): this test needs a table that fails verification"
[ -e "$work/refused/gains.json" ] && fail "beamgen wrote a refused table"
"$BEAMGEN" -q --out "$work/g" "${paper[@]}" --allow-unverified || { echo "FAIL: beamgen --allow-unverified"; exit 1; }
gains=$work/g/gains.json
read -r worst radius passed < <(/usr/bin/python3 -c '
import json, sys
v = json.load(open(sys.argv[1]))["verification"]
print(v["worst_case"], "%.4g" % v["worst_radius"], v["passed"])' "$gains")
[ "$passed" = False ] || fail "verification.passed is $passed in $gains"

# lockstep with no data would wait for ever: the realtime clock stops after --periods waits
run=(--url memq:// --clock realtime --periods 3 --status-channel "")

# refused TABLE WHAT WANT...: exit 1, every WANT in the message; allowed TABLE WHAT PATTERN: with
# --allow-unverified exit 0 and a warning matching PATTERN
refused() {
  local table=$1 what=$2 rc want
  shift 2
  "$BEAMCTL" --gains "$table" "${run[@]}" 2> "$work/ctl.err"
  rc=$?
  [ "$rc" -eq 1 ] || fail "beamctl ran $what (exit $rc)"
  for want in "$@"; do
    grep -qF -- "$want" "$work/ctl.err" || fail "refusal message lacks \"$want\""
  done
  echo "--- $what refused:"; cat "$work/ctl.err"
}
allowed() {
  local table=$1 what=$2 pattern=$3 rc
  "$BEAMCTL" --gains "$table" "${run[@]}" --allow-unverified 2> "$work/ctl.err"
  rc=$?
  [ "$rc" -eq 0 ] || fail "beamctl --allow-unverified on $what: exit $rc"
  grep -q -- "$pattern" "$work/ctl.err" || fail "no warning for $what with --allow-unverified"
  echo "--- $what allowed:"; cat "$work/ctl.err"
}

refused "$gains" "a table that failed verification" "refusing to start" "$gains" "verification failed" \
  "worst case \"$worst\"" "spectral radius $radius" "--allow-unverified"
allowed "$gains" "a table that failed verification" "warning: .*verification failed.*running it anyway"

# a table of an older beamgen: no "verification" object
/usr/bin/python3 -c '
import json, sys
g = json.load(open(sys.argv[1])); del g["verification"]
json.dump(g, open(sys.argv[2], "w"))' "$gains" "$work/old.json"
refused "$work/old.json" "a table without verification" "refusing to start" "$work/old.json" \
  "no \"verification\" object" "regenerate" "--allow-unverified"
allowed "$work/old.json" "a table without verification" "warning: .*no \"verification\" object"

[ "$fails" -eq 0 ] && echo "all passed" || echo "$fails failed"
[ "$fails" -eq 0 ]
