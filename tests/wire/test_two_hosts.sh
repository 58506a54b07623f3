#!/usr/bin/env bash
# Two hosts: beamsim (realtime clock, the full 20-DOF plant, exact ZOH, the shipped default table)
# in one network namespace and beamctl (realtime) in another, LCM udpm between them across a link
# that delays each datagram 500 +- 200 us each way (tc netem where the kernel has it, else
# delay_relay in a third namespace between two veth pairs): tools/run_one.sh --link-delay-us. With
# the latch one period after the boundary that follows the samples (latch_periods 1: tau of slack)
# a round trip of about 1 ms must leave the latch on time: at least 99 % of the periods latched,
# every direction really delayed (the round trip at least 2 (D - J), the relay never early), and
# the acceptance at +-200 V against the open loop (smartbeam.report, claims.acceptance).
# Skipped (exit 77) with the reason where the link cannot be made (no CAP_NET_ADMIN, ip netns
# cannot mount, no veth).
# usage: test_two_hosts.sh SOURCE_DIR BUILD_DIR
set -u
src=$1 build=$2
D=500 J=200 dur=1.0
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
trap 'exit 1' INT TERM
fail=0 pass=0
check() { if eval "$1"; then pass=$((pass + 1)); echo "ok   $2"; else fail=$((fail + 1)); echo "FAIL $2"; fi; }
common=(--duration "$dur" --model full --integrator zoh --build "$build")

# SCHED_FIFO for the plant, the controller and the relay (root is needed for the namespaces
# anyway): the suite's other tests and other builds share the two CPUs, and a realtime loop at
# normal priority behind them overran its periods (the plant itself: 46 of 337 in one such run)
"$src/tools/run_one.sh" --out "$work/mimo" --structure mimo --clock realtime --link-delay-us "$D" --link-jitter-us "$J" \
  --rt-priority 80 "${common[@]}" > "$work/mimo.out" 2>&1
rc=$?
if [ "$rc" -eq 77 ]; then
  echo "SKIP: $(sed -n 's/^run_one.sh: two hosts: //p' "$work/mimo.out" | head -1)"
  exit 77
fi
cat "$work/mimo.out"
if [ "$rc" -ne 0 ]; then
  echo "FAIL run over the link (exit $rc)"
  for f in "$work/mimo"/*.log; do echo "--- $f"; tail -20 "$f"; done
  exit 1
fi
"$src/tools/run_one.sh" --out "$work/open_loop" --open-loop "${common[@]}" > "$work/open.out" 2>&1 ||
  { echo "FAIL open-loop run"; cat "$work/open.out" "$work/open_loop"/*.log; exit 1; }

# the link's figures (run_one.sh: link.json from beamsim's report, --slack-report and the relay)
get() { /usr/bin/python3 -c "
import json, sys
v = json.load(open('$work/mimo/link.json'))
for k in sys.argv[1].split('.'):
    v = v.get(k) if isinstance(v, dict) else None
print('nan' if v is None else v)" "$1"; }
ge() { /usr/bin/python3 -c "import sys; sys.exit(0 if float(sys.argv[1]) >= float(sys.argv[2]) else 1)" "$1" "$2"; }
mode=$(get mode)
echo "     link: $mode, $D +- $J us each way"
check 'ge "$(get latched_fraction)" 0.99' "at least 99 % of the periods latched on time ($(get periods_expected) periods, $(get misses) missed, $(get late) late)"
check 'ge "$(get slack_us.p99)" 0' "the commands' slack after the delay: p50 $(get slack_us.p50) us, p99 $(get slack_us.p99) us (the slack 99 % had at least)"
check 'ge "$(get round_trip_us.p50)" $((2 * (D - J)))' \
      "the round trip (batch to its command at the plant) went through the delay: p50 $(get round_trip_us.p50) us, p99 $(get round_trip_us.p99) us (>= $((2 * (D - J))))"
if [ "$mode" = relay ]; then
  for dir in plant_to_controller controller_to_plant; do
    check 'ge "$(get relay.$dir.forwarded)" 300 && [ "$(get relay.$dir.dropped)" = 0 ]' \
          "relay ${dir//_/ }: $(get relay.$dir.forwarded) datagrams forwarded, none dropped"
    check 'ge "$(get relay.$dir.added_us.min)" $((D - J)) && ge $((D + J)) "$(get relay.$dir.added_us.p50)"' \
          "relay ${dir//_/ }: its added latency p50 $(get relay.$dir.added_us.p50) us, p99 $(get relay.$dir.added_us.p99) us, min $(get relay.$dir.added_us.min) us (never below $((D - J)), median within $((D + J)))"
  done
elif [ "$(get ping_rtt_us.avg)" != nan ]; then
  echo "     ICMP round trip of the path (netem): avg $(get ping_rtt_us.avg) us, max $(get ping_rtt_us.max) us"
fi

PYTHONPATH="$build/python" /usr/bin/python3 -m smartbeam.report --run "open_loop=$work/open_loop/csv" --run "mimo=$work/mimo/csv" \
  --out "$work/report" > "$work/report.log" 2>&1 || { echo "FAIL report"; cat "$work/report.log"; exit 1; }
/usr/bin/python3 "$src/tests/demo/acceptance.py" "$work/report/summary.json" > "$work/acc.txt"
sed 's/^/     /' "$work/acc.txt"
check 'grep -q "^mimo PASS" "$work/acc.txt"' "acceptance at the +-200 V limit on the full plant, two hosts"
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
