#!/usr/bin/env bash
# Benchmark table, printed (not a test): builds a Release build and measures, in one run, each
# figure next to an anchor measured the same way on the same machine, then prints one table and
# writes it as JSON. Every figure is the median over repeated runs (the count is printed per row).
#
# usage: tools/run_bench.sh [options]
#   --out FILE            JSON output (default out/bench/bench-<date>-<time>.json; out/ is ignored by git)
#   --markdown FILE       also the table as Markdown, with the date, commit and machine: between the
#                         lines "<!-- run_bench.sh: begin -->" and "<!-- run_bench.sh: end -->" of
#                         FILE when it has them (docs/benchmarks.md does), else FILE is the table alone
#   --build DIR           Release build folder (default build-bench)
#   --repeats R           runs per figure (default 3; the cheap figures use max(R, 5))
#   --latency-seconds S   length of each wake-up latency run, beamctl and cyclictest alike
#                         (default auto: what the time budget leaves, 5 to 20 s)
#   --budget S            time budget of the whole run in seconds, build included (default 600)
#   --priority P          SCHED_FIFO priority of the latency runs (default 80)
#   --cpu C               CPU of the latency runs (default 1)
#   --quick               a smoke test: 1 run per figure, short runs (figures not representative)
# Figures (anchor in brackets):
#   law step time, default and 10-mode 4-actuator table  [the step's multiply-adds as a plain
#     matrix-vector product; the default table for the 10-mode one]
#   plant-controller round trip over udpm                [the same over shm]
#   the same over shm, median and p99; both sides blocking [a bare futex ping-pong between two
#     processes (bench_ipc); the transport's shm ping-pong alone; the futex one spinning]
#   deadline slack of the realtime pair at 1 kHz, shm and udpm: p50, p99, p99.9, misses
#     [Delta, the slack the timing contract leaves; the periods]
#   the DAQ case, the shipped table (latched one period later), realtime pair on the full beam, over
#     udpm, shm, udpm beside stress-ng --cpu 2 and udpm across two hosts with a 1 ms round trip
#     (root): periods latched on time, slack, the acceptance [the goals 99.5 / 99.9 / 99 / 99 %; tau]
#   closed-loop lockstep throughput, shm                 [the plant alone, open loop, bench_plant]
#   generator wall time, 10 / 1,000 / 10,000 / 100,000 elements, whole pipeline
#                                                        [model stage / dense eigensolver / 1,000 / 10,000]
#   generator at 10 elements with the verification       [the whole pipeline alone]
#   generator peak memory, 100,000 elements              [10,000 elements]
#   peak resident memory of each process                 [/bin/true]
#   realtime wake-up latency at 1 and 10 kHz             [cyclictest, same period, priority, CPU]
#   design study: candidates per second on one core (generate, verify, simulate 1 s), and per core
#     on a Dask local cluster of every core            [beamgen alone, one core; the serial rate]
# Progress goes to stderr, the table to stdout. Timing-sensitive: run it on a quiet machine.
set -euo pipefail
cd "$(dirname "$0")/.."

out="" md="" build=build-bench repeats=3 lat_secs=auto budget=600 prio=80 cpu=1 quick=0
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out=$2; shift 2 ;;
    --markdown) md=$2; shift 2 ;;
    --build) build=$2; shift 2 ;;
    --repeats) repeats=$2; shift 2 ;;
    --latency-seconds) lat_secs=$2; shift 2 ;;
    --budget) budget=$2; shift 2 ;;
    --priority) prio=$2; shift 2 ;;
    --cpu) cpu=$2; shift 2 ;;
    --quick) quick=1; shift ;;
    -h|--help) awk 'NR > 1 && /^#/ {sub(/^# ?/, ""); print; next} NR > 1 {exit}' "$0"; exit 0 ;;
    *) echo "run_bench.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
done
isint() { [[ "$1" =~ ^[0-9]+$ ]]; }
isint "$repeats" && [ "$repeats" -ge 1 ] || { echo "run_bench.sh: --repeats $repeats: expected an integer >= 1" >&2; exit 2; }
[ "$lat_secs" = auto ] || { isint "$lat_secs" && [ "$lat_secs" -ge 1 ]; } ||
  { echo "run_bench.sh: --latency-seconds $lat_secs: expected auto or an integer >= 1" >&2; exit 2; }
isint "$budget" || { echo "run_bench.sh: --budget $budget: expected seconds" >&2; exit 2; }
isint "$prio" && [ "$prio" -ge 1 ] && [ "$prio" -le 99 ] || { echo "run_bench.sh: --priority $prio: expected 1..99" >&2; exit 2; }
isint "$cpu" || { echo "run_bench.sh: --cpu $cpu: expected a CPU number" >&2; exit 2; }
[ -z "$md" ] || [ -d "$(dirname "$md")" ] || { echo "run_bench.sh: --markdown $md: no folder $(dirname "$md")" >&2; exit 2; }

t_begin=$(date +%s.%N)
stamp=$(date +%Y%m%d-%H%M%S)
[ -n "$out" ] || out="out/bench/bench-$stamp.json"
elapsed() { awk -v a="$t_begin" -v b="$(date +%s.%N)" 'BEGIN {printf "%.0f", b - a}'; }
log() { printf '[%4ss] %s\n' "$(elapsed)" "$*" >&2; }
warn() { log "warning: $*"; }

if [ "$quick" -eq 1 ]; then
  R=1 RS=1 step_calls=20000 rtt_periods=1000 slack_secs=2
  [ "$lat_secs" = auto ] && lat_secs=2
else
  R=$repeats RS=$((repeats > 5 ? repeats : 5)) step_calls=200000 rtt_periods=5000 slack_secs=10
fi

