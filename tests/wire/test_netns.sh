#!/usr/bin/env bash
# LCM's UDP multicast across hosts: the controller and the test plant in two network
# namespaces joined by a veth pair (documentation addresses 198.51.100.1/.2, a multicast
# route on the veth, ttl=1), running the lockstep closed loop of the process tests.
# Skipped (exit 77) with the reason only where the machine forbids namespaces.
# usage: test_netns.sh BEAMCTL FAKE_PLANT BEAMGEN
set -u
BEAMCTL=$1 FAKE=$2 BEAMGEN=$3
tag=$(( $$ % 100000 ))
A=sbA$tag B=sbB$tag VA=sba$tag VB=sbb$tag
work=$(mktemp -d)
ctl=""
cleanup() {
  [ -n "$ctl" ] && kill -9 "$ctl" 2>/dev/null
  ip netns del "$A" 2>/dev/null; ip netns del "$B" 2>/dev/null
  rm -rf "$work"
}
trap cleanup EXIT
trap 'exit 1' INT TERM
if ! command -v ip > /dev/null; then echo "SKIP: iproute2 (ip) is not installed"; exit 77; fi
if ! ip netns add "$A" 2> "$work/err"; then echo "SKIP: this machine forbids network namespaces: $(cat "$work/err")"; exit 77; fi
set -e
ip netns add "$B"
ip link add "$VA" type veth peer name "$VB"
ip link set "$VA" netns "$A"
ip link set "$VB" netns "$B"
ip -n "$A" addr add 198.51.100.1/24 dev "$VA"
ip -n "$B" addr add 198.51.100.2/24 dev "$VB"
for ns in "$A" "$B"; do ip -n "$ns" link set lo up; done
ip -n "$A" link set "$VA" up multicast on
ip -n "$B" link set "$VB" up multicast on
ip -n "$A" route add 239.0.0.0/8 dev "$VA"
ip -n "$B" route add 239.0.0.0/8 dev "$VB"
set +e
"$BEAMGEN" --out "$work/g" -q || exit 1
url="udpm://239.255.76.67:$((20000 + tag % 20000))?ttl=1"
ip netns exec "$A" "$BEAMCTL" --gains "$work/g/gains.json" --url "$url" --timeout 0.5 2> "$work/ctl.err" &
ctl=$!
ip netns exec "$B" timeout 60 "$FAKE" "$work/g/gains.json" "$url" basic "$ctl"
rc=$?
for _ in $(seq 50); do kill -0 "$ctl" 2>/dev/null || break; sleep 0.1; done
if kill -0 "$ctl" 2>/dev/null; then echo "FAIL: beamctl still running"; kill -9 "$ctl"; rc=1; fi
wait "$ctl"; crc=$?; ctl=""
echo "--- beamctl (namespace $A) stderr:"; cat "$work/ctl.err"
[ "$crc" -eq 0 ] || { echo "FAIL: beamctl exit status $crc"; rc=1; }
exit $rc
