# Two hosts on one machine, sourced by tools/run_one.sh (--link-delay-us): the plant's and the
# controller's network namespaces, LCM udpm (ttl=1) between them, each datagram delayed D +- J us
# each way. With tc netem (the kernel's sch_netem): one veth pair joins the two namespaces and
# netem delays each end's output. Without it: a third namespace between two veth pairs, where
# delay_relay (tests/wire/delay_relay.c) forwards the bus's datagrams from one pair to the other
# after the delay. Documentation addresses only (198.51.100.0/24, 203.0.113.0/24), inside the
# namespaces this makes; nothing is routed out of them.
#
#   netns_link_up TAG MODE DELAY_US JITTER_US  MODE auto|netem|relay; 0 up, 77 not possible here
#                                              (the reason in LINK_WHY), 1 failed (LINK_WHY)
#   netns_link_down                            removes what netns_link_up made (idempotent)
# After netns_link_up: LINK_MODE (netem|relay), LINK_PLANT_NS, LINK_CTL_NS, LINK_RELAY_NS (relay),
# LINK_RELAY_A / LINK_RELAY_B (the relay's interfaces towards the plant and the controller).

LINK_NS=()
netns_link_down() {
  local ns
  for ns in "${LINK_NS[@]}"; do ip netns del "$ns" 2>/dev/null || true; done
  LINK_NS=()
}

# ip with its error kept in LINK_WHY
_link_ip() { local e; e=$(ip "$@" 2>&1) || { LINK_WHY="ip $*: $e"; return 1; }; }

# why a namespace step failed, from what ip said and the capabilities this shell has
_link_cause() {
  local e=$1 cap
  cap=$(sed -n 's/^CapEff:[[:space:]]*//p' /proc/self/status 2>/dev/null)
  if [ -n "$cap" ] && [ $(( 0x$cap >> 12 & 1 )) -eq 0 ]; then echo "CAP_NET_ADMIN is missing (run as root)"
  elif [[ "$e" == *mount* ]]; then echo "ip netns cannot mount here (a chroot or a container?)"
  elif [[ "$e" == *"not permitted"* || "$e" == *"ermission denied"* ]]; then echo "not permitted here (root, CAP_NET_ADMIN, CAP_SYS_ADMIN)"
  else echo "network namespaces do not work here"
  fi
}

_link_ns() {  # a namespace, usable: `ip netns exec` (it mounts /sys) works and lo comes up
  local ns=$1 e
  if ! e=$(ip netns add "$ns" 2>&1); then
    LINK_WHY="$(_link_cause "$e"): ip netns add: $e"; return 77
  fi
  LINK_NS+=("$ns")
  if ! e=$(ip netns exec "$ns" ip link set lo up 2>&1); then
    LINK_WHY="$(_link_cause "$e"): ip netns exec $ns ip link set lo up: $e"; return 77
  fi
}

_link_veth() {  # NAME_A NS_A NAME_B NS_B
  local e
  if ! e=$(ip link add "$1" type veth peer name "$3" 2>&1); then
    LINK_WHY="no veth pair here (the kernel's veth driver): ip link add $1 type veth: $e"; return 77
  fi
  _link_ip link set "$1" netns "$2" && _link_ip link set "$3" netns "$4" || return 1
}

_link_end() {  # NS IFACE ADDR/LEN [multicast route]: the address, up, multicast on
  _link_ip -n "$1" addr add "$3" dev "$2" && _link_ip -n "$1" link set "$2" up multicast on || return 1
  if [ "${4:-}" = route ]; then _link_ip -n "$1" route add 239.0.0.0/8 dev "$2" || return 1; fi
}

netns_link_up() {
  local tag=$1 mode=$2 d=$3 j=$4 rc e
  LINK_WHY="" LINK_MODE="" LINK_RELAY_NS=""
  command -v ip > /dev/null || { LINK_WHY="iproute2 (ip) is not installed"; return 77; }
  LINK_PLANT_NS=sbP$tag LINK_CTL_NS=sbC$tag
  _link_ns "$LINK_PLANT_NS" || return $?
  _link_ns "$LINK_CTL_NS" || return $?
  if [ "$mode" != relay ]; then
    # one pair, plant <-> controller; netem on each end (its jitter is uniform without a
    # distribution table; it may reorder datagrams closer together than 2 J)
    _link_veth sbp$tag "$LINK_PLANT_NS" sbc$tag "$LINK_CTL_NS" || return $?
    _link_end "$LINK_PLANT_NS" sbp$tag 198.51.100.1/24 route && _link_end "$LINK_CTL_NS" sbc$tag 198.51.100.2/24 route \
      || return 1
    if e=$(tc -n "$LINK_PLANT_NS" qdisc add dev sbp$tag root netem delay "${d}us" "${j}us" 2>&1) &&
       e=$(tc -n "$LINK_CTL_NS" qdisc add dev sbc$tag root netem delay "${d}us" "${j}us" 2>&1); then
      LINK_MODE=netem
      return 0
    fi
    if [ "$mode" = netem ]; then LINK_WHY="tc netem is not available here: $e"; return 77; fi
    ip -n "$LINK_PLANT_NS" link del sbp$tag 2>/dev/null || true  # the relay's topology instead
  fi
  LINK_MODE=relay LINK_RELAY_NS=sbR$tag LINK_RELAY_A=sbrp$tag LINK_RELAY_B=sbrc$tag
  _link_ns "$LINK_RELAY_NS" || return $?
  _link_veth sbp$tag "$LINK_PLANT_NS" "$LINK_RELAY_A" "$LINK_RELAY_NS" || return $?
  _link_veth sbc$tag "$LINK_CTL_NS" "$LINK_RELAY_B" "$LINK_RELAY_NS" || return $?
  _link_end "$LINK_PLANT_NS" sbp$tag 198.51.100.1/24 route && _link_end "$LINK_RELAY_NS" "$LINK_RELAY_A" 198.51.100.2/24 &&
    _link_end "$LINK_CTL_NS" sbc$tag 203.0.113.1/24 route && _link_end "$LINK_RELAY_NS" "$LINK_RELAY_B" 203.0.113.2/24 \
    || return 1
  return 0
}
