#!/usr/bin/env bash
# The main job on a fresh Debian 12 machine: installs what is missing (apt), builds, and runs the
# paper's scenario as real processes (beamsim plant + beamctl controller over LCM, every run
# recorded with lcm-logger), in three stories side by side, each with plots and a report:
#  1. the paper's design (tools/config/beam-paper.toml) on the paper's 3-mode model: open loop,
#     SISO and MIMO with the +-200 V limit and without it, as the paper simulated it;
#  2. the paper's design on the full 20-DOF beam: unstable there (its spectral radius is in the report);
#  3. the verified design (tools/config/beam.toml) on the full beam: open loop, MIMO at +-200 V and
#     without the limit in lockstep, and MIMO at +-200 V with both processes on their own realtime
#     clocks (the DAQ case: the plant latches each command one period after the boundary that
#     follows its samples, the shipped timing contract, so the whole period is slack), over LCM
#     udpm (a DAQ's bus) and over shm:// (mirrored to lcm-logger by beambridge), with the exact-ZOH
#     integrator (CVODE on the full 40-state model runs slower than real time), and across two hosts
#     (mimo_two_hosts: network namespaces, every datagram delayed 500 +- 200 us each way; root).
# The two paper tables fail verification: they are generated and run with --allow-unverified.
#   tools/run_demo.sh [OUTDIR] [DURATION_S]     defaults out/demo-YYYYmmdd-HHMMSS, 1.0
# Any single run again, with other options: tools/run_one.sh --help
set -euo pipefail
cd "$(dirname "$0")/.."
case "${1:-}" in -h|--help) sed -n '2,7p' "$0"; exit 0 ;; esac
out=${1:-out/demo-$(date +%Y%m%d-%H%M%S)}
dur=${2:-1.0}
step() { printf '\n== [%s] %s\n' "$(date +%H:%M:%S)" "$*"; }

step "1/4 dependencies"
tools/install_deps.sh
step "2/4 build (Release)"
cmake -S . -B build-release -G Ninja -DCMAKE_BUILD_TYPE=Release > /dev/null
cmake --build build-release
mkdir -p "$out"
step "3/4 model and gains: the verified default and the paper's design"
build-release/bin/beamgen --out "$out/gains-verified" | tee "$out/beamgen-summary.txt"
build-release/bin/beamgen --config tools/config/beam-paper.toml --allow-unverified \
  --out "$out/gains-paper" > "$out/beamgen-summary-paper.txt" || true
grep -A12 "verification:" "$out/beamgen-summary-paper.txt" || true

