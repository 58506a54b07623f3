#!/usr/bin/env bash
# Starts beamctl and the fake plant on a private LCM port, runs one scenario, checks that
# beamctl exits 0 after SIGTERM, and cleans up whatever happens. The gain table is the shipped
# configuration's (latch_periods 1), or with LATCH the same design for that timing contract
# (beamgen --set control.latch_periods=LATCH); the fake plant follows the table's contract.
# usage: run_process_test.sh BEAMCTL FAKE_PLANT BEAMGEN SCENARIO [udpm|shm] [LATCH]
set -u
BEAMCTL=$1 FAKE=$2 BEAMGEN=$3 SCEN=$4 TRANSPORT=${5:-udpm} LATCH=${6:-}
work=$(mktemp -d)
port=$((20000 + ($$ % 20000)))
if [ "$TRANSPORT" = shm ]; then url="shm://test$$"; else url="udpm://239.255.76.67:$port?ttl=0"; fi
ctl=""
cleanup() { [ -n "$ctl" ] && kill -9 "$ctl" 2>/dev/null; rm -rf "$work" "/dev/shm/smartbeam.test$$"; }
trap cleanup EXIT
trap 'exit 1' INT TERM
gen=(--out "$work/g" -q)
[ -n "$LATCH" ] && gen+=(--set "control.latch_periods=$LATCH")
"$BEAMGEN" "${gen[@]}" || exit 1
args=(--gains "$work/g/gains.json" --url "$url" --timeout 0.2)
case "$SCEN" in sample|sample_forge|sample_contract) args+=(--input sample) ;; realtime|backlog) args+=(--clock realtime) ;; esac
[ "$SCEN" = echo ] && args+=(--out-gain 0.5)   # the fake plant converts with the same gain
# garbage: its out-of-order part must come within one lockstep timeout of the last period taken
# (two 100 ms waits for no answer in a row): 0.5 s leaves a loaded host 0.4 s, where 0.2 left 0.1
[ "$SCEN" = garbage ] && args+=(--timeout 0.5)
"$BEAMCTL" "${args[@]}" 2> "$work/ctl.err" &
ctl=$!
timeout 60 "$FAKE" "$work/g/gains.json" "$url" "$SCEN" "$ctl" | tee "$work/fake.out"
rc=${PIPESTATUS[0]}
for _ in $(seq 50); do kill -0 "$ctl" 2>/dev/null || break; sleep 0.1; done
if kill -0 "$ctl" 2>/dev/null; then echo "FAIL: beamctl still running after SIGTERM"; rc=1
else wait "$ctl"; crc=$?; ctl=""
  if [ "$crc" -ne 0 ]; then echo "FAIL: beamctl exit status $crc"; rc=1; fi
fi
# the stale period the garbage scenario sent is counted in beamctl's exit report
# (period 0 after 1, and the unconfirmed jump to 4)
if [ "$SCEN" = garbage ] && ! grep -q "stale periods 2;" "$work/ctl.err"; then echo "FAIL: beamctl did not count 2 stale periods"; rc=1; fi
# the forged start requests mid-run were ignored and counted
if [ "$SCEN" = forge_start ] && ! grep -q "start requests ignored (a run in progress) 4;" "$work/ctl.err"; then
  echo "FAIL: beamctl did not report 4 start requests ignored"; rc=1; fi
# the period with a conflicting duplicate sample was dropped and counted
if [ "$SCEN" = sample_forge ] && [[ "${FAKE_PLANT_STEPS:-conflict}" == *conflict* ]] && ! grep -q "periods with conflicting duplicate samples 1;" "$work/ctl.err"; then
  echo "FAIL: beamctl did not count 1 period with conflicting duplicate samples"; rc=1; fi
# the period whose samples carried two echoes was dropped and counted
if [ "$SCEN" = sample ] && ! grep -q "periods with differing echoes 1;" "$work/ctl.err"; then echo "FAIL: beamctl did not count 1 period with differing echoes"; rc=1; fi
# a source of another timing contract: refused, said once (naming both contracts), every message
# of it counted
if [[ "$SCEN" == *contract ]]; then
  theirs=$(sed -nE 's/.*contract: ([0-9]+) messages of latch_periods ([0-9]) refused.*/\2/p' "$work/fake.out")
  sent=$(sed -nE 's/.*contract: ([0-9]+) messages of latch_periods ([0-9]) refused.*/\1/p' "$work/fake.out")
  ours=$(/usr/bin/python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["latch_periods"])' "$work/g/gains.json")
  said=$(grep -c "refusing the sensor data on BEAM_SAMPLES\|refusing the sensor data on BEAM_SENSORS" "$work/ctl.err")
  if [ "$said" -ne 1 ] || ! grep -q "(latch_periods = ${theirs:-x}), but the gain table was made for latch_periods = $ours;" "$work/ctl.err"; then
    echo "FAIL: beamctl said the refusal $said times (once expected, naming latch_periods ${theirs:-?} and $ours)"; rc=1; fi
  if ! grep -q "(of a source with another timing contract ${sent:-x})" "$work/ctl.err"; then
    echo "FAIL: beamctl did not report the ${sent:-?} messages of another contract refused"; rc=1; fi
fi
echo "--- beamctl stderr:"; cat "$work/ctl.err"
exit $rc
