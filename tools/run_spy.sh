#!/usr/bin/env bash
# lcm-spy on an LCM URL with the smartbeam messages decoded: builds the Java classes of
# lcmtypes/*.lcm once (lcm-gen -j, javac) into BUILD/lcmtypes-java/smartbeam-lcmtypes.jar and
# starts LCM's spy with them on its class path. Debian 12's /usr/bin/lcm-spy passes -Xincgc, which
# Java 17 refuses ("Unrecognized option"), so the spy's class is started here directly.
# A shm:// run is watched through beambridge (README: recording a shm run).
#   tools/run_spy.sh [--build DIR] URL      e.g. 'udpm://239.255.76.67:7667?ttl=0'
# Needs a display and tools/install_deps.sh --spy (a JRE, javac, lcm.jar, jchart2d.jar).
set -euo pipefail
cd "$(dirname "$0")/.."
build=build
case "${1:-}" in
  -h|--help) sed -n '2,8p' "$0"; exit 0 ;;
  --build) build=$2; shift 2 ;;
esac
[ $# -eq 1 ] || { echo "run_spy.sh: expected one LCM URL (see --help)" >&2; exit 2; }
url=$1
case "$url" in shm://*) echo "run_spy.sh: $url: lcm-spy reaches LCM URLs only; mirror it first: beambridge --from $url --to 'udpm://...?ttl=0'" >&2; exit 2 ;; esac
lcmjar=/usr/share/java/lcm.jar chartjar=/usr/share/java/jchart2d.jar
for f in "$lcmjar" "$chartjar"; do
  [ -f "$f" ] || { echo "run_spy.sh: $f missing: tools/install_deps.sh --spy" >&2; exit 2; }
done
command -v javac > /dev/null || { echo "run_spy.sh: no javac: tools/install_deps.sh --spy" >&2; exit 2; }
dir=$build/lcmtypes-java jar=$build/lcmtypes-java/smartbeam-lcmtypes.jar
stale=0
[ -f "$jar" ] || stale=1
for def in lcmtypes/*.lcm; do [ "$def" -nt "$jar" ] && stale=1; done
if [ "$stale" -eq 1 ]; then
  rm -rf "$dir"; mkdir -p "$dir/src" "$dir/classes"
  lcm-gen -j --jpath "$dir/src" lcmtypes/*.lcm > /dev/null
  javac -nowarn -cp "$lcmjar" -d "$dir/classes" $(find "$dir/src" -name '*.java')
  jar cf "$jar" -C "$dir/classes" .
fi
exec java -Djava.net.preferIPv4Stack=true -cp "$lcmjar:$chartjar:$jar" lcm.spy.Spy --lcm-url="$url"
