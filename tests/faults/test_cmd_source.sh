#!/usr/bin/env bash
# What beamsim accepts on its command channel (issue 13, items 4, 7, 9), with the real programs
# and a forging publisher (forge_cmd.c), recorded with beamrec and checked from the log and
# beamsim's report by check_cmd_source.py:
#   two_ctl        two beamctl on one channel (realtime, shm), the second with another table: the
#                  plant keeps the first (the second's commands refused, counted, reported once);
#                  SIGTERM of the first: its SHUTDOWN (0 V) frees the channel, the second takes over
#   shutdown       two forged commands with SHUTDOWN and 150 V beside beamctl (lockstep, udpm):
#                  refused (another source); the real controller keeps the loop
#   spoof          the same under the owner's source id: SHUTDOWN means 0 V, never 150 V, and the
#                  real controller takes the channel again
#   safe_volts     beamctl --safe-volts 120 stopped by SIGTERM (lockstep, udpm): its SHUTDOWN
#   safe_volts_rt  carries 120 V, the plant applies 0 V (realtime, shm: the same)
#   stop_ctl       beamctl stopped (SIGSTOP) 1 s beside a realtime plant over udpm, then continued:
#                  no command computed from data older than two periods is applied; the plant
#                  accounts for those it refused (outdated)
#   stale          a controller answering from a backlog 50 periods old with the newest period
#                  numbers (forged, lockstep, udpm): never applied (outdated)
# LATCH (0 or 1): the timing contract of the tables and model (default: the shipped configuration's);
# the forgeries follow the plant's.
# usage: test_cmd_source.sh BEAMGEN BEAMCTL BEAMSIM BEAMLOG FORGE_CMD SCENARIO [LATCH]
# Everything started is stopped (and the shm segment removed) whatever happens.
set -u
GEN=$1 CTL=$2 SIM=$3 LOG=$4 FORGE=$5 SCEN=$6 LATCH=${7:-}
here=$(cd "$(dirname "$0")" && pwd)
. "$here/lib.sh" 13
REC=$(dirname "$LOG")/beamrec
fail() { echo "FAIL: $*"; for f in "$work"/*.err "$work"/*.out; do [ -f "$f" ] && { echo "--- $f"; tail -5 "$f"; }; done; exit 1; }
alive() { kill -0 "$1" 2>/dev/null; }
# sends SIG to PID and waits up to 5 s for it to exit; its exit status in $rc (255: still running)
stop() {
  kill -"$1" "$2" 2>/dev/null
  for _ in $(seq 50); do alive "$2" || break; sleep 0.1; done
  if alive "$2"; then rc=255; else wait "$2"; rc=$?; fi
}

latch_set "$LATCH"
"$GEN" --out "$work/g" -q "${gen_latch[@]}" || fail "beamgen"
case "$SCEN" in two_ctl|safe_volts_rt) shm_name=src$$; url="shm://$shm_name" ;; esac
"$REC" --url "$url" --out "$work/run.lcmlog" 2> "$work/logger.err" & logger=$!; pids+=("$logger")
sleep 0.3
sim_common=(-f "$work/g/model.json" --url "$url" --model reduced --integrator zoh --watchdog 2)
start_sim() { "$SIM" "${sim_common[@]}" "$@" 2> "$work/sim.err" & sim=$!; pids+=("$sim"); }
start_ctl() { "$CTL" --url "$url" "${@:2}" 2> "$work/ctl$1.err" & ctl=$!; pids+=("$ctl"); }
wait_sim() {  # waits up to $1 s for beamsim to finish on its own; rc_sim
  for _ in $(seq $(($1 * 10))); do alive "$sim" || break; sleep 0.1; done
  alive "$sim" && fail "beamsim did not finish within $1 s"
  wait "$sim"; rc_sim=$?
}

case "$SCEN" in
  two_ctl)
    "$GEN" --out "$work/g2" -q "${gen_latch[@]}" --set surface.lqr_q=40 || fail "beamgen (second table)"
    start_ctl 1 --gains "$work/g/gains.json" --clock realtime; ctl1=$ctl
    sleep 0.3
    start_sim --clock realtime --duration 4 --disturbance noise --dist-amplitude 2
    sleep 0.5
    # another table, and a lower limit: the two differ also while both saturate
    start_ctl 2 --gains "$work/g2/gains.json" --clock realtime --allow-unverified --limit 120; ctl2=$ctl
    sleep 1.5
    alive "$ctl1" && alive "$ctl2" && alive "$sim" || fail "a process died on its own"
    stop TERM "$ctl1"; [ "$rc" = 0 ] || fail "beamctl 1: exit status $rc after SIGTERM"
    wait_sim 20
    stop TERM "$ctl2"; [ "$rc" = 0 ] || fail "beamctl 2: exit status $rc after SIGTERM"
    ;;
  shutdown|spoof)
    start_ctl 1 --gains "$work/g/gains.json" --clock lockstep --timeout 0.5
    "$FORGE" "$url" "$SCEN" 200 150 > "$work/forge.out" 2> "$work/forge.err" & forge=$!; pids+=("$forge")
    sleep 0.3
    # 3 s (1013 periods): after a SHUTDOWN the plant stops waiting and runs ahead of what it has
    # published by its outgoing ring (about 250 periods) before the real controller is heard again.
    # --pub-gap 1000 paces it at 2 ms a period, so that the free run after the forgery lasts
    # long enough for beamctl to be heard on a loaded host (at the default 50 us it could end the
    # run before beamctl was scheduled: the tail check then failed)
    start_sim --clock lockstep --duration 3 --pub-gap 1000
    wait_sim 60
    wait "$forge" || fail "forge_cmd: exit status $?"
    stop TERM "$ctl"; [ "$rc" = 0 ] || fail "beamctl: exit status $rc after SIGTERM"
    ;;
  safe_volts|safe_volts_rt)
    clock=lockstep; [ "$SCEN" = safe_volts_rt ] && clock=realtime
    start_ctl 1 --gains "$work/g/gains.json" --clock $clock --timeout 0.5 --safe-volts 120
    sleep 0.3
    # lockstep: a run far longer than the 1.2 s before SIGTERM (the pair runs a few thousand
    # periods a second; after the SHUTDOWN the plant stops waiting and finishes); realtime: 3 s
    dur=3; [ $clock = lockstep ] && dur=100
    start_sim --clock $clock --duration $dur --gone-after 5
    sleep 1.2
    alive "$ctl" || fail "beamctl died on its own"
    stop TERM "$ctl"; [ "$rc" = 0 ] || fail "beamctl: exit status $rc after SIGTERM"
    wait_sim 60
    ;;
  stop_ctl)
    start_ctl 1 --gains "$work/g/gains.json" --clock realtime
    sleep 0.3
    start_sim --clock realtime --duration 4
    sleep 1.5
    kill -STOP "$ctl"; sleep 1; kill -CONT "$ctl"
    wait_sim 20
    stop TERM "$ctl"; [ "$rc" = 0 ] || fail "beamctl: exit status $rc after SIGTERM"
    ;;
  stale)
    "$FORGE" "$url" stale 50 77 > "$work/forge.out" 2> "$work/forge.err" & forge=$!; pids+=("$forge")
    sleep 0.3
    start_sim --clock lockstep --duration 0.6 --cmd-timeout 0.05 --retries 0 --gone-after 3
    wait_sim 60
    stop TERM "$forge"
    ;;
  *) fail "unknown scenario $SCEN" ;;
esac
[ "$rc_sim" = 0 ] || fail "beamsim: exit status $rc_sim"
sleep 0.3
kill -INT "$logger"; wait "$logger" 2>/dev/null
"$LOG" "$work/run.lcmlog" --out "$work/csv" > /dev/null || fail "beamlog"
echo "--- beamsim: $(grep -E "second source|shut down|now owns|commands again" "$work/sim.err" | cut -c1-240)"
echo "--- beamsim: $(grep "beamsim: commands" "$work/sim.err" | cut -c1-300)"
/usr/bin/python3 "$here/check_cmd_source.py" "$SCEN" "$work/csv" "$work/g/gains.json" "$work/sim.err" ||
  fail "check_cmd_source.py $SCEN"
echo "PASS: $SCEN"
