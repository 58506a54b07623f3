#!/usr/bin/env bash
# beamsim's refusals: each bad command line (exit 2), bad option value or bad model file (exit 1)
# with the message it must print; --help; and the shape of the offline CSV output.
# usage: test_cli.sh BEAMSIM MODEL_DIR
set -u
SIM=$1 DIR=$2
M=$DIR/model/model.json
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# every run gets a private LCM port and a short start timeout, in case one reaches the bus
SAFE=(--url "udpm://239.255.76.67:$((20000 + $$ % 20000))?ttl=0" --start-timeout 1)
# the model's sampling, for the messages and counts that depend on it
read -r TAU DELTA N NYQ < <(python3 -c 'import json, sys
s = json.load(open(sys.argv[1]))["sampling"]
print("%g %g %d %g" % (s["tau_s"], s["delta_s"], s["N"], 1 / (2 * s["delta_s"])))' "$M")
pass=0 fail=0

# expect RC "substring of stderr" args...
expect() {
  local want=$1 msg=$2
  shift 2
  timeout 30 "$SIM" "${SAFE[@]}" "$@" >"$work/out" 2>"$work/err"
  local rc=$?
  if [ "$rc" -ne "$want" ]; then
    echo "FAIL: beamsim $* -> exit $rc, expected $want"; sed 's/^/    /' "$work/err"; fail=$((fail + 1)); return
  fi
  if ! grep -qF -- "$msg" "$work/err" "$work/out"; then
    echo "FAIL: beamsim $* -> exit $rc but the output lacks \"$msg\":"; sed 's/^/    /' "$work/err"; fail=$((fail + 1)); return
  fi
  printf '  ok  exit %d  %-58s %s\n' "$rc" "$*" "$(head -c 150 "$work/err" | head -1)"
  pass=$((pass + 1))
}

# --help and the exit codes it documents
expect 0 "Exit status: 0 done" --help
expect 0 "--model reduced|full" -h

# 2: the command line cannot be parsed
expect 2 "--model-file MODEL.json is required"
expect 2 "see --help" -f "$M" --no-such-option
expect 2 "--model banana: expected reduced or full" -f "$M" --model banana
expect 2 "--integrator rk4: expected cvode or zoh" -f "$M" --integrator rk4
expect 2 "--clock wall: expected lockstep or realtime" -f "$M" --clock wall
expect 2 "--output file: expected batch or sample" -f "$M" --output file
expect 2 "--disturbance wind: expected pulse, step, impulse, sine, noise or none" -f "$M" --disturbance wind
expect 2 "--rtol abc: not a number" -f "$M" --rtol abc
expect 2 "--duration 1s: not a number" -f "$M" --duration 1s
expect 2 "--retries 2.5: not an integer" -f "$M" --retries 2.5
expect 2 "--seed -3: expected a non-negative integer" -f "$M" --seed -3
expect 2 "unexpected argument \"extra\"" -f "$M" extra
expect 2 "see --help" -f

# 1: values out of range, option combinations, model-dependent values
expect 1 "--rtol -1: expected 1e-15 <= rtol < 1" -f "$M" --rtol -1
expect 1 "--atol 0: expected a finite atol > 0" -f "$M" --atol 0
expect 1 "--duration 0: expected 0 < duration <= 1e6 s" -f "$M" --duration 0
expect 1 "--limit 0: expected > 0 V, or inf for no limit" -f "$M" --limit 0
expect 1 "--cmd-timeout -1" -f "$M" --cmd-timeout -1
expect 1 "--retries -1: expected 0..1000" -f "$M" --retries -1
expect 1 "--hmax-div 0: expected 1..1000" -f "$M" --hmax-div 0
expect 1 "--adc-bits 40: expected 0 (off) or 1..32" -f "$M" --adc-bits 40
expect 1 "--adc-range -1" -f "$M" --adc-range -1 --adc-bits 12
expect 1 "--sensor-noise -0.1" -f "$M" --sensor-noise -0.1
expect 1 "--csv-every 0: expected >= 1" -f "$M" --csv - --csv-every 0
expect 1 "cannot be combined with --clock realtime" -f "$M" --csv - --clock realtime
expect 1 '--cmd-channel "bad channel": channel names are 1..63 characters' -f "$M" --cmd-channel "bad channel"
expect 1 '--sensor-channel and --cmd-channel are both "X"' -f "$M" --sensor-channel X --cmd-channel X
expect 1 "is not a multicast group" -f "$M" --url "udpm://10.0.0.1:7667?ttl=0"
expect 1 "the port must be 1 to 65535" -f "$M" --url "udpm://239.255.76.67:70000?ttl=0"
expect 1 "ttl must be 0 to 255" -f "$M" --url "udpm://239.255.76.67:7667?ttl=300"
expect 1 'unknown udpm option "tll=0"' -f "$M" --url "udpm://239.255.76.67:7667?tll=0"
expect 1 "the group is not a dotted IPv4 address" -f "$M" --url "udpm://239.255.x.67:7667"
expect 1 "expected tcpq://HOST:PORT" -f "$M" --url "tcpq://localhost"
expect 1 "URL contains a space or control character" -f "$M" --url "udpm://239.255.76.67:7667?ttl=0 "
expect 1 "shm:// names use only" -f "$M" --url "shm://../etc"
expect 1 "--url: http://example: expected udpm://, tcpq://, memq://, file:// (LCM) or shm://NAME" -f "$M" --url http://example
expect 1 "--dist-bandwidth 60000: expected 0 < bandwidth <= $NYQ Hz" -f "$M" --disturbance noise --dist-bandwidth 60000 --csv -
expect 1 "--dist-frequency 0" -f "$M" --disturbance sine --dist-frequency 0 --csv -
expect 1 "shorter than half a sub-interval" -f "$M" --dist-duration 0.00001 --csv -
expect 1 "--watchdog 0: expected >= 1 periods" -f "$M" --watchdog 0
expect 2 "--latch-periods one: not an integer" -f "$M" --latch-periods one
expect 1 "--latch-periods 2: expected 0 (latched at the boundary after the data) or 1 (a period later)" -f "$M" --latch-periods 2
expect 1 "--latch-periods -1: expected 0 (latched at the boundary after the data) or 1 (a period later)" -f "$M" --latch-periods -1
# the timing contract: the model's table's (the shipped one latches a period later), or --latch-periods
expect 0 "latching each command one period after the boundary that follows its data (latch_periods 1)" -f "$M" --open-loop --duration 0.01
expect 0 "latching each command at the boundary that follows its data (latch_periods 0)" -f "$M" --open-loop --duration 0.01 --latch-periods 0
expect 0 "(latch_periods 0)" -f "$DIR/model_latch0/model.json" --open-loop --duration 0.01
expect 2 "--cmd-delay 1ms: not a number" -f "$M" --cmd-delay 1ms
expect 1 "--cmd-delay -0.0001: expected 0 <= S < tau" -f "$M" --cmd-delay -0.0001
# --cmd-delay against the model's tau and Delta (known once the model is loaded)
half=$(python3 -c "print('%g' % (1.5 * $DELTA))") last=$(python3 -c "print('%g' % (($N - 1) * $DELTA))")
expect 1 "--cmd-delay $half: expected a whole number of sub-intervals Delta = $DELTA s below tau = $TAU s (0, $DELTA, ..., $last)" -f "$M" --cmd-delay "$half" --csv -
expect 1 "--cmd-delay $TAU: expected a whole number of sub-intervals Delta = $DELTA s below tau = $TAU s" -f "$M" --cmd-delay "$TAU" --csv -

# 1: bad model files
expect 1 "refusing to start: $work/none.json: " -f "$work/none.json"
expect 1 "this is a gain table: give model.json" -f "$DIR/model/gains.json"
head -c 5000 "$M" > "$work/truncated.json"
expect 1 "invalid JSON" -f "$work/truncated.json"
sed 's/"version": 1$/"version": 3/' "$M" > "$work/v3.json"
expect 1 "version: expected 1, got 3" -f "$work/v3.json"
expect 1 "(a different model)" -f "$M" --expect-model 0000000000000000000000000000000000000000000000000000000000000000
expect 1 "--model full: $DIR/model_nofull/model.json has no full matrices" -f "$DIR/model_nofull/model.json" --model full --csv -
expect 1 "has no full.zoh" -f "$DIR/model_sparse/model.json" --model full --integrator zoh --csv -

# 0: the offline CSV
expect 0 "offline open loop" -f "$M" --csv "$work/a.csv" --duration 0.05 --csv-every 10
rows=$(grep -vc '^#' "$work/a.csv")
header=$(grep -v '^#' "$work/a.csv" | head -1)
# 0.05 s rounded up to whole periods, one row every 10 sub-intervals, and the header
want=$(python3 -c "import math; print(1 + -(-math.ceil(0.05 / $TAU - 1e-9) * $N // 10))")
if [ "$rows" -eq "$want" ] && [ "$header" = "t_s,tip_w_m,tip_v_m_per_s,force_n,y_S1_v,y_S2_v" ] && head -1 "$work/a.csv" | grep -q '^# beamsim: .*model_sha256'; then
  echo "  ok  CSV: banner, header and $((want - 1)) rows (0.05 s in whole periods, every 10 Delta)"; pass=$((pass + 1))
else
  echo "FAIL: CSV has $rows lines after the banner (expected $want), header \"$header\""; fail=$((fail + 1))
fi
# the same run on stdout, quiet: byte-identical
"$SIM" -f "$M" --csv - --duration 0.05 --csv-every 10 -q > "$work/b.csv" 2>"$work/err"
if cmp -s "$work/a.csv" "$work/b.csv" && [ ! -s "$work/err" ]; then
  echo "  ok  CSV on stdout with -q is identical and stderr is empty"; pass=$((pass + 1))
else
  echo "FAIL: --csv - differs from --csv FILE, or -q printed"; fail=$((fail + 1))
fi
expect 3 "beamsim: cannot write /nonexistent/dir/x.csv" -f "$M" --csv /nonexistent/dir/x.csv --duration 0.01

echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
