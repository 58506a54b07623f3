#!/usr/bin/env bash
# End to end (issue 6), short: open loop and unconstrained MIMO MROF-DSMC, each as real
# processes (beamsim + beamctl over LCM, logged with lcm-logger, converted by beamlog), then the
# report. Checks every artefact and that the MIMO loop's 2% settling time of the tip envelope
# after the pulse is shorter than open loop's.
# usage: test_demo.sh SOURCE_DIR BUILD_DIR
set -u
src=$1 build=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
trap 'exit 1' INT TERM
fail=0 pass=0
check() { if eval "$1"; then pass=$((pass + 1)); echo "ok   $2"; else fail=$((fail + 1)); echo "FAIL $2"; fi; }
for r in open_loop mimo_unlimited; do
  args=(--out "$work/$r" --duration 0.4 --model reduced --integrator cvode --build "$build")
  [ "$r" = open_loop ] && args+=(--open-loop) || args+=(--structure mimo --limit inf)
  "$src/tools/run_one.sh" "${args[@]}" || { echo "FAIL run $r"; cat "$work/$r"/*.log; exit 1; }
  for f in run.lcmlog csv/BEAM_SENSORS.csv csv/BEAM_TRUTH.csv csv/summary.json gen/model.json gen/gains.json; do
    check '[ -s "$work/$r/$f" ]' "$r: $f"
  done
done
check '[ -s "$work/mimo_unlimited/csv/BEAM_CMD.csv" ] && [ -s "$work/mimo_unlimited/csv/BEAM_CTRL_STATUS.csv" ]' \
      "mimo_unlimited: command and status logged"
/usr/bin/python3 "$src/tools/report.py" --run "open_loop=$work/open_loop/csv" --run "mimo_unlimited=$work/mimo_unlimited/csv" \
  --out "$work/report" 2> "$work/report.log" || { echo "FAIL report"; cat "$work/report.log"; exit 1; }
for f in report.md summary.json control_inputs.png sensor_outputs.png sliding_functions.png tip_displacement.png; do
  check '[ -s "$work/report/$f" ]' "report: $f"
done
read -r so sm < <(/usr/bin/python3 -c "
import json, sys
s = json.load(open('$work/report/summary.json'))
def st(name):
    v = s['runs'][name]['tip']['settling_time_s']
    return 'nan' if v is None else repr(v)
print(st('open_loop'), st('mimo_unlimited'))
")
echo "     2% settling of the tip envelope after the pulse: open loop $so s, MIMO unconstrained $sm s"
check "/usr/bin/python3 -c 'import sys; a, b = float(\"$so\"), float(\"$sm\"); sys.exit(0 if b < a else 1)'" \
      "MIMO without the limit settles sooner than open loop"
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
