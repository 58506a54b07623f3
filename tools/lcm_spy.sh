#!/usr/bin/env bash
# lcm-spy with the project's message types: Debian's lcm.jar (liblcm-java) and jchart2d (its
# plots), and smartbeam_types.jar (lcm-gen --java of lcmtypes/*.lcm, built by the CMake build
# when Java is found), on a Java 17 command line. Debian's own lcm-spy wrapper passes -Xincgc,
# which Java 9 and later refuse ("Unrecognized VM option 'incgc'"), and knows no project types.
#
# usage: tools/lcm_spy.sh [--url URL] [--jar JAR] [--build DIR] [--print-command] [-- lcm-spy options]
#   --url URL        the LCM URL to watch (default: LCM's default, udpm://239.255.76.67:7667?ttl=0,
#                    which beamctl and beamsim use when given no --url)
#   --jar JAR        the project's types (default: $SMARTBEAM_TYPES_JAR, else the installed
#                    share/java/smartbeam_types.jar beside this script's prefix, else
#                    BUILD/lcmtypes/smartbeam_types.jar of build/ then build-release/)
#   --build DIR      look for the jar in DIR/lcmtypes first
#   --print-command  print the java command line and exit
#   --version        the version (smartbeam's, with the git commit) and exit
# Needs a display (X11; under ssh: ssh -X). Exit status: java's; 2 bad command line or a missing jar.
set -euo pipefail
here=$(cd "$(dirname "$(readlink -f "$0")")" && pwd)
url="" jar=${SMARTBEAM_TYPES_JAR:-} build="" print=0 extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --url) url=$2; shift 2 ;;
    --url=*) url=${1#--url=}; shift ;;
    --jar) jar=$2; shift 2 ;;
    --build) build=$2; shift 2 ;;
    --print-command) print=1; shift ;;
    --) shift; extra=("$@"); break ;;
    -h|--help) sed -n '2,17p' "$0"; exit 0 ;;
    --version)  # the project's, written at build time: beside the installed prefix, else the build's
      for v in "$here/../share/smartbeam/smartbeam_version.sh" ${build:+"$build/generated/smartbeam_version.sh"} \
               "$here/../build/generated/smartbeam_version.sh" "$here/../build-release/generated/smartbeam_version.sh"; do
        # shellcheck disable=SC1090
        if [ -f "$v" ]; then . "$v"; echo "$(basename "$0") (smartbeam) $SMARTBEAM_VERSION"; echo "$SMARTBEAM_VERSION_COMMIT_LINE"; exit 0; fi
      done
      echo "$(basename "$0") (smartbeam) unknown"; echo "git commit unknown (no build found)"; exit 0 ;;
    *) echo "lcm_spy.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
done
if [ -z "$jar" ]; then
  for c in ${build:+"$build/lcmtypes/smartbeam_types.jar"} "$here/../share/java/smartbeam_types.jar" \
           "$here/../build/lcmtypes/smartbeam_types.jar" "$here/../build-release/lcmtypes/smartbeam_types.jar"; do
    if [ -f "$c" ]; then jar=$c; break; fi
  done
fi
[ -n "$jar" ] && [ -f "$jar" ] || {
  echo "lcm_spy.sh: smartbeam_types.jar ${jar:+($jar) }not found: build with Java (tools/install_deps.sh installs" \
       "default-jdk-headless and liblcm-java; cmake --build build), or give --jar" >&2; exit 2; }
lcm_jar=$(pkg-config --variable=classpath lcm-java 2>/dev/null || true)
[ -n "$lcm_jar" ] && [ -f "$lcm_jar" ] || lcm_jar=/usr/share/java/lcm.jar
[ -f "$lcm_jar" ] || { echo "lcm_spy.sh: $lcm_jar not found: apt install liblcm-java" >&2; exit 2; }
cp="$lcm_jar:$jar"
# jchart2d draws lcm-spy's plots of a field (its message viewer uses it): on the path when installed
[ -f /usr/share/java/jchart2d.jar ] && cp="$lcm_jar:/usr/share/java/jchart2d.jar:$jar"
cmd=(java -Djava.net.preferIPv4Stack=true -Xmx128m -Xms64m -ea -cp "$cp" lcm.spy.Spy)
[ -n "$url" ] && cmd+=("--lcm-url=$url")
cmd+=("${extra[@]}")
if [ "$print" -eq 1 ]; then printf '%q ' "${cmd[@]}"; echo; exit 0; fi
command -v java > /dev/null || { echo "lcm_spy.sh: no java: apt install default-jre" >&2; exit 2; }
exec "${cmd[@]}"