log "dependencies (tools/install_deps.sh --bench)"
tools/install_deps.sh --bench >&2
log "Release build in $build"
t0=$(date +%s.%N)
cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build "$build" --target beamgen beamgen_bench beamctl beamsim beamlog beambridge beamrec controller_bench_step bench_plant \
  fake_plant bench_ipc beamloop smartbeam_python > /dev/null
build_s=$(awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN {printf "%.1f", b - a}')
log "build done in $build_s s"
GEN=$build/bin/beamgen GENB=$build/bin/beamgen_bench CTL=$build/bin/beamctl
SIM=$build/bin/beamsim LOG=$build/bin/beamlog STEP=$build/bin/bench_step
PLANT=$build/bin/bench_plant FAKE=$build/bin/fake_plant IPC=$build/bin/bench_ipc
command -v cyclictest > /dev/null || { echo "run_bench.sh: cyclictest missing (rt-tests)" >&2; exit 1; }
[ -x /usr/bin/time ] || { echo "run_bench.sh: /usr/bin/time missing (package time)" >&2; exit 1; }

work=$(mktemp -d)
shm=bench$$
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  rm -rf "$work" "/dev/shm/smartbeam.$shm"
}
trap cleanup EXIT
trap 'exit 1' INT TERM
port=$((20000 + $$ % 20000))
next_url() { port=$((port + 1 > 40000 ? 20001 : port + 1)); echo "udpm://239.255.76.67:$port?ttl=0"; }

# Helpers. kv KEY: the value of KEY=... in a line of key=value pairs on stdin.
kv() { tr ' ' '\n' | sed -n "s/^$1=//p" | head -1; }
# median of the numbers on stdin (mean of the middle two for an even count); "nan" for none
med() { sort -g | awk '{a[NR]=$1} END {if (!NR) print "nan"; else if (NR % 2) print a[(NR+1)/2];
                                              else printf "%.6g\n", (a[NR/2] + a[NR/2+1]) / 2}'; }
# a file of one number per run -> its median; the runs joined by commas
medf() { [ -s "$1" ] && med < "$1" || echo nan; }
runs() { [ -s "$1" ] && paste -sd, "$1" || echo ""; }
nruns() { [ -s "$1" ] && wc -l < "$1" | tr -d ' ' || echo 0; }
rows=$work/rows.tsv
: > "$rows"
# row KEY FIGURE VALUES_FILE ANCHOR ANCHOR_VALUES_FILE UNIT [NOTE [RUNS [ANCHOR_RUNS]]]: one table
# row from two files of per-run values (RUNS: when a file holds the median of in-process runs)
row() {
  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$1" "$2" "$(medf "$3")" "$4" "$(medf "$5")" "$6" \
    "${8:-$(nruns "$3")}" "${9:-$(nruns "$5")}" "$(runs "$3")" "$(runs "$5")" "${7:-}" >> "$rows"
}
v() { echo "$work/v.$1"; }  # the file of per-run values of a quantity

log "gain tables and models: default, 10-mode 4-actuator (tools/config/beam-10mode-4act.toml), 10 kHz, 1 kHz"
"$GEN" -q --out "$work/g-default"
"$GEN" -q --config tools/config/beam-10mode-4act.toml --allow-unverified --out "$work/g-10mode"  # a size benchmark: not a deployable design
# a 10 kHz timing table, not a design (the default verified command delay, 185 us, exceeds its period)
"$GEN" -q --out "$work/g-10k" --set sampling.tau_s=0.0001 --set 'verify.command_delay_s=[0.0, 0.0]' --allow-unverified
# a 1 kHz timing table for the deadline slack: its verification fails (the full-order loop at 1 ms with
# the default design is unstable), so written with --allow-unverified, and run on the reduced model
"$GEN" -q --out "$work/g-1k" --set sampling.tau_s=0.001 --allow-unverified
dims() { "$STEP" --machine "$1" 100 | awk '{for (i=1;i<=NF;i++) {split($i,a,"="); d[a[1]]=a[2]}}
                                          END {printf "n %s, m %s, p %s, N %s", d["n"], d["m"], d["p"], d["N"]}'; }
dims_default=$(dims "$work/g-default/gains.json") dims_10mode=$(dims "$work/g-10mode/gains.json")

# 1. Law step time: bench_step per table, RS runs each, interleaved.
log "law step time: $RS runs of $step_calls calls per table"
for r in $(seq "$RS"); do
  for t in default 10mode; do
    line=$("$STEP" --machine "$work/g-$t/gains.json" "$step_calls") || { warn "bench_step $t failed"; continue; }
    for q in step_net_median_ns step_net_p99_ns matvec_net_median_ns matvec_net_p99_ns timer_median_ns; do
      kv "$q" <<< "$line" >> "$(v "$t.$q")"
    done
    kv matvec_rows <<< "$line" > "$work/mv.$t.rows"; kv matvec_cols <<< "$line" > "$work/mv.$t.cols"
  done
done
mvd="$(cat "$work/mv.default.rows" 2>/dev/null)x$(cat "$work/mv.default.cols" 2>/dev/null)"
net="ns, net of the timer pair ($(medf "$(v default.timer_median_ns)") ns)"
row step.default.median "law step, default table ($dims_default): median" "$(v default.step_net_median_ns)" \
  "plain ${mvd} matrix-vector product (the step's multiply-adds)" "$(v default.matvec_net_median_ns)" "$net"
row step.default.p99 "law step, default table: p99" "$(v default.step_net_p99_ns)" \
  "plain ${mvd} matrix-vector product, p99" "$(v default.matvec_net_p99_ns)" "$net"
row step.10mode.median "law step, 10-mode table ($dims_10mode): median" "$(v 10mode.step_net_median_ns)" \
  "law step, default table, median" "$(v default.step_net_median_ns)" "$net"
row step.10mode.p99 "law step, 10-mode table: p99" "$(v 10mode.step_net_p99_ns)" \
  "law step, default table, p99" "$(v default.step_net_p99_ns)" "$net"

# 2. Plant-controller round trip: fake_plant's bench mode against beamctl, lockstep, default table.
# Over shm both sides poll for up to 20 us before they sleep (beamctl --spin-us, the default; the
# test peer as beamsim's lockstep loop, --spin-us 20); shmblock: both sleep at once (--spin-us 0).
# Anchors from bench_ipc: a bare futex ping-pong between two processes (the floor of two blocking
# hand-overs), the same spinning, and the transport's shm ping-pong alone (no beamctl).
log "round trip: $RS runs of $rtt_periods periods over udpm, shm and shm blocking; bench_ipc anchors"
# p50_p99 PREFIX LINE KEY WHAT: a "... median X ... p99 Y ..." line starting with PREFIX adds X and
# Y to the values KEY.p50 and KEY.p99; any other line is warned about as WHAT without figures
p50_p99() {
  case "$2" in
    "$1"*)
      sed -E 's/.*median ([0-9.]+).*/\1/' <<< "$2" >> "$(v "$3.p50")"
      sed -E 's/.*p99 ([0-9.]+).*/\1/' <<< "$2" >> "$(v "$3.p99")" ;;
    *) warn "$4: no figures ($2)" ;;
  esac
}
for r in $(seq "$RS"); do
  for t in udpm shm shmblock; do
    if [ "$t" = udpm ]; then url=$(next_url); else url="shm://$shm"; fi
    spin=20; [ "$t" = shmblock ] && spin=0
    "$CTL" --gains "$work/g-default/gains.json" --url "$url" --spin-us "$spin" --quiet & pid=$!; pids+=("$pid")
    line=$(FAKE_PLANT_SPIN_US=$spin "$FAKE" "$work/g-default/gains.json" "$url" bench "$pid" "$rtt_periods" | head -1) || true
    wait "$pid" || true
    p50_p99 "round trip" "$line" "rtt.$t" "round trip over $t"
  done
  for t in futex spin shm; do
    line=$("$IPC" "$t" $((4 * rtt_periods)) "shm://${shm}ipc" 2>&1 | head -1) || true
    rm -f "/dev/shm/smartbeam.${shm}ipc"
    p50_p99 "ipc " "$line" "ipc.$t" "bench_ipc $t"
  done
