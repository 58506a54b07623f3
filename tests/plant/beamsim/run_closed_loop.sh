#!/usr/bin/env bash
# Closed loop with the real controller: beamctl (the model's gain table) and beamsim (lockstep,
# default scenario, 0.3 s) on a private LCM port or shared-memory segment, watched by fake_ctl in
# its listen-only "observe" scenario. beamsim and the observer must exit 0, and beamctl 0 after
# SIGTERM. Every process started here is killed on exit, whatever happens.
# usage: run_closed_loop.sh BEAMSIM BEAMCTL FAKE_CTL MODEL_DIR [udpm|shm]
set -u
SIM=$1 CTL=$2 FAKE=$3 DIR=$4 TRANSPORT=${5:-udpm}
work=$(mktemp -d)
if [ "$TRANSPORT" = shm ]; then shm_name="plant_cl_$$"; url="shm://$shm_name"
else shm_name=""; url="udpm://239.255.76.67:$((20000 + $$ % 20000))?ttl=0"; fi
obs="" ctl="" sim=""
cleanup() {
  for p in $sim $ctl $obs; do kill -9 "$p" 2>/dev/null; done
  [ -n "$shm_name" ] && rm -f "/dev/shm/smartbeam.$shm_name"
  rm -rf "$work"
}
trap cleanup EXIT
timeout 60 "$FAKE" "$DIR/model.json" "$url" observe "$work/ready" > "$work/obs.out" 2>&1 &
obs=$!
for _ in $(seq 100); do [ -e "$work/ready" ] && break; sleep 0.05; done
timeout 60 "$CTL" --gains "$DIR/gains.json" --url "$url" --timeout 0.5 2> "$work/ctl.err" &
ctl=$!
timeout 60 "$SIM" -f "$DIR/model.json" --url "$url" --duration 0.3 --start-timeout 10 2> "$work/sim.err"
src=$?
kill -TERM "$ctl" 2>/dev/null
for _ in $(seq 50); do kill -0 "$ctl" 2>/dev/null || break; sleep 0.1; done
wait "$ctl"; crc=$?; ctl=""
wait "$obs"; orc=$?; obs=""
cat "$work/obs.out"
echo "--- beamsim stderr:"; cat "$work/sim.err"
echo "--- beamctl stderr:"; cat "$work/ctl.err"
rc=0
[ "$src" -eq 0 ] || { echo "FAIL: beamsim exit status $src"; rc=1; }
[ "$crc" -eq 0 ] || { echo "FAIL: beamctl exit status $crc"; rc=1; }
[ "$orc" -eq 0 ] || { echo "FAIL: observer exit status $orc"; rc=1; }
exit $rc
