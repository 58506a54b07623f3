#!/usr/bin/env bash
# Controller performance figures, printed (not a test):
#   1. compute time of one law step for the default table (median, p99);
#   2. realtime wake-up latency of beamctl at a period, next to cyclictest at the same period
#      and priority, in the same run, one after the other (not at once: 2 cores).
# usage: tools/bench_controller.sh [SECONDS] [PERIOD_US] [PRIORITY]   defaults 60 1000 80
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-60} period_us=${2:-1000} prio=${3:-80}
tools/install_deps.sh --bench
cmake -S . -B build-release -G Ninja -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build build-release > /dev/null
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
tau=$(awk "BEGIN{printf \"%.9g\", $period_us / 1e6}")
# a timing figure at any period: the table need not pass verification at that tau
build-release/bin/beamgen -q --out "$work" --set "sampling.tau_s=$tau" --allow-unverified
echo "== law step, default table"
build-release/bin/bench_step "$work/gains.json"
n=$((secs * 1000000 / period_us))
port=$((20000 + ($$ % 20000)))
echo "== beamctl --clock realtime: ${secs} s at ${period_us} us, SCHED_FIFO $prio, mlockall, CPU 1, cpu_dma_latency 0"
build-release/bin/beamctl --gains "$work/gains.json" --allow-unverified --clock realtime --periods "$n" --latency-report \
  --rt-priority "$prio" --mlock --cpu 1 --cpu-dma-latency 0 --url "udpm://239.255.76.67:$port?ttl=0" --quiet
echo "== cyclictest: ${secs} s at ${period_us} us, SCHED_FIFO $prio, mlockall, CPU 1, cpu_dma_latency 0 (its default)"
cyclictest -q -m -a 1 -t 1 -p "$prio" -i "$period_us" -l "$n" -h 20000 > "$work/cyc.txt" 2>&1 || true
awk '/^# Histogram/ {h=1; next} h && /^[0-9]/ {c[$1+0]=$2; tot+=$2} /^# Max Latencies/ {mx=$NF+0}
     END {acc=0; split("0.5 0.9 0.99 0.999", q, " "); for (i=0;i<=20000;i++) {acc+=c[i];
          for (j=1;j<=4;j++) if (!done[j] && acc>=q[j]*tot) {p[j]=i; done[j]=1}}
          printf "cyclictest over %d loops [us]: p50 %s p90 %s p99 %s p99.9 %s max %d\n", tot, p[1], p[2], p[3], p[4], mx}' \
  "$work/cyc.txt"
