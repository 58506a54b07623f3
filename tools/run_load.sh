#!/usr/bin/env bash
# Load test (documented command, not part of the test suite): the closed loop on the realtime
# clock while stress-ng loads both cores, then a lockstep run under the same load.
#
# usage: tools/run_load.sh [--minutes M] [--lockstep-seconds S] [--out DIR] [--no-stress]
#   --minutes M            realtime run length (default 10)
#   --lockstep-seconds S   simulated seconds of the lockstep run under load (default 20)
#   --out DIR              keep logs, CSVs and results.json here (default: a temporary folder)
#   --no-stress            the same runs without stress-ng (the anchor)
#
# Realtime run, 1 kHz (the default table's tau): beamctl --clock realtime on CPU 1 (SCHED_FIFO 80,
# mlockall, cpu_dma_latency 0), beamsim --clock realtime (SCHED_FIFO 70, reduced model, exact ZOH,
# band-limited noise on the tip), lcm-logger (SCHED_FIFO 60) on a private udpm port;
# stress-ng --cpu 2 --vm 1 --io 1 at normal priority for the whole run. Reports: the controller's
# wake-up latency (p50, p99, p99.9, max) next to cyclictest's under the same load (the anchor)
# and deadline misses (woke later than tau - offset; after a stall the wake-ups already past are
# skipped and counted, as cyclictest does), its
# missed periods (no data in time: safe output) and faults; the plant's periods without a new
# command, late commands and overruns; RSS of each process at start (after 5 s) and at the end;
# and the gaps in the logged period indices of every channel (beamlog).
# Lockstep run: beamctl and beamsim lockstep (no real-time priority) under the same stress: the
# plant must never hold a period without its command (re-publishing is allowed and counted).
# Exit status 0 when the lockstep run lost no period, 1 otherwise, 2 bad command line.
set -euo pipefail
cd "$(dirname "$0")/.."
minutes=10 lsecs=20 out="" stress=1
while [ $# -gt 0 ]; do
  case "$1" in
    --minutes) minutes=$2; shift 2 ;;
    --lockstep-seconds) lsecs=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --no-stress) stress=0; shift ;;
    -h|--help) awk 'NR > 1 && /^#/ {sub(/^# ?/, ""); print; next} NR > 1 {exit}' "$0"; exit 0 ;;
    *) echo "run_load.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
done
[[ "$minutes" =~ ^[0-9]+([.][0-9]+)?$ ]] || { echo "run_load.sh: --minutes $minutes: expected a number" >&2; exit 2; }
[[ "$lsecs" =~ ^[0-9]+([.][0-9]+)?$ ]] || { echo "run_load.sh: --lockstep-seconds $lsecs: expected a number" >&2; exit 2; }

tools/install_deps.sh --bench >&2
cmake -S . -B build-release -G Ninja -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build build-release > /dev/null
B=build-release
if [ -z "$out" ]; then out=$(mktemp -d); keep=0; else mkdir -p "$out"; keep=1; fi
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  sleep 0.3
  for p in "${pids[@]}"; do kill -9 "$p" 2>/dev/null || true; done
  [ "$keep" -eq 1 ] || rm -rf "$out"
}
trap cleanup EXIT
trap 'exit 1' INT TERM
say() { echo "run_load: $*" >&2; }
rss_kb() { awk '/^VmRSS:/ {print $2}' "/proc/$1/status" 2>/dev/null || echo 0; }
hwm_kb() { awk '/^VmHWM:/ {print $2}' "/proc/$1/status" 2>/dev/null || echo 0; }

"$B/bin/beamgen" -q --out "$out/gen"
secs=$(awk "BEGIN {printf \"%d\", $minutes * 60}")
port=$((20000 + ($$ * 13) % 20000))
url="udpm://239.255.76.67:$port?ttl=0"
stress_pid=""
if [ "$stress" -eq 1 ]; then
  stress-ng --cpu 2 --vm 1 --vm-bytes 256M --io 1 --timeout $((secs + lsecs * 10 + 180))s --quiet & stress_pid=$!
  pids+=("$stress_pid")
  sleep 1
  say "stress-ng --cpu 2 --vm 1 --io 1 running (pid $stress_pid)"
fi

# ---- realtime run ----
say "realtime run: ${minutes} min at 1 kHz over $url"
chrt -f 60 lcm-logger -q -f --lcm-url="$url&recv_buf_size=4194304" "$out/rt.lcmlog" 2> "$out/rt.logger.err" & logger=$!; pids+=("$logger")
sleep 0.3
"$B/bin/beamctl" --gains "$out/gen/gains.json" --url "$url" --clock realtime --rt-priority 80 --mlock --cpu 1 \
  --cpu-dma-latency 0 --latency-report > "$out/rt.latency.txt" 2> "$out/rt.beamctl.err" & ctl=$!; pids+=("$ctl")
