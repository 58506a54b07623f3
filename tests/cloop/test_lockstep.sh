#!/usr/bin/env bash
# cloop.lockstep.*: the closed loop in one process (beamloop) against the two real processes in
# lockstep (beamctl + beamsim over shm://, recorded by beamrec, converted by beamlog), on the same
# table and plant options: every command (volts, period, the data it answers) bit for bit, and the
# plant's fine-grid tip and sensor samples bit for bit (check_lockstep.py). The pair runs with a
# --cmd-timeout of 2 s so that a loaded host makes the plant wait rather than hold a command over. A
# run in which the plant held a period over or beamctl missed one (and restarted its law from a
# reconstructed state: measured once in about ten runs beside two other builds, a batch whose
# answer never came until the plant re-published it) is another experiment: it is run again.
# usage: test_lockstep.sh SOURCE_DIR BUILD_DIR CASE
#   CASE default: the shipped table (latched one period later), full model, exact ZOH, +-200 V;
#        latch0:  the table latched at the boundary (control.latch_periods = 0), reduced model,
#                 sensor noise 2 mV (the DAQ path, seeded);
#        siso:    the paper's SISO design on its 3-mode model, unverified (--allow-unverified), no limit.
set -u
src=$1 build=$2 case=$3
bin=$build/bin
work=$(mktemp -d)
name=cloop$$
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill -9 "$p" 2>/dev/null; done
  rm -f "/dev/shm/smartbeam.$name"
  rm -rf "$work"
}
trap cleanup EXIT
trap 'exit 1' INT TERM
gen=() plant=() allow=()
case "$case" in
  default) plant=(--model full) ;;
  latch0) gen=(--set control.latch_periods=0); plant=(--model reduced --sensor-noise 0.002 --seed 7) ;;
  siso) gen=(--config "$src/tools/config/beam-paper.toml" --set control.structure=siso --set control.voltage_limit_v=inf)
        allow=(--allow-unverified); plant=(--model reduced) ;;
  *) echo "unknown case $case"; exit 2 ;;
esac
"$bin/beamgen" --out "$work/gen" -q "${allow[@]}" "${gen[@]}" || { echo "FAIL: beamgen"; exit 1; }
url="shm://$name"
# One run of the pair and the comparison: 0 same, 1 differ, 2 the pair ran another experiment (a
# loaded host: a period missed or held over; the part before it the same), which is run again, up to
# 5 times; then the test is reported skipped (77), saying why.
pair() {
  rm -rf "$work/csv" "$work/run.lcmlog"
  "$bin/beamrec" --url "$url" --out "$work/run.lcmlog" --quiet 2> "$work/rec.log" & pids+=($!)
  local rec=$!
  sleep 0.3
  "$bin/beamctl" --gains "$work/gen/gains.json" --url "$url" --timeout 20 "${allow[@]}" 2> "$work/ctl.log" & pids+=($!)
  local ctl=$!
  sleep 0.3
  timeout 300 "$bin/beamsim" -f "$work/gen/model.json" --integrator zoh --duration 0.5 --url "$url" --cmd-timeout 2 \
    "${plant[@]}" 2> "$work/sim.log"
  local src_rc=$?
  kill -TERM "$ctl"; wait "$ctl"; local ctl_rc=$?
  sleep 0.2
  kill -INT "$rec"; wait "$rec"; local rec_rc=$?
  pids=()
  rm -f "/dev/shm/smartbeam.$name"
  tail -2 "$work/sim.log"
  [ "$src_rc" -eq 0 ] || { echo "FAIL: beamsim exit status $src_rc"; cat "$work/sim.log"; return 1; }
  [ "$ctl_rc" -eq 0 ] || { echo "FAIL: beamctl exit status $ctl_rc"; cat "$work/ctl.log"; return 1; }
  [ "$rec_rc" -eq 0 ] || { echo "FAIL: beamrec exit status $rec_rc"; cat "$work/rec.log"; return 1; }
  "$bin/beamlog" "$work/run.lcmlog" --out "$work/csv" > /dev/null || { echo "FAIL: beamlog"; return 1; }
  /usr/bin/python3 "$src/tests/cloop/check_lockstep.py" "$work/csv" "$work/loop.json" "$work/loop.f64"
}
"$bin/beamloop" -f "$work/gen/model.json" --integrator zoh --duration 0.5 --run mrof=mrof "${plant[@]}" "${allow[@]}" \
  --arrays "$work/loop.f64" -q > "$work/loop.json" || { echo "FAIL: beamloop"; exit 1; }
for attempt in 1 2 3 4 5; do
  pair; rc=$?
  [ "$rc" -eq 2 ] || break
  echo "attempt $attempt: the pair ran another experiment (the part before it was the same); again"
  tail -3 "$work/ctl.log"
done
if [ "$rc" -eq 2 ]; then  # the pair's problem, not the loop's: said, and reported skipped, not passed
  echo "--- beamsim:"; cat "$work/sim.log"; echo "--- beamctl:"; cat "$work/ctl.log"
  echo "SKIP: the two-process pair ran another experiment five times in a row (a period held over or missed on a"
  echo "loaded host); every part compared before it was the same, bit for bit"
  exit 77
fi
if [ "$rc" -ne 0 ]; then
  echo "--- beamsim:"; cat "$work/sim.log"; echo "--- beamctl:"; cat "$work/ctl.log"
  exit 1
fi
