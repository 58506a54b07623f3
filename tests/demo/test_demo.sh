#!/usr/bin/env bash
# End to end, short: the verified default design on the full 20-DOF plant, open loop, MIMO at the
# +-200 V limit and MIMO without it, each as real processes (beamsim + beamctl over LCM, logged
# with lcm-logger, converted by beamlog), then the report. Checks every artefact, the verification
# table in the report, and the design's acceptance (issue 12 item 4): at the limit it settles at
# least 20 % sooner than open loop with a lower RMS tip, no sensor's RMS after the pulse above open
# loop, saturated at most 0.2 s; without the limit it settles sooner with a lower RMS tip.
# usage: test_demo.sh SOURCE_DIR BUILD_DIR
set -u
src=$1 build=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
trap 'exit 1' INT TERM
fail=0 pass=0
check() { if eval "$1"; then pass=$((pass + 1)); echo "ok   $2"; else fail=$((fail + 1)); echo "FAIL $2"; fi; }
for r in open_loop mimo mimo_unlimited; do
  args=(--out "$work/$r" --duration 0.5 --model full --integrator cvode --build "$build")
  case "$r" in
    open_loop) args+=(--open-loop) ;;
    mimo) args+=(--structure mimo) ;;
    mimo_unlimited) args+=(--structure mimo --limit inf) ;;
  esac
  "$src/tools/run_one.sh" "${args[@]}" || { echo "FAIL run $r"; cat "$work/$r"/*.log; exit 1; }
  for f in run.lcmlog csv/BEAM_SENSORS.csv csv/BEAM_TRUTH.csv csv/summary.json gen/model.json gen/gains.json; do
    check '[ -s "$work/$r/$f" ]' "$r: $f"
  done
done
check '[ -s "$work/mimo_unlimited/csv/BEAM_CMD.csv" ] && [ -s "$work/mimo_unlimited/csv/BEAM_CTRL_STATUS.csv" ]' \
      "mimo_unlimited: command and status logged"
PYTHONPATH="$build/python" /usr/bin/python3 -m smartbeam.report --run "open_loop=$work/open_loop/csv" --run "mimo=$work/mimo/csv" \
  --run "mimo_unlimited=$work/mimo_unlimited/csv" \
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
check 'grep -q "Verification of the gain table" "$work/report/report.md" && grep -q "verified, deployable" "$work/report/report.md"' \
      "report: the verification table, deployable"
/usr/bin/python3 "$src/tests/demo/acceptance.py" "$work/report/summary.json" > "$work/acc.txt"
sed 's/^/     /' "$work/acc.txt"
check 'grep -q "^mimo PASS" "$work/acc.txt"' "acceptance at the +-200 V limit on the full plant"
check 'grep -q "^mimo_unlimited PASS" "$work/acc.txt"' "acceptance without the limit on the full plant"
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