chrt -f 70 "$B/bin/beamsim" -f "$out/gen/model.json" --url "$url" --clock realtime --duration "$secs" --model reduced \
  --integrator zoh --disturbance noise --dist-amplitude 0.5 2> "$out/rt.beamsim.err" & sim=$!; pids+=("$sim")
sleep 5
rss0_ctl=$(rss_kb "$ctl") rss0_sim=$(rss_kb "$sim") rss0_log=$(rss_kb "$logger")
t_start=$(date +%s)
while kill -0 "$sim" 2>/dev/null; do
  sleep 5
  el=$(( $(date +%s) - t_start + 5 ))
  [ -f "$out/rt.beamsim.err" ] && say "  ${el} s of ${secs}: $(grep -o 't = .*' "$out/rt.beamsim.err" | tail -1 | cut -c1-120)"
  if kill -0 "$sim" 2>/dev/null; then  # the last reading while everything still runs = the end
    rss1_ctl=$(rss_kb "$ctl"); rss1_sim=$(rss_kb "$sim"); rss1_log=$(rss_kb "$logger")
    hwm_ctl=$(hwm_kb "$ctl"); hwm_sim=$(hwm_kb "$sim"); hwm_log=$(hwm_kb "$logger")
  fi
done
wait "$sim" || say "beamsim exit status $?"
kill -TERM "$ctl"; wait "$ctl" || say "beamctl exit status $?"
sleep 0.5
kill -INT "$logger"; wait "$logger" || true
"$B/bin/beamlog" "$out/rt.lcmlog" --out "$out/rt.csv" > /dev/null

# ---- lockstep run under the same load ----
say "lockstep run: ${lsecs} s simulated"
lport=$((port + 1))
lurl="udpm://239.255.76.67:$lport?ttl=0"
lcm-logger -q -f --lcm-url="$lurl&recv_buf_size=4194304" "$out/ls.lcmlog" 2> "$out/ls.logger.err" & llog=$!; pids+=("$llog")
sleep 0.3
"$B/bin/beamctl" --gains "$out/gen/gains.json" --url "$lurl" --timeout 5 2> "$out/ls.beamctl.err" & lctl=$!; pids+=("$lctl")
t0=$(date +%s.%N)
"$B/bin/beamsim" -f "$out/gen/model.json" --url "$lurl" --duration "$lsecs" --model reduced --integrator cvode \
  --disturbance noise --dist-amplitude 0.5 --gone-after 0 2> "$out/ls.beamsim.err" || say "lockstep beamsim exit status $?"
t1=$(date +%s.%N)
kill -TERM "$lctl"; wait "$lctl" || say "lockstep beamctl exit status $?"
sleep 0.5
kill -INT "$llog"; wait "$llog" || true
"$B/bin/beamlog" "$out/ls.lcmlog" --out "$out/ls.csv" > /dev/null
# ---- the anchor: cyclictest under the same load, same priority, CPU and period ----
say "cyclictest: 60 s at 1000 us, SCHED_FIFO 80, CPU 1, mlockall"
cyclictest -q -m -a 1 -t 1 -p 80 -i 1000 -l 60000 -h 20000 > "$out/cyclictest.txt" 2>&1 || true
awk -v q="0.5 0.99 0.999" -f tools/cyclictest_pct.awk "$out/cyclictest.txt" > "$out/cyclictest.summary" || true
[ -n "$stress_pid" ] && { kill -TERM "$stress_pid" 2>/dev/null || true; wait "$stress_pid" 2>/dev/null || true; }

# ---- figures ----
/usr/bin/python3 - "$out" "$minutes" "$stress" "$lsecs" "$t0" "$t1" \
  "${rss0_ctl:-0}" "${rss1_ctl:-0}" "${hwm_ctl:-0}" "${rss0_sim:-0}" "${rss1_sim:-0}" "${hwm_sim:-0}" \
  "${rss0_log:-0}" "${rss1_log:-0}" "${hwm_log:-0}" <<'EOF'
import json, re, sys
out, minutes, stress, lsecs, t0, t1 = sys.argv[1], float(sys.argv[2]), sys.argv[3] == "1", float(sys.argv[4]), float(sys.argv[5]), float(sys.argv[6])
rss = [int(v) for v in sys.argv[7:16]]
def text(p):
    try:
        return open(p).read()
    except OSError:
        return ""
def num(pattern, s, default=None):
    m = re.search(pattern, s)
    return float(m.group(1)) if m else default
