#!/usr/bin/env bash
# The whole test suite on a fresh Debian 12 machine: installs what is missing (apt), configures,
# builds and runs every test through ctest.
#   tools/run_tests.sh              RelWithDebInfo build in build/
#   tools/run_tests.sh --sanitize   ASan + UBSan build in build-asan/
set -euo pipefail
cd "$(dirname "$0")/.."

build=build
extra=()
for arg in "$@"; do
  case "$arg" in
    --sanitize) build=build-asan; extra+=(-DSMARTBEAM_SANITIZE=ON) ;;
    -h|--help) sed -n '2,6p' "$0"; exit 0 ;;
    *) echo "run_tests.sh: unknown option $arg (see --help)" >&2; exit 2 ;;
  esac
done

tools/install_deps.sh
cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSMARTBEAM_WERROR=ON "${extra[@]}"
cmake --build "$build" -j "$(nproc)"
ctest --test-dir "$build" --output-on-failure -j "$(nproc)" --timeout 900