done
row rtt.median "round trip plant-controller, LCM udpm: median" "$(v rtt.udpm.p50)" \
  "the same over shm, median" "$(v rtt.shm.p50)" "us"
row rtt.p99 "round trip plant-controller, LCM udpm: p99" "$(v rtt.udpm.p99)" "the same over shm, p99" "$(v rtt.shm.p99)" "us"
row rtt.shm.median "round trip plant-controller, shm (both poll 20 us, then sleep): median" "$(v rtt.shm.p50)" \
  "bare futex ping-pong between two processes (bench_ipc), median" "$(v ipc.futex.p50)" "us"
row rtt.shm.p99 "round trip plant-controller, shm: p99" "$(v rtt.shm.p99)" \
  "bare futex ping-pong, p99" "$(v ipc.futex.p99)" "us"
row rtt.shmblock.median "round trip plant-controller, shm, both sleep at once (--spin-us 0): median" \
  "$(v rtt.shmblock.p50)" "bare futex ping-pong, median" "$(v ipc.futex.p50)" "us"
row rtt.shmblock.p99 "round trip plant-controller, shm, --spin-us 0: p99" "$(v rtt.shmblock.p99)" \
  "bare futex ping-pong, p99" "$(v ipc.futex.p99)" "us"
row ipc.shm.median "shm transport ping-pong alone (280-byte message, 80-byte answer): median" "$(v ipc.shm.p50)" \
  "bare futex ping-pong, median" "$(v ipc.futex.p50)" "us"
row ipc.futex.median "bare futex ping-pong between two processes: median" "$(v ipc.futex.p50)" \
  "the same spinning (no futex), median" "$(v ipc.spin.p50)" "us"

# 2b. Deadline slack: the realtime pair (beamctl and beamsim --clock realtime, SCHED_FIFO, mlockall) at
# 1 kHz on the reduced model (exact ZOH), over shm and udpm. beamsim --slack-report: for each command
# the boundary of the period it names minus its arrival, i.e. what is left of Delta after the last
# sample's publication (negative: late); p99 = the slack 99 % of the commands had at least; misses:
# periods whose boundary passed with no command.
log "deadline slack: $R x (shm, udpm) realtime pairs at 1 kHz, $slack_secs s each"
delta_us=$(python3 -c "import json,sys; print(1e6 * json.load(open(sys.argv[1]))['delta_s'])" "$work/g-1k/gains.json" 2>/dev/null || echo nan)
for r in $(seq "$R"); do
  for t in shm udpm; do
    if [ "$t" = udpm ]; then url=$(next_url); else url="shm://$shm"; fi
    "$CTL" --gains "$work/g-1k/gains.json" --allow-unverified --clock realtime --url "$url" --rt-priority "$prio" --mlock \
      --quiet 2> "$work/slackctl.log" & pid=$!; pids+=("$pid")  # (its warning: the unverified table)
    sleep 0.3
    line=$("$SIM" --model-file "$work/g-1k/model.json" --model reduced --integrator zoh --clock realtime \
      --duration "$slack_secs" --url "$url" --rt-priority "$prio" --mlock --slack-report --quiet 2> "$work/slack.log" |
      grep -m1 '^deadline slack') || true
    kill -TERM "$pid" 2>/dev/null || true; wait "$pid" || true
    rm -f "/dev/shm/smartbeam.$shm"
    if [ -n "$line" ]; then
      for q in p50 p99 p99.9; do sed -E "s/.* $q ([-0-9.]+).*/\1/" <<< "$line" >> "$(v slack.$t.$q)"; done
      sed -E 's/.*misses ([0-9]+) of.*/\1/' <<< "$line" >> "$(v slack.$t.misses)"
      sed -E 's/.*misses [0-9]+ of ([0-9]+) periods.*/\1/' <<< "$line" >> "$(v slack.$t.periods)"
      echo "$delta_us" >> "$(v slack.delta)"
    else
      warn "deadline slack over $t: no report ($(tail -1 "$work/slack.log"))"
    fi
  done