paper_cfg=(--config tools/config/beam-paper.toml --allow-unverified)
# story: run name: options
runs=(
  "paper:open_loop:--model reduced --open-loop"
  "paper:siso:--model reduced --structure siso"
  "paper:mimo:--model reduced --structure mimo"
  "paper:siso_unlimited:--model reduced --structure siso --limit inf"
  "paper:mimo_unlimited:--model reduced --structure mimo --limit inf"
  "paper-full:open_loop:--model full --open-loop"
  "paper-full:mimo:--model full --structure mimo"
  "paper-full:mimo_unlimited:--model full --structure mimo --limit inf"
  "verified:open_loop:--model full --open-loop"
  "verified:mimo:--model full --structure mimo"
  "verified:mimo_unlimited:--model full --structure mimo --limit inf"
  "verified:mimo_realtime:--model full --structure mimo --clock realtime --transport udpm --integrator zoh --rt-priority 80"
  "verified:mimo_realtime_shm:--model full --structure mimo --clock realtime --transport shm --integrator zoh --rt-priority 80"
  "verified:mimo_two_hosts:--model full --structure mimo --clock realtime --integrator zoh --link-delay-us 500 --link-jitter-us 200 --rt-priority 80"
)
i=0
for spec in "${runs[@]}"; do
  i=$((i + 1))
  story=${spec%%:*} rest=${spec#*:}
  name=${rest%%:*} opts=${rest#*:}
  read -r -a args <<< "$opts"
  [ "$story" = verified ] || args+=("${paper_cfg[@]}")
  step "4/4 run $i/${#runs[@]}: $story/$name (${opts}), CVODE, ${dur} s, 10 N tip pulse for 60 ms"
  tools/run_one.sh --out "$out/$story/$name" --duration "$dur" --integrator cvode "${args[@]}" \
    || echo "  run $story/$name failed: see $out/$story/$name/*.log (the report marks it)"
done

step "reports"
report() {  # report STORY RUN...
  local story=$1; shift
  local rargs=()
  for r in "$@"; do rargs+=(--run "$r=$out/$story/$r/csv"); done
  PYTHONPATH="build-release/python${PYTHONPATH:+:$PYTHONPATH}" /usr/bin/python3 -m smartbeam.report "${rargs[@]}" \
    --out "$out/report-$story"
}
report paper open_loop siso mimo siso_unlimited mimo_unlimited
report paper-full open_loop mimo mimo_unlimited
report verified open_loop mimo mimo_unlimited mimo_realtime mimo_realtime_shm mimo_two_hosts

/usr/bin/python3 - "$out" "$dur" > "$out/README.md" <<'PY'
import json, os, sys, time
out, dur = sys.argv[1], sys.argv[2]
stories = [("paper", "the paper's design on the paper's 3-mode model (as the paper simulated it)"),
           ("paper-full", "the paper's design on the full 20-DOF beam"),
           ("verified", "the verified design on the full 20-DOF beam (lockstep, and realtime: the DAQ case, "
                        "over udpm and over shm, each command latched one period after its samples' period)")]
def f(x, d=3):
    return "n/a" if x is None else ("%.*g" % (d, x))
print("# MROF-DSMC demo run (%s, %s s per run)\n" % (time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), dur))
print("Three stories side by side; each has its report (plots, metrics, the verification table of its gains).\n")
print("Tip metrics on the fine grid (the plant's tip at every sample instant). The bound: the full-state bang-bang")
print("reference at the run's voltage limit on the same plant (the report's section \"What the actuators allow\"),")
print("and the share of its reduction the run realised (RMS tip / settling).\n")
print("| story | run | worst spectral radius (truth plants) | RMS tip / open loop | settling / open loop | "
      "sensor RMS after the pulse / open loop | saturated [s] | late / NO_COMMAND periods | bound: RMS / settling | "
      "realised: RMS / settling | acceptance |")
print("|---|---|---|---|---|---|---|---|---|---|---|")
for key, what in stories:
    try:
        s = json.load(open(os.path.join(out, "report-" + key, "summary.json")))
    except (OSError, ValueError):
        print("| %s | report missing | | | | | | | |" % key)
        continue
    acc = {a["run"]: a for a in s.get("acceptance", [])}
    for n, m in s["runs"].items():
        if m["structure"] == "open loop":
            continue
        r, v, d = m.get("ratios_to_open_loop") or {}, m.get("verification") or {}, m["deadlines"]
        rad = "n/a" if not v else "%s on %s (%s)" % (f(v.get("worst_radius"), 4), v.get("worst_case"),
                                                    "deployable" if v.get("passed") else "NOT deployable")
        sens = ", ".join("%s %s" % (k, f(x)) for k, x in (r.get("rms_sensor_after_pulse") or {}).items())
        a = acc.get(n)
        b = m.get("bound") or {}
        bnd = ("%s / %s" % (f(b.get("rms_tip_ratio")), f(b.get("settling_ratio"))) if b.get("computed")
               else "-" if not b else "n/a")
        fr = b.get("realised_fraction") or {}
        pct = lambda x: "n/a" if x is None else "%.0f %%" % (100 * x)
        rea = "%s / %s" % (pct(fr.get("rms_tip")), pct(fr.get("settling_time"))) if b.get("computed") else "-"
        print("| [%s](report-%s/report.md) | %s%s | %s | %s | %s | %s | %s | %s / %s | %s | %s | %s |" % (
            key, key, n, "" if m["status"] == "ok" else " (FAILED)", rad, f(r.get("rms_tip")), f(r.get("settling_time")),
            sens, f(m["actuators"]["saturation_time_s"]), d.get("late_periods", "n/a"), d.get("no_command_periods", "n/a"),
            bnd, rea, "-" if a is None else ("PASS" if a["passed"] else "FAIL")))
print()
for key, what in stories:
    print("- [report-%s/report.md](report-%s/report.md): %s." % (key, key, what))
print("""- Per run: `<story>/<run>/gen/` (model.json, gains.json from beamgen), `run.lcmlog` (lcm-logger, all
  channels), `csv/` (beamlog), and the stderr of each process (`beamsim.log`, `beamctl.log`).
- beamgen summaries (with the verification table): [beamgen-summary.txt](beamgen-summary.txt) (verified),
  [beamgen-summary-paper.txt](beamgen-summary-paper.txt) (the paper's design). Rerun one scenario:
  `tools/run_one.sh --help`.""")
PY
step "done"
echo "output folder: $(cd "$out" && pwd)"
cat "$out/README.md" | sed -n '5,20p'
