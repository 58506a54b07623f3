#!/usr/bin/env bash
# The lockstep closed loop under load loses no period: stress-ng loads both cores (normal
# priority) while beamctl and beamsim run 3 s of the default scenario in lockstep over udpm,
# recorded by lcm-logger. Asserted: every plant period was held with its own command (no
# NO_COMMAND period; re-publishing is allowed and reported), the controller missed none, and
# the log has every period of the commands and the truth, in order. The long realtime version
# is tools/run_load.sh.
# LATCH (0 or 1): the timing contract of the table and model (default: the shipped configuration's).
# usage: test_load_lockstep.sh BEAMGEN BEAMCTL BEAMSIM BEAMLOG [LATCH]
set -u
GEN=$1 CTL=$2 SIM=$3 LOG=$4 LATCH=${5:-}
. "$(dirname "$0")/lib.sh" 17
fail() { echo "FAIL: $*"; tail -n 4 "$work"/*.err; exit 1; }
command -v stress-ng > /dev/null || fail "stress-ng is not installed (tools/install_deps.sh installs it)"

latch_set "$LATCH"
"$GEN" --out "$work/g" -q "${gen_latch[@]}" || fail beamgen
stress-ng --cpu 2 --vm 1 --vm-bytes 128M --timeout 120s --quiet & stress=$!; pids+=("$stress")
sleep 1
# the logger at SCHED_FIFO 10 where allowed (as on a bench PC): a starved logger loses datagrams
# that the loop itself never lost
rt=(chrt -f 10); "${rt[@]}" true 2>/dev/null || rt=()
"${rt[@]}" lcm-logger -q -f --lcm-url="$url&recv_buf_size=4194304" "$work/run.lcmlog" 2> "$work/logger.err" & logger=$!; pids+=("$logger")
sleep 0.3
"$CTL" --gains "$work/g/gains.json" --url "$url" --timeout 5 2> "$work/ctl.err" & ctl=$!; pids+=("$ctl")
t0=$(date +%s%N)
"$SIM" -f "$work/g/model.json" --url "$url" --duration 3 --model reduced --gone-after 0 2> "$work/sim.err" \
  || fail "beamsim exit status $?"
t1=$(date +%s%N)
kill -TERM "$ctl"; wait "$ctl" || fail "beamctl exit status $?"
sleep 0.3
kill -INT "$logger"; wait "$logger" 2>/dev/null
kill -TERM "$stress" 2>/dev/null; wait "$stress" 2>/dev/null
"$LOG" "$work/run.lcmlog" --out "$work/csv" > /dev/null || fail beamlog

line=$(grep "beamsim: commands" "$work/sim.err") || fail "no beamsim report"
get() { sed -E "s/.*$1 ([0-9]+).*/\1/" <<<"$line"; }
periods=$(grep -oE "after [0-9]+ of [0-9]+" "$work/sim.err" | awk '{print $2}')
total=$(grep -oE "after [0-9]+ of [0-9]+" "$work/sim.err" | awk '{print $4}')
cmds=$(get "commands") nocmd=$(get "no-command periods") repub=$(get "re-published")
missed=$(grep -oE "[0-9]+ missed" "$work/ctl.err" | awk '{print $1}')
echo "under stress-ng (2 cpu + 1 vm workers): $periods of $total periods in $(( (t1 - t0) / 1000000 )) ms, $cmds commands," \
     "$nocmd periods without their command, $repub re-published; controller missed $missed"
# The logger asks for a 4 MiB socket buffer; the kernel grants at most net.core.rmem_max. With
# less, a logger starved by the load can lose datagrams the loop itself never lost (bounded then).
rmem=$(cat /proc/sys/net/core/rmem_max 2>/dev/null || echo 0)
# Latched a period later, a re-publication sends the batch before the awaited command's too (k - 1,
# then k): the log's sensor periods go back by one there, which its summary counts as a gap; what
# must hold is that no period is missing from it.
L=$(/usr/bin/python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["latch_periods"])' "$work/g/gains.json")
/usr/bin/python3 - "$work/csv" "$rmem" "$([ ${#rt[@]} -gt 0 ] && echo 1 || echo 0)" "$L" <<'EOF' || exit 1
import csv, json, sys
s = json.load(open(sys.argv[1] + "/summary.json"))["channels"]
rmem = int(sys.argv[2])
rt = sys.argv[3] == "1"
latch = int(sys.argv[4])
allowed = 0 if rmem >= 4194304 and rt else 0.02
if allowed:
    print("  logger %s, net.core.rmem_max = %d: it may lose up to 2%% under load" % ("at SCHED_FIFO" if rt else "without SCHED_FIFO", rmem))
bad = []
for ch in ("BEAM_CMD", "BEAM_TRUTH", "BEAM_SENSORS"):
    c = s.get(ch, {})
    print("  log %-13s %6s messages, %s period gaps, %s repeats" % (ch, c.get("messages"), c.get("period_gaps"), c.get("period_repeats")))
    gaps = c.get("period_gaps", 0)
    if ch == "BEAM_SENSORS" and latch == 1 and c:
        seen = {int(float(r["period"])) for r in csv.DictReader(open(sys.argv[1] + "/BEAM_SENSORS.csv"))}
        gaps = len(set(range(min(seen), max(seen) + 1)) - seen) if seen else 3000
        print("  log %-13s %6d periods missing (latch_periods 1: re-published batches go back one period)" % (ch, gaps))
    if not c or gaps > allowed * 3000 or c["undecodable"] != 0:
        bad.append(ch)
if bad:
    print("FAIL: periods missing from the log of " + ", ".join(bad))
    sys.exit(1)
EOF
[ "$periods" = "$total" ] || fail "the plant stopped after $periods of $total periods"
[ "$nocmd" -eq 0 ] || fail "$nocmd periods held without their command"
[ "$cmds" -ge "$total" ] || fail "$cmds commands for $total periods"
[ "$missed" -eq 0 ] || fail "the controller missed $missed periods"
echo "PASS: no period lost under load"
