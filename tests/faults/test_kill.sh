#!/usr/bin/env bash
# Fault tests with the real programs, both on the realtime clock (the default table's tau), over
# shm:// (the transport that meets the timing contract's Delta slack on one host: udpm's round trip
# does not, so a realtime plant would hold nearly every command over; SPEC.md section 8), recorded
# with beamrec and checked from the log by check_faults.py:
#   plant    kill -9 beamsim mid-run; start it again; then SIGTERM beamsim and beamctl
#   ctl      kill -9 beamctl mid-run; start it again; then SIGTERM both
#   shm      the same two kills over shared memory: kill -9 both, start both again on the
#            segment the dead processes left behind; the loop must run again, in lockstep so
#            that every period must have its command
#   plant_lockstep  as plant, with beamctl on the lockstep clock (--timeout 1.5 tau) against
#            the realtime plant: the data-triggered configuration for a DAQ on its own clock
# LATCH (0 or 1): the timing contract of the table and model (default: the shipped configuration's).
# usage: test_kill.sh BEAMGEN BEAMCTL BEAMSIM BEAMLOG SCENARIO [LATCH]
# Everything started is stopped (and the shm segment removed) whatever happens.
set -u
GEN=$1 CTL=$2 SIM=$3 LOG=$4 SCEN=$5 LATCH=${6:-}
here=$(cd "$(dirname "$0")" && pwd)
. "$here/lib.sh" 7
name=kill$$
shm_name=$name
fail() { echo "FAIL: $*"; for f in "$work"/*.err; do [ -f "$f" ] && { echo "--- $f"; tail -5 "$f"; }; done; exit 1; }

latch_set "$LATCH"
"$GEN" --out "$work/g" -q "${gen_latch[@]}" || fail "beamgen"
url="shm://$name"
REC=$(dirname "$LOG")/beamrec
tau=$(/usr/bin/python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['tau_s'])" "$work/g/gains.json")
clock=(--clock realtime)
[ "$SCEN" = plant_lockstep ] && clock=(--clock lockstep --timeout "$(/usr/bin/python3 -c "print(1.5 * $tau)")")
ctl_args=(--gains "$work/g/gains.json" --url "$url" "${clock[@]}" --fault-after 3)
sim_args=(-f "$work/g/model.json" --url "$url" --clock realtime --duration 60 --model reduced --integrator zoh
          --disturbance noise --dist-amplitude 2 --watchdog 2)

start_ctl() { "$CTL" "${ctl_args[@]}" 2> "$work/ctl$1.err" & ctl=$!; pids+=("$ctl"); }
start_sim() { "$SIM" "${sim_args[@]}" "${@:2}" 2> "$work/sim$1.err" & sim=$!; pids+=("$sim"); }
alive() { kill -0 "$1" 2>/dev/null; }
# sends SIG to PID and waits up to 5 s for it to exit; its exit status in $rc (255: still running)
stop() {
  kill -"$1" "$2" 2>/dev/null
  for _ in $(seq 50); do alive "$2" || break; sleep 0.1; done
  if alive "$2"; then rc=255; else wait "$2"; rc=$?; fi
}

case "$SCEN" in
  plant|ctl|plant_lockstep)
    "$REC" --url "$url" --out "$work/run.lcmlog" 2> "$work/logger.err" & logger=$!; pids+=("$logger")
    sleep 0.3
    start_ctl 1; sleep 0.3; start_sim 1
    sleep 1.5
    if [ "$SCEN" != ctl ]; then
      alive "$sim" || fail "beamsim died on its own"
      kill -9 "$sim"; wait "$sim" 2>/dev/null
      sleep 0.5
      alive "$ctl" || fail "beamctl did not survive the plant's death"
      start_sim 2 --disturbance impulse --dist-amplitude 2000  # the beam is moving when the plant returns
    else
      alive "$ctl" || fail "beamctl died on its own"
      kill -9 "$ctl"; wait "$ctl" 2>/dev/null
      sleep 0.5
      alive "$sim" || fail "beamsim did not survive the controller's death"
      start_ctl 2
    fi
    sleep 1.5
    stop TERM "$sim"; rc_sim=$rc; sleep 0.2
    stop TERM "$ctl"; rc_ctl=$rc; sleep 0.3
    kill -INT "$logger"; wait "$logger" 2>/dev/null
    [ "$rc_sim" = 0 ] || fail "beamsim: exit status $rc_sim after SIGTERM (expected 0 within 5 s)"
    [ "$rc_ctl" = 0 ] || fail "beamctl: exit status $rc_ctl after SIGTERM (expected 0 within 5 s)"
    "$LOG" "$work/run.lcmlog" --out "$work/csv" > /dev/null || fail "beamlog"
    /usr/bin/python3 "$here/check_faults.py" "$SCEN" "$work/csv" "$work/g/gains.json" || fail "check_faults.py $SCEN"
    echo "--- beamctl: $(tail -1 "$work/ctl1.err" | cut -c1-200)"
    echo "--- beamsim: $(tail -1 "$work/sim1.err" | cut -c1-200)"
    ;;
  shm)
    start_ctl 1; sleep 0.3; start_sim 1
    sleep 1.0
    alive "$ctl" && alive "$sim" || fail "a process died on its own"
    kill -9 "$ctl" "$sim"; wait 2>/dev/null
    [ -e "/dev/shm/smartbeam.$name" ] || fail "the segment is gone after kill -9 (expected it left behind)"
    echo "left behind: $(stat -c '%n %a %U %s bytes' "/dev/shm/smartbeam.$name")"
    # the second pair runs in lockstep on the recovered segment: the plant waits for every
    # period's command, so every message the segment carries must arrive, whatever the host's
    # scheduling does (the realtime deadlines are the other scenarios' subject)
    ctl_args=(--gains "$work/g/gains.json" --url "$url" --clock lockstep --fault-after 3)
    start_ctl 2; sleep 0.3
    start_sim 2 --clock lockstep --duration 1.5
    for _ in $(seq 300); do alive "$sim" || break; sleep 0.1; done
    alive "$sim" && fail "beamsim in lockstep on the recovered segment did not finish 1.5 s in 30 s"
    wait "$sim"; rc_sim=$?
    stop TERM "$ctl"; rc_ctl=$rc
    [ "$rc_sim" = 0 ] || fail "beamsim: exit status $rc_sim on the recovered segment"
    [ "$rc_ctl" = 0 ] || fail "beamctl: exit status $rc_ctl after SIGTERM"
    # the second pair ran the loop: every period of the plant's run had its command
    line=$(grep "beamsim: commands" "$work/sim2.err") || fail "no beamsim report"
    cmds=$(sed -E 's/.*commands ([0-9]+),.*/\1/' <<<"$line")
    nocmd=$(sed -E 's/.*no-command periods ([0-9]+),.*/\1/' <<<"$line")
    done_k=$(grep -oE "after [0-9]+ of" "$work/sim2.err" | grep -oE "[0-9]+" | head -1)
    echo "second run on the recovered segment: $done_k periods, $cmds commands applied, $nocmd without a command"
    [ "$done_k" -ge 500 ] || fail "the lockstep run stopped after $done_k periods (expected 506)"
    [ "$nocmd" = 0 ] && [ "$cmds" = "$done_k" ] || fail "$cmds commands for $done_k periods on the recovered segment (expected one per period)"
    grep -q "FLAG_SHUTDOWN\|stopped after" "$work/ctl2.err" || fail "no beamctl report"
    echo "--- beamctl: $(tail -1 "$work/ctl2.err" | cut -c1-200)"
    ;;
  *) fail "unknown scenario $SCEN" ;;
esac
echo "PASS: $SCEN"
