#!/usr/bin/env bash
# The example design studies (docs/study.md): installs what is missing (apt, and the project's .venv
# with Dask distributed), builds (Release), then runs with smartbeam.study on a Dask local cluster of
# every core:
#  1. tools/config/study-example.toml: where to put two actuator patches (at most four elements in
#     all) and which LQR weight to design with, at +-100, 200 and 400 V, for the soonest settling on
#     the fine grid (the goal at +-200 V: at most 0.62 of the candidate's own open loop; the paper's
#     placement for comparison);
#  2. tools/config/study-voltage.toml: the paper's placement with the verified design from 100 to
#     1000 V, the settling of the law and of the bang-bang bound against the voltage limit.
#   tools/run_study.sh [--out DIR] [--build DIR] [--serial-check] [--scheduler ADDRESS] [--workers N]
#   --out DIR          output folder (default out/study-YYYYmmdd-HHMMSS): DIR/example/, DIR/voltage/
#   --build DIR        build folder (default build-release)
#   --serial-check     run the example again serially and check that table.csv is the same, byte for byte
#   --scheduler ADDR   an existing Dask cluster instead of the local one (its workers need this build)
#   --workers N        workers of the local cluster (default: every core)
set -euo pipefail
cd "$(dirname "$0")/.."
out="" build=build-release check=0 engine=()
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out=$2; shift 2 ;;
    --build) build=$2; shift 2 ;;
    --serial-check) check=1; shift ;;
    --scheduler) engine=(--scheduler "$2"); shift 2 ;;
    --workers) engine=(--workers "$2"); shift 2 ;;
    -h|--help) sed -n '2,16p' "$0"; exit 0 ;;
    *) echo "run_study.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
done
out=${out:-out/study-$(date +%Y%m%d-%H%M%S)}
step() { printf '\n== [%s] %s\n' "$(date +%H:%M:%S)" "$*"; }
step "dependencies"
tools/install_deps.sh
py=.venv/bin/python3
"$py" -c 'import dask.distributed' 2> /dev/null || { echo "run_study.sh: .venv has no dask.distributed (tools/install_deps.sh could not fill it): running serially" >&2; py=/usr/bin/python3; engine=(--serial); }
step "build (Release) in $build"
cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build "$build" --target beamgen beamloop smartbeam_python
export PYTHONPATH="$build/python${PYTHONPATH:+:$PYTHONPATH}" SMARTBEAM_BEAMGEN="$build/bin/beamgen" \
  SMARTBEAM_BEAMLOOP="$build/bin/beamloop"
for s in example voltage; do
  step "study $s (tools/config/study-$s.toml)"
  "$py" -m smartbeam.study "tools/config/study-$s.toml" --out "$out/$s" "${engine[@]}"
done
if [ "$check" -eq 1 ]; then
  step "the example again, serially: the same table?"
  "$py" -m smartbeam.study tools/config/study-example.toml --out "$out/example-serial" --serial --no-progress
  cmp "$out/example/table.csv" "$out/example-serial/table.csv" && echo "table.csv: identical, serial and on the cluster"
fi
step "done"
echo "output folder: $(cd "$out" && pwd)"
sed -n '/## The goal/,/## The best/p' "$out/example/report.md" | head -8
