#!/usr/bin/env bash
# Runs beamsim against the scripted controller fake_ctl for one scenario, on a private LCM port
# (20000 + PID % 20000, ttl=0) or, with TRANSPORT shm, a private shared-memory segment; both
# processes must exit 0, and beamsim's final report must count what the script did on purpose
# (late commands, periods without a command, commands of another timing contract), as fake_ctl
# says for the model's contract. Every process started here is killed on exit, whatever happens,
# and the segment removed; each process has its own timeout.
# usage: run_bus_test.sh BEAMSIM FAKE_CTL MODEL.json SCENARIO [udpm|shm]
set -u
SIM=$1 FAKE=$2 MODEL=$3 SCEN=$4 TRANSPORT=${5:-udpm}
work=$(mktemp -d)
if [ "$TRANSPORT" = shm ]; then
  shm_name="plant_test_$$"
  url="shm://$shm_name"
else
  shm_name=""
  url="udpm://239.255.76.67:$((20000 + $$ % 20000))?ttl=0"
fi
fake="" sim=""
cleanup() {
  [ -n "$sim" ] && kill -9 "$sim" 2>/dev/null
  [ -n "$fake" ] && kill -9 "$fake" 2>/dev/null
  [ -n "$shm_name" ] && rm -f "/dev/shm/smartbeam.$shm_name"
  rm -rf "$work"
}
trap cleanup EXIT
# the scenario's beamsim options and what its final report must count come from fake_ctl
# (durations in periods of this model, the counts of what the script does on purpose under the
# model's timing contract): "R ERE" lines for the final report, "W ERE" for a line said once
mapfile -t report < <("$FAKE" "$MODEL" - "$SCEN" --report) || true
[ "${#report[@]}" -gt 0 ] || { echo "FAIL: fake_ctl $SCEN --report gave nothing"; exit 1; }
mapfile -t args < <("$FAKE" "$MODEL" - "$SCEN" --args) || true
[ "${#args[@]}" -gt 0 ] || { echo "FAIL: fake_ctl $SCEN --args gave no options"; exit 1; }
# the receiver asks for a 4 MiB socket buffer (udpm): descheduled on a busy machine, it loses nothing
furl=$url; [ "$TRANSPORT" = shm ] || furl="$url&recv_buf_size=4194304"
timeout 60 "$FAKE" "$MODEL" "$furl" "$SCEN" "$work/ready" > "$work/fake.out" 2>&1 &
fake=$!
for _ in $(seq 100); do [ -e "$work/ready" ] && break; sleep 0.05; done
[ -e "$work/ready" ] || { echo "FAIL: fake_ctl did not start"; cat "$work/fake.out"; exit 1; }
timeout 60 "$SIM" -f "$MODEL" --url "$url" --start-timeout 10 "${args[@]}" 2> "$work/sim.err" &
sim=$!
wait "$sim"; src=$?; sim=""
wait "$fake"; frc=$?; fake=""
cat "$work/fake.out"
echo "--- beamsim stderr:"; cat "$work/sim.err"
rc=0
[ "$src" -eq 0 ] || { echo "FAIL: beamsim exit status $src"; rc=1; }
[ "$frc" -eq 0 ] || { echo "FAIL: fake_ctl exit status $frc"; rc=1; }
for line in "${report[@]}"; do
  re=${line#? }
  case $line in
    R*) grep -Eq "beamsim: commands .*$re" "$work/sim.err" ||
          { echo "FAIL: beamsim's final report does not match \"$re\""; rc=1; } ;;
    W*) n=$(grep -Ec "$re" "$work/sim.err")
        [ "$n" = 1 ] || { echo "FAIL: beamsim said \"$re\" $n times (expected once)"; rc=1; } ;;
  esac
done
exit $rc
