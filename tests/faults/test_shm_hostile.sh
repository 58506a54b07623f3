#!/usr/bin/env bash
# Hostile shared memory with the real programs (issue 13, items 1, 2, 3 and 5): beamctl and beamsim
# over shm://, on the realtime clock unless said, and one thing done to their segment:
#   truncate  truncate -s 0 while both run: neither dies of SIGBUS; both exit 3 naming the cause;
#             beamctl says why its safe output could not be published (the ring is gone)
#   unlink    rm of the segment while both run: both exit 3 ("removed while in use"); beamctl
#             publishes the safe output first (the pair still shares the unlinked segment)
#   header    random bytes over the header: both exit 3 ("header overwritten"), beamctl after
#             the safe output
#   claiming  every channel-table entry set CLAIMING: both exit 3 ("channel table entry"),
#             beamctl after the safe output
#   rings     (lockstep pair) the command ring's head near 2^64, the sensor ring's head moved
#             back and its sequence words randomised: both warn ("inconsistent ring words"),
#             the loop goes on with a command for every period, both exit 0 on SIGTERM
#   fifo, symlink, device, empty   that at the path before the start: both refuse it by name
#             and kind (exit 3) and leave it as it was (a symlink's target is never created)
#   full      creation under a file size limit: beamctl exits 3 naming the segment and its
#             size, not killed by SIGXFSZ, and leaves nothing at the path
#   full_tmpfs  the same on a 4 MiB tmpfs over /dev/shm, in a private mount namespace (not
#             killed by SIGBUS either); skipped (77) with the reason where no private mount is
#             permitted (a container, a chroot, no CAP_SYS_ADMIN)
# LATCH (0 or 1): the timing contract of the table and model (default: the shipped configuration's).
# usage: test_shm_hostile.sh BEAMGEN BEAMCTL BEAMSIM SCENARIO [LATCH]
# Everything started is stopped (and the segment removed) whatever happens.
set -u
GEN=$1 CTL=$2 SIM=$3 SCEN=$4 LATCH=${5:-}
here=$(cd "$(dirname "$0")" && pwd)
. "$here/lib.sh" 11
name=hostile$$
shm_name=$name
seg=/dev/shm/smartbeam.$name
url="shm://$name"
fail() { echo "FAIL: $*"; for f in "$work"/*.err; do [ -f "$f" ] && { echo "--- $f"; tail -6 "$f"; }; done; exit 1; }
edit() { /usr/bin/python3 "$here/shm_edit.py" "$seg" "$@"; }
alive() { kill -0 "$1" 2>/dev/null; }
# waits up to 5 s for PID to exit; its exit status in $rc (255: still running, then killed)
await_exit() {
  for _ in $(seq 50); do alive "$1" || break; sleep 0.1; done
  if alive "$1"; then rc=255; kill -9 "$1" 2>/dev/null; wait "$1" 2>/dev/null; else wait "$1"; rc=$?; fi
}
# fails unless the exit status $2 of program $1 is $3; names a death by signal
expect_rc() {
  [ "$2" -ge 128 ] && [ "$2" != 255 ] && fail "$1 died of signal $(kill -l $(($2 - 128)) 2>/dev/null || echo $(($2 - 128))) (status $2)"
  [ "$2" = 255 ] && fail "$1 still ran 5 s after the fault (killed)"
  [ "$2" = "$3" ] || fail "$1: exit status $2, expected $3"
}
expect_msg() { grep -q -- "$2" "$work/$1.err" || fail "$1: no message matching \"$2\""; }

latch_set "$LATCH"
"$GEN" --out "$work/g" -q "${gen_latch[@]}" || fail "beamgen"
ctl_args=(--gains "$work/g/gains.json" --url "$url" --clock realtime --fault-after 3)
sim_args=(-f "$work/g/model.json" --url "$url" --clock realtime --duration 60 --model reduced --integrator zoh
          --disturbance noise --dist-amplitude 2 --watchdog 2)
start_pair() {
  "$CTL" "${ctl_args[@]}" 2> "$work/ctl.err" & ctl=$!; pids+=("$ctl")
  sleep 0.3
  "$SIM" "${sim_args[@]}" 2> "$work/sim.err" & sim=$!; pids+=("$sim")
  sleep 1.5
  alive "$ctl" && alive "$sim" || fail "a process died before the fault"
}

case "$SCEN" in
  truncate|unlink|header|claiming)
    start_pair
    case "$SCEN" in
      truncate) truncate -s 0 "$seg" || fail "truncate"; cause="truncated to 0 bytes\|faulted (SIGBUS, caught)" ;;
      unlink) rm "$seg" || fail "rm"; cause="removed while in use" ;;
      header) edit header-random || fail "shm_edit.py"; cause="header overwritten" ;;
      claiming) edit claiming || fail "shm_edit.py"; cause="channel table entry" ;;
    esac
    await_exit "$ctl"; rc_ctl=$rc
    await_exit "$sim"; rc_sim=$rc
    expect_rc beamctl "$rc_ctl" 3
    expect_rc beamsim "$rc_sim" 3
    expect_msg ctl "beamctl: transport lost: $seg: .*\($cause\)"
    expect_msg sim "beamsim: transport lost: $seg: .*\($cause\).*actuators at 0 V"
    if [ "$SCEN" = truncate ]; then
      expect_msg ctl "the safe output could not be published: $seg"
    else
      expect_msg ctl "published the safe output .* on the plant's behalf"
    fi
    echo "--- beamctl: $(grep -m1 'transport lost' "$work/ctl.err" | cut -c1-220)"
    echo "--- beamctl: $(grep -m1 'safe output' "$work/ctl.err" | cut -c1-220)"
    echo "--- beamsim: $(grep -m1 'transport lost' "$work/sim.err" | cut -c1-220)"
    ;;
  rings)
    # lockstep: the plant waits for every period's command, so a dead link stops the run
    ctl_args=(--gains "$work/g/gains.json" --url "$url" --clock lockstep --fault-after 3)
    sim_args=(-f "$work/g/model.json" --url "$url" --clock lockstep --duration 100000 --model reduced --integrator zoh
              --disturbance noise --dist-amplitude 2)
    start_pair
    before=$(edit head BEAM_TRUTH) || fail "shm_edit.py head"
    edit rings BEAM_CMD BEAM_SENSORS || fail "shm_edit.py rings"
    sleep 2
    after=$(edit head BEAM_TRUTH) || fail "shm_edit.py head"
    alive "$ctl" && alive "$sim" || fail "a process died after the ring words were overwritten"
    kill -TERM "$sim"; await_exit "$sim"; rc_sim=$rc
    kill -TERM "$ctl"; await_exit "$ctl"; rc_ctl=$rc
    expect_rc beamsim "$rc_sim" 0
    expect_rc beamctl "$rc_ctl" 0
    echo "periods run: $before before the corruption, $((after - before)) in the 2 s after it"
    [ $((after - before)) -ge 200 ] || fail "only $((after - before)) periods in 2 s after the corruption (the link died)"
    expect_msg sim "beamsim: warning: $seg: .* inconsistent ring words"
    expect_msg ctl "beamctl: warning: $seg: .* inconsistent ring words"
    line=$(grep "beamsim: commands" "$work/sim.err") || fail "no beamsim report"
    nocmd=$(sed -E 's/.*no-command periods ([0-9]+),.*/\1/' <<<"$line")
    [ "$nocmd" = 0 ] || fail "$nocmd periods without a command (expected every period commanded)"
    stale=$(grep -oE "stale periods [0-9]+" "$work/ctl.err" | grep -oE "[0-9]+")
    [ "${stale:-0}" -le 2 ] || fail "beamctl: $stale stale periods (old batches replayed)"
    echo "--- beamsim: $(grep -m1 'inconsistent' "$work/sim.err" | cut -c1-200)"
    echo "--- beamctl: $(grep -m1 'inconsistent' "$work/ctl.err" | cut -c1-200)"
    echo "--- beamsim: $(cut -c1-200 <<<"$line")"
    ;;
  fifo|symlink|device|empty)
    victim=$work/victim
    case "$SCEN" in
      fifo) mkfifo -m 600 "$seg"; kind="is a FIFO"; test_kind=-p ;;
      symlink) ln -s "$victim" "$seg"; kind="is a symbolic link to $victim"; test_kind=-L ;;
      device)
        mknod -m 600 "$seg" c 1 3 2> "$work/mknod.err" ||
          { echo "SKIP: no device node can be made here (mknod needs CAP_MKNOD): $(cat "$work/mknod.err")"; exit 77; }
        kind="is a character device 1:3"; test_kind=-c ;;
      empty) (umask 077; : > "$seg"); kind="an empty regular file"; test_kind=-f ;;
    esac
    timeout 10 "$CTL" "${ctl_args[@]}" 2> "$work/ctl.err"; rc_ctl=$?
    timeout 10 "$SIM" "${sim_args[@]}" 2> "$work/sim.err"; rc_sim=$?
    [ "$rc_ctl" = 124 ] && fail "beamctl ran on (the thing at $seg was replaced)"
    [ "$rc_sim" = 124 ] && fail "beamsim ran on (the thing at $seg was replaced)"
    expect_rc beamctl "$rc_ctl" 3
    expect_rc beamsim "$rc_sim" 3
    expect_msg ctl "$seg:\? $kind"
    expect_msg sim "$seg:\? $kind"
    [ $test_kind "$seg" ] || fail "$seg is no longer what was there (removed or replaced)"
    [ "$SCEN" = empty ] && { [ -s "$seg" ] && fail "the empty file was written"; }
    [ -e "$victim" ] && fail "the symlink's target $victim was created"
    echo "--- beamctl: $(head -c 220 "$work/ctl.err")"
    ;;
  full)
    (ulimit -f 1024; exec timeout 10 "$CTL" "${ctl_args[@]}") 2> "$work/ctl.err"; rc_ctl=$?
    [ "$rc_ctl" = 124 ] && fail "beamctl ran on under a 1 MiB file size limit"
    expect_rc beamctl "$rc_ctl" 3
    expect_msg ctl "$seg: cannot allocate the segment's [0-9]* bytes: File too large"
    [ -e "$seg" ] && fail "something was left at $seg"
    echo "--- file size limit: $(head -c 220 "$work/ctl.err")"
    ;;
  full_tmpfs)
    private_shm='mount --make-rprivate / && mount -t tmpfs -o size=4m tmpfs /dev/shm'
    if ! unshare -m sh -c "$private_shm" 2> "$work/unshare.err"; then
      echo "SKIP: no private mount of a tmpfs over /dev/shm here (needs a mount namespace, CAP_SYS_ADMIN):" \
           "$(tr '\n' ' ' < "$work/unshare.err")(faults.shm_hostile.full checks the same path under a file size limit)"
      exit 77
    fi
    unshare -m bash -c "$private_shm"' && exec timeout 10 "$@"' _ "$CTL" "${ctl_args[@]}" 2> "$work/ctl.err"; rc_ctl=$?
    [ "$rc_ctl" = 124 ] && fail "beamctl ran on a 4 MiB /dev/shm"
    expect_rc beamctl "$rc_ctl" 3
    expect_msg ctl "$seg: cannot allocate the segment's [0-9]* bytes: No space left on device"
    [ -e "$seg" ] && fail "something was left at $seg"
    echo "--- a 4 MiB /dev/shm: $(head -c 220 "$work/ctl.err")"
    ;;
  *) fail "unknown scenario $SCEN" ;;
esac
echo "PASS: $SCEN"
