#!/usr/bin/env bash
# The shm-to-LCM mirror (issue 16):
#  1. a lockstep run over shm:// (beamsim, reduced model, ZOH, and beamctl) mirrored by beambridge
#     to a private udpm port on the loopback (ttl=0) and recorded there by lcm-logger;
#  2. the log decodes (beamlog) and holds what the bridge forwarded, and its counts are the loop's
#     own, the bridge's drops added (0 in lockstep): sensor batches + truth = beamsim's messages
#     published, truth = its periods + the last one, commands = beamctl's periods + the
#     SHUTDOWN (answers to re-sent batches apart; latched one period later, as the shipped table
#     is, + u(1) of each start request), one status per command;
#  3. the sensor channel of that log replayed with lcm-logplayer into a fresh controller
#     reproduces the recorded commands bit for bit (as wire.replay does for a udpm run), and the
#     controller answers every period the recorded one did;
#  4. the bridge exits 3 naming the segment when it is removed, 0 with its counts on SIGTERM, and
#     2 on a bad command line (--to shm://, --from an LCM URL).
# lcm-logger is a plain UDP receiver and may lose a datagram on a starved machine, which the
# bridge cannot see, and a starved bridge sends what queued meanwhile back to back (the log's
# times are the logger's): a log short of what the bridge forwarded, a run with drops or a replay
# that skipped a period is recorded again, at most 3 times, on fresh ports. Everything started is
# stopped whatever happens.
# usage: test_bridge.sh BEAMGEN BEAMCTL BEAMSIM BEAMLOG BEAMBRIDGE
set -u
GEN=$1 CTL=$2 SIM=$3 LOG=$4 BRIDGE=$5
work=$(mktemp -d)
name=bridge$$
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill -9 "$p" 2>/dev/null; done
  wait 2>/dev/null
  rm -f "/dev/shm/smartbeam.$name" "/dev/shm/smartbeam.${name}b" "/dev/shm/smartbeam.${name}c"
  if [ -n "${KEEP:-}" ]; then echo "kept $work"; else rm -rf "$work"; fi
}
trap cleanup EXIT
trap 'exit 1' INT TERM
port_next=$((20000 + ($$ * 11) % 20000))
fail=0 pass=0
check() { if eval "$1"; then pass=$((pass + 1)); echo "ok   $2"; else fail=$((fail + 1)); echo "FAIL $2"; fi; }
alive() { kill -0 "$1" 2>/dev/null; }
# stop SIG PID: sends SIG and waits up to 5 s for the exit; its status in $rc (255: still running)
stop() {
  kill -"$1" "$2" 2>/dev/null
  for _ in $(seq 50); do alive "$2" || break; sleep 0.1; done
  if alive "$2"; then rc=255; kill -9 "$2"; else wait "$2"; rc=$?; fi
}
# ready FILE: waits up to 5 s for the bridge's start line (it has subscribed)
ready() { for _ in $(seq 100); do grep -q "reading .* channels" "$1" 2>/dev/null && return 0; sleep 0.05; done; return 1; }
# logger_ready PORT: waits up to 5 s for lcm-logger's socket on its private port (it joins the
# group in lcm_create and subscribes right after; what comes before that is not recorded)
logger_ready() {
  for _ in $(seq 100); do [ -n "$(ss -Huan "sport = :$1")" ] && { sleep 0.1; return 0; }; sleep 0.05; done
  echo "lcm-logger has no socket on port $1 after 5 s"; return 1
}
# the bridge's count of a channel: forwarded F, dropped D
fwd() { sed -nE "s/^beambridge: $2: ([0-9]+) forwarded, ([0-9]+) dropped.*/\\$3/p" "$1"; }
logged() { /usr/bin/python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['channels'].get(sys.argv[2], {}).get('messages', 0))" "$@"; }
# The closed-loop stream (as wire.replay): period, answers, flags, volts of the commands that
# answer a sensor period, and u(0) (and with latch_periods 1 u(1), for period 1); repeats (answers
# to re-sent batches: the same row again, not always next to the first, as beamsim re-publishes the
# period before the newest too) collapsed.
commands() { cut -d, -f3-5,7- "$1" | awk -F, -v L="$L" 'NR > 1 && !seen[$0]++ && ($2 != -1 || $1 <= L)'; }
# answers to re-sent batches (beamctl sends the command it sent for the period again, not counted in
# its periods; a re-sent start request is answered with a new u(0), counted)
repeats() { cut -d, -f3-5,7- "$1" | awk -F, 'NR > 1 && $2 != -1 && seen[$0]++ { n++ } END { print n + 0 }'; }
# u(0) commands: one per start request answered (each one of beamctl's periods, with u(1) beside it
# when latched one period later)
starts() { cut -d, -f3-5 "$1" | awk -F, 'NR > 1 && $1 == 0 && $2 == -1 { n++ } END { print n + 0 }'; }

