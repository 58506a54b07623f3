#!/usr/bin/env bash
# Signals (issue 13, item 14) with the real programs on a private udpm port, recorded with
# beamrec. For each signal that ends a process by default and can be caught (SIGHUP, SIGUSR1,
# SIGUSR2, SIGALRM, SIGXCPU, SIGQUIT, SIGRTMIN+1) sent to a running beamctl beside a realtime
# beamsim: beamctl exits within 5 s with status 0 (HUP, a stop request like TERM) or 128 + n (any
# other, as if killed, so that a supervisor sees it), says so on stderr, and the last command it
# published is the safe output (0 V, SAFE | SHUTDOWN). Before, all of these killed beamctl with
# the law's last command (-200 V in the issue's run) on the actuators. SIGPIPE is ignored by
# both: beamctl keeps running after one. beamsim stopped by SIGHUP publishes its last truth message
# (FLAG_STOPPED) and exits 0. beamsim with stderr on a pipe whose reader is gone (its start-up and
# progress lines fail with EPIPE) finishes its run and writes its CSV, instead of dying of SIGPIPE.
# usage: test_signals.sh BEAMGEN BEAMCTL BEAMSIM BEAMLOG
set -u
GEN=$1 CTL=$2 SIM=$3 LOG=$4
here=$(cd "$(dirname "$0")" && pwd)
. "$here/lib.sh" 23
REC=$(dirname "$LOG")/beamrec
pass=0 fail=0
ok() { echo "  ok    $*"; pass=$((pass + 1)); }
bad() { echo "  FAIL  $*"; fail=$((fail + 1)); }
alive() { kill -0 "$1" 2>/dev/null; }
# waits up to 5 s for PID to exit; its status in $rc (255: still running, then killed)
reap() {
  for _ in $(seq 50); do alive "$1" || break; sleep 0.1; done
  if alive "$1"; then kill -9 "$1"; wait "$1" 2>/dev/null; rc=255; else wait "$1"; rc=$?; fi
}

"$GEN" --out "$work/g" -q || { echo "FAIL: beamgen"; exit 1; }
G=$work/g/gains.json M=$work/g/model.json

# the last command of a log: "flags u0 u1 ..."
last_cmd() {
  /usr/bin/python3 - "$1" <<'EOF'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1] + "/BEAM_CMD.csv")))
if not rows:
    print("none")
else:
    r = rows[-1]
    print(r["flags"], *[r[k] for k in r if k.startswith("u") and k[1:].isdigit()])
EOF
}

# run SIGNAL WANT_RC: a realtime pair, SIGNAL to beamctl after 1 s
run() {
  local sig=$1 want=$2 i=$((${3:-0}))
  local u="udpm://239.255.76.67:$((port + i))?ttl=0"
  "$REC" --url "$u" --out "$work/$sig.lcmlog" 2> /dev/null & local rec=$!; pids+=("$rec")
  sleep 0.3
  "$CTL" --gains "$G" --url "$u" --clock realtime 2> "$work/ctl_$sig.err" & local ctl=$!; pids+=("$ctl")
  sleep 0.2
  "$SIM" -f "$M" --url "$u" --clock realtime --duration 60 --model reduced --integrator zoh -q \
    2> "$work/sim_$sig.err" & local sim=$!; pids+=("$sim")
  sleep 1.0
  alive "$ctl" || { bad "SIG$sig: beamctl died before the signal: $(tail -2 "$work/ctl_$sig.err")"; return; }
  kill -"$sig" "$ctl"
  if [ "$sig" = PIPE ]; then  # ignored: still running, then stopped by SIGTERM
    sleep 0.5
    if alive "$ctl"; then ok "SIGPIPE ignored: beamctl still running 0.5 s later"; else bad "SIGPIPE killed beamctl"; fi
    kill -TERM "$ctl"
  fi
  reap "$ctl"; local rc_ctl=$rc
  kill -HUP "$sim"; reap "$sim"; local rc_sim=$rc
  sleep 0.3; kill -INT "$rec"; wait "$rec" 2>/dev/null
  "$LOG" "$work/$sig.lcmlog" --out "$work/csv_$sig" > /dev/null 2>&1
  local last; last=$(last_cmd "$work/csv_$sig" 2>/dev/null || echo "unreadable")
  read -r flags volts <<<"$last"
  local what="SIG$sig to beamctl: exit $rc_ctl (want $want), last command flags ${flags:-?} volts ${volts:-?}"
  if [ "$rc_ctl" = "$want" ] && [[ "$flags" =~ ^[0-9]+$ ]] && [ $((flags & 17)) = 17 ] \
     && /usr/bin/python3 -c "import sys; sys.exit(any(float(v) != 0 for v in sys.argv[1:]))" $volts; then
    ok "$what (SAFE|SHUTDOWN, 0 V)"
  else
    bad "$what: expected SAFE|SHUTDOWN (17) at 0 V; stderr: $(tail -1 "$work/ctl_$sig.err" | cut -c1-160)"
  fi
  if [ "$want" != 0 ] && [ "$sig" != PIPE ]; then
    grep -q "stopped by signal" "$work/ctl_$sig.err" && ok "SIG$sig: beamctl says: $(grep -o 'stopped by signal.*' "$work/ctl_$sig.err")" \
      || bad "SIG$sig: no 'stopped by signal' on beamctl's stderr"
  fi
  # the plant, stopped by SIGHUP: a clean stop (exit 0, last truth STOPPED)
  if [ "$sig" = HUP ]; then
    local stopped
    stopped=$(/usr/bin/python3 -c "
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1] + '/BEAM_TRUTH.csv')))
print(int(rows[-1]['flags']) & 4 if rows else -1)" "$work/csv_$sig" 2>/dev/null)
    [ "$rc_sim" = 0 ] && [ "${stopped:-0}" = 4 ] && ok "SIGHUP to beamsim: exit 0, last truth message FLAG_STOPPED" \
      || bad "SIGHUP to beamsim: exit $rc_sim, last truth flags & STOPPED = ${stopped:-?}"
  fi
}

echo "signals to a running beamctl (realtime, beside beamsim):"
run HUP 0 0
run USR1 $((128 + 10)) 1
run USR2 $((128 + 12)) 2
run ALRM $((128 + 14)) 3
run XCPU $((128 + 24)) 4
run QUIT $((128 + 3)) 5
rtmin1=$(( $(kill -l RTMIN) + 1 ))
run RTMIN+1 $((128 + rtmin1)) 6
run PIPE 0 7

echo "beamsim with stderr on a pipe whose reader is gone:"
/usr/bin/python3 - "$SIM" "$M" "$work/closed.csv" <<'EOF'
import os, subprocess, sys
sim, model, out = sys.argv[1:4]
r, w = os.pipe()
os.close(r)  # no reader: every write to w raises SIGPIPE (or fails with EPIPE when ignored)
p = subprocess.run([sim, "-f", model, "--csv", out, "--duration", "2", "--model", "reduced"], stderr=w, timeout=120)
os.close(w)
rows = sum(1 for _ in open(out)) if os.path.exists(out) else 0
print("exit %d, %d CSV lines" % (p.returncode, rows))
sys.exit(0 if p.returncode == 0 and rows > 1000 else 1)
EOF
[ $? -eq 0 ] && ok "beamsim finished its offline run with stderr on a closed pipe" \
  || bad "beamsim with stderr on a closed pipe did not finish (SIGPIPE?)"

echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
