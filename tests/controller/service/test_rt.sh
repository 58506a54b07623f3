#!/usr/bin/env bash
# The real-time set-up of both programs, as the service unit runs beamctl: beamctl --rt-priority
# 20 --mlock and beamsim --rt-priority 20 --mlock, a realtime pair over shm:// for about 1.5 s.
# Checks each program's start-up lines (SCHED_FIFO of the loop and of the I/O thread, mlockall),
# the threads' policy as the kernel has it (ps: the loop at FF 20, the I/O thread at FF 19), that
# the loop served periods and that both exit 0 on SIGTERM.
# Needs SCHED_FIFO (CAP_SYS_NICE or RLIMIT_RTPRIO) and mlockall (CAP_IPC_LOCK or a large enough
# RLIMIT_MEMLOCK): skipped (exit 77) with the reason where either is refused (a container, a
# chroot, a user without them).
# usage: test_rt.sh BEAMCTL BEAMSIM BEAMGEN
set -u
CTL=$1 SIM=$2 GEN=$3
work=$(mktemp -d)
name=rt$$
pids=()
cleanup() { for p in "${pids[@]}"; do kill -9 "$p" 2>/dev/null; done; wait 2>/dev/null; rm -rf "$work" "/dev/shm/smartbeam.$name"; }
trap cleanup EXIT
trap 'exit 1' INT TERM
fail() { echo "FAIL: $*"; for f in "$work"/*.err; do [ -f "$f" ] && { echo "--- $f"; tail -8 "$f"; }; done; exit 1; }

if ! chrt -f 1 true 2> "$work/chrt.err"; then
  echo "SKIP: SCHED_FIFO is not permitted here (needs CAP_SYS_NICE or RLIMIT_RTPRIO): chrt -f 1: $(cat "$work/chrt.err")"
  exit 77
fi
if ! /usr/bin/python3 -c 'import ctypes, os, sys; libc = ctypes.CDLL(None, use_errno=True)
sys.exit(0 if libc.mlockall(3) == 0 else os.strerror(ctypes.get_errno()))' 2> "$work/mlock.err"; then
  echo "SKIP: mlockall is not permitted here (needs CAP_IPC_LOCK or RLIMIT_MEMLOCK unlimited): $(cat "$work/mlock.err")"
  exit 77
fi

"$GEN" --out "$work/g" -q || fail "beamgen"
url="shm://$name"
"$CTL" --gains "$work/g/gains.json" --url "$url" --clock realtime --rt-priority 20 --mlock 2> "$work/ctl.err" &
ctl=$!; pids+=("$ctl")
sleep 0.3
"$SIM" -f "$work/g/model.json" --url "$url" --clock realtime --duration 60 --model reduced --integrator zoh \
  --rt-priority 20 --mlock 2> "$work/sim.err" &
sim=$!; pids+=("$sim")
sleep 1.5
# the kernel's view of each thread: class and real-time priority
ps -L -o tid=,cls=,rtprio=,comm= -p "$ctl" > "$work/ctl.threads"
ps -L -o tid=,cls=,rtprio=,comm= -p "$sim" > "$work/sim.threads"
echo "beamctl threads (tid class rtprio):"; sed 's/^/  /' "$work/ctl.threads"
echo "beamsim threads:"; sed 's/^/  /' "$work/sim.threads"
kill -TERM "$sim" "$ctl"
for p in "$sim" "$ctl"; do
  for _ in $(seq 50); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
done
wait "$sim"; rc_sim=$?
wait "$ctl"; rc_ctl=$?
pids=()

for line in "beamctl: control loop: SCHED_FIFO 20: ok" "beamctl: I/O thread: SCHED_FIFO 19: ok" "beamctl: mlockall: ok"; do
  grep -qF "$line" "$work/ctl.err" || fail "beamctl did not report \"$line\""
done
for line in "beamsim: simulation loop: SCHED_FIFO 20: ok" "beamsim: I/O thread: SCHED_FIFO 19: ok" "beamsim: mlockall: ok"; do
  grep -qF "$line" "$work/sim.err" || fail "beamsim did not report \"$line\""
done
# the main thread (tid = pid) is the loop; at least one other thread (the I/O thread) at FF 19
for p in ctl sim; do
  pid=${!p}
  awk -v pid="$pid" '$1 == pid && $2 == "FF" && $3 == 20 { ok = 1 } END { exit !ok }' "$work/$p.threads" ||
    fail "$p: the loop thread is not SCHED_FIFO 20"
  awk -v pid="$pid" '$1 != pid && $2 == "FF" && $3 == 19 { ok = 1 } END { exit !ok }' "$work/$p.threads" ||
    fail "$p: no thread at SCHED_FIFO 19 (the I/O thread)"
done
[ "$rc_ctl" = 0 ] || fail "beamctl: exit status $rc_ctl after SIGTERM"
[ "$rc_sim" = 0 ] || fail "beamsim: exit status $rc_sim after SIGTERM"
served=$(sed -n 's/^beamctl: stopped after \([0-9]*\) periods.*/\1/p' "$work/ctl.err")
[ "${served:-0}" -gt 100 ] || fail "beamctl served ${served:-no} periods in 1.5 s"
echo "PASS: both loops at SCHED_FIFO 20 with memory locked; beamctl answered $served periods"