done
for t in shm udpm; do
  for q in p50 p99 p99.9; do
    row "slack.$t.$q" "deadline slack at 1 kHz, realtime pair over $t (unverified 1 kHz timing table): $q" \
      "$(v slack.$t.$q)" "Delta, the slack the timing contract leaves" "$(v slack.delta)" "us" \
      "boundary minus command arrival (< 0 late; pQ: Q of the commands had at least this), $slack_secs s per run"
  done
  row "slack.$t.misses" "deadline slack at 1 kHz over $t: misses of the period boundary" "$(v slack.$t.misses)" \
    "periods that expected a command" "$(v slack.$t.periods)" "periods" "$slack_secs s per run"
done

# 2d. The DAQ case with the shipped table (latched one period later: tau of slack): the realtime pair
# (beamctl and beamsim --clock realtime, SCHED_FIFO, the full-order beam with the exact ZOH, the
# paper's 10 N pulse at +-200 V), recorded and reported as tools/run_one.sh does, over udpm, over
# shm and over udpm beside `stress-ng --cpu 2`. Latched: periods whose command was there at their
# boundary, of those that expected one (beamsim --slack-report: misses); the acceptance at the limit
# (smartbeam.report, against a lockstep open loop of the same length): runs that pass.
rt_dur=5; [ "$quick" -eq 1 ] && rt_dur=1
log "the DAQ case: $R x (udpm, shm, udpm + stress-ng --cpu 2) realtime pairs with the shipped table, $rt_dur s each"
tools/run_one.sh --out "$work/rt-open" --build "$build" --duration "$rt_dur" --model full --integrator zoh --open-loop \
  > "$work/rt-open.log" 2>&1 || warn "the DAQ case: the open loop failed ($(tail -1 "$work/rt-open.log"))"
for r in $(seq "$R"); do
  for t in udpm shm udpm-load udpm-load-softirq link; do
    tp=${t%%-*} spid="" linkopt=(-- --slack-report) softirq=()
    # two hosts, 1 ms round trip (root; run_one.sh asks beamsim for the slack report itself)
    [ "$t" = link ] && tp=udpm linkopt=(--link-delay-us 500 --link-jitter-us 200)
    if [ "${t#udpm-load}" != "$t" ]; then stress-ng --cpu 2 --quiet > /dev/null 2>&1 & spid=$!; pids+=("$spid"); sleep 0.5; fi
    # the kernel's deferred network processing (ksoftirqd, SCHED_OTHER) competes with the load for
    # the CPU: the same run with it at SCHED_FIFO above the loops (root; restored after)
    if [ "$t" = udpm-load-softirq ]; then
      for p in $(pgrep -x 'ksoftirqd/[0-9]*'); do chrt -f -p "$((prio + 1))" "$p" 2>/dev/null && softirq+=("$p"); done
      [ "${#softirq[@]}" -gt 0 ] || warn "the DAQ case: ksoftirqd's priority could not be raised (root?)"
    fi
    d=$work/rt-$t-$r
    lrc=0
    tools/run_one.sh --out "$d" --build "$build" --duration "$rt_dur" --model full --integrator zoh --clock realtime \
      --transport "$tp" --rt-priority "$prio" "${linkopt[@]}" > "$d.log" 2>&1 || lrc=$?
    if [ "$lrc" -eq 77 ]; then warn "the DAQ case over two hosts skipped: $(tail -1 "$d.log")"; continue; fi
    [ "$lrc" -eq 0 ] || warn "the DAQ case over $t: run $r failed"
    [ -n "$spid" ] && { kill -TERM "$spid" 2>/dev/null || true; wait "$spid" 2>/dev/null || true; }
    for p in "${softirq[@]}"; do chrt -o -p 0 "$p" 2>/dev/null || true; done
    line=$(grep -h -m1 '^deadline slack' "$d.log" "$d/beamsim.log" "$d/slack.txt" 2>/dev/null | head -1) || true
    if [ -n "$line" ]; then
      miss=$(sed -E 's/.*misses ([0-9]+) of.*/\1/' <<< "$line") of=$(sed -E 's/.*misses [0-9]+ of ([0-9]+) periods.*/\1/' <<< "$line")
      awk -v m="$miss" -v n="$of" 'BEGIN {printf "%.3f\n", n > 0 ? 100 * (n - m) / n : 0}' >> "$(v rt.$t.latched)"
      sed -E "s/.* p50 ([-0-9.]+).*/\1/" <<< "$line" >> "$(v rt.$t.p50)"
      sed -E "s/.* p99 ([-0-9.]+).*/\1/" <<< "$line" >> "$(v rt.$t.p99)"
    else
      warn "the DAQ case over $t: no slack report ($(tail -1 "$d.log"))"
    fi
    PYTHONPATH="$build/python" /usr/bin/python3 -m smartbeam.report --run "open_loop=$work/rt-open/csv" \
      --run "mimo_realtime=$d/csv" --out "$d/report" > /dev/null 2>&1 || true
    /usr/bin/python3 -c "import json,sys; a=json.load(open(sys.argv[1]))['acceptance']; print(1 if a and all(x['passed'] for x in a) else 0)" \
      "$d/report/summary.json" >> "$(v rt.$t.accept)" 2>/dev/null || echo 0 >> "$(v rt.$t.accept)"
    echo 1 >> "$(v rt.one)"
    python3 -c "import json,sys; print(1e6 * json.load(open(sys.argv[1]))['tau_s'])" "$work/g-default/gains.json" >> "$(v rt.tau)"
    case $t in udpm) echo 99.5 ;; shm) echo 99.9 ;; *) echo 99 ;; esac >> "$(v rt.$t.goal)"
  done
