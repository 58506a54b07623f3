#!/usr/bin/env bash
# Security and bad-input refusals of beamctl with the real programs:
#  - bad URLs and channel names are refused (exit 2) with a message naming the option and value;
#    a udpm ttl above 0 is accepted with a warning (the data would leave the host);
#  - hostile or broken gain tables and model files are refused (exit 1) before anything is
#    published: a logger on the private port records no message from any of those attempts;
#    among them (issue 13, items 11 and 12) a tau outside 1 us .. 1 s in either file, and what is
#    not a regular file (a FIFO, which hung beamctl, a directory, /dev/zero) or is above the stated
#    size limit, named by kind or size; a symbolic link to a table is followed; a model whose table
#    latches by no timing contract (controller.latch_periods 2), or beamsim --latch-periods 2;
#  - out of file descriptors, beamctl and beamsim say so (with the limit and the URL as given)
#    instead of "bad URL, or no multicast route" (item 16);
#  - damaged LCM logs (crafted lengths that crash LCM's own reader, a cut-off event) are
#    converted up to the damage by beamlog, which exits 1 naming the byte offset;
#  - voltages are clamped on both sides: the controller to its --limit, the plant to its own.
# usage: test_refusals.sh BEAMGEN BEAMCTL BEAMSIM BEAMLOG
set -u
GEN=$1 CTL=$2 SIM=$3 LOG=$4
. "$(dirname "$0")/lib.sh" 19
pass=0 fail=0
ok() { echo "  ok    $*"; pass=$((pass + 1)); }
bad() { echo "  FAIL  $*"; fail=$((fail + 1)); }

"$GEN" --out "$work/g" -q || { echo "FAIL: beamgen"; exit 1; }
G=$work/g/gains.json M=$work/g/model.json

# expect PROGRAM RC "message" args...  (runs with a 10 s cap; the private URL comes first)
expect() {
  local prog=$1 want=$2 msg=$3; shift 3
  timeout 10 "$prog" --url "$url" "$@" > "$work/out" 2> "$work/err"
  local rc=$?
  if [ "$rc" -ne "$want" ]; then bad "$(basename "$prog") $* -> exit $rc, expected $want: $(head -c 200 "$work/err")"; return; fi
  if ! grep -qF -- "$msg" "$work/err"; then bad "$(basename "$prog") $* -> exit $rc but no \"$msg\" in: $(head -c 200 "$work/err")"; return; fi
  ok "exit $rc  $(basename "$prog") $(echo "$*" | cut -c1-60)  ->  $(grep -F -- "$msg" "$work/err" | head -1 | cut -c1-110)"
}

lcm-logger -q -f --lcm-url="$url" "$work/refusals.lcmlog" 2> /dev/null & logger=$!; pids+=("$logger")
sleep 0.3

