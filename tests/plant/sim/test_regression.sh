#!/usr/bin/env bash
# Stored-answer regression of the default open-loop run: tip displacement, tip velocity, force
# and sensor volts every 10 sub-intervals over 0.2 s (whole periods) of the shipped model
# (answers/default_open_loop.csv),
# checked with CVODE (the default integrator that made the answer) and with the exact ZOH.
# Tolerance: every column within REL_TOL = 1e-6 of that column's peak.
#
# Regenerate the answer (only after an intended change of the model or of the plant), from the
# project root, with the build in build/:
#   build/bin/beamgen --out build/m -q
#   build/bin/beamsim -f build/m/model.json --csv tests/plant/sim/answers/default_open_loop.csv \
#       --duration 0.2 --csv-every 10 -q
# usage: test_regression.sh BEAMSIM MODEL_DIR ANSWER_CSV
set -u
SIM=$1 DIR=$2 ANSWER=$3
REL_TOL=1e-6
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail=0
for integ in cvode zoh; do
  if ! "$SIM" -f "$DIR/model/model.json" --csv "$work/$integ.csv" --duration 0.2 --csv-every 10 -q --integrator "$integ"; then
    echo "FAIL: beamsim --integrator $integ did not run"; fail=1; continue
  fi
  # the banners name the model hash: say so when the answer was made from another model
  want=$(head -1 "$ANSWER" | sed -n 's/.*model_sha256 \([0-9a-f]*\).*/\1/p')
  got=$(head -1 "$work/$integ.csv" | sed -n 's/.*model_sha256 \([0-9a-f]*\).*/\1/p')
  [ "$want" = "$got" ] || echo "  note: the answer was made from model $want, this model is $got"
  if ! awk -F, -v tol="$REL_TOL" -v name="$integ" '
      FNR == 1 && /^#/ { next }
      FNR == NR && !hdr_a { hdr_a = 1; hdr = $0; ncol = NF; for (i = 1; i <= NF; ++i) col[i] = $i; next }
      FNR == NR { nref++; for (i = 1; i <= NF; ++i) { ref[nref, i] = $i; a = $i < 0 ? -$i : $i; if (a > peak[i]) peak[i] = a } next }
      !hdr_b { hdr_b = 1; if ($0 != hdr) { printf "FAIL: %s header \"%s\", the answer has \"%s\"\n", name, $0, hdr; exit 1 } next }
      { nrow++; if (NF != ncol) { printf "FAIL: %s row %d has %d columns, expected %d\n", name, nrow, NF, ncol; bad = 1; next }
        for (i = 1; i <= NF; ++i) { d = $i - ref[nrow, i]; if (d < 0) d = -d; if (d > err[i]) err[i] = d } }
      END {
        if (nrow != nref) { printf "FAIL: %s: %d rows, the answer has %d\n", name, nrow, nref; exit 1 }
        printf "  %-5s vs stored answer (%d rows): max |difference| / column peak:", name, nrow
        for (i = 2; i <= ncol; ++i) {
          r = peak[i] > 0 ? err[i] / peak[i] : err[i]
          printf " %s %.2e", col[i], r
          if (r > tol) bad = 1
        }
        # the time column must match exactly
        if (err[1] > 1e-15) { printf " (time column differs)"; bad = 1 }
        printf " (tolerance %g)\n", tol
        exit bad ? 1 : 0
      }' "$ANSWER" "$work/$integ.csv"; then
    echo "FAIL: $integ run differs from $ANSWER"; fail=1
  fi
done
[ "$fail" -eq 0 ] && echo "regression: passed"
exit $fail
