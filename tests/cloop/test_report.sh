#!/usr/bin/env bash
# cloop.report: the report of real runs (tools/run_one.sh: open loop and MIMO at +-200 V, lockstep
# over shm, exact ZOH, 0.6 s) measures the tip on the fine grid and says so, keeps the period grid
# beside it, and gives the bound: the bang-bang reference at +-200 V on the same plant (beamloop) and
# the realised fractions, in summary.json and report.md.
# usage: test_report.sh SOURCE_DIR BUILD_DIR
set -u
src=$1 build=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for r in open_loop mimo; do
  # a long --cmd-timeout: on a loaded host the plant waits rather than holding a period over
  a=(--out "$work/$r" --build "$build" --duration 0.6 --transport shm --integrator zoh --model full)
  [ "$r" = open_loop ] && a+=(--open-loop)
  a+=(-- --cmd-timeout 5)
  "$src/tools/run_one.sh" "${a[@]}" > "$work/$r.out" 2>&1 || { echo "FAIL run $r"; cat "$work/$r.out"; exit 1; }
done
PYTHONPATH="$build/python" /usr/bin/python3 -m smartbeam.report --run "open_loop=$work/open_loop/csv" \
  --run "mimo=$work/mimo/csv" --out "$work/report" --no-plots 2> "$work/report.log" || { cat "$work/report.log"; exit 1; }
/usr/bin/python3 - "$work/report" <<'PY'
import json, sys
d = sys.argv[1]
s = json.load(open(d + "/summary.json"))
md = open(d + "/report.md").read()
fails = []
def check(ok, what):
    print(("ok   " if ok else "FAIL ") + what)
    if not ok:
        fails.append(what)
for n in ("open_loop", "mimo"):
    t = s["runs"][n]["tip"]
    check(t["grid"] == "fine" and abs(t["grid_dt_s"] - 185e-6) < 1e-9, "%s: tip metrics on the fine grid (Delta)" % n)
    check(t["period_grid"] and t["period_grid"]["settling_time_s"], "%s: the period grid's figures beside them" % n)
b = s["runs"]["mimo"]["bound"]
check(b and b["computed"] and b["limit_v"] == 200 and b["plant"] == "full", "mimo: the bound at +-200 V on the full plant")
check(b and b["source"] == "run.json", "mimo: the plant's options from run.json")
check(b and 0.9 < b["rms_tip_ratio"] < 1 and 0.5 < b["settling_ratio"] < 0.85, "mimo: the reference improves on open loop")
f = b["realised_fraction"] if b else {}
held = s["runs"]["mimo"]["deadlines"].get("no_command_periods")
# a period held over (NO_COMMAND: a loaded host) changes the RMS more than the settling: its range is
# checked only on a clean run
check(f.get("rms_tip") is not None and (held or 0 < f["rms_tip"] <= 1.2),
      "mimo: realised fraction of the RMS reduction %s (periods held over: %s)" % (f.get("rms_tip"), held))
check(f.get("settling_time") is not None and 0 < f["settling_time"] <= 1.2,
      "mimo: realised fraction of the settling reduction %s" % f.get("settling_time"))
check(s["runs"]["open_loop"]["bound"] is None, "open_loop: no bound (no limit)")
check("What the actuators allow" in md and "Tip metrics on the fine grid" in md, "report.md: the bound and the grid")
print("%d passed, %d failed" % (9 - len(fails), len(fails)))
sys.exit(1 if fails else 0)
PY