echo "URLs and channels (exit 2):"
expect "$CTL" 2 "is not a multicast group" --gains "$G" --url "udpm://192.168.1.10:7667"
expect "$CTL" 2 "the port must be 1 to 65535" --gains "$G" --url "udpm://239.255.76.67:0"
expect "$CTL" 2 "ttl must be 0 to 255" --gains "$G" --url "udpm://239.255.76.67:7667?ttl=-1"
expect "$CTL" 2 'unknown udpm option "mode=r"' --gains "$G" --url "udpm://239.255.76.67:7667?mode=r"
expect "$CTL" 2 "expected udpm://, tcpq://, memq://, file:// (LCM) or shm://NAME" --gains "$G" --url "udp://239.255.76.67:7667"
expect "$CTL" 2 "shm:// names use only [A-Za-z0-9_-]" --gains "$G" --url "shm://a/../../etc/passwd"
expect "$CTL" 2 "shm://NAME needs a NAME of 1 to 48 characters" --gains "$G" --url "shm://$(printf 'x%.0s' $(seq 60))"
expect "$CTL" 2 "URL contains a space or control character" --gains "$G" --url $'udpm://239.255.76.67:7667\tx'
expect "$CTL" 2 '--cmd-channel "BEAM CMD": channel names are 1..63 characters' --gains "$G" --cmd-channel "BEAM CMD"
expect "$CTL" 2 '--sensor-channel "": channel names are 1..63' --gains "$G" --sensor-channel ""
expect "$CTL" 2 "--sensor-channel and --cmd-channel are both \"BEAM_CMD\"" --gains "$G" --sensor-channel BEAM_CMD
expect "$CTL" 2 "channel names are 1..63" --gains "$G" --status-channel "$(printf 'S%.0s' $(seq 64))"
wport=$((port + 1))
timeout 10 "$CTL" --gains "$G" --url "udpm://239.255.76.67:$wport?ttl=1" --clock realtime --periods 3 > /dev/null 2> "$work/err"
if [ $? -eq 0 ] && grep -q "warning: --url .*ttl 1: commands leave this host" "$work/err"; then ok "ttl=1 accepted with a warning: $(grep -o 'warning.*host' "$work/err")"
else bad "ttl=1: no warning or failed: $(head -c 300 "$work/err")"; fi

echo "limits (exit 1):"
expect "$CTL" 1 "--limit 500 V is above the table's limit 200 V" --gains "$G" --limit 500
expect "$CTL" 2 "--limit" --gains "$G" --limit nan

