#!/usr/bin/env bash
# Log and replay (issue 5):
#  1. a lockstep closed loop (beamctl + the fake plant) recorded with lcm-logger, all channels;
#  2. the same run again: the command stream is bit-identical (lockstep is deterministic);
#  3. the recorded sensor channel replayed with lcm-logplayer into a controller started alone
#     (no plant) with the same gains reproduces the recorded commands exactly.
# Commands are compared as the CSV text beamlog writes (17 significant digits: exact), with
# repeats (answers to re-sent batches) collapsed and the final SHUTDOWN row dropped. The table is
# the shipped one, latched one period later: a start request is answered with u(0) and u(1).
# usage: test_replay.sh BEAMCTL FAKE_PLANT BEAMGEN BEAMLOG
set -u
BEAMCTL=$1 FAKE=$2 BEAMGEN=$3 BEAMLOG=$4
work=$(mktemp -d)
pids=()
cleanup() { for p in "${pids[@]}"; do kill -9 "$p" 2>/dev/null; done; rm -rf "$work"; }
trap cleanup EXIT
trap 'exit 1' INT TERM
base=$((20000 + ($$ % 15000)))
fail=0 pass=0
check() { if eval "$1"; then pass=$((pass + 1)); echo "ok   $2"; else fail=$((fail + 1)); echo "FAIL $2"; fi; }

"$BEAMGEN" --out "$work/g" -q || exit 1
G=$work/g/gains.json
L=$(/usr/bin/python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["latch_periods"])' "$G")

stop_logger() { kill -INT "$1" 2>/dev/null; for _ in $(seq 50); do kill -0 "$1" 2>/dev/null || return 0; sleep 0.1; done; kill -9 "$1"; }

record_run() {  # record_run NAME PORT
  local url="udpm://239.255.76.67:$2?ttl=0"
  lcm-logger -q -f --lcm-url="$url&recv_buf_size=4194304" "$work/$1.lcmlog" & local lg=$!; pids+=($lg)
  sleep 0.3
  "$BEAMCTL" --gains "$G" --url "$url" --timeout 0.2 --quiet & local ctl=$!; pids+=($ctl)
  # paced 200 us per period, as beamsim paces its messages (--pub-gap): lcm-logger is a third
  # UDP receiver and drops messages of an unpaced 10 kHz burst on a loaded machine
  FAKE_PLANT_PACE_US=200 timeout 60 "$FAKE" "$G" "$url" basic "$ctl" > "$work/$1.out" || { cat "$work/$1.out"; return 1; }
  wait "$ctl"
  sleep 0.3
  stop_logger "$lg"
  "$BEAMLOG" "$work/$1.lcmlog" --out "$work/$1" > /dev/null
}

# The closed-loop stream: commands that answer a sensor period, and u(0) (and with latch_periods
# 1 u(1), for period 1). Left out: repeats (answers to re-sent batches, the same row again), and
# what the controller says after the run, whose timing is not part of the loop (a lockstep
# timeout's safe output before SIGTERM arrives, for a period after 1, the SHUTDOWN row).
commands() {  # commands CSV: period,answers,flags,u... (not the source id: one per beamctl process)
  cut -d, -f3-5,7- "$1" | awk -F, -v L="$L" 'NR > 1 && !seen[$0]++ && ($2 != -1 || $1 <= L)'
}

# The fake plant's basic scenario: u(0) (and u(1)) and the answers to its 300 periods. lcm-logger is a
# plain UDP receiver and can still lose a datagram when the machine is starved (seen under a
# parallel valgrind test, 4 of 301, despite its 4 MiB socket buffer); the loop itself never
# does (the test plant re-sends). A log missing commands is recorded again, at most 3 times,
# on a fresh port: what is compared is the loop's determinism, not the logger's luck.
FULL=$((301 + L))
port_next=$((base + 3))
record_complete() {  # record_complete NAME PORT
  local port=$2 n
  for attempt in 1 2 3; do
    record_run "$1" "$port" || return 1
    n=$(commands "$work/$1/BEAM_CMD.csv" | wc -l)
    [ "$n" -ge "$FULL" ] && return 0
    echo "note: run $1, attempt $attempt: the log holds $n of $FULL commands (logger loss); recording again"
    port=$port_next; port_next=$((port_next + 1))
  done  # (lcm-logger -f and beamlog overwrite the previous attempt's files)
}
record_complete a $base || exit 1
record_complete b $((base + 1)) || exit 1
na=$(commands "$work/a/BEAM_CMD.csv" | wc -l)
check '[ "$na" -eq "$FULL" ]' "recorded run has $na of $FULL commands"
check 'cmp -s <(commands "$work/a/BEAM_CMD.csv") <(commands "$work/b/BEAM_CMD.csv")' \
      "two lockstep runs give bit-identical command streams"