done
for t in udpm shm udpm-load udpm-load-softirq link; do
  what=$t; [ "$t" = udpm-load ] && what="udpm beside stress-ng --cpu 2"
  [ "$t" = udpm-load-softirq ] && what="udpm beside stress-ng --cpu 2, ksoftirqd at SCHED_FIFO above the loops"
  [ "$t" = link ] && what="udpm across two hosts (network namespaces, 500 +- 200 us each way)"
  row "rt.$t.latched" "the DAQ case (shipped table, realtime pair, full beam, exact ZOH) over $what: periods latched on time" \
    "$(v rt.$t.latched)" "the goal" "$(v rt.$t.goal)" "%" "$rt_dur s per run (beamsim --slack-report misses)"
  row "rt.$t.p50" "the DAQ case over $what: slack p50 (the boundary minus the command's arrival)" "$(v rt.$t.p50)" \
    "the period's boundary after the batch: tau" "$(v rt.tau)" "us"
  row "rt.$t.p99" "the DAQ case over $what: slack p99" "$(v rt.$t.p99)" "the same" "$(v rt.tau)" "us"
  row "rt.$t.accept" "the DAQ case over $what: the acceptance at +-200 V passed (1) or not (0)" "$(v rt.$t.accept)" \
    "every run" "$(v rt.one)" "runs" "smartbeam.report against a lockstep open loop of $rt_dur s"
done

# 3. Closed-loop lockstep throughput: beamctl + beamsim over shm (--pub-gap 0: lockstep paces the
# plant), beamsim's own sim s / wall s; anchor: the plant alone, open loop, bench_plant, with CVODE
# re-initialised every period as in the closed loop. Short simulated spans where a run is slow.
if [ "$quick" -eq 1 ]; then spans="reduced:cvode:0.5 reduced:zoh:1 full:zoh:1 full:cvode:0.02"
else spans="reduced:cvode:2 reduced:zoh:5 full:zoh:5 full:cvode:0.2"; fi
for s in $spans; do
  IFS=: read -r model integ dur <<< "$s"
  n=$R; [ "$model:$integ" = full:cvode ] || n=$RS
  log "throughput $model $integ: $n closed-loop runs of $dur s simulated (shm), then bench_plant"
  for r in $(seq "$n"); do
    "$CTL" --gains "$work/g-default/gains.json" --url "shm://$shm" --quiet & pid=$!; pids+=("$pid")
    if "$SIM" --model-file "$work/g-default/model.json" --model "$model" --integrator "$integ" --duration "$dur" \
         --url "shm://$shm" --pub-gap 0 2> "$work/sim.log"; then
      sed -nE 's/.*\(([0-9.]+) s simulated\) in ([0-9.]+) s wall.*/\1 \2/p' "$work/sim.log" |
        awk '{printf "%.6g\n", $1 / $2}' >> "$(v thr.$model.$integ)"
    else
      warn "beamsim $model $integ failed: $(tail -1 "$work/sim.log")"
    fi
    kill -TERM "$pid" 2>/dev/null || true; wait "$pid" || true
  done
  key=$model-$integ; [ "$integ" = cvode ] && key=$key-reinit
  "$PLANT" --machine --rows "$key" "$work/g-default/model.json" "$n" "$dur" > "$work/plant.txt" ||
    warn "bench_plant $key failed"
  kv sim_per_wall < "$work/plant.txt" > "$(v thr.$model.$integ.open)"
  label=CVODE; [ "$integ" = zoh ] && label="exact ZOH"
  anchor="plant alone, open loop (bench_plant"; [ "$integ" = cvode ] && anchor="$anchor, re-init every period"
  row "throughput.$model.$integ" "lockstep throughput, $model model, $label (shm, $dur s simulated)" \
    "$(v thr.$model.$integ)" "$anchor)" "$(v thr.$model.$integ.open)" "sim s / wall s (1 = real time)" \
    "anchor: median of $n in-process runs" "" "$n"
done

# 4. Generator wall time: beamgen_bench, in process. "whole pipeline": everything beamgen computes
# and serialises except the verification (FE, eigensolve, reduction, multirate matrices, surface,
# bounds, hashes, the text of model.json with gains.json in it; not the file write), R repetitions
# each, and its peak resident memory in a fresh process. The verification against the truth plants
# (docs/design/verification.md) has its own row at the shipped 10-element design: its truths (up to
# verify.max_modes modes of meshes up to verify.mesh_factor times finer) cost what they cost
# whatever the design mesh, see docs/benchmarks.md.
if [ "$quick" -eq 1 ]; then counts="10 300 600 6000"; else counts="10 1000 10000 100000"; fi
log "generator: beamgen_bench -e $counts, $R repetitions (mostly the dense anchor)"
"$GENB" --machine -r "$R" -e $counts > "$work/gen.txt" || warn "beamgen_bench failed"
genval() {  # ELEMENTS STAGE [KEY] -> median of KEY (default seconds) into a file
  grep -E "^elements=$1 .*stage=$2 " "$work/gen.txt" | kv "${3:-median_s}" > "$(v "gen.$1.$2${3:+.$3}")" || true
}
set -- $counts
for c in "$@"; do genval "$c" full; genval "$c" model; genval "$c" dense-anchor; genval "$c" full peak_rss_mib; done
genval "$1" verified
fmt() { sed -E ':a; s/([0-9])([0-9]{3})($|,)/\1,\2\3/; ta' <<< "$1"; }
row gen.$1 "generator, $(fmt "$1") elements ($((2 * $1)) DOF), whole pipeline" "$(v gen.$1.full)" \
  "model stage alone (FE, eigensolve, reduction), same mesh" "$(v gen.$1.model)" "s" "median of $R in-process runs" "$R" "$R"
