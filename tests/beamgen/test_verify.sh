#!/usr/bin/env bash
# beamgen's verification (SPEC.md section 8):
# - the shipped design passes every truth plant below verify.max_radius and says so in gains.json;
# - the paper's design (tools/config/beam-paper.toml) is refused: exit 1, nothing written, the
#   message names the case, its radius and the knobs; with --allow-unverified it is written and
#   marked not deployable;
# - analysis against simulation: every radius of the tables (the default latched one period later
#   and latched at the boundary, with a declared command delay range of 0..2 Delta, the peaks just
#   before the sample instants included; the paper's) matches the growth factor of a closed loop
#   simulated by an independent method (check_radius.py) within 1 %.
# usage: test_verify.sh BEAMGEN CONFIG_DIR
set -u
BEAMGEN=$1
CONF=$2
here=$(cd "$(dirname "$0")" && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail=0
bad() { echo "FAIL: $*"; fail=1; }
field() { /usr/bin/python3 -c "import json,sys; g=json.load(open(sys.argv[1])); print(eval(sys.argv[2]))" "$@"; }

# 1. the default passes, with the radius table in gains.json and model.json
if "$BEAMGEN" -q --out "$work/def" > "$work/def.out" 2>&1; then
  [ "$(field "$work/def/gains.json" "g['verification']['passed']")" = True ] || bad "default: verification.passed is not true"
  [ "$(field "$work/def/gains.json" "g['verification']['deployable']")" = True ] || bad "default: not deployable"
  [ "$(field "$work/def/model.json" "g['controller']['verification']['passed']")" = True ] || bad "default: model.json lacks the verification"
  worst=$(field "$work/def/gains.json" "g['verification']['worst_radius']")
  n=$(field "$work/def/gains.json" "len(g['verification']['cases'])")
  echo "ok   default passes: $n truth plants, worst radius $worst"
  /usr/bin/python3 -c "import sys; sys.exit(0 if float(sys.argv[1]) < 0.98 else 1)" "$worst" || bad "default: worst radius $worst"
else
  bad "default configuration refused: $(tail -2 "$work/def.out")"
fi

# 2. the paper's design is refused, naming the case, its radius and the knobs
"$BEAMGEN" -q --config "$CONF/beam-paper.toml" --out "$work/paper" > "$work/paper.out" 2>&1
rc=$?
[ "$rc" -eq 1 ] || bad "paper design: exit status $rc, expected 1"
[ -e "$work/paper" ] && bad "paper design: output written although refused"
for p in "beam-paper.toml" "verify.max_radius" "spectral radius" "unstable" "model.modes" "sampling.tau_s" "--allow-unverified"; do
  grep -qF -- "$p" "$work/paper.out" || bad "paper design: the message lacks '$p': $(cat "$work/paper.out")"
done
[ "$fail" -eq 0 ] && echo "ok   paper design refused: $(grep -m1 'error' "$work/paper.out" | cut -c1-160)..."

# 3. --allow-unverified writes it, marked not deployable
if "$BEAMGEN" -q --config "$CONF/beam-paper.toml" --out "$work/paper" --allow-unverified \
    --set "verify.command_delay_s=[0.0, 0.0001]" --set verify.delay_points=2 > "$work/paper.out" 2>&1; then
  [ "$(field "$work/paper/gains.json" "g['verification']['passed']")" = False ] || bad "paper design: passed is not false"
  [ "$(field "$work/paper/gains.json" "g['verification']['deployable']")" = False ] || bad "paper design: marked deployable"
  echo "ok   paper design written with --allow-unverified, not deployable (worst $(field "$work/paper/gains.json" "g['verification']['worst_case']") $(field "$work/paper/gains.json" "g['verification']['worst_radius']"))"
else
  bad "paper design with --allow-unverified: $(tail -2 "$work/paper.out")"
fi

# 4. analysis against simulation, for both tables (growth and decay)
d=$(field "$work/def/gains.json" "2 * g['tau_s'] / g['N']")
"$BEAMGEN" -q --out "$work/dl" --allow-unverified --set "verify.command_delay_s=[0.0, $d]" > /dev/null 2>&1 \
  || bad "default with a delay range: beamgen failed"
"$BEAMGEN" -q --out "$work/dl0" --allow-unverified --set "verify.command_delay_s=[0.0, $d]" \
  --set control.latch_periods=0 > /dev/null 2>&1 || bad "default latched at the boundary with a delay range: beamgen failed"
"$BEAMGEN" -q --out "$work/fine" --allow-unverified --set beam.elements=40 > /dev/null 2>&1 || bad "40-element model: beamgen failed"
"$BEAMGEN" -q --config "$CONF/beam-paper.toml" --out "$work/pfine" --allow-unverified --set beam.elements=40 > /dev/null 2>&1 \
  || bad "paper 40-element model: beamgen failed"
req=(design full stiffness_x0.9 stiffness_x1.1 mesh_x4 beta_x0.5)
echo "-- default design, declared command delay 0..$d s"
/usr/bin/python3 "$here/check_radius.py" --gains "$work/dl/gains.json" --model "$work/dl/model.json" \
  --model-fine "$work/fine/model.json" --require "${req[@]}" || bad "default design: analysis and simulation differ"
echo "-- default design latched at the boundary (latch_periods 0), declared command delay 0..$d s"
/usr/bin/python3 "$here/check_radius.py" --gains "$work/dl0/gains.json" --model "$work/dl0/model.json" \
  --model-fine "$work/fine/model.json" --require "${req[@]}" || bad "default design, latch 0: analysis and simulation differ"
[ "$(field "$work/dl/gains.json" "g['latch_periods']")" = 1 ] || bad "default: latch_periods is not 1"
[ "$(field "$work/dl0/gains.json" "g['latch_periods']")" = 0 ] || bad "default with latch_periods=0: not 0"
echo "-- the paper's design, command delay 0..100 us"
/usr/bin/python3 "$here/check_radius.py" --gains "$work/paper/gains.json" --model "$work/paper/model.json" \
  --model-fine "$work/pfine/model.json" --require "${req[@]}" || bad "paper design: analysis and simulation differ"

[ "$fail" -eq 0 ] && echo "test_verify: all passed"
exit "$fail"
