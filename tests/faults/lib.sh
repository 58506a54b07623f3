# Set-up shared by the fault tests, sourced as `. lib.sh SALT`: a scratch folder $work, a private
# udpm port $port (20000 + PID * SALT mod 20000, so that the scripts of one run differ) and $url on
# it, and an exit trap that kills every PID added to `pids`, removes /dev/shm/smartbeam.$shm_name
# when set, and the scratch folder (kept when KEEP is set, for debugging). `latch_set L` puts in the
# array gen_latch the beamgen options of a table for timing contract L (0: each command latched at
# the boundary that follows its data, 1: a period later; none given: the shipped configuration's).
work=$(mktemp -d)
port=$((20000 + ($$ * $1) % 20000))
url="udpm://239.255.76.67:$port?ttl=0"
pids=()
shm_name=""
cleanup() {
  for p in "${pids[@]}"; do kill -9 "$p" 2>/dev/null; done
  wait 2>/dev/null
  [ -n "$shm_name" ] && rm -f "/dev/shm/smartbeam.$shm_name"
  if [ -n "${KEEP:-}" ]; then echo "kept $work"; else rm -rf "$work"; fi
}
trap cleanup EXIT
latch_set() {
  gen_latch=()
  if [ -n "${1:-}" ]; then gen_latch=(--set "control.latch_periods=$1"); fi
}
gen_latch=()
trap 'exit 1' INT TERM