row gen.$1.verified "generator, $(fmt "$1") elements, whole pipeline and the verification (17 truth plants)" \
  "$(v gen.$1.verified)" "the whole pipeline alone, same mesh" "$(v gen.$1.full)" "s" "median of $R in-process runs" "$R" "$R"
row gen.$2 "generator, $(fmt "$2") elements ($((2 * $2)) DOF), whole pipeline" "$(v gen.$2.full)" \
  "dense eigensolver (all modes), same mesh" "$(v gen.$2.dense-anchor)" "s" "median of $R in-process runs" "$R" "$R"
row gen.$3 "generator, $(fmt "$3") elements ($((2 * $3)) DOF), whole pipeline" "$(v gen.$3.full)" \
  "the same at $(fmt "$2") elements" "$(v gen.$2.full)" "s" "median of $R in-process runs" "$R" "$R"
row gen.$4 "generator, $(fmt "$4") elements ($((2 * $4)) DOF), whole pipeline" "$(v gen.$4.full)" \
  "the same at $(fmt "$3") elements" "$(v gen.$3.full)" "s" "median of $R in-process runs" "$R" "$R"
row gen.$4.rss "generator peak resident memory, $(fmt "$4") elements, whole pipeline" "$(v gen.$4.full.peak_rss_mib)" \
  "the same at $(fmt "$3") elements" "$(v gen.$3.full.peak_rss_mib)" "MiB" "one fresh process (beamgen_bench --peak-of)" "1" "1"

# 6. The design study (smartbeam.study, docs/study.md): the first candidates of the example study
# (tools/config/study-example.toml: two patches at +-200 V, three LQR weights per placement), each
# generated and verified by beamgen and its verified law run for 1 s on the full plant by beamloop
# (the open loop and the bound once per placement and limit, shared by its design variants), serially
# on one core and on a Dask local cluster of every core (the project's .venv; the cluster's start-up
# left out). Anchor: beamgen alone on the default table, one core.
if [ "$quick" -eq 1 ]; then ncand=12; else ncand=60; fi
study_py=/usr/bin/python3
[ -x .venv/bin/python3 ] && .venv/bin/python3 -c 'import dask.distributed' 2> /dev/null && study_py=.venv/bin/python3
log "design study: the first $ncand candidates of tools/config/study-example.toml, $R runs serial and on a local cluster"
study() {  # ENGINE-OPTIONS... -> prints "rate per_worker workers"
  rm -rf "$work/study"
  PYTHONPATH="$build/python" SMARTBEAM_BEAMGEN="$build/bin/beamgen" SMARTBEAM_BEAMLOOP="$build/bin/beamloop" \
    "$study_py" -m smartbeam.study tools/config/study-example.toml --out "$work/study" --max-candidates "$ncand" \
    --no-progress "$@" 2> "$work/study.log" || { warn "smartbeam.study $* failed: $(tail -1 "$work/study.log")"; return 0; }
  python3 -c 'import json, sys; m = json.load(open(sys.argv[1]))["meta"]; print(m["rate"], m["per_worker_rate"], m["workers"])' \
    "$work/study/study.json"
}
for i in $(seq "$R"); do
  study --serial | awk '{print $1}' >> "$(v study.serial)"
  if [ "$study_py" != /usr/bin/python3 ]; then
    study | tee -a "$work/study.cluster.txt" | awk '{print $2}' >> "$(v study.cluster)"
  fi
  t0=$(date +%s.%N)
  for j in $(seq 10); do "$GEN" -q --out "$work/g-study" || true; done
  awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN {printf "%.6g\n", 10 / (b - a)}' >> "$(v study.beamgen)"
done
[ "$study_py" = /usr/bin/python3 ] && warn "no .venv with dask.distributed (tools/install_deps.sh): no cluster row"
ncores=$(awk 'END {print $3}' "$work/study.cluster.txt" 2> /dev/null || echo "?")
row study.serial "design study, one core (serial): candidates per second (generate, verify, simulate 1 s)" \
  "$(v study.serial)" "beamgen alone (generate and verify the default table), one core" "$(v study.beamgen)" "1/s" \
  "$ncand candidates of study-example.toml"
row study.cluster "design study, Dask local cluster of ${ncores:-?} workers: candidates per second per core" \
  "$(v study.cluster)" "the same serially, one core" "$(v study.serial)" "1/s" "start-up left out"

