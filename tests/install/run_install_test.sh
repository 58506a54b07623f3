#!/usr/bin/env bash
# An outside project on an installed smartbeam (issue 15): cmake --install BUILD into a temporary
# prefix, then a consumer configured with find_package(smartbeam) (CMAKE_PREFIX_PATH = the prefix)
# and one compiled with pkg-config smartbeam, each linking the law and its loader and checking
# the commands of GAINS against the law's formula (law_consumer.c). Nothing outside the temporary
# folder is written.
# usage: run_install_test.sh BUILD_DIR SOURCE_DIR GAINS.JSON [CFLAGS]
#   CFLAGS: compile and link flags of the consumer (a sanitizer build's -fsanitize=...)
set -euo pipefail
build=$1 src=$2 gains=$3 flags=${4:-}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cmake --install "$build" --prefix "$work/prefix" > "$work/install.log"
for f in lib/cmake/smartbeam/smartbeamConfig.cmake lib/pkgconfig/smartbeam.pc include/smartbeam/mrof_law.h \
         include/smartbeam/sb_transport.h include/smartbeam/lcmtypes/smartbeam_actuator_cmd_t.h; do
  [ -e "$work/prefix/$f" ] || { echo "FAIL: $f not installed"; exit 1; }
done
echo "installed into a temporary prefix: config, pkg-config file, headers, libraries"
cmake -S "$src/tests/install/consumer" -B "$work/consumer" -G Ninja -DCMAKE_PREFIX_PATH="$work/prefix" \
  -DCMAKE_C_FLAGS="$flags" -DCMAKE_EXE_LINKER_FLAGS="$flags" > "$work/configure.log" 2>&1 || { cat "$work/configure.log"; echo "FAIL: find_package(smartbeam)"; exit 1; }
cmake --build "$work/consumer" > "$work/build.log" 2>&1 || { cat "$work/build.log"; echo "FAIL: consumer build"; exit 1; }
"$work/consumer/law_consumer" "$gains" 200
# the same table made for the other timing contract, beside it (default/ -> default_latch0/)
other=$(dirname "$(dirname "$gains")")/default_latch0/gains.json
[ -e "$other" ] && "$work/consumer/law_consumer" "$other" 200
# the same program through pkg-config, no CMake
export PKG_CONFIG_PATH="$work/prefix/lib/pkgconfig"
# shellcheck disable=SC2046,SC2086
cc -std=c11 $flags -o "$work/law_consumer_pc" "$src/tests/install/consumer/law_consumer.c" $(pkg-config --cflags --libs smartbeam) \
  || { echo "FAIL: pkg-config smartbeam"; exit 1; }
"$work/law_consumer_pc" "$gains" 200
echo "ok: find_package(smartbeam) and pkg-config smartbeam link the installed law"
