#!/usr/bin/env bash
# Installs, from Debian's packages, exactly what the project needs to build, test and run.
# Idempotent: packages already present are left alone; nothing else is downloaded.
set -euo pipefail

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
  libcmocka-dev iproute2                  # tests (iproute2: the network-namespace test)
  systemd                                 # tests: systemd-analyze verify of the example unit
  valgrind stress-ng                      # tests: memcheck of each process, the lockstep loop under load
  python3 python3-numpy python3-matplotlib # plots and report
  python3-scipy                           # tests: the c2d / LQR / pole-placement cross-checks (python-control: PyPI only)
  liblcm-java default-jdk-headless        # lcm-spy: lcm.jar, and javac/jar for the project's types jar
  default-jre libjchart2d-java xvfb       # lcm-spy's window and plots; its test on a virtual display
)

# Benchmarks and load tests only (tools/bench_*.sh): --bench adds these.
BENCH_PACKAGES=(rt-tests stress-ng time)
if [ "${1:-}" = "--bench" ]; then PACKAGES+=("${BENCH_PACKAGES[@]}"); fi
# Fuzzing only (tools/run_fuzz.sh): --fuzz adds clang, its libFuzzer/sanitizer runtimes and
# OpenMP (SUNDIALS' CMake package requires it of the compiler).
FUZZ_PACKAGES=(clang libclang-rt-14-dev libomp-14-dev)
if [ "${1:-}" = "--fuzz" ]; then PACKAGES+=("${FUZZ_PACKAGES[@]}"); fi

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ "${#missing[@]}" -eq 0 ]; then
  echo "install_deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi

echo "install_deps: installing ${#missing[@]} package(s): ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null || { echo "install_deps: not root and no sudo: install ${missing[*]} by hand" >&2; exit 1; }
  SUDO=sudo
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
echo "install_deps: done"
