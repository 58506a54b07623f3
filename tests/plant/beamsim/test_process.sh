#!/usr/bin/env bash
# beamsim as a process: it gives up on a missing controller after --start-timeout with exit 3 and
# a clear message (the start request, and per-sample output's first answer: for period 1 + L); it
# stops cleanly (exit 0, final report) on SIGTERM while running and on SIGINT while waiting for the
# controller. The start handshake for each model given (the shipped one latches a period later
# than the other: latch_periods 1 and 0). Private LCM port; every process started here is killed
# on exit.
# usage: test_process.sh BEAMSIM MODEL.json [MODEL.json ...]
set -u
SIM=$1 MODEL=$2
MODELS=("${@:2}")
work=$(mktemp -d)
url="udpm://239.255.76.67:$((20000 + $$ % 20000))?ttl=0"
pid=""
cleanup() { [ -n "$pid" ] && kill -9 "$pid" 2>/dev/null; rm -rf "$work"; }
trap cleanup EXIT
pass=0 fail=0
ok() { echo "  ok  $*"; pass=$((pass + 1)); }
bad() { echo "FAIL: $*"; sed 's/^/    /' "$work/err"; fail=$((fail + 1)); }
now_ms() { date +%s%3N; }

for M in "${MODELS[@]}"; do
L=$(/usr/bin/python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["controller"]["latch_periods"])' "$M")
# 1. nobody answers the start request
t0=$(now_ms)
timeout 20 "$SIM" -f "$M" --url "$url" --start-timeout 0.5 2> "$work/err"
rc=$? el=$(( $(now_ms) - t0 ))
if [ "$rc" -eq 3 ] && grep -q "no controller answered the start request on BEAM_SENSORS within 0.5 s" "$work/err" && [ "$el" -lt 5000 ]; then
  ok "latch_periods $L, no controller: exit 3 after ${el} ms: $(grep 'no controller' "$work/err")"
else bad "latch_periods $L, no controller: exit $rc after $el ms"; fi

# 2. per-sample output: the same, for period 0's samples (the command for period 1 + L)
timeout 20 "$SIM" -f "$M" --url "$url" --start-timeout 0.3 --output sample 2> "$work/err"
rc=$?
if [ "$rc" -eq 3 ] && grep -q "no controller answered period 0's samples" "$work/err" \
   && grep -q "beamsim: failed after $((1 + L)) of" "$work/err"; then
  ok "latch_periods $L, per-sample, no controller: exit 3 after $((1 + L)) periods"
else bad "latch_periods $L, per-sample, no controller: exit $rc"; fi

# 3. SIGINT while waiting for the controller
timeout 60 "$SIM" -f "$M" --url "$url" --start-timeout 30 2> "$work/err" &
pid=$!
sleep 0.5
kill -INT "$pid"
for _ in $(seq 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.05; done
if kill -0 "$pid" 2>/dev/null; then bad "latch_periods $L: still running 5 s after SIGINT"
else
  wait "$pid"; rc=$?; pid=""
  if [ "$rc" -eq 0 ] && grep -q "beamsim: stopped after 0 of" "$work/err"; then ok "latch_periods $L, SIGINT while waiting: exit 0"
  else bad "latch_periods $L, SIGINT while waiting: exit $rc"; fi
fi
done

# 4. SIGTERM during a long open-loop run
timeout 60 "$SIM" -f "$MODEL" --url "$url" --open-loop --integrator zoh --duration 100000 --pub-gap 0 2> "$work/err" &
pid=$!
sleep 0.5
kill -TERM "$pid"
t0=$(now_ms)
for _ in $(seq 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.05; done
if kill -0 "$pid" 2>/dev/null; then bad "still running 5 s after SIGTERM"
else
  wait "$pid"; rc=$?; pid=""
  el=$(( $(now_ms) - t0 ))
  if [ "$rc" -eq 0 ] && grep -q "beamsim: stopped after" "$work/err"; then ok "SIGTERM: exit 0 within ${el} ms: $(grep 'stopped after' "$work/err" | cut -c1-110)"
  else bad "SIGTERM: exit $rc"; fi
fi

# 5. SIGTERM in the realtime clock
timeout 60 "$SIM" -f "$MODEL" --url "$url" --open-loop --clock realtime --duration 1000 2> "$work/err" &
pid=$!
sleep 0.5
kill -TERM "$pid"
for _ in $(seq 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.05; done
if kill -0 "$pid" 2>/dev/null; then bad "realtime: still running 5 s after SIGTERM"
else
  wait "$pid"; rc=$?; pid=""
  if [ "$rc" -eq 0 ] && grep -q "beamsim: stopped after" "$work/err"; then ok "realtime SIGTERM: exit 0: $(grep 'stopped after' "$work/err" | cut -c1-110)"
  else bad "realtime SIGTERM: exit $rc"; fi
fi

echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