# the same over shared memory (lcm-logger cannot record shm: the test plant dumps what it receives)
for k in 1 2; do
  url="shm://replay$$"
  "$BEAMCTL" --gains "$G" --url "$url" --timeout 0.2 --quiet & ctl=$!; pids+=($ctl)
  FAKE_PLANT_DUMP="$work/shm$k.txt" timeout 60 "$FAKE" "$G" "$url" basic "$ctl" > /dev/null
  wait "$ctl"
  rm -f "/dev/shm/smartbeam.replay$$"
done
loop() { awk -v L="$L" '!seen[$0]++ && ($2 != -1 || $1 <= L)' "$1"; }
nshm=$(loop "$work/shm1.txt" | wc -l)
check 'cmp -s <(loop "$work/shm1.txt") <(loop "$work/shm2.txt") && [ "$nshm" -ge 300 ]' \
      "two lockstep runs over shm give bit-identical command streams ($nshm commands)"

# replay the sensor channel alone into a fresh controller (again, at most 3 times, when the
# replay's own log misses commands)
port=$((base + 2))
for attempt in 1 2 3; do
  url="udpm://239.255.76.67:$port?ttl=0"
  rm -rf "$work/replay" "$work/replay.lcmlog"
  lcm-logger -q -f --lcm-url="$url&recv_buf_size=4194304" "$work/replay.lcmlog" & lg=$!; pids+=($lg)
  # --timeout 60: the slowed replay stretches every gap of the recording 50 times (a start request
  # the test plant re-sent after 100 ms comes 5 s later), and a lockstep timeout meanwhile would
  # add a safe output and a second u(0) that the recorded run did not have
  "$BEAMCTL" --gains "$G" --url "$url" --timeout 60 2> "$work/replay_ctl.err" & ctl=$!; pids+=($ctl)
  sleep 0.5
  # at a fiftieth of the recorded speed (about 10 ms a period): the log player does not wait for
  # the controller, and beamctl answers only the newest period of a backlog (issue 13: a command
  # for old data is never sent), so a controller descheduled for a few periods on a loaded
  # machine would skip some; UDP buffers would also drop a burst
  lcm-logplayer --lcm-url="$url" -s 0.02 -e '^BEAM_SENSORS$' "$work/a.lcmlog"
  sleep 0.5
  kill -TERM "$ctl"; wait "$ctl"; crc=$?
  sleep 0.3
  stop_logger "$lg"
  "$BEAMLOG" "$work/replay.lcmlog" --out "$work/replay" > /dev/null
  nr=$(commands "$work/replay/BEAM_CMD.csv" | wc -l)
  [ "$crc" -ne 0 ] || [ "$nr" -ge "$na" ] && break
  echo "note: replay, attempt $attempt: the log holds $nr of $na commands (logger loss); replaying again"
  port=$port_next; port_next=$((port_next + 1))
done
check '[ "$crc" -eq 0 ]' "replay controller exits 0 on SIGTERM"
# The controller's own count says whether it saw every recorded period (a sensor datagram lost on
# its way in would also make every later command differ: a fresh start); the logger, a third UDP
# receiver, may still have missed some of its answers on a starved machine after three attempts:
# then every command it did log must be the recorded one of its period, and at least 90 % logged.
# (u(1) is the start request's second command, not a period of its own: the count is na - L.)
nctl=$(sed -nE 's/.*stopped after ([0-9]+) periods.*/\1/p' "$work/replay_ctl.err")
check '[ "${nctl:-0}" -ge $((na - L)) ]' "the replay controller answered every recorded period (${nctl:-?} of $((na - L)))"
if [ "$nr" -ge "$na" ]; then
  check 'cmp -s <(commands "$work/a/BEAM_CMD.csv") <(commands "$work/replay/BEAM_CMD.csv")' \
        "replayed sensors reproduce the recorded commands exactly ($nr of $na)"
else
  check 'awk -F, "NR == FNR { want[\$1] = \$0; next } !(\$1 in want) || want[\$1] != \$0 { bad++ } END { exit bad > 0 }" \
           <(commands "$work/a/BEAM_CMD.csv") <(commands "$work/replay/BEAM_CMD.csv") && [ $((nr * 10)) -ge $((na * 9)) ]' \
        "replayed sensors reproduce the recorded commands exactly: each of the $nr of $na the logger kept"
fi
if [ "$fail" -ne 0 ]; then diff <(commands "$work/a/BEAM_CMD.csv") <(commands "$work/replay/BEAM_CMD.csv") | head -5; fi
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