# 5. Peak resident memory (VmHWM): a logged closed-loop run over udpm as tools/run_one.sh runs it
# (beamgen, lcm-logger, beamctl, beamsim on the full model with the exact ZOH for 1 s, beamlog).
# GNU time for the processes that end by themselves, /proc/PID/status before the signal for the
# others; anchor: /bin/true under GNU time.
log "peak resident memory: $RS logged closed-loop runs over udpm"
hwm() { awk '/^VmHWM:/ {print $2}' "/proc/$1/status" 2>/dev/null || true; }
T() { local f=$1; shift; /usr/bin/time -f %M -o "$f" "$@"; }
for r in $(seq "$RS"); do
  d=$work/rss$r url=$(next_url)
  mkdir -p "$d"
  T "$d/true.kb" /bin/true
  T "$d/beamgen.kb" "$GEN" -q --out "$d/gen"
  # at 10,000 elements the verification keeps 20-mode truths of the same mesh: with the default
  # [verify] (200-mode truths, a 4x finer mesh) it alone takes minutes here, see section 4
  T "$d/beamgen10k.kb" "$GEN" -q --out "$d/gen10k" --set beam.elements=10000 \
    --set verify.max_modes=20 --set verify.mesh_factor=1
  lcm-logger -q -f --lcm-url="$url" "$d/run.lcmlog" 2> "$d/logger.log" & lg=$!; pids+=("$lg")
  sleep 0.3
  "$CTL" --gains "$d/gen/gains.json" --url "$url" --timeout 2 --quiet & ctl=$!; pids+=("$ctl")
  T "$d/beamsim.kb" "$SIM" --model-file "$d/gen/model.json" --model full --integrator zoh --duration 1 \
    --url "$url" 2> "$d/sim.log" || warn "beamsim (memory run) failed: $(tail -1 "$d/sim.log")"
  hwm "$ctl" > "$d/beamctl.kb"
  kill -TERM "$ctl"; wait "$ctl" || true
  sleep 0.3
  hwm "$lg" > "$d/lcm-logger.kb"
  kill -INT "$lg"; wait "$lg" || true
  T "$d/beamlog.kb" "$LOG" "$d/run.lcmlog" --out "$d/csv" > /dev/null || warn "beamlog failed"
  for p in true beamgen beamgen10k beamctl beamsim lcm-logger beamlog; do
    tail -1 "$d/$p.kb" | awk '/^[0-9]+$/ {printf "%.3f\n", $1 / 1024}' >> "$(v rss.$p)"
  done
  rm -rf "$d"
done

# 6. Realtime wake-up latency, beamctl --clock realtime (no data source: every period is a
# missed one, answered with the safe output) and cyclictest at the same period, priority and CPU,
# alternating, R runs each. Last, so that its length can use what the budget leaves.
if [ "$lat_secs" = auto ]; then
  left=$(awk -v b="$budget" -v e="$(elapsed)" 'BEGIN {printf "%d", b - e - 30}')
  lat_secs=$(awk -v l="$left" -v n="$((4 * R))" 'BEGIN {s = int(l / n) - 1; print (s > 20 ? 20 : (s < 5 ? 5 : s))}')
fi
isint "$lat_secs" && [ "$lat_secs" -ge 1 ] || { echo "run_bench.sh: latency run length '$lat_secs'" >&2; exit 1; }
log "realtime latency: $R x (beamctl, cyclictest) x (1 kHz, 10 kHz), $lat_secs s each, SCHED_FIFO $prio, CPU $cpu"
pctl() { awk -v q="0.5 0.99" -f tools/cyclictest_pct.awk "$1"; }  # "p50 V p99 V max M" of a cyclictest histogram
for r in $(seq "$R"); do
  for per in 1000 100; do
    # the 1 kHz and 10 kHz timing tables (the default design's period is 2.96 ms: at 1 kHz its
    # --periods would outlast the run's timeout)
    g=$work/g-1k; [ "$per" = 100 ] && g=$work/g-10k
    n=$((lat_secs * 1000000 / per))
    T "$work/rt.kb" timeout -s INT $((lat_secs + 30)) "$CTL" --gains "$g/gains.json" --allow-unverified --clock realtime --periods "$n" --latency-report \
      --rt-priority "$prio" --mlock --cpu "$cpu" --cpu-dma-latency 0 --url "$(next_url)" --quiet > "$work/lat.txt" ||
      warn "beamctl realtime at $per us failed"
    line=$(grep -m1 '^wake-up latency' "$work/lat.txt" || true)
    if [ -n "$line" ]; then
      sed -E 's/.* p50 ([0-9.]+).*/\1/' <<< "$line" >> "$(v lat.$per.ctl.p50)"
      sed -E 's/.* p99 ([0-9.]+).*/\1/' <<< "$line" >> "$(v lat.$per.ctl.p99)"
      sed -E 's/.* max ([0-9.]+).*/\1/' <<< "$line" >> "$(v lat.$per.ctl.max)"
    else
      warn "beamctl at $per us printed no latency report"
    fi
    [ "$per" = 1000 ] && tail -1 "$work/rt.kb" | awk '/^[0-9]+$/ {printf "%.3f\n", $1 / 1024}' >> "$(v rss.beamctl-rt)"
    timeout -s INT $((lat_secs + 30)) cyclictest -q -m -a "$cpu" -t 1 -p "$prio" -i "$per" -l "$n" -h 20000 > "$work/cyc.txt" 2>&1 || true
    if read -r _ a _ b _ c < <(pctl "$work/cyc.txt"); then
      echo "$a" >> "$(v lat.$per.cyc.p50)"; echo "$b" >> "$(v lat.$per.cyc.p99)"; echo "$c" >> "$(v lat.$per.cyc.max)"
    else
      warn "cyclictest at $per us printed no histogram: $(head -2 "$work/cyc.txt")"
    fi
  done
  log "  latency run $r of $R done"
done
for per in 1000 100; do
  hz="1 kHz"; [ "$per" = 100 ] && hz="10 kHz"
  for q in p50 p99 max; do
    row "latency.$per.$q" "realtime wake-up latency, beamctl at $hz: $q" "$(v lat.$per.ctl.$q)" \
      "cyclictest, $per us, SCHED_FIFO $prio, CPU $cpu, $q" "$(v lat.$per.cyc.$q)" "us" "$lat_secs s per run"
  done
done