t_start=$(date +%s%N) t_run=0
"$GEN" --out "$work/g" -q || exit 1
G=$work/g/gains.json
L=$(/usr/bin/python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["latch_periods"])' "$G")

# record_run DIR: the shm run, mirrored and logged, in DIR; 0 when the log is complete
record_run() {
  local d=$work/$1 port=$port_next
  port_next=$((port_next + 1))
  mkdir -p "$d"
  local mirror="udpm://239.255.76.67:$port?ttl=0"
  timeout 60 lcm-logger -q -f --lcm-url="$mirror&recv_buf_size=4194304" "$d/run.lcmlog" 2> "$d/logger.err" & local lg=$!
  pids+=($lg)
  logger_ready "$port" || return 2
  timeout 60 "$BRIDGE" --from "shm://$name" --to "$mirror" 2> "$d/bridge.err" & local br=$!; pids+=($br)
  ready "$d/bridge.err" || { echo "no start line from the bridge"; cat "$d/bridge.err"; return 2; }
  timeout 60 "$CTL" --gains "$G" --url "shm://$name" --timeout 2 2> "$d/ctl.err" & local ctl=$!; pids+=($ctl)
  # subscribed (its start line) before the plant's start request: else the bridge sees a request
  # the controller missed, and the replayed log has one u(0) more than the run
  for _ in $(seq 100); do grep -q "clock, batched input on" "$d/ctl.err" && break; sleep 0.05; done
  # paced at 200 us a message (--pub-gap), as wire.replay paces its plant: lcm-logger queues at most 30
  # messages for its one subscription (LCM 1.3) and drops the rest when the machine starves it
  timeout 60 "$SIM" -f "$work/g/model.json" --url "shm://$name" --model reduced --integrator zoh --duration 0.3 \
    --pub-gap 200 --start-timeout 10 2> "$d/sim.err" || { echo "beamsim failed"; tail -3 "$d/sim.err"; return 2; }
  stop TERM "$ctl"; [ "$rc" -eq 0 ] || { echo "beamctl: exit $rc after SIGTERM"; tail -3 "$d/ctl.err"; return 2; }
  stop INT "$br"; brc=$rc
  sleep 0.3
  stop INT "$lg"
  rm -f "/dev/shm/smartbeam.$name"
  "$LOG" "$d/run.lcmlog" --out "$d/csv" > /dev/null; logrc=$?
  [ "$brc" -eq 0 ] && [ "$logrc" -eq 0 ] || return 0  # (checked below)
  local ch short=0 drops=0
  for ch in BEAM_SENSORS BEAM_CMD BEAM_CTRL_STATUS BEAM_TRUTH; do
    [ "$(logged "$d/csv/summary.json" $ch)" = "$(fwd "$d/bridge.err" $ch 1)" ] || short=1
    drops=$((drops + $(fwd "$d/bridge.err" $ch 2)))
  done
  [ "$short" -eq 0 ] && [ "$drops" -eq 0 ] && return 0
  echo "note: run $1: the log holds less than the bridge forwarded (logger loss: $short) or the bridge dropped $drops"
  return 1
}
# replay_log DIR: the sensor channel of DIR's log replayed into a fresh controller (udpm), its
# commands recorded by lcm-logger in $work/replay; slowly (-s 0.02: at least 20 ms a period): the
# player does not wait, and beamctl answers only the newest period of a backlog (README: logging,
# replay). 0 when the controller answered every period the recorded one did and all is logged.
replay_log() {
  local port=$port_next
  port_next=$((port_next + 1))
  local url="udpm://239.255.76.67:$port?ttl=0"
  rm -rf "$work/replay" "$work/replay.lcmlog"
  timeout 60 lcm-logger -q -f --lcm-url="$url&recv_buf_size=4194304" "$work/replay.lcmlog" & local lg=$!; pids+=($lg)
  logger_ready "$port" || return 1
  timeout 60 "$CTL" --gains "$G" --url "$url" --timeout 60 2> "$work/replay_ctl.err" & local ctl=$!; pids+=($ctl)
  for _ in $(seq 100); do grep -q "clock, batched input on" "$work/replay_ctl.err" && break; sleep 0.05; done
  timeout 60 lcm-logplayer --lcm-url="$url" -s 0.02 -e '^BEAM_SENSORS$' "$1/run.lcmlog" > /dev/null
  sleep 0.3
  stop TERM "$ctl"; crc=$rc
  sleep 0.2
  stop INT "$lg"
  "$LOG" "$work/replay.lcmlog" --out "$work/replay" > /dev/null
  na=$(commands "$1/csv/BEAM_CMD.csv" | wc -l)
  nr=$(commands "$work/replay/BEAM_CMD.csv" | wc -l)
  N=$(sed -nE 's/^beamctl: stopped after ([0-9]+) periods.*/\1/p' "$1/ctl.err")
  nctl=$(sed -nE 's/.*stopped after ([0-9]+) periods.*/\1/p' "$work/replay_ctl.err")
  [ "$crc" -ne 0 ] || { [ "$nr" -ge "$na" ] && [ "${nctl:-0}" -eq "${N:--1}" ]; }
}
# The smallest gap between two sensor batches in a log [us]: the log's times are lcm-logger's, at
# arrival; a bridge descheduled for a while sends what queued meanwhile back to back, and the
# replay then delivers those batches as a backlog, of which beamctl answers only the newest.
min_gap() { awk -F, 'NR > 1 && $3 == 0 { if (p) { g = $1 - p; if (m == "" || g < m) m = g } p = $1 } END { print m }' "$1"; }

