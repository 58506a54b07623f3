#!/usr/bin/env bash
# Installs, from Debian's packages, exactly what the project needs to build, test and run, then
# the project's Python virtual environment .venv/ (PyPI packages Debian 12 lacks, every version
# pinned in tools/python/requirements-venv.txt: python-control, and nbconvert with an IPython
# kernel for the example notebook's test), made with --system-site-packages so that Debian's
# numpy, scipy and matplotlib are the ones used. Idempotent: packages already present are left
# alone, and so is a .venv that has the pinned versions; nothing else is downloaded.
#   tools/install_deps.sh [--bench] [--fuzz] [--no-venv]
# A .venv that cannot be made or filled (PyPI unreachable) is a warning, not a failure: the tests
# that need it then report themselves skipped with the reason (ctest exit 77).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)

PACKAGES=(
  build-essential cmake ninja-build pkg-config git
  libeigen3-dev libspectra-dev            # generator: linear algebra, sparse eigensolver
  libtomlplusplus-dev nlohmann-json3-dev  # generator: configuration in, model/gains out
  libcli11-dev libssl-dev                 # generator: command line, SHA-256 of model and config
  libsundials-dev                         # plant: CVODE
  liblcm-dev liblcm-bin libglib2.0-dev    # wire: LCM runtime, lcm-gen, lcm-logger/logplayer
  libjansson-dev                          # controller/plant: loading model and gain files
  libsystemd-dev                          # controller: sd_notify (the service's READY and watchdog)
  help2man                                # man pages of every program, from its --help
  libcmocka-dev iproute2                  # tests (iproute2: the network-namespace tests, tc netem)
  systemd                                 # tests: systemd-analyze verify of the example unit
  valgrind stress-ng                      # tests: memcheck of each process, the lockstep loop under load
  python3 python3-numpy python3-matplotlib # plots and report
  python3-venv                            # .venv (below) and the test of pip install tools/python
  python3-scipy                           # tests: the c2d / LQR / pole-placement cross-checks (python-control: PyPI only)
  liblcm-java default-jdk-headless        # lcm-spy: lcm.jar, and javac/jar for the project's types jar
  default-jre libjchart2d-java xvfb       # lcm-spy's window and plots; its test on a virtual display
)

# Benchmarks and load tests only (tools/bench_*.sh): --bench adds these.
BENCH_PACKAGES=(rt-tests stress-ng time)
# Fuzzing only (tools/run_fuzz.sh): --fuzz adds clang, its libFuzzer/sanitizer runtimes and
# OpenMP (SUNDIALS' CMake package requires it of the compiler).
FUZZ_PACKAGES=(clang libclang-rt-14-dev libomp-14-dev)
venv=1
for arg in "$@"; do
  case "$arg" in
    --bench) PACKAGES+=("${BENCH_PACKAGES[@]}") ;;
    --fuzz) PACKAGES+=("${FUZZ_PACKAGES[@]}") ;;
    --no-venv) venv=0 ;;
    -h|--help) sed -n '2,11p' "$0"; exit 0 ;;
    *) echo "install_deps: unknown option $arg (see --help)" >&2; exit 2 ;;
  esac
done

apt_packages() {
  local missing=() p
  for p in "${PACKAGES[@]}"; do
    if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
      missing+=("$p")
    fi
  done
  if [ "${#missing[@]}" -eq 0 ]; then
    echo "install_deps: all ${#PACKAGES[@]} packages present"
    return 0
  fi
  echo "install_deps: installing ${#missing[@]} package(s): ${missing[*]}"
  local sudo=""
  if [ "$(id -u)" -ne 0 ]; then
    command -v sudo >/dev/null || { echo "install_deps: not root and no sudo: install ${missing[*]} by hand" >&2; exit 1; }
    sudo=sudo
  fi
  export DEBIAN_FRONTEND=noninteractive
  $sudo apt-get update -qq
  $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
  echo "install_deps: done"
}

# The pins of requirements-venv.txt that .venv's interpreter does not have (one per line; none:
# all there). Exit status 0 when the interpreter runs.
venv_missing() {
  "$1" - "$2" <<'PY'
import importlib.metadata as md, sys
for line in open(sys.argv[1]):
    line = line.split("#")[0].strip()
    if line:
        name, _, want = line.partition("==")
        try:
            have = md.version(name)
        except md.PackageNotFoundError:
            have = None
        if have != want:
            print("%s %s (pinned %s)" % (name, have or "missing", want))
PY
}

venv_packages() {
  local dir=$root/.venv req=$root/tools/python/requirements-venv.txt py=$root/.venv/bin/python3 left
  local count
  count=$(grep -c '^[^#]' "$req")
  if left=$(venv_missing "$py" "$req" 2>/dev/null) && [ -z "$left" ]; then
    echo "install_deps: .venv has the $count pinned Python packages"
    return 0
  fi
  if ! "$py" -c 'import sys' 2>/dev/null; then
    echo "install_deps: making .venv (python3 -m venv --system-site-packages)"
    rm -rf "$dir"
    /usr/bin/python3 -m venv --system-site-packages "$dir" || { venv_warning "python3 -m venv failed"; return 0; }
  fi
  echo "install_deps: .venv: installing the pinned Python packages of tools/python/requirements-venv.txt"
  "$py" -m pip install --disable-pip-version-check --no-input --quiet --prefer-binary -r "$req" ||
    { venv_warning "pip install -r tools/python/requirements-venv.txt failed"; return 0; }
  if ! left=$(venv_missing "$py" "$req") || [ -n "$left" ]; then
    venv_warning "after pip install, not as pinned: ${left//$'\n'/; }"
    return 0
  fi
  echo "install_deps: .venv: the $count pinned Python packages installed"
}

venv_warning() {
  echo "install_deps: warning: .venv not ready ($1): the tests python.crosscheck.control and python.notebook will be reported skipped" >&2
}

apt_packages
if [ "$venv" -eq 1 ]; then venv_packages; fi
