#!/usr/bin/env bash
# The ttl=0 route check (threat model, LCM issue 158): in a network namespace of our own,
# beamctl and beamsim warn at start when the udpm group is routed through an interface other
# than the loopback (one end of a veth pair, 198.51.100.1), name it, and say nothing once the group
# is pinned to the loopback (`ip route add GROUP/32 dev lo`). ttl=1 gets the other warning only.
# Skipped (exit 77) with the reason only where the machine forbids namespaces.
# usage: test_route.sh BEAMCTL BEAMSIM BEAMGEN
set -u
CTL=$1 SIM=$2 GEN=$3
ns=sbR$(( $$ % 100000 ))
work=$(mktemp -d)
cleanup() { ip netns del "$ns" 2>/dev/null; rm -rf "$work"; }
trap cleanup EXIT
trap 'exit 1' INT TERM
if ! command -v ip > /dev/null; then echo "SKIP: iproute2 (ip) is not installed"; exit 77; fi
if ! ip netns add "$ns" 2> "$work/err"; then echo "SKIP: this machine forbids network namespaces: $(cat "$work/err")"; exit 77; fi
"$GEN" --out "$work/g" -q || { echo "FAIL: beamgen"; exit 1; }
ip -n "$ns" link set lo up multicast on
ip -n "$ns" link add d0 type veth peer name d1 || { echo "FAIL: no veth pair in the namespace"; exit 1; }
ip -n "$ns" addr add 198.51.100.1/24 dev d0
ip -n "$ns" link set d1 up
ip -n "$ns" link set d0 up multicast on
ip -n "$ns" route add 239.0.0.0/8 dev d0
rc=0
# runs PROGRAM for 0.4 s with ARGS in the namespace; its stderr in $work/out
run() {
  ip netns exec "$ns" timeout -s TERM 0.4 "$@" 2> "$work/out" > /dev/null
}
url="udpm://239.255.76.67:$((20000 + $$ % 20000))?ttl=0"
check() { # LABEL EXPECT(warn|none) PATTERN
  if [ "$2" = warn ]; then
    grep -q "$3" "$work/out" || { echo "FAIL: $1: no warning matching '$3'"; cat "$work/out"; rc=1; }
  else
    ! grep -q "LCM issue 158" "$work/out" || { echo "FAIL: $1: warned although the group is on the loopback"; cat "$work/out"; rc=1; }
  fi
  echo "$1: $(grep -c "LCM issue 158" "$work/out") route warning(s)"
}
run "$CTL" --gains "$work/g/gains.json" --url "$url"; check "beamctl, group via d0" warn "routed via d0,"
run "$SIM" -f "$work/g/model.json" --url "$url" --open-loop --clock realtime --duration 0.2; check "beamsim, group via d0" warn "routed via d0,"
run "$CTL" --gains "$work/g/gains.json" --url "${url%ttl=0}ttl=1"; check "beamctl, ttl=1" none
grep -q "ttl 1: commands leave this host" "$work/out" || { echo "FAIL: no ttl=1 warning"; rc=1; }
ip -n "$ns" route add 239.255.76.67/32 dev lo
run "$CTL" --gains "$work/g/gains.json" --url "$url"; check "beamctl, group pinned to lo" none
run "$SIM" -f "$work/g/model.json" --url "$url" --open-loop --clock realtime --duration 0.2; check "beamsim, group pinned to lo" none
[ $rc = 0 ] && echo PASS
exit $rc