# Recorded and replayed again, at most 3 times, when lcm-logger lost messages or the replay's
# controller skipped a period (the log's timing squeezed, or a starved machine).
for attempt in 1 2 3; do
  record_run "a$attempt"; r=$?
  [ "$r" -eq 2 ] && exit 1
  [ "$r" -eq 0 ] || continue
  t_run=$(date +%s%N)
  replay_log "$work/a$attempt" && break
  echo "note: attempt $attempt: the replay's log holds $nr of $na commands, its controller answered ${nctl:-?} of ${N:-?} periods (smallest gap between two sensor batches in the recorded log: $(min_gap "$work/a$attempt/csv/BEAM_SENSORS.csv") us); recording again"
done
t_replay=$(date +%s%N)
d=$work/a$attempt
check '[ "$brc" -eq 0 ]' "beambridge exits 0 on SIGINT (attempt $attempt)"
check '[ "$logrc" -eq 0 ]' "the log of the shm run decodes (beamlog: $(grep -c . "$d/csv/BEAM_CMD.csv" 2>/dev/null) command rows)"
grep -E "^beambridge: (BEAM_|total)" "$d/bridge.err" | sed 's/^/  /'
for ch in BEAM_SENSORS BEAM_CMD BEAM_CTRL_STATUS BEAM_TRUTH; do
  eval "L_$ch=$(logged "$d/csv/summary.json" $ch) F_$ch=$(fwd "$d/bridge.err" $ch 1) D_$ch=$(fwd "$d/bridge.err" $ch 2)"
done
P=$(sed -nE 's/.*messages published ([0-9]+),.*/\1/p' "$d/sim.err")
K=$(sed -nE 's/^beamsim: done after ([0-9]+) of.*/\1/p' "$d/sim.err")
O=$(sed -nE 's/.*overflow in [0-9]+ out ([0-9]+).*/\1/p' "$d/ctl.err")
R=$(repeats "$d/csv/BEAM_CMD.csv") U0=$(starts "$d/csv/BEAM_CMD.csv")
echo "  loop: beamsim $K periods, $P messages published; beamctl $N periods, $O outputs lost to its overflow; $R repeated commands; $U0 start requests answered (latch_periods $L)"
check '[ "$L_BEAM_SENSORS" = "$F_BEAM_SENSORS" ] && [ "$L_BEAM_CMD" = "$F_BEAM_CMD" ] && [ "$L_BEAM_CTRL_STATUS" = "$F_BEAM_CTRL_STATUS" ] && [ "$L_BEAM_TRUTH" = "$F_BEAM_TRUTH" ]' \
      "the log holds every message the bridge forwarded ($L_BEAM_SENSORS sensor batches, $L_BEAM_CMD commands, $L_BEAM_CTRL_STATUS statuses, $L_BEAM_TRUTH truth)"
check '[ $((D_BEAM_SENSORS + D_BEAM_CMD + D_BEAM_CTRL_STATUS + D_BEAM_TRUTH)) -eq 0 ]' "the bridge dropped nothing in lockstep"
check '[ $((L_BEAM_SENSORS + D_BEAM_SENSORS + L_BEAM_TRUTH + D_BEAM_TRUTH)) -eq "${P:--1}" ]' \
      "sensor batches + truth in the log + dropped = beamsim's messages published (${P:-?})"
check '[ $((L_BEAM_TRUTH + D_BEAM_TRUTH)) -eq $((${K:--9} + 1)) ]' "truth messages = beamsim's periods + its last ($K + 1)"
# (latched one period later a start request, one period, is answered with two commands: u(0), u(1))
check '[ "${O:-x}" = 0 ] && [ $((L_BEAM_CMD + D_BEAM_CMD - R)) -eq $((${N:--9} + 1 + L * U0)) ]' \
      "commands in the log + dropped - repeats = beamctl's periods + the SHUTDOWN + u(1) of each start ($N + 1 + $L x $U0)"
