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
read -r worst radius passed < <(python3 -c '
import json, sys
v = json.load(open(sys.argv[1]))["verification"]
print(v["worst_case"], "%.4g" % v["worst_radius"], v["passed"])' "$gains")
[ "$passed" = False ] || fail "verification.passed is $passed in $gains"

# lockstep with no data would wait for ever: the realtime clock stops after --periods waits
run=(--url memq:// --clock realtime --periods 3 --status-channel "")

"$BEAMCTL" --gains "$gains" "${run[@]}" 2> "$work/ctl.err"
rc=$?
[ "$rc" -eq 1 ] || fail "beamctl ran a table that failed verification (exit $rc)"
for want in "refusing to start" "$gains" "verification failed" "worst case \"$worst\"" "spectral radius $radius" \
            "--allow-unverified"; do
  grep -qF -- "$want" "$work/ctl.err" || fail "refusal message lacks \"$want\""
done
echo "--- refused:"; cat "$work/ctl.err"

"$BEAMCTL" --gains "$gains" "${run[@]}" --allow-unverified 2> "$work/ctl.err"
rc=$?
[ "$rc" -eq 0 ] || fail "beamctl --allow-unverified exit $rc"
grep -q "warning: .*verification failed.*running it anyway" "$work/ctl.err" || fail "no warning with --allow-unverified"
echo "--- allowed:"; cat "$work/ctl.err"

# a table of an older beamgen: no "verification" object
python3 -c '
import json, sys
g = json.load(open(sys.argv[1])); del g["verification"]
json.dump(g, open(sys.argv[2], "w"))' "$gains" "$work/old.json"
"$BEAMCTL" --gains "$work/old.json" "${run[@]}" 2> "$work/ctl.err"
rc=$?
[ "$rc" -eq 1 ] || fail "beamctl ran a table without verification (exit $rc)"
for want in "refusing to start" "$work/old.json" "no \"verification\" object" "regenerate" "--allow-unverified"; do
  grep -qF -- "$want" "$work/ctl.err" || fail "refusal message lacks \"$want\""
done
echo "--- old table refused:"; cat "$work/ctl.err"
"$BEAMCTL" --gains "$work/old.json" "${run[@]}" --allow-unverified 2> "$work/ctl.err"
rc=$?
[ "$rc" -eq 0 ] || fail "beamctl --allow-unverified on the old table: exit $rc"
grep -q "warning: .*no \"verification\" object" "$work/ctl.err" || fail "no warning for the old table"

[ "$fails" -eq 0 ] && echo "all passed" || echo "$fails failed"
[ "$fails" -eq 0 ]
