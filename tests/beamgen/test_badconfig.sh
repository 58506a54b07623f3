#!/usr/bin/env bash
# Every rejection of a bad configuration: exit status non-zero, one message that names the file,
# the key and the value, and nothing written.
# usage: test_badconfig.sh BEAMGEN DEFAULT_CONFIG
set -u
BEAMGEN=$1
DEFAULT=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
pass=0
fail=0

# case NAME EXPECT_RC 'SED-SCRIPT or -' 'grep patterns separated by |' [--set ...]
case_() {
  local name=$1 rc_want=$2 edit=$3 pattern=$4
  shift 4
  local cfg="$work/$name.toml" out="$work/out-$name"
  if [ "$edit" = "-" ]; then cp "$DEFAULT" "$cfg"; else sed -e "$edit" "$DEFAULT" > "$cfg"; fi
  "$BEAMGEN" --config "$cfg" --out "$out" "$@" > "$work/stdout" 2> "$work/stderr"
  local rc=$? ok=1 why=""
  if [ "$rc" -ne "$rc_want" ]; then ok=0; why="exit status $rc, expected $rc_want"; fi
  if [ -e "$out" ]; then ok=0; why="$why; output directory was created"; fi
  if ! grep -q -- "$cfg" "$work/stderr" && [ "$name" != "cli" ]; then ok=0; why="$why; message does not name the file"; fi
  local IFS='|'
  for p in $pattern; do
    grep -qF -- "$p" "$work/stderr" || { ok=0; why="$why; message lacks '$p'"; }
  done
  if [ "$ok" -eq 1 ]; then
    pass=$((pass + 1)); printf 'ok   %-28s %s\n' "$name" "$(head -1 "$work/stderr")"
  else
    fail=$((fail + 1)); printf 'FAIL %-28s %s\n     stderr: %s\n' "$name" "$why" "$(cat "$work/stderr")"
  fi
}

case_ unknown-key        1 '/^width_m/a colour = "red"'        'beam.colour|"red"|unknown key'
case_ unknown-table      1 '$a [extra]\nvalue = 1'             'extra.value|unknown key'
case_ missing-key        1 '/^width_m/d'                        'beam.width_m|missing'
case_ negative-length    1 's/^length_m = 0.4/length_m = -0.4/' 'beam.length_m|-0.4|> 0'
case_ zero-width         1 's/^width_m = 0.02/width_m = 0.0/'   'beam.width_m|0.0|> 0'
case_ zero-face          1 's/^face_thickness_m = 0.01 /face_thickness_m = 0 /' 'beam.face_thickness_m|= 0|> 0'
case_ negative-density   1 '0,/^rho_kg_m3 = 8030.0/s//rho_kg_m3 = -8030.0/' 'materials.face.rho_kg_m3|-8030|> 0'
case_ zero-elements      1 's/^elements = 10 /elements = 0 /'   'beam.elements|= 0|[1, 100000]'
case_ wrong-type         1 's/^elements = 10 /elements = "ten" /' 'beam.elements|"ten"|integer'
case_ bad-choice         1 's/^structure = "mimo"/structure = "both"/' 'control.structure|"both"|one of'
case_ patch-outside      1 's/^to_m = 0.40$/to_m = 0.44/'      'sensors[1].to_m|0.44|outside the beam'
case_ patch-off-grid     1 's/^from_m = 0.04 /from_m = 0.041 /' 'actuators[0].from_m|0.041|element boundary'
case_ patch-reversed     1 's/^to_m = 0.08$/to_m = 0.02/'      'actuators[0].to_m|0.02|greater than from_m'
case_ patch-empty        1 's/^to_m = 0.08$/to_m = 0.0400000001/' 'actuators[0].to_m|covers no element'
case_ patch-overlap      1 's/^from_m = 0.16 /from_m = 0.04 /; s/^to_m = 0.20$/to_m = 0.08/' "actuators[1].from_m|overlaps patch 'A1'"
case_ siso-unknown-patch 1 's/^siso_sensor = "S1"/siso_sensor = "S9"/' 'control.siso_sensor|"S9"|names no patch'
case_ N-below-nu         1 's/^samples_per_period = 16 /samples_per_period = 5 /; s/^tau_s = 0.00296 /tau_s = 0.000925 /' 'sampling.samples_per_period = 5|observability index nu = 6'
case_ tau-too-short      1 's/^tau_s = 0.00296 /tau_s = 1e-10 /' 'sampling.tau_s|1e-10|[1e-6, 1] s'
case_ tau-too-long       1 's/^tau_s = 0.00296 /tau_s = 1e6 /'   'sampling.tau_s|1000000.0|[1e-6, 1] s'
case_ singular-PGamma    1 's/^modes = 6 /modes = 1 /'          'model.modes = 1|P^T Gamma_tau is singular'
case_ no-piezo-effect    1 's/^d15_m_per_v = 1.34e-9/d15_m_per_v = 0.0/' 'materials.piezo.d15_m_per_v = 0|not observable'
case_ zero-voltage-limit 1 's/^voltage_limit_v = 200.0/voltage_limit_v = 0.0/' 'control.voltage_limit_v|0.0|> 0'
case_ pole-outside       1 's/^poles = \[\]/poles = [[1.2, 0.0], [0.5, 0.1]]/' 'surface.poles|not inside the unit circle'
case_ pole-count         1 's/^poles = \[\]/poles = [[0.5, 0.1]]/; s/^method = "lqr" /method = "poles" /' 'surface.poles|gives 2 poles|n - m = 10'
case_ bounds-reversed    1 's/^r_max_n = 10.0/r_max_n = -20.0/' 'disturbance.r_max_n|-20.0|>= r_min_n'
case_ too-many-modes     1 's/^modes = 6 /modes = 21 /'         'model.modes|21|20 DOF'
case_ malformed-toml     1 's/^length_m = 0.4/length_m = = 0.4/' 'line'
case_ set-unknown-key    1 -                                    '--set beam.colour|unknown key' --set beam.colour=red
case_ set-bad-value      1 -                                    'beam.elements|-3' --set beam.elements=-3
case_ cli                2 -                                    'unknown-option|--help' --unknown-option

# a file that does not exist
"$BEAMGEN" --config "$work/none.toml" --out "$work/out-none" > /dev/null 2> "$work/stderr"
rc=$?
if [ "$rc" -ne 0 ] && [ ! -e "$work/out-none" ] && grep -q "none.toml" "$work/stderr"; then
  pass=$((pass + 1)); echo "ok   missing-file                 $(head -1 "$work/stderr")"
else
  fail=$((fail + 1)); echo "FAIL missing-file (rc $rc): $(cat "$work/stderr")"
fi
# the unmodified default passes (so the cases above fail for their own reason)
if "$BEAMGEN" --config "$DEFAULT" --out "$work/out-ok" -q && [ -s "$work/out-ok/gains.json" ] && [ -s "$work/out-ok/model.json" ]; then
  pass=$((pass + 1)); echo "ok   default-accepted"
else
  fail=$((fail + 1)); echo "FAIL default-accepted"
fi
echo "$pass passed, $fail failed"
[ "$fail" -eq 0 ]