for p in beamgen:"beamgen (default beam)" beamgen10k:"beamgen, 10,000 elements (20-mode truths)" \
         lcm-logger:"lcm-logger (closed-loop run, udpm)" beamctl:"beamctl (lockstep, closed-loop run)" \
         beamsim:"beamsim (full model, exact ZOH, 1 s)" beamlog:"beamlog (CSV of that run)" \
         beamctl-rt:"beamctl --clock realtime --mlock (1 kHz latency runs)"; do
  row "rss.${p%%:*}" "peak resident memory, ${p#*:}" "$(v "rss.${p%%:*}")" "/bin/true" "$(v rss.true)" "MiB"
done

total_s=$(awk -v a="$t_begin" -v b="$(date +%s.%N)" 'BEGIN {printf "%.1f", b - a}')
mkdir -p "$(dirname "$out")"
machine_cpu=$(awk -F': ' '/^model name/ {print $2; exit}' /proc/cpuinfo)
python3 - "$rows" "$out" "$total_s" "$build_s" "$R" "$RS" "$lat_secs" "$quick" "$stamp" "$machine_cpu" \
  "$(git rev-parse HEAD 2>/dev/null || echo unknown)" "$(git status --porcelain 2>/dev/null | grep -c . || true)" "$md" <<'EOF'
import json, math, os, platform, sys
rows_tsv, out, total, build, R, RS, lat, quick, stamp, cpu, commit, dirty, md = sys.argv[1:14]
def num(s):
    try:
        x = float(s)
        return None if math.isnan(x) else x
    except ValueError:
        return None
order = ["step.", "latency.", "rtt.", "ipc.", "slack.", "rt.", "throughput.", "gen.", "study.", "rss."]  # the order of the issue
rows = []
for line in open(rows_tsv):
    f = line.rstrip("\n").split("\t")
    key, fig, val, anc, aval, unit, nv, na, vs, avs, note = f
    val, aval = num(val), num(aval)
    rows.append({"key": key, "figure": fig, "value": val, "anchor": anc, "anchor_value": aval,
                 "ratio": val / aval if val is not None and aval else None, "unit": unit,
                 "runs": int(nv), "anchor_runs": int(na),
                 "values": [float(x) for x in vs.split(",") if x],
                 "anchor_values": [float(x) for x in avs.split(",") if x], "note": note})
def g(x):
    if x is None: return "n/a"
    if x == 0: return "0"
    a = abs(x)
    return f"{x:.3g}" if a < 1000 else f"{x:.0f}"
hdr = ["figure", "value", "anchor", "anchor value", "ratio", "unit", "runs"]
rows.sort(key=lambda r: next(i for i, p in enumerate(order) if r["key"].startswith(p)))
tab = [[r["figure"], g(r["value"]), r["anchor"], g(r["anchor_value"]), g(r["ratio"]), r["unit"],
        str(r["runs"]) if r["runs"] == r["anchor_runs"] else f'{r["runs"]}/{r["anchor_runs"]}'] for r in rows]
w = [max(len(h), *(len(t[i]) for t in tab)) for i, h in enumerate(hdr)]
right = {1, 3, 4, 6}
def fmt(cells): return " | ".join(c.rjust(w[i]) if i in right else c.ljust(w[i]) for i, c in enumerate(cells))
print(fmt(hdr))
print("-+-".join("-" * x for x in w))
for t in tab: print(fmt(t))
u = platform.uname()
doc = {"format": "smartbeam-bench", "version": 1, "date": stamp, "quick": quick == "1",
       "machine": {"host": u.node, "kernel": u.release, "cpu": cpu, "cpus": os.cpu_count(),
                   "loadavg_at_end": open("/proc/loadavg").read().split()[:3]},
       "source": {"commit": commit, "uncommitted_files": int(dirty or 0)},
       "settings": {"repeats": int(R), "repeats_cheap": int(RS), "latency_seconds": int(lat)},
       "build_wall_s": float(build), "total_wall_s": float(total), "rows": rows}
with open(out, "w") as fh:
    json.dump(doc, fh, indent=1)
    fh.write("\n")
if md:  # the same rows as Markdown, said where and when they were measured
    BEGIN, END = "<!-- run_bench.sh: begin -->", "<!-- run_bench.sh: end -->"
    cell = lambda c: c.replace("|", "\\|")
    when = "%s-%s-%s %s:%s" % (stamp[:4], stamp[4:6], stamp[6:8], stamp[9:11], stamp[11:13])
    lines = ["Measured by `tools/run_bench.sh%s` on %s at commit %s%s, on %s (%d CPUs, kernel %s), load "
             "average %s at the end; %d runs per figure (%d for the cheap ones), latency runs of %s s; build "
             "%.0f s, total %.0f s.%s" % (
                 " --quick" if quick == "1" else "", when, commit[:12],
                 " with %s files uncommitted" % dirty if int(dirty or 0) else "", cpu, os.cpu_count(), u.release,
                 " ".join(doc["machine"]["loadavg_at_end"]), int(R), int(RS), lat, float(build), float(total),
                 " A --quick run: the figures are not representative." if quick == "1" else ""),
             "", "| " + " | ".join(hdr) + " |",
             "| " + " | ".join("---:" if i in right else "---" for i in range(len(hdr))) + " |"]
    lines += ["| " + " | ".join(cell(c) for c in t) + " |" for t in tab]
    table = "\n".join(lines) + "\n"
    try:
        with open(md) as fh:
            old = fh.read()
    except FileNotFoundError:
        old = ""
    b, e = old.find(BEGIN), old.find(END)
    text = old[:b + len(BEGIN)] + "\n" + table + old[e:] if 0 <= b < e else table
    with open(md + ".tmp", "w") as fh:
        fh.write(text)
    os.replace(md + ".tmp", md)
EOF
echo "runs: per row (value/anchor when they differ); every figure is the median over its runs"
echo "ratio = value / anchor value. Build $build_s s; total $total_s s (budget $budget s). JSON: $out${md:+; Markdown: $md}"
log "done"