check '[ $((L_BEAM_CTRL_STATUS + D_BEAM_CTRL_STATUS)) -eq $((L_BEAM_CMD + D_BEAM_CMD)) ]' "one status per command"
check '[ "$crc" -eq 0 ]' "replay controller exits 0 on SIGTERM"
check '[ "${nctl:-0}" -eq "$N" ]' "the replay controller answered every recorded period (${nctl:-?} of $N)"
check '[ "$na" -ge 100 ] && cmp -s <(commands "$d/csv/BEAM_CMD.csv") <(commands "$work/replay/BEAM_CMD.csv")' \
      "the shm run's sensors replayed with lcm-logplayer reproduce its commands bit for bit ($nr of $na)"
if ! cmp -s <(commands "$d/csv/BEAM_CMD.csv") <(commands "$work/replay/BEAM_CMD.csv"); then
  diff <(commands "$d/csv/BEAM_CMD.csv") <(commands "$work/replay/BEAM_CMD.csv") | head -5
fi

# the segment removed under the bridge: exit 3 naming it, within a second at normal priority; under
# SCHED_IDLE (--idle) the bridge runs only when a CPU has nothing else to do, so on a loaded host
# (the suite runs two tests at once) its look at the segment comes when the load leaves it one:
# within 10 s there
# removed NAME BOUND_MS WHAT [BRIDGE OPTIONS...]
removed() {
  local b=$1 bound=$2 what=$3
  shift 3
  timeout 30 "$BRIDGE" --from "shm://$b" --to "udpm://239.255.76.67:$port_next?ttl=0" "$@" 2> "$work/lost.err" & br=$!
  pids+=($br)
  ready "$work/lost.err"
  if [ "$*" = --idle ]; then
    check 'grep -q "SCHED_IDLE" "$work/lost.err" && ! grep -q "warning: --idle" "$work/lost.err"' "--idle: $(grep -o 'reading.*' "$work/lost.err")"
  fi
  rm -f "/dev/shm/smartbeam.$b"
  t0=$(date +%s%N)
  for _ in $(seq $((bound / 20 + 1))); do alive "$br" || break; sleep 0.02; done
  ms=$((($(date +%s%N) - t0) / 1000000))
  stop TERM "$br"
  check '[ "$rc" -eq 3 ] && [ "$ms" -lt "$bound" ] && grep -q "source lost: /dev/shm/smartbeam.$b: removed while in use" "$work/lost.err"' \
        "segment removed ($what): exit $rc after $ms ms (bound $bound): $(grep -o 'source lost.*use' "$work/lost.err")"
}
removed "${name}b" 1000 "normal priority"
removed "${name}c" 10000 "SCHED_IDLE" --idle
b=${name}b
# SIGTERM: exit 0 with the counts
timeout 20 "$BRIDGE" --from "shm://$b" --to "udpm://239.255.76.67:$port_next?ttl=0" 2> "$work/term.err" & br=$!; pids+=($br)
ready "$work/term.err"
stop TERM "$br"
rm -f "/dev/shm/smartbeam.$b"
check '[ "$rc" -eq 0 ] && grep -q "^beambridge: total: 0 forwarded, 0 dropped" "$work/term.err"' "SIGTERM: exit $rc with the counts"
# bad command lines: exit 2, nothing created
timeout 10 "$BRIDGE" --from "shm://$b" --to "shm://x$b" 2> "$work/bad.err"; r1=$?
timeout 10 "$BRIDGE" --from "udpm://239.255.76.67:7667?ttl=0" --to "udpm://239.255.76.67:7668?ttl=0" 2>> "$work/bad.err"; r2=$?
timeout 10 "$BRIDGE" --from "shm://$b" 2>> "$work/bad.err"; r3=$?
check '[ "$r1$r2$r3" = 222 ] && [ ! -e "/dev/shm/smartbeam.$b" ] && [ ! -e "/dev/shm/smartbeam.x$b" ] && [ "$(wc -l < "$work/bad.err")" -eq 3 ]' \
      "bad command lines: exit $r1 $r2 $r3, nothing created"
sed 's/^/  /' "$work/bad.err"
t_end=$(date +%s%N)
echo "times: $attempt attempt(s); the last recorded $(((t_run - t_start) / 1000000)) ms after the start (beamgen included), replayed in $(((t_replay - t_run) / 1000000)) ms; the rest $(((t_end - t_replay) / 1000000)) ms"
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
