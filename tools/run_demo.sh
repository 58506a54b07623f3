#!/usr/bin/env bash
# The main job on a fresh Debian 12 machine: installs what is missing (apt), builds, and runs the
# paper's scenario. Everything lands in one output folder, printed at the end.
#   tools/run_demo.sh [OUTDIR]      default OUTDIR: out/demo-YYYYmmdd-HHMMSS
set -euo pipefail
cd "$(dirname "$0")/.."
case "${1:-}" in -h|--help) sed -n '2,5p' "$0"; exit 0 ;; esac

out=${1:-out/demo-$(date +%Y%m%d-%H%M%S)}
step() { printf '\n== [%s] %s\n' "$(date +%H:%M:%S)" "$*"; }

step "1/3 dependencies"
tools/install_deps.sh
step "2/3 build (Release)"
cmake -S . -B build-release -G Ninja -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build build-release -j "$(nproc)"
mkdir -p "$out"
step "3/3 model and gains from the default configuration (the paper's tables)"
build-release/tools/beamgen/beamgen --progress --out "$out/mimo" | tee "$out/mimo/summary.txt"
build-release/tools/beamgen/beamgen --out "$out/siso" --set control.structure=siso > "$out/siso/summary.txt"
echo "  SISO gains: $out/siso (summary in $out/siso/summary.txt)"

step "done"
echo "output folder: $(cd "$out" && pwd)"
