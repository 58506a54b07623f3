#!/usr/bin/env bash
# valgrind memcheck on a short closed-loop run of each process: beamgen; beamctl (under valgrind)
# with beamsim, over udpm and over shm; beamsim (under valgrind, CVODE) with beamctl; beamlog on
# the log of those runs. LCM's one known leak (lcm.supp, 56 bytes per instance) is suppressed.
# Lockstep over a private udpm port, with timeouts long enough for valgrind's slowness, on a table
# and model latched at the boundary after their data (latch_periods 0); then latched a period later
# (1, the shipped default): beamsim (under valgrind) in lockstep with beamctl, and beamctl (under
# valgrind) beside a realtime plant over shm. A run fails on any memcheck error (invalid access,
# uninitialised value) or a definite/indirect leak.
# usage: test_valgrind.sh BEAMGEN BEAMCTL BEAMSIM BEAMLOG
set -u
GEN=$1 CTL=$2 SIM=$3 LOG=$4
. "$(dirname "$0")/lib.sh" 11
VG=(valgrind --suppressions="$(dirname "$0")/lcm.supp" --error-exitcode=99 --leak-check=full --show-leak-kinds=definite,indirect
    --errors-for-leak-kinds=definite,indirect --track-origins=yes --num-callers=30)
failed=0
report() { # NAME LOGFILE RC
  local errs leaks
  errs=$(grep -oE "ERROR SUMMARY: [0-9]+ errors" "$2" | tail -1)
  leaks=$(grep -E "definitely lost:|indirectly lost:|suppressed: [0-9,]+ bytes" "$2" | sed -E 's/==[0-9]+== +//' | tr '\n' ' ')
  if [ "$3" -eq 0 ]; then echo "  ok    $1: ${errs:-no summary}; ${leaks:-no leaks reported (all heap freed)}"
  else echo "  FAIL  $1: exit $3; ${errs:-}; $leaks"; grep -E "==[0-9]+== (Invalid|Conditional|Use of|  (at|by) 0x|[0-9,]+ bytes in)" "$2" | head -30; failed=1; fi
}

"${VG[@]}" --log-file="$work/vg.beamgen" "$GEN" --out "$work/g" -q --set control.latch_periods=0
report beamgen "$work/vg.beamgen" $?
"$GEN" --out "$work/g1" -q --set control.latch_periods=1 || { echo "  FAIL  beamgen (latch_periods 1)"; failed=1; }

lcm-logger -q -f --lcm-url="$url" "$work/run.lcmlog" 2> /dev/null & logger=$!; pids+=("$logger")
sleep 0.3
# beamctl under valgrind, 200 periods with the real plant
"${VG[@]}" --log-file="$work/vg.beamctl" "$CTL" --gains "$work/g/gains.json" --url "$url" --timeout 10 -q & ctl=$!; pids+=("$ctl")
"$SIM" -f "$work/g/model.json" --url "$url" --duration 0.2 --model reduced --start-timeout 120 --cmd-timeout 2 --retries 10 -q \
  || { echo "  FAIL  beamsim (native) with beamctl under valgrind: exit $?"; failed=1; }
kill -TERM "$ctl"; wait "$ctl"; report "beamctl (200 periods, lockstep, SIGTERM)" "$work/vg.beamctl" $?

# beamsim under valgrind (CVODE, full model), 100 periods with the real controller
"$CTL" --gains "$work/g/gains.json" --url "$url" --timeout 30 -q & ctl=$!; pids+=("$ctl")
"${VG[@]}" --log-file="$work/vg.beamsim" "$SIM" -f "$work/g/model.json" --url "$url" --duration 0.1 --model full \
  --start-timeout 120 --cmd-timeout 2 --retries 10 -q
report "beamsim (100 periods, full model, CVODE)" "$work/vg.beamsim" $?
kill -TERM "$ctl"; wait "$ctl" || { echo "  FAIL  beamctl (native) exit $?"; failed=1; }
sleep 0.3
kill -INT "$logger"; wait "$logger" 2>/dev/null

# beamctl under valgrind over shared memory (its control thread decodes straight from the ring)
shm=vg$$; shm_name=$shm
"${VG[@]}" --log-file="$work/vg.beamctl.shm" "$CTL" --gains "$work/g/gains.json" --url "shm://$shm" --timeout 10 -q & ctl=$!; pids+=("$ctl")
"$SIM" -f "$work/g/model.json" --url "shm://$shm" --duration 0.2 --model reduced --start-timeout 120 --cmd-timeout 2 --retries 10 -q \
  || { echo "  FAIL  beamsim (native) over shm with beamctl under valgrind: exit $?"; failed=1; }
kill -TERM "$ctl"; wait "$ctl"; report "beamctl over shm:// (200 periods)" "$work/vg.beamctl.shm" $?
rm -f "/dev/shm/smartbeam.$shm"

# latched a period later: beamsim under valgrind (lockstep: the controller has each batch long before
# the next), and beamctl under valgrind beside a realtime plant (periods it misses are held, not waited for)
"$CTL" --gains "$work/g1/gains.json" --url "$url" --timeout 30 -q & ctl=$!; pids+=("$ctl")
"${VG[@]}" --log-file="$work/vg.beamsim1" "$SIM" -f "$work/g1/model.json" --url "$url" --duration 0.1 --model full \
  --start-timeout 120 --cmd-timeout 2 --retries 10 -q
report "beamsim, latch_periods 1 (100 periods, full model, CVODE)" "$work/vg.beamsim1" $?
kill -TERM "$ctl"; wait "$ctl" || { echo "  FAIL  beamctl (native, latch_periods 1) exit $?"; failed=1; }
shm=vg1$$; shm_name=$shm
"${VG[@]}" --log-file="$work/vg.beamctl1" "$CTL" --gains "$work/g1/gains.json" --url "shm://$shm" --clock realtime -q &
ctl=$!; pids+=("$ctl")
sleep 2 # valgrind's start
"$SIM" -f "$work/g1/model.json" --url "shm://$shm" --clock realtime --duration 0.5 --model reduced --integrator zoh -q \
  || { echo "  FAIL  beamsim (native, realtime) beside beamctl under valgrind, latch_periods 1: exit $?"; failed=1; }
kill -TERM "$ctl"; wait "$ctl"; report "beamctl, latch_periods 1 (realtime, shm://)" "$work/vg.beamctl1" $?
rm -f "/dev/shm/smartbeam.$shm"

"${VG[@]}" --log-file="$work/vg.beamlog" "$LOG" "$work/run.lcmlog" --out "$work/csv" > /dev/null
report "beamlog ($(stat -c %s "$work/run.lcmlog") byte log)" "$work/vg.beamlog" $?
[ "$failed" -eq 0 ] && echo "PASS: valgrind memcheck clean on beamgen, beamctl, beamsim, beamlog"
exit $failed
