#!/usr/bin/env bash
# Wire figures, printed (not a test): plant-controller round trip (publish the batch of a period,
# receive its command, through both of beamctl's threads) and closed-loop lockstep throughput,
# over LCM udpm and over shm, side by side in one run, REPEATS runs each, medians.
# usage: tools/bench_wire.sh [PERIODS] [REPEATS]     defaults 5000 5
set -euo pipefail
cd "$(dirname "$0")/.."
periods=${1:-5000} repeats=${2:-5}
tools/install_deps.sh > /dev/null
cmake -S . -B build-release -G Ninja -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build build-release > /dev/null
work=$(mktemp -d)
name=bench$$
trap 'rm -rf "$work" /dev/shm/smartbeam.$name' EXIT
build-release/bin/beamgen -q --out "$work"
for t in udpm shm; do
  for r in $(seq "$repeats"); do
    if [ "$t" = shm ]; then url="shm://$name"; else url="udpm://239.255.76.67:$((20000 + ($$ + r) % 20000))?ttl=0"; fi
    build-release/bin/beamctl --gains "$work/gains.json" --url "$url" --quiet &
    pid=$!
    build-release/bin/fake_plant "$work/gains.json" "$url" bench "$pid" "$periods" | head -1 >> "$work/$t.txt"
    wait "$pid"
  done
done
printf '%-6s %10s %10s %14s   (medians of %d runs of %d periods)\n' transport "rtt_p50_us" "rtt_p99_us" "periods_per_s" "$repeats" "$periods"
for t in udpm shm; do
  med() { sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }
  p50=$(sed -E 's/.*median ([0-9.]+).*/\1/' "$work/$t.txt" | med)
  p99=$(sed -E 's/.*p99 ([0-9.]+).*/\1/' "$work/$t.txt" | med)
  thr=$(sed -E 's/.*throughput ([0-9.]+).*/\1/' "$work/$t.txt" | med)
  printf '%-6s %10s %10s %14s\n' "$t" "$p50" "$p99" "$thr"
  eval "p50_$t=$p50; thr_$t=$thr"
done
awk -v a="$p50_udpm" -v b="$p50_shm" -v c="$thr_udpm" -v d="$thr_shm" \
  'BEGIN {printf "ratio udpm/shm: round trip %.2f, throughput shm/udpm %.2f\n", a / b, d / c}'
