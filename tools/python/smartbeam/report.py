"""smartbeam.report - plots and metrics of the smartbeam runs (open loop, SISO and MIMO MROF-DSMC).

usage:
  python3 -m smartbeam.report --run open_loop=DIR --run siso=DIR --run mimo=DIR --run mimo_unlimited=DIR
                               [--run siso_unlimited=DIR] [--gains MIMO/gains.json] [--pulse-end 0.06] --out DIR

Each run folder holds the CSV files that beamlog writes (one per LCM channel): BEAM_TRUTH.csv and
BEAM_SENSORS.csv (or BEAM_SAMPLES.csv) for every run, BEAM_CMD.csv and BEAM_CTRL_STATUS.csv for a
closed loop; the CSVs may also sit in DIR/csv/. A channel written under another name is found by
its header. gains.json is looked up in the run folder, then in its parent, then --gains.

Writes into --out: control_inputs.png, sensor_outputs.png, sliding_functions.png, sliding_ratio.png,
tip_displacement.png, zoom_first_0.2s.png, summary.json and report.md. A run whose files are
missing or empty is reported as failed (with what is missing); whatever can be measured from the
files it has is still measured. Progress goes to stderr.

Metric definitions (also written into summary.json under "definitions"):
  tip grid            the plant's tip at every sample instant (BEAM_TRUTH_tip.csv) when the log has
                      it, else once per period (BEAM_TRUTH); the report says which.
  tip peak / RMS      max |tip_w| and sqrt(mean tip_w^2) over every sample of the tip grid (whole run).
  sensor RMS          sqrt(mean y_i^2) over the sensor samples with t_s > pulse_end, per channel.
  settling time       envelope e(t) = max |tip_w(t')| over t' >= t (running max to the end of the
                      record); settling time = the smallest truth time t >= pulse_end with
                      e(t) <= 0.02 * peak |tip_w| of the same run. null when e never gets there, or
                      when it gets there less than --settle-tail seconds (default 0.05 s) before the
                      end of the record (a zero crossing of the last samples is not settling).
  actuator peak / RMS max |u_i| and sqrt(mean u_i^2) over the periods of BEAM_CMD (each command is
                      held for one period tau, so the mean over periods is the time mean).
  demanded peak       max |demanded_i| of BEAM_CTRL_STATUS (the law's output before clamping).
  saturation time     (periods whose command carries the SATURATED flag) * tau.
  band check          from the status rows (state RUNNING, neither SAFE nor SHUTDOWN, finite S):
                      k0 = first period of the last reaching phase (REACHING flag or Sd != 0), or
                      the first status period if there was none; the check covers k >= k0 +
                      max(n*, 2) (SPEC section 5). inside = |S_i(k)| <= band_i(k) for every i and k.
                      Reported: inside (bool), fraction of checked periods inside (all components),
                      per component, max |S_i| / band_i, first period outside.
  deadlines           final `missed`, `rejected`, `faults`, `dropped_samples`, `duplicate_samples`
                      of the status; NO_COMMAND and CLAMPED periods of the truth; gaps in its periods.
  ratios              closed / open loop of tip peak, tip RMS, settling time, sensor RMS (by sensor).
  bound               for every run with a voltage limit: the full-state bang-bang reference at that
                      limit on the same plant and disturbance (smartbeam.bound, beamloop), on the
                      lowest one and two retained modes, the better per metric; the fraction of its
                      reduction (against open loop) that the run realised, for RMS tip and settling.

Exit status: 0 report written (even when runs failed); 1 output not writable; 2 bad command line.
"""

import argparse
import json
import math
import os
import sys

import numpy as np

from . import bound as bound_mod
from .claims import acceptance, claims
from .markdown import write_report
from .metrics import DEFINITIONS, SETTLE_FRACTION, compute_metrics, ratios_to_open
from .plots import make_plots
from .progress import log
from .runs import is_open_name, load_json, load_run
from .version import add_version_option


