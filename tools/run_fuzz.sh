#!/usr/bin/env bash
# Fuzzes every decoder and file loader (the harnesses of tests/fuzz) with libFuzzer, under
# AddressSanitizer and UndefinedBehaviorSanitizer, and prints one line per harness.
set -euo pipefail

usage() {
  cat <<'TXT'
usage: tools/run_fuzz.sh [SECONDS_PER_HARNESS] [HARNESS...]
Builds the libFuzzer harnesses of tests/fuzz with clang (-DSMARTBEAM_FUZZ=ON: coverage, ASan,
UBSan) in build-fuzz/, runs each for SECONDS_PER_HARNESS (default 60) seeded from
tests/fuzz/corpus/<harness>/, and prints: harness, executions, exec/s, corpus size, crashes.
Exit status: 0 no crash, 1 a harness crashed (or leaked, hung, ran out of memory), 2 bad usage
or build failure. Installs clang first if it is missing (tools/install_deps.sh --fuzz).
Harnesses (default all): ctl_batch ctl_sample plant_cmd gains_json model_json beamgen_config
beamlog shm.
Environment:
  SMARTBEAM_FUZZ_BUILD  build directory (default: build-fuzz in the source tree)
  SMARTBEAM_FUZZ_WORK   scratch folder for the growing corpora, crash files and logs
                        (default: /tmp/smartbeam-fuzz); the source tree is never written
  SMARTBEAM_FUZZ_LOCK   a lock file taken (flock) around each harness run, e.g. one shared
                        with timing-sensitive jobs on the same machine
  SMARTBEAM_FUZZ_FLAGS  extra libFuzzer flags (e.g. -jobs=2 or -max_len=8192)
Found inputs worth keeping: minimise (HARNESS -minimize_crash=1 / -merge=1) and copy them into
tests/fuzz/corpus/<harness>/; the test fuzz.replay.<harness> replays that folder in every build.
TXT
}

ALL=(ctl_batch ctl_sample plant_cmd gains_json model_json beamgen_config beamlog shm)
secs=60
if [ $# -gt 0 ]; then
  case "$1" in
    -h|--help) usage; exit 0 ;;
    ''|*[!0-9]*) echo "run_fuzz: SECONDS_PER_HARNESS must be a positive integer, got '$1' (see --help)" >&2; exit 2 ;;
    *) secs=$1; shift ;;
  esac
fi
[ "$secs" -gt 0 ] || { echo "run_fuzz: SECONDS_PER_HARNESS must be > 0" >&2; exit 2; }
harnesses=("$@")
[ ${#harnesses[@]} -gt 0 ] || harnesses=("${ALL[@]}")
for h in "${harnesses[@]}"; do
  [[ " ${ALL[*]} " == *" $h "* ]] || { echo "run_fuzz: unknown harness '$h' (see --help)" >&2; exit 2; }
done

root=$(cd "$(dirname "$0")/.." && pwd)
build=${SMARTBEAM_FUZZ_BUILD:-$root/build-fuzz}
work=${SMARTBEAM_FUZZ_WORK:-/tmp/smartbeam-fuzz}
lock=${SMARTBEAM_FUZZ_LOCK:-}

# clang, its libFuzzer runtime, OpenMP (installs only what is missing)
"$root/tools/install_deps.sh" --fuzz >&2

mkdir -p "$work"
if [ ! -f "$build/CMakeCache.txt" ]; then
  CC=clang CXX=clang++ cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DSMARTBEAM_FUZZ=ON >"$work/configure.log" 2>&1 ||
    { cat "$work/configure.log" >&2; echo "run_fuzz: configure failed" >&2; exit 2; }
fi
targets=()
for h in "${harnesses[@]}"; do targets+=("fuzz_$h"); done
cmake --build "$build" -j"$(nproc)" --target "${targets[@]}" || { echo "run_fuzz: build failed" >&2; exit 2; }

rows=()
failed=0
for h in "${harnesses[@]}"; do
  corpus=$work/corpus/$h artifacts=$work/artifacts/$h log=$work/logs/$h.log
  mkdir -p "$corpus" "$artifacts" "$(dirname "$log")"
  rm -f "$artifacts"/*
  cmd=("$build/tests/fuzz/fuzz_$h" -max_total_time="$secs" -print_final_stats=1 -timeout=10
       -rss_limit_mb=2048 -close_fd_mask=1 -artifact_prefix="$artifacts/")
  # shellcheck disable=SC2206
  cmd+=(${SMARTBEAM_FUZZ_FLAGS:-} "$corpus" "$root/tests/fuzz/corpus/$h")
  [ -n "$lock" ] && cmd=(flock "$lock" "${cmd[@]}")
  echo "run_fuzz: $h for ${secs}s (log $log)" >&2
  set +e
  (cd "$work" && "${cmd[@]}") >"$log" 2>&1
  rc=$?
  set -e
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)
  corp=$({ grep -o 'corp: [0-9]*/[0-9]*[a-zA-Z]*' "$log" || true; } | tail -1 | cut -d' ' -f2)
  crashes=$(find "$artifacts" -type f | wc -l)
  if [ "$rc" -ne 0 ] && [ "$crashes" -eq 0 ]; then crashes=1; fi
  [ "$crashes" -eq 0 ] || failed=1
  rows+=("$(printf '%-16s %14s %10s %14s %8s' "$h" "${execs:-?}" "${rate:-?}" "${corp:-?}" "$crashes")")
  if [ "$crashes" -ne 0 ]; then
    echo "run_fuzz: $h: exit status $rc; see $log and $artifacts/" >&2
    grep -m1 -E '^(==[0-9]+==ERROR|SUMMARY)|runtime error|invariant violated' "$log" >&2 || true
  fi
done

echo
printf '%-16s %14s %10s %14s %8s\n' harness executions exec/s corpus crashes
for r in "${rows[@]}"; do echo "$r"; done
echo "(${secs} s per harness; corpus = units/bytes libFuzzer kept; new inputs in $work/corpus/)"
exit "$failed"
