#!/usr/bin/env bash
# The Python message types kept in the tree, tools/python/smartbeam/lcmtypes/: exactly what
# `lcm-gen --python` writes for lcmtypes/*.lcm (package smartbeam), so that `pip install
# tools/python` needs neither CMake nor lcm-gen. After any change of a .lcm file:
#   tools/python/gen_lcmtypes.sh            regenerate them (then commit the result)
#   tools/python/gen_lcmtypes.sh --check    compare them byte for byte with a fresh lcm-gen run
#                                           (the test python.lcmtypes): exit 0 equal, 1 stale
#                                           (the files that differ are named), 77 no lcm-gen
# LCM_GEN=PATH chooses the lcm-gen (default: the one on PATH).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
dest=$root/tools/python/smartbeam/lcmtypes
regen="tools/python/gen_lcmtypes.sh"
check=0
case "${1:-}" in
  "") ;;
  --check) check=1 ;;
  -h|--help) sed -n '2,9p' "$0"; exit 0 ;;
  *) echo "gen_lcmtypes.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
esac
lcm_gen=${LCM_GEN:-$(command -v lcm-gen || true)}
if [ -z "$lcm_gen" ] || [ ! -x "$lcm_gen" ]; then
  echo "SKIP: no lcm-gen (Debian: liblcm-bin, in tools/install_deps.sh): cannot regenerate the Python types" >&2
  exit 77
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
defs=("$root"/lcmtypes/*.lcm)
"$lcm_gen" --python --ppath "$tmp" "${defs[@]}"
fresh=$tmp/smartbeam  # the .lcm files' package

if [ "$check" -eq 0 ]; then
  mkdir -p "$dest"
  rm -f "$dest"/*.py
  cp "$fresh"/*.py "$dest"/
  echo "gen_lcmtypes.sh: wrote $(cd "$fresh" && ls ./*.py | wc -l) modules into ${dest#"$root"/} ($("$lcm_gen" --version | head -1))"
  exit 0
fi

bad=()
for f in "$fresh"/*.py; do
  n=$(basename "$f")
  if [ ! -f "$dest/$n" ]; then bad+=("$n (missing from the tree)")
  elif ! cmp -s "$f" "$dest/$n"; then bad+=("$n (differs)"); fi
done
for f in "$dest"/*.py; do
  [ -e "$f" ] || continue
  n=$(basename "$f")
  [ -f "$fresh/$n" ] || bad+=("$n (no .lcm file makes it)")
done
if [ "${#bad[@]}" -gt 0 ]; then
  echo "FAIL: tools/python/smartbeam/lcmtypes/ is not what lcm-gen --python makes of lcmtypes/*.lcm:" >&2
  printf '  %s\n' "${bad[@]}" >&2
  for f in "$fresh"/*.py; do
    n=$(basename "$f")
    [ -f "$dest/$n" ] && diff -u "$dest/$n" "$f" --label "tree/$n" --label "lcm-gen/$n" | head -40 >&2 || true
  done
  echo "Run: $regen   (then commit tools/python/smartbeam/lcmtypes/)" >&2
  exit 1
fi
echo "ok: the $(cd "$dest" && ls ./*.py | wc -l) modules of tools/python/smartbeam/lcmtypes/ are lcm-gen --python's of ${#defs[@]} .lcm files ($("$lcm_gen" --version | head -1))"