def clean_json(x):
    if isinstance(x, dict):
        return {k: clean_json(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [clean_json(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def parse_args(argv):
    ap = argparse.ArgumentParser(prog="python3 -m smartbeam.report", description=__doc__.split("\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n", 2)[2])
    add_version_option(ap, "smartbeam.report")
    ap.add_argument("--run", action="append", default=[], metavar="NAME=DIR",
                    help="a run folder and its name (open_loop, siso, mimo, mimo_unlimited, siso_unlimited, ...); "
                         "repeatable; DIR alone takes its base name")
    ap.add_argument("--gains", help="the MIMO gains.json (fallback for runs without their own)")
    ap.add_argument("--pulse-end", type=float, default=0.06, metavar="S", help="end of the disturbance pulse [s] (0.06)")
    ap.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    ap.add_argument("--open-loop", default="open_loop", metavar="NAME", help="name of the reference run (open_loop)")
    ap.add_argument("--settle-tail", type=float, default=0.05, metavar="S",
                    help="record needed after the settling time for it to count [s] (0.05)")
    ap.add_argument("--n-star", type=int, default=None, help="override n* of every run")
    ap.add_argument("--dpi", type=int, default=120)
    ap.add_argument("--no-plots", action="store_true", help="metrics and report only")
    ap.add_argument("--no-bound", action="store_true",
                    help="no full-state bang-bang reference for the limited runs (it needs beamloop)")
    ap.add_argument("--beamloop", metavar="PATH", help="the beamloop program (default: the build's or the PATH's)")
    a = ap.parse_args(argv)
    runs = []
    for spec in a.run:
        name, sep, folder = spec.partition("=")
        if not sep:
            name, folder = os.path.basename(os.path.normpath(spec)), spec
        if not name or not folder:
            ap.error("--run %r: expected NAME=DIR" % spec)
        if name in [n for n, _ in runs]:
            ap.error("--run %r: run name given twice" % name)
        runs.append((name, folder))
    if not runs:
        ap.error("at least one --run NAME=DIR is needed")
    if a.pulse_end < 0:
        ap.error("--pulse-end must be >= 0")
    a.runs = runs
    return a


# beamsim's options that shape the disturbance: what the bound's reference is given of a run's options
DIST_OPTIONS = ("--disturbance", "--dist-amplitude", "--dist-start", "--dist-duration", "--dist-frequency",
                "--dist-bandwidth", "--seed")


def plant_of(run):
    """(plant model, disturbance options, where they came from) of a run: its run.json (tools/run_one.sh),
    else the plant's state size and beamsim's default pulse (said)."""
    if run.plant:
        args, a = [], list(run.plant.get("beamsim_args") or [])
        for i, x in enumerate(a):
            opt, eq, val = x.partition("=")
            if opt in DIST_OPTIONS:
                args += [opt, val] if eq else [opt] + a[i + 1:i + 2]
        return run.plant.get("model") or "full", args, "run.json"
    nx = run.truth.indexed("x").shape[1] if run.truth is not None else 0
    n = ((run.gains or {}).get("dims") or {}).get("n")
    kind = "reduced" if n and nx == n else "full"
    return kind, [], "no run.json: the %s plant (its state size) and beamsim's default pulse assumed" % kind


def run_bound(run, m, cache, pulse_end, settle_tail, beamloop):
    """The bound of one limited run (summary.json runs.NAME.bound), or None for a run without a limit."""
    if run.is_open or m["voltage_limit_v"] is None or m["tip"]["rms_m"] is None:
        return None
    if run.model_path is None or not run.gains:
        return {"computed": False, "why": "no model.json and gains.json beside the run"}
    plant, args, source = plant_of(run)
    key = (os.path.abspath(run.model_path), plant, float(m["voltage_limit_v"]), tuple(args), m.get("duration_s"))
    if key not in cache:
        try:
            cache[key] = bound_mod.reference(run.model_path, m["voltage_limit_v"], run.gains["dims"]["n"] // 2,
                                             plant=plant, plant_args=args, duration=m.get("duration_s") or 1.0,
                                             pulse_end=pulse_end, settle_tail=settle_tail, beamloop=beamloop)
            log("bound: the bang-bang reference of %s at +-%g V on the %s plant" % (run.name, m["voltage_limit_v"], plant))
        except (bound_mod.LoopError, OSError, ValueError, KeyError) as e:
            cache[key] = {"computed": False, "why": str(e)}
    ref = cache[key]
    if ref.get("computed") is False:
        return dict(ref)
    out = dict(ref, computed=True, source=source)
    out["realised_fraction"] = bound_mod.realised(m.get("ratios_to_open_loop") or {}, ref)
    return out


def summarize(runs, pulse_end=0.06, settle_tail=0.05, with_bound=True, beamloop=None):
    """summary.json's content for runs (smartbeam.runs.Run; the open loop is the one whose
    is_open is set): every run's metrics, the ratios to the open loop, the claims and the
    acceptance, as JSON-ready values."""
    open_name = next((r.name for r in runs if r.is_open), None)
    summary = {"format": "smartbeam-report", "version": 1, "generator": "smartbeam.report",
               "pulse_end_s": pulse_end, "settle_fraction": SETTLE_FRACTION, "settle_min_tail_s": settle_tail,
               "open_loop_run": open_name, "definitions": DEFINITIONS, "runs": {}}
    for r in runs:
        summary["runs"][r.name] = compute_metrics(r, pulse_end, settle_tail)
    mo = summary["runs"].get(open_name) if open_name else None
    for r in runs:
        m = summary["runs"][r.name]
        m["ratios_to_open_loop"] = (ratios_to_open(m, mo) if mo is not None and not r.is_open
                                    and mo["tip"]["rms_m"] is not None and m["tip"]["rms_m"] is not None else None)
    durations = {n: m.get("duration_s") for n, m in summary["runs"].items() if m.get("duration_s")}
    if durations and max(durations.values()) - min(durations.values()) > 0.01 * max(durations.values()):
        summary["warning"] = "runs of different lengths (%s): whole-run RMS values compare unequal windows" % (
            ", ".join("%s %.3g s" % kv for kv in durations.items()))
        log("warning: " + summary["warning"])
    cache = {}
    for r in runs:
        m = summary["runs"][r.name]
        m["bound"] = run_bound(r, m, cache, pulse_end, settle_tail, beamloop) if with_bound else None
    summary["claims"] = claims(summary, open_name)
    summary["acceptance"] = acceptance(summary, open_name)
    summary["claims_leave_out"] = [n for n, m in summary["runs"].items() if m["status"] != "ok"]
    return clean_json(summary)


def main(argv=None):
    a = parse_args(sys.argv[1:] if argv is None else argv)
    gg = None
    if a.gains:
        gg = load_json(a.gains)
        if gg is None:
            log("warning: --gains %s: unreadable, ignored" % a.gains)
    try:
        os.makedirs(a.out, exist_ok=True)
    except OSError as e:
        log("error: %s: %s" % (a.out, e))
        return 1
    names = [n for n, _ in a.runs]
    open_name = a.open_loop if a.open_loop in names else next((n for n in names if is_open_name(n)), None)
    runs = [load_run(n, d, open_name, gg, a.gains, a.n_star) for n, d in a.runs]
    summary = summarize(runs, a.pulse_end, a.settle_tail, not a.no_bound, a.beamloop)
    plots = []
    if not a.no_plots:
        import matplotlib
        matplotlib.use("Agg")  # the command writes files: no window, whatever the environment
        plots = make_plots(runs, a.out, a.pulse_end, a.dpi, summary)
    with open(os.path.join(a.out, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2, allow_nan=False)
        f.write("\n")
    log("wrote %s" % os.path.join(a.out, "summary.json"))
    write_report(os.path.join(a.out, "report.md"), summary, plots,
                 "runs: " + ", ".join("%s=`%s`" % nd for nd in a.runs))
    log("wrote %s" % os.path.join(a.out, "report.md"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