echo "hostile and broken gain tables and models (exit 1, nothing published):"
/usr/bin/python3 - "$G" "$M" "$work" <<'EOF'
import json, sys
g, m, w = json.load(open(sys.argv[1])), json.load(open(sys.argv[2])), sys.argv[3]
raw = open(sys.argv[1]).read()
open(w + "/trunc.json", "w").write(raw[: len(raw) // 2])
def put(name, obj):
    json.dump(obj, open(w + "/" + name, "w"))
h = json.loads(raw); h["dims"]["n"] = 1000000000; put("huge_n.json", h)
h = json.loads(raw); h["dims"]["N"] = 2 ** 31 - 1; put("huge_N.json", h)
h = json.loads(raw); h["dims"]["m"] = -1; put("neg_m.json", h)
h = json.loads(raw); h["F_y"][0][0] = "NaN"; put("nan.json", h)
h = json.loads(raw); h["F_y"] = h["F_y"][:-1]; put("short.json", h)
h = json.loads(raw); h["voltage_limit_v"] = -5; put("neg_limit.json", h)
h = json.loads(raw); h["tau_s"] = 0; put("zero_tau.json", h)
h = json.loads(raw); h["format"] = "smartbeam-model"; put("format.json", h)
open(w + "/deep.json", "w").write("[" * 100000 + "]" * 100000)
open(w + "/binary.json", "wb").write(bytes(range(256)) * 64)
mm = json.load(open(sys.argv[2])); mm["state_space"]["n"] = 10 ** 9; put("model_huge.json", mm)
mm = json.load(open(sys.argv[2])); mm["full"]["ndof"] = 10 ** 7; put("model_huge_full.json", mm)
mm = json.load(open(sys.argv[2])); mm["state_space"]["A"][0][0] = 1e999 if False else "inf"; put("model_bad.json", mm)
mm = json.load(open(sys.argv[2])); mm["controller"]["latch_periods"] = 2; put("model_latch.json", mm)
EOF
expect "$CTL" 1 "refusing to start: $work/trunc.json" --gains "$work/trunc.json"
expect "$CTL" 1 "refusing to start: $work/huge_n.json" --gains "$work/huge_n.json"
expect "$CTL" 1 "refusing to start: $work/huge_N.json" --gains "$work/huge_N.json"
expect "$CTL" 1 "refusing to start: $work/neg_m.json" --gains "$work/neg_m.json"
expect "$CTL" 1 "refusing to start: $work/nan.json" --gains "$work/nan.json"
expect "$CTL" 1 "refusing to start: $work/short.json" --gains "$work/short.json"
expect "$CTL" 1 "refusing to start: $work/neg_limit.json" --gains "$work/neg_limit.json"
expect "$CTL" 1 "refusing to start: $work/zero_tau.json" --gains "$work/zero_tau.json"
expect "$CTL" 1 "refusing to start: $work/format.json" --gains "$work/format.json"
expect "$CTL" 1 "refusing to start: $work/deep.json" --gains "$work/deep.json"
expect "$CTL" 1 "refusing to start: $work/binary.json" --gains "$work/binary.json"
expect "$CTL" 1 "refusing to start: $work/none.json" --gains "$work/none.json"
expect "$CTL" 1 "refusing to start: $M" --gains "$M"
expect "$CTL" 1 "model_sha256" --gains "$G" --expect-model 0000000000000000000000000000000000000000000000000000000000000000
expect "$SIM" 1 "refusing to start: $work/trunc.json" -f "$work/trunc.json" --start-timeout 1
expect "$SIM" 1 "refusing to start: $work/deep.json" -f "$work/deep.json" --start-timeout 1
expect "$SIM" 1 "refusing to start: $work/model_bad.json" -f "$work/model_bad.json" --start-timeout 1
expect "$SIM" 1 "refusing to start: $work/model_huge.json" -f "$work/model_huge.json" --start-timeout 1
expect "$SIM" 1 "refusing to start: $work/model_huge_full.json" -f "$work/model_huge_full.json" --model full --start-timeout 1
expect "$SIM" 1 "this is a gain table" -f "$G" --start-timeout 1
expect "$SIM" 1 "$work/model_latch.json: controller.latch_periods = 2: expected 0..1" -f "$work/model_latch.json" --start-timeout 1
expect "$SIM" 1 "--latch-periods 2: expected 0" -f "$M" --latch-periods 2 --start-timeout 1

echo "times out of range, files that are not regular files or too big (exit 1, nothing published):"
/usr/bin/python3 - "$G" "$M" "$work" <<'EOF'
import json, sys
w = sys.argv[3]
for tau, name in ((1e-10, "tiny"), (1e6, "huge")):
    g = json.load(open(sys.argv[1]))  # Delta consistent: only the bound refuses it
    g["tau_s"], g["delta_s"] = tau, tau / g["N"]
    json.dump(g, open("%s/tau_%s.json" % (w, name), "w"))
    m = json.load(open(sys.argv[2]))
    N = m["sampling"]["N"]
    m["sampling"].update(tau_s=tau, delta_s=tau / N)
    m["state_space"]["zoh"]["delta_s"] = tau / N
    m["controller"].update(tau_s=tau, delta_s=tau / N)
    json.dump(m, open("%s/model_tau_%s.json" % (w, name), "w"))
EOF
# realtime: 1e-10 s rounded Delta to 0 ns (SIGFPE), 1e6 s put the first wake-up 23 days away
rt=(--clock realtime --periods 3)
expect "$CTL" 1 "$work/tau_tiny.json: tau_s = 1e-10: expected 1e-06 to 1 s" --gains "$work/tau_tiny.json" "${rt[@]}"
expect "$CTL" 1 "$work/tau_huge.json: tau_s = 1e+06: expected 1e-06 to 1 s" --gains "$work/tau_huge.json" "${rt[@]}"
expect "$SIM" 1 "$work/model_tau_tiny.json: sampling.tau_s = 1e-10: expected 1e-06 to 1 s" -f "$work/model_tau_tiny.json" --start-timeout 1
expect "$SIM" 1 "$work/model_tau_huge.json: sampling.tau_s = 1e+06: expected 1e-06 to 1 s" -f "$work/model_tau_huge.json" --start-timeout 1
mkfifo "$work/fifo.json"                                 # no writer: reading it blocked for ever
truncate -s $((16 * 1024 * 1024 + 1)) "$work/big.json"   # sparse
truncate -s $((512 * 1024 * 1024 + 1)) "$work/bigmodel.json"
expect "$CTL" 1 "$work/fifo.json: not a regular file (a FIFO): refusing to read it" --gains "$work/fifo.json"
expect "$CTL" 1 "$work/g: not a regular file (a directory)" --gains "$work/g"
expect "$CTL" 1 "/dev/zero: not a regular file (a character device)" --gains /dev/zero
expect "$CTL" 1 "$work/big.json: file of 16777217 bytes exceeds the maximum 16777216 (MROF_GAINS_MAX_BYTES)" --gains "$work/big.json"
expect "$SIM" 1 "$work/fifo.json: not a regular file (a FIFO): refusing to read it" -f "$work/fifo.json" --start-timeout 1
expect "$SIM" 1 "$work/g: not a regular file (a directory)" -f "$work/g" --start-timeout 1
expect "$SIM" 1 "/dev/zero: not a regular file (a character device)" -f /dev/zero --start-timeout 1
expect "$SIM" 1 "$work/bigmodel.json: file of 536870913 bytes exceeds the maximum 536870912 (PLANT_MODEL_MAX_BYTES)" -f "$work/bigmodel.json" --start-timeout 1
# a symbolic link to a regular file is how a service is pointed at its current table: followed
# (on a port of its own: the run publishes its SHUTDOWN command)
ln -s "$G" "$work/current.json"
timeout 10 "$CTL" --gains "$work/current.json" --url "udpm://239.255.76.67:$((port + 6))?ttl=0" "${rt[@]}" -q 2> "$work/err"
rc=$?
[ "$rc" = 0 ] && ok "exit 0  a symbolic link to the gain table is followed" || bad "symbolic link to the table: exit $rc: $(head -c 200 "$work/err")"

echo "out of file descriptors (exit 3, the real cause, the URL as given):"
# RLIMIT_NOFILE 16 with descriptors 3..14 taken: the file loads (one descriptor), LCM cannot open
# its sockets and pipe; before, "bad URL, or no multicast route"
nofd() {
  local prog=$1; shift
  ( ulimit -n 16; for fd in $(seq 3 14); do eval "exec $fd</dev/null"; done; exec timeout 10 "$prog" --url "$url" "$@" ) \
    > /dev/null 2> "$work/err"
  local rc=$? line
  line=$(grep -F "$(basename "$prog"):" "$work/err" | tail -1)
  if [ "$rc" = 3 ] && grep -qF "$url: lcm_create failed: out of file descriptors" <<<"$line" \
     && grep -q "RLIMIT_NOFILE soft limit 16" <<<"$line" && ! grep -q "bad URL" <<<"$line"; then
    ok "exit 3  $(basename "$prog") with 1 free descriptor -> $(cut -c1-200 <<<"$line")"
  else
    bad "$(basename "$prog") out of descriptors: exit $rc: $(tr '\n' ' ' < "$work/err" | cut -c1-300)"
  fi
}
nofd "$CTL" --gains "$G" "${rt[@]}"
nofd "$SIM" -f "$M" --start-timeout 1
sleep 0.5
kill -INT "$logger"; wait "$logger" 2>/dev/null
events=$("$LOG" "$work/refusals.lcmlog" --out "$work/rcsv" 2>&1 | grep -oE "[0-9]+ events" | awk '{print $1}')
[ "${events:-x}" = 0 ] && ok "the bus saw 0 messages from all the refused starts" || bad "the bus saw ${events:-?} messages from refused starts"

echo "damaged logs (beamlog exit 1, naming the byte; the whole events before the damage converted):"
/usr/bin/python3 - "$work" <<'EOF'
import struct, sys
w = sys.argv[1]
def ev(n, ch, data):
    return struct.pack(">IqqII", 0xEDA1DA01, n, 1000 + n, len(ch), len(data)) + ch + data
good = ev(0, b"X", b"abc") + ev(1, b"Y", b"defg")
open(w + "/huge.lcmlog", "wb").write(good + struct.pack(">IqqIi", 0xEDA1DA01, 2, 3, 1, 2 ** 31 - 1) + b"Z" * 51)
open(w + "/negative.lcmlog", "wb").write(good + struct.pack(">IqqIi", 0xEDA1DA01, 2, 3, 1, -5) + b"Z")
open(w + "/channel.lcmlog", "wb").write(good + struct.pack(">IqqiI", 0xEDA1DA01, 2, 3, -1, 1) + b"Z")
open(w + "/cut.lcmlog", "wb").write(good + ev(2, b"Z", b"12345678")[:-3])
EOF
for f in huge negative channel cut; do
  timeout 10 "$LOG" "$work/$f.lcmlog" --out "$work/log_$f" > /dev/null 2> "$work/err"; rc=$?
  if [ "$rc" -eq 1 ] && grep -q "event at byte 65: .*converting the 2 whole events" "$work/err" \
     && grep -q '"damaged_at_byte": 65' "$work/log_$f/summary.json" && grep -q '"events": 2' "$work/log_$f/summary.json"; then
    ok "$f: $(cut -c1-150 "$work/err")"
  else bad "$f: exit $rc: $(cat "$work/err")"; fi
done

echo "clamping on both sides (lockstep, 0.2 s, 10 N pulse):"
run_loop() { # CTL_LIMIT SIM_LIMIT TAG
  local p=$((port + 2 + $3)) ; local u="udpm://239.255.76.67:$p?ttl=0"
  lcm-logger -q -f --lcm-url="$u" "$work/clamp$3.lcmlog" 2> /dev/null & local lg=$!; pids+=("$lg")
  sleep 0.3
  "$CTL" --gains "$G" --url "$u" --limit "$1" --timeout 2 -q & local c=$!; pids+=("$c")
  "$SIM" -f "$M" --url "$u" --duration 0.2 --model reduced --limit "$2" -q
  kill -TERM "$c"; wait "$c"; sleep 0.3; kill -INT "$lg"; wait "$lg" 2>/dev/null
  "$LOG" "$work/clamp$3.lcmlog" --out "$work/clamp$3" > /dev/null
}
run_loop 50 200 0
run_loop 200 20 1
/usr/bin/python3 - "$work" <<'EOF'
import csv, sys
w = sys.argv[1]
def rows(p):
    return list(csv.DictReader(open(p)))
def vmax(rs):
    return max(abs(float(r[k])) for r in rs for k in r if k.startswith("u") and k[1:].isdigit())
fails = 0
def check(okv, what):
    global fails
    print(("  ok    " if okv else "  FAIL  ") + what)
    fails += not okv
c0, t0 = rows(w + "/clamp0/BEAM_CMD.csv"), rows(w + "/clamp0/BEAM_TRUTH.csv")
sat0 = sum(1 for r in c0 if int(r["flags"]) & 2)
check(vmax(c0) <= 50 and sat0 > 0, "controller --limit 50: |command| max %.3f V, %d commands SATURATED" % (vmax(c0), sat0))
check(vmax(t0) <= 50, "plant limit 200: applied |u| max %.3f V (the controller's clamp held)" % vmax(t0))
c1, t1 = rows(w + "/clamp1/BEAM_CMD.csv"), rows(w + "/clamp1/BEAM_TRUTH.csv")
cl1 = sum(1 for r in t1 if int(r["flags"]) & 2)
check(vmax(c1) > 20, "controller limit 200: commands up to %.3f V" % vmax(c1))
check(vmax(t1) <= 20 and cl1 > 0, "plant --limit 20: applied |u| max %.3f V, %d periods flagged CLAMPED" % (vmax(t1), cl1))
sys.exit(1 if fails else 0)
EOF
[ $? -eq 0 ] && pass=$((pass + 4)) || fail=$((fail + 1))
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