lat = text(out + "/rt.latency.txt")
cyc = text(out + "/cyclictest.summary")
rc, rs = text(out + "/rt.beamctl.err"), text(out + "/rt.beamsim.err")
lc, ls = text(out + "/ls.beamctl.err"), text(out + "/ls.beamsim.err")
def log_counts(p):
    """Per channel of a beamlog summary.json: messages, undecodable, period gaps and repeats."""
    chans = json.loads(text(p) or '{"channels": {}}')["channels"]
    keep = ("messages", "undecodable", "period_gaps", "period_repeats")
    return {ch: {k: c[k] for k in keep} for ch, c in chans.items()}
r = {
    "load": "stress-ng --cpu 2 --vm 1 --io 1" if stress else "none",
    "realtime": {
        "minutes": minutes,
        "periods": num(r"stopped after (\d+) periods", rc),
        "wake_latency_us": {q: num(q + r" ([0-9.]+)", lat) for q in ("p50", "p99", "p99.9", "max")},
        "cyclictest_us": {q: num(q + r" ([0-9.]+)", cyc) for q in ("p50", "p99", "p99.9", "max")},
        "deadline_misses": num(r"deadline misses \(later than tau - offset\) (\d+)", lat),
        "skipped_wakeups": num(r"wake-ups skipped \(a period or more late\) (\d+)", lat),
        "missed_periods": num(r"(\d+) missed", rc),
        "faults": num(r"(\d+) faults", rc),
        "plant_periods": num(r"after (\d+) of", rs),
        "plant_no_command_periods": num(r"no-command periods (\d+)", rs),
        "plant_late_commands": num(r"late (\d+)", rs.split("beamsim: commands")[-1]),
        "plant_overruns": num(r"overruns (\d+);", rs),
        "rss_kb": {"beamctl": rss[0:3], "beamsim": rss[3:6], "lcm-logger": rss[6:9]},
        "log": log_counts(out + "/rt.csv/summary.json"),
    },
    "lockstep": {
        "simulated_s": lsecs, "wall_s": round(t1 - t0, 2),
        "plant_periods": num(r"after (\d+) of", ls),
        "commands": num(r"beamsim: commands (\d+)", ls),
        "no_command_periods": num(r"no-command periods (\d+)", ls),
        "republished": num(r"re-published (\d+)", ls),
        "controller_missed": num(r"(\d+) missed", lc),
        "log": log_counts(out + "/ls.csv/summary.json"),
    },
}
json.dump(r, open(out + "/results.json", "w"), indent=2)
R, L = r["realtime"], r["lockstep"]
w = R["wake_latency_us"]
print("load: %s" % r["load"])
print("realtime %.1f min at 1 kHz: %s controller periods" % (minutes, R["periods"]))
c = R["cyclictest_us"]
print("  controller wake-up latency [us]: p50 %s p99 %s p99.9 %s max %s" % (w["p50"], w["p99"], w["p99.9"], w["max"]))
print("  cyclictest, same load, 60 s [us]: p50 %s p99 %s p99.9 %s max %s" % (c["p50"], c["p99"], c["p99.9"], c["max"]))
if all(c[q] and w[q] for q in c):
    print("  ratio beamctl/cyclictest:        p50 %.2f p99 %.2f p99.9 %.2f max %.2f" % tuple(w[q] / c[q] for q in ("p50", "p99", "p99.9", "max")))
print("  deadline misses (woke later than tau - offset) %s, of which wake-ups skipped (a period or more late) %s" % (R["deadline_misses"], R["skipped_wakeups"]))
print("  controller missed periods (data late: safe output) %s, faults %s" % (R["missed_periods"], R["faults"]))
print("  plant: %s periods, %s without a new command, %s late commands, %s overruns" % (R["plant_periods"], R["plant_no_command_periods"], R["plant_late_commands"], R["plant_overruns"]))
for name, v in R["rss_kb"].items():
    print("  RSS %-10s start %6d kB, end %6d kB (growth %+d kB), peak %6d kB" % (name, v[0], v[1], v[1] - v[0], v[2]))
for ch, c in R["log"].items():
    print("  log %-18s %s" % (ch, ", ".join("%s %s" % kv for kv in c.items())))
print("lockstep %.0f s simulated in %.1f s wall under the same load" % (lsecs, L["wall_s"]))
print("  plant periods %s, commands %s, periods without their command %s, re-published %s; controller missed %s" % (L["plant_periods"], L["commands"], L["no_command_periods"], L["republished"], L["controller_missed"]))
for ch, c in L["log"].items():
    print("  log %-18s %s" % (ch, ", ".join("%s %s" % kv for kv in c.items())))
ok = L["no_command_periods"] == 0 and L["commands"] is not None and L["commands"] >= L["plant_periods"]
print("lockstep lost no period: %s" % ("yes" if ok else "NO"))
print("results: %s/results.json" % out)
sys.exit(0 if ok else 1)
EOF
