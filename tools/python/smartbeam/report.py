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
  tip peak / RMS      max |tip_w| and sqrt(mean tip_w^2) over every period of BEAM_TRUTH (whole run).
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

Exit status: 0 report written (even when runs failed); 1 output not writable; 2 bad command line.
"""

import argparse
import json
import math
import os
import sys

import numpy as np

# actuator_cmd_t / controller_status_t flags
FLAG_SAFE, FLAG_SATURATED, FLAG_FAULT, FLAG_REACHING, FLAG_SHUTDOWN, FLAG_REJECTED = 1, 2, 4, 8, 16, 32
# plant_truth_t flags
TRUTH_NO_COMMAND, TRUTH_CLAMPED, TRUTH_STOPPED, TRUTH_WATCHDOG, TRUTH_LATE = 1, 2, 4, 8, 16
# Item 4 of the verified design (README, "At the voltage limit"): limits of the acceptance check.
ACCEPT_SETTLE_RATIO, ACCEPT_SATURATED_S = 0.8, 0.2
STATE_RUNNING = 1

SETTLE_FRACTION = 0.02
# A relative change smaller than this is "no measurable change" in the claims section.
CHANGE_THRESHOLD = 0.05

PLOTS = [
    ("control_inputs.png", "Control inputs u1, u2 (paper Fig. 2): SISO against MIMO"),
    ("sensor_outputs.png", "Sensor outputs y1, y2 (paper Fig. 3): open loop against SISO and MIMO"),
    ("sliding_functions.png", "Sliding functions S1, S2 with the quasi-sliding band (paper Fig. 4)"),
    ("sliding_ratio.png", "|S_i| / band_i on a log scale (inside the band below 1)"),
    ("tip_displacement.png", "Tip displacement and its envelope (log scale)"),
    ("zoom_first_0.2s.png", "The first 0.2 s: tip displacement, control input u1 and sensor output y1"),
]

FILES = {  # key: (standard file names, header prefix that identifies the type)
    "truth": (["BEAM_TRUTH.csv"], "log_utime,period,t_s,tip_w_m"),
    "sensors": (["BEAM_SENSORS.csv", "BEAM_SAMPLES.csv"], None),
    "cmd": (["BEAM_CMD.csv"], "log_utime,utime,period,answers,flags"),
    "status": (["BEAM_CTRL_STATUS.csv"], "log_utime,period,state,flags"),
}
SENSOR_HEADERS = ("log_utime,period,sample,t_s", "log_utime,sample,t_s")


def log(msg):
    print("report: " + msg, file=sys.stderr, flush=True)


# ----------------------------------------------------------------------------------------------
# Metric functions (pure: arrays in, numbers out; imported by tests/report/test_report.py)


def rms(x):
    """Root mean square of a 1-D array; None for an empty one."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if x.size else None


def peak_abs(x):
    """max |x|; None for an empty array."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.max(np.abs(x))) if x.size else None


def envelope(x):
    """e[i] = max |x[j]| over j >= i: the running max of |x| from each sample to the end."""
    a = np.abs(np.asarray(x, dtype=float))
    return np.maximum.accumulate(a[::-1])[::-1] if a.size else a


def settling_time(t, x, t_from=0.0, fraction=SETTLE_FRACTION, min_tail=0.0, peak=None):
    """Smallest t[i] >= t_from such that |x[j]| <= fraction * peak for all j >= i.

    peak defaults to max |x| over the whole record. Returns (time or None, note): None when the
    envelope never falls below the threshold, or falls below it less than min_tail before the end
    of the record (t[-1])."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if t.size == 0:
        return None, "no data"
    if peak is None:
        peak = peak_abs(x)
    if not peak:
        return None, "zero signal"
    thr = fraction * peak
    e = envelope(x)
    ok = (t >= t_from - 1e-12) & (e <= thr)
    if not ok.any():
        return None, "not settled within the run (the envelope stays above %g%% of the peak up to %.4g s)" % (
            100 * fraction, t[-1])
    ts = float(t[np.argmax(ok)])
    if t[-1] - ts < min_tail:
        return None, ("not settled within the run (the envelope drops below %g%% of the peak only %.4g s "
                      "before the end of the record, less than %.4g s)" % (100 * fraction, t[-1] - ts, min_tail))
    return ts, "settled"


def flagged_periods(flags, bit):
    """Number of entries with the bit set."""
    f = np.asarray(flags, dtype=np.int64)
    return int(np.count_nonzero(f & bit))


def saturation_time(flags, tau):
    """(periods with the SATURATED flag) * tau [s]."""
    return flagged_periods(flags, FLAG_SATURATED) * float(tau)


def band_check_start(periods, reaching, n_star):
    """First period of the band check: k0 + max(n*, 2), with k0 the first period of the last
    reaching phase (a run of True in `reaching`), or periods[0] when there was none."""
    periods = np.asarray(periods)
    reaching = np.asarray(reaching, dtype=bool)
    if periods.size == 0:
        return None
    k0 = periods[0]
    if reaching.any():
        starts = np.flatnonzero(reaching & ~np.concatenate(([False], reaching[:-1])))
        k0 = periods[starts[-1]]
    return int(k0 + max(int(n_star), 2))


def band_check(periods, S, band, start):
    """|S_i(k)| <= band_i(k) for k >= start. S, band: arrays (K, m). Returns a dict."""
    periods = np.asarray(periods)
    S = np.atleast_2d(np.asarray(S, dtype=float).reshape(len(periods), -1))
    band = np.atleast_2d(np.asarray(band, dtype=float).reshape(len(periods), -1))
    sel = periods >= start
    Ssel, bsel, psel = np.abs(S[sel]), band[sel], periods[sel]
    m = S.shape[1]
    res = {"check_from_period": int(start), "checked_periods": int(sel.sum())}
    if not sel.any():
        res.update(inside=None, fraction_inside=None, fraction_inside_per_component=[None] * m,
                   max_abs_S_over_band=[None] * m, first_exit_period=None)
        return res
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(bsel > 0, Ssel / bsel, np.where(Ssel > 0, np.inf, 0.0))
    inside = Ssel <= bsel
    all_in = inside.all(axis=1)
    res["inside"] = bool(all_in.all())
    res["fraction_inside"] = float(all_in.mean())
    res["fraction_inside_per_component"] = [float(v) for v in inside.mean(axis=0)]
    res["max_abs_S_over_band"] = [float(v) for v in ratio.max(axis=0)]
    res["first_exit_period"] = None if all_in.all() else int(psel[np.argmin(all_in)])
    return res


def true_states(truth, model, n):
    """The design's modal state x = [a; a'] (n = 2 r) at the end of each truth row's period, from the
    plant's own state: the reduced plant's state is x itself; the full plant's is [d; d'] (2 ndof),
    projected on the retained mass-normalised modes: a = Phi^T M d. None when not possible."""
    if truth is None or "x0" not in truth:
        return None
    X = truth.indexed("x")
    if X.shape[1] == n:
        return X
    if model is None:
        return None
    full = model.get("full") or {}
    shapes = model.get("mode_shapes")
    if not full.get("written") or shapes is None:
        return None
    Mf, Phi = np.asarray(full["M"], dtype=float), np.asarray(shapes, dtype=float)
    ndof = Mf.shape[0]
    if X.shape[1] != 2 * ndof or Phi.shape != (ndof, n // 2):
        return None
    W = Phi.T @ Mf  # r x ndof
    return np.hstack([X[:, :ndof] @ W.T, X[:, ndof:] @ W.T])


def sliding_from_samples(sample, y, S_y, N):
    """Open-loop sliding values from a sensor record, with the law's own map and u = 0:
    S(k) = S_y y_k, y_k = the N samples of period k-1 (sample indices (k-1)N .. kN-1), oldest
    first, each sample its p values. sample: (M,) global sample indices; y: (M, p).
    Returns (k, S) for the periods whose N samples are all present: k (K,), S (K, m)."""
    sample = np.asarray(sample).astype(np.int64)
    y = np.asarray(y, dtype=float).reshape(len(sample), -1)
    S_y = np.atleast_2d(np.asarray(S_y, dtype=float))
    p = y.shape[1]
    if S_y.shape[1] != N * p or sample.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros((0, S_y.shape[0]))
    per = sample // N
    k0, k1 = int(per.min()), int(per.max())
    Y = np.full((k1 - k0 + 1, N, p), np.nan)
    Y[per - k0, sample % N, :] = y
    full = ~np.any(np.isnan(Y), axis=(1, 2))
    Yk = Y[full].reshape(int(full.sum()), N * p)
    return np.flatnonzero(full) + k0 + 1, Yk @ S_y.T


def spread(v):
    """median, p1, p99, min, max of a non-empty array, as floats."""
    return {"median": float(np.median(v)), "p1": float(np.percentile(v, 1)), "p99": float(np.percentile(v, 99)),
            "min": float(v.min()), "max": float(v.max())}


def ratio(a, b):
    """a / b, None when either is missing or b is zero."""
    if a is None or b is None or b == 0:
        return None
    return float(a) / float(b)


# ----------------------------------------------------------------------------------------------
# Reading


class Table:
    """Columns of one CSV: name -> float array, with the rows that could not be parsed counted."""

    def __init__(self, header, rows, skipped):
        self.header = header
        self.skipped = skipped
        self.n = len(rows)
        data = np.array(rows, dtype=float).reshape(len(rows), len(header))
        self.cols = {h: data[:, i] for i, h in enumerate(header)}

    def __contains__(self, name):
        return name in self.cols

    def __getitem__(self, name):
        return self.cols[name]

    def indexed(self, prefix):
        """Columns prefix0, prefix1, ... in order."""
        out, i = [], 0
        while "%s%d" % (prefix, i) in self.cols:
            out.append(self.cols["%s%d" % (prefix, i)])
            i += 1
        return np.column_stack(out) if out else np.zeros((self.n, 0))

    def select(self, idx):
        t = Table.__new__(Table)
        t.header, t.skipped, t.n = self.header, self.skipped, len(idx)
        t.cols = {k: v[idx] for k, v in self.cols.items()}
        return t


def read_csv(path):
    """Table, or None when the file is missing; a Table with n == 0 when it has no data rows.
    Rows with the wrong field count or unparsable numbers (a logger killed mid-line) are skipped."""
    if not os.path.isfile(path):
        return None
    with open(path, "r", errors="replace") as f:
        lines = f.read().splitlines()
    if not lines or not lines[0].strip():
        return Table([], [], 0)
    header = [h.strip() for h in lines[0].split(",")]
    rows, skipped = [], 0
    for line in lines[1:]:
        if not line.strip():
            continue
        parts = line.split(",")
        if len(parts) != len(header):
            skipped += 1
            continue
        try:
            rows.append([float(p) for p in parts])
        except ValueError:
            skipped += 1
    return Table(header, rows, skipped)


def unique_last(key):
    """Indices of the last occurrence of each key value, sorted by key (repeats dropped)."""
    key = np.asarray(key)
    if key.size == 0:
        return np.zeros(0, dtype=int)
    _, idx = np.unique(key[::-1], return_index=True)  # sorted unique values, first seen from the end
    return key.size - 1 - idx


def find_file(folders, key):
    names, prefix = FILES[key]
    for d in folders:
        for n in names:
            p = os.path.join(d, n)
            if os.path.isfile(p):
                return p
    prefixes = SENSOR_HEADERS if key == "sensors" else (prefix,)
    for d in folders:
        if not os.path.isdir(d):
            continue
        for n in sorted(os.listdir(d)):
            p = os.path.join(d, n)
            if not n.endswith(".csv") or not os.path.isfile(p):
                continue
            with open(p, "r", errors="replace") as f:
                head = f.readline().strip()
            if any(head.startswith(pre) and (key != "status" or ",S0" in head) for pre in prefixes):
                return p
    return None


def load_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


class Run:
    def __init__(self, name, folder):
        self.name = name
        self.dir = folder
        self.problems = []
        self.files = {}
        self.truth = self.sensors = self.cmd = self.status = None
        self.gains = None
        self.gains_path = None
        self.model = None  # model.json beside the gains (full matrices, mode shapes)
        self.tau = None
        self.n_star = None
        self.limit = None
        self.structure = None
        self.act_names = []
        self.sens_names = []
        self.is_open = False

    @property
    def failed(self):
        return bool(self.problems)


def is_open_name(name):
    return "open" in name.lower()


def load_run(name, folder, open_name, global_gains, global_gains_path, n_star_override):
    run = Run(name, folder)
    run.is_open = name == open_name
    folders = [folder, os.path.join(folder, "csv")]
    if not os.path.isdir(folder):
        run.problems.append("run folder %s does not exist" % folder)
    expected = ("truth", "sensors") if run.is_open else ("truth", "sensors", "cmd", "status")
    for key in ("truth", "sensors", "cmd", "status"):
        path = find_file(folders, key)
        tab = read_csv(path) if path else None
        if tab is None:
            run.files[key] = "missing"
            if key in expected:
                run.problems.append("%s missing" % (FILES[key][0][0]))
            continue
        fname = os.path.basename(path)
        if tab.n == 0:
            run.files[key] = "%s: empty" % fname
            if key in expected:
                run.problems.append("%s empty" % fname)
            continue
        run.files[key] = "%s: %d rows" % (fname, tab.n) + (", %d unparsable rows skipped" % tab.skipped
                                                            if tab.skipped else "")
        if key == "sensors":
            idx = unique_last(tab["sample"]) if "sample" in tab else np.arange(tab.n)
        elif "period" in tab:
            idx = unique_last(tab["period"])
            if key == "truth" and "flags" in tab:  # the plant's closing message is not a period
                idx = idx[(tab["flags"][idx].astype(int) & TRUTH_STOPPED) == 0]
        else:
            run.problems.append("%s has no period column" % fname)
            continue
        setattr(run, key, tab.select(idx))

    # Gains: the run's own, then its parent's, then --gains.
    for p in (os.path.join(folder, "gains.json"), os.path.join(os.path.dirname(os.path.abspath(folder)), "gains.json")):
        g = load_json(p) if os.path.isfile(p) else None
        if g is not None:
            run.gains, run.gains_path = g, p
            break
    if run.gains is None and global_gains is not None:
        run.gains, run.gains_path = global_gains, global_gains_path
    if run.gains_path:
        mp = os.path.join(os.path.dirname(run.gains_path), "model.json")
        run.model = load_json(mp) if os.path.isfile(mp) else None
    g = run.gains or {}
    n_u = run.cmd.indexed("u").shape[1] if run.cmd is not None else None
    n_y = run.sensors.indexed("y").shape[1] if run.sensors is not None else None
    dims = g.get("dims", {})
    names_fit = (run.gains is not None and (n_u is None or dims.get("m") == n_u)
                 and (n_y is None or dims.get("p") == n_y))
    if run.gains is not None and not names_fit:
        log("warning: %s: %s does not match the run's channel counts (u %s, y %s): names and n* not taken from it"
            % (name, run.gains_path, n_u, n_y))
    if names_fit and g.get("actuators"):
        run.act_names = [str(a) for a in g["actuators"]]
    if names_fit and g.get("sensors"):
        run.sens_names = [str(s) for s in g["sensors"]]
    if names_fit:
        run.structure = g.get("structure")
    if run.is_open:
        run.structure = "open loop"
    if n_u is not None and len(run.act_names) != n_u:
        run.act_names = ["A%d" % (i + 1) for i in range(n_u)]
    if n_y is not None and len(run.sens_names) != n_y:
        run.sens_names = ["S%d" % (i + 1) for i in range(n_y)]
    if run.structure is None and n_u is not None:
        run.structure = "siso" if n_u == 1 else "mimo"

    # tau: gains, else the spacing of the truth periods.
    run.tau = g.get("tau_s")
    if run.tau is None and run.truth is not None and run.truth.n > 1:
        run.tau = float(np.median(np.diff(run.truth["t_s"])))
    if run.tau is None:
        run.tau = 1e-3
        log("warning: %s: tau unknown, 1 ms assumed" % name)
    run.n_star = n_star_override if n_star_override is not None else (g.get("n_star") if names_fit else None)
    if run.n_star is None and not run.is_open:
        run.n_star = (global_gains or {}).get("n_star")
    if not run.is_open:
        if name.endswith("unlimited") or "nolimit" in name:
            run.limit = None
        elif names_fit and "voltage_limit_v" in g:
            run.limit = g["voltage_limit_v"]
        elif global_gains is not None:
            run.limit = global_gains.get("voltage_limit_v")
        elif run.cmd is not None and flagged_periods(run.cmd["flags"], FLAG_SATURATED):
            satp = (run.cmd["flags"].astype(np.int64) & FLAG_SATURATED) != 0
            run.limit = float(np.max(np.abs(run.cmd.indexed("u")[satp])))
            log("warning: %s: no gains: voltage limit taken as %g V, the largest saturated command" % (name, run.limit))
        else:
            log("warning: %s: no gains and no saturated command: treated as without voltage limit" % name)
    log("read run %s from %s: %s%s" % (name, folder, "; ".join("%s %s" % (k, v) for k, v in run.files.items()),
                                       ("  -> FAILED: " + "; ".join(run.problems)) if run.problems else ""))
    return run


# ----------------------------------------------------------------------------------------------
# Metrics of one run


def compute_metrics(run, pulse_end, settle_tail):
    m = {"dir": run.dir, "status": "failed" if run.failed else "ok", "problems": list(run.problems),
         "files": dict(run.files), "structure": run.structure, "gains": run.gains_path,
         "tau_s": run.tau, "n_star": run.n_star,
         "voltage_limit_v": None if run.is_open else run.limit}
    tip = {"peak_m": None, "rms_m": None, "settling_time_s": None, "settled": False, "settling_note": "no truth data"}
    if run.truth is not None:
        t, w = run.truth["t_s"], run.truth["tip_w_m"]
        m["duration_s"] = float(t[-1])
        m["periods"] = int(run.truth.n)
        tip["peak_m"], tip["rms_m"] = peak_abs(w), rms(w)
        ts, note = settling_time(t, w, pulse_end, SETTLE_FRACTION, settle_tail)
        tip.update(settling_time_s=ts, settled=ts is not None, settling_note=note)
    m["tip"] = tip

    sens = {"names": list(run.sens_names), "rms_after_pulse_v": {}, "peak_v": {}}
    if run.sensors is not None:
        y = run.sensors.indexed("y")
        after = run.sensors["t_s"] > pulse_end
        for i, n in enumerate(run.sens_names):
            sens["rms_after_pulse_v"][n] = rms(y[after, i])
            sens["peak_v"][n] = peak_abs(y[:, i])
    m["sensors"] = sens

    act = {"names": list(run.act_names), "source": None, "peak_v": {}, "rms_v": {}, "demanded_peak_v": {},
           "saturation_time_s": None, "saturated_periods": None, "plant_clamped_periods": None}
    if run.cmd is not None:
        u = run.cmd.indexed("u")
        act["source"] = "BEAM_CMD"
        for i, n in enumerate(run.act_names):
            act["peak_v"][n], act["rms_v"][n] = peak_abs(u[:, i]), rms(u[:, i])
        act["saturated_periods"] = flagged_periods(run.cmd["flags"], FLAG_SATURATED)
        act["saturation_time_s"] = saturation_time(run.cmd["flags"], run.tau)
    elif run.truth is not None and not run.is_open:
        u = run.truth.indexed("u")
        act["source"] = "BEAM_TRUTH applied volts (no BEAM_CMD)"
        act["names"] = ["A%d" % (i + 1) for i in range(u.shape[1])]
        for i, n in enumerate(act["names"]):
            act["peak_v"][n], act["rms_v"][n] = peak_abs(u[:, i]), rms(u[:, i])
    if run.status is not None:
        dem = run.status.indexed("demanded")
        for i in range(dem.shape[1]):
            n = run.act_names[i] if i < len(run.act_names) else "A%d" % (i + 1)
            act["demanded_peak_v"][n] = peak_abs(dem[:, i])
        if act["saturation_time_s"] is None:
            act["saturated_periods"] = flagged_periods(run.status["flags"], FLAG_SATURATED)
            act["saturation_time_s"] = saturation_time(run.status["flags"], run.tau)
    if run.truth is not None:
        act["plant_clamped_periods"] = flagged_periods(run.truth["flags"], TRUTH_CLAMPED)
    m["actuators"] = act

    if run.status is not None:
        st = run.status
        S, band, sd = st.indexed("S"), st.indexed("band"), st.indexed("Sd")
        flags = st["flags"].astype(np.int64)
        use = ((st["state"] == STATE_RUNNING) & ((flags & (FLAG_SAFE | FLAG_SHUTDOWN)) == 0)
               & np.all(np.isfinite(S), axis=1) & np.all(np.isfinite(band), axis=1))
        periods = st["period"][use]
        reaching = ((flags[use] & FLAG_REACHING) != 0) | (np.any(sd[use] != 0, axis=1) if sd.shape[1] else False)
        n_star = run.n_star if run.n_star is not None else 0
        start = band_check_start(periods, reaching, n_star)
        sl = {"n_star": run.n_star, "n_star_note": None if run.n_star is not None else "n* unknown: 0 assumed",
              "excluded_periods": int((~use).sum()), "band": [float(v) for v in np.median(band, axis=0)]}
        if start is None:
            sl.update(inside=None, note="no usable status row")
        else:
            sl.update(band_check(periods, S[use], band[use], start))
        names = run.act_names if len(run.act_names) == S.shape[1] else ["S%d" % (i + 1) for i in range(S.shape[1])]
        sl["components"] = ["S%d (%s)" % (i + 1, n) for i, n in enumerate(names)]
        # The true S = P x(k tau) from the plant's truth (row k - 1 ends at k tau), checked the same way.
        P = np.asarray(run.gains.get("P"), dtype=float) if run.gains and run.gains.get("P") else None
        X = true_states(run.truth, run.model, P.shape[1]) if P is not None else None
        if X is not None and start is not None:
            tp = run.truth["period"].astype(np.int64)
            row_of = {int(k): i for i, k in enumerate(tp)}
            rows = [row_of.get(int(k) - 1) for k in periods]
            keep = np.array([r is not None for r in rows], dtype=bool)
            St = X[[r for r in rows if r is not None]] @ P.T
            tr = band_check(periods[keep], St, band[use][keep], start)
            dif = np.abs(St - S[use][keep])
            tr["max_abs_true_minus_reconstructed"] = [float(v) for v in dif.max(axis=0)] if dif.size else None
            sl["true"] = tr
        else:
            sl["true"] = None
        m["sliding"] = sl
    else:
        m["sliding"] = None

    dl = {}
    if run.status is not None:
        for k in ("missed", "rejected", "faults", "dropped_samples", "duplicate_samples"):
            dl[k] = int(run.status[k][-1]) if k in run.status else None
        tim = {}
        for k in ("late", "echo_mismatch"):
            if k in run.status:
                dl[k] = int(run.status[k][-1])
        for k in ("compute_ns", "wake_latency_ns", "slack_ns"):
            if k in run.status:
                tim[k] = spread(run.status[k])
        m["timing"] = tim
    if run.cmd is not None:
        dl["rejected_commands"] = flagged_periods(run.cmd["flags"], FLAG_REJECTED)
        dl["safe_commands"] = flagged_periods(run.cmd["flags"], FLAG_SAFE)
    if run.truth is not None:
        dl["no_command_periods"] = None if run.is_open else flagged_periods(run.truth["flags"], TRUTH_NO_COMMAND)
        dl["late_periods"] = None if run.is_open else flagged_periods(run.truth["flags"], TRUTH_LATE)
        dl["watchdog_periods"] = None if run.is_open else flagged_periods(run.truth["flags"], TRUTH_WATCHDOG)
        p = run.truth["period"]
        dl["truth_period_gaps"] = int((p[-1] - p[0] + 1) - p.size)
        # the plant's clock, from the spacing of its truth messages in log time: tau on its own
        # period clock (realtime), else as fast as the commands come (lockstep)
        if "log_utime" in run.truth and run.truth.n > 10 and run.tau:
            gap = float(np.median(np.diff(run.truth["log_utime"]))) * 1e-6
            dl["plant_clock"] = "realtime" if abs(gap / run.tau - 1) < 0.05 else "lockstep"
        if "cmd_margin_ns" in run.truth and not run.is_open:
            own = (run.truth["applied_period"] == run.truth["period"]) & (run.truth["cmd_margin_ns"] > 0)
            v = run.truth["cmd_margin_ns"][own]
            if v.size:
                m.setdefault("timing", {})["cmd_margin_ns"] = dict(spread(v), latched_own=int(own.sum()),
                                                                    periods=int(run.truth.n))
    m["deadlines"] = dl
    ver = (run.gains or {}).get("verification")
    m["verification"] = None if run.is_open or not isinstance(ver, dict) else {
        k: ver.get(k) for k in ("passed", "deployable", "max_radius", "worst_case", "worst_radius", "cases")}
    return m


def acceptance(summary, open_name):
    """The verified design's criteria at the voltage limit, per closed-loop run against the open loop:
    limited runs settle (2 % envelope) at least 20 % sooner with a lower RMS tip, raise no sensor's RMS
    after the pulse above open loop and are saturated at most 0.2 s; unlimited runs settle, sooner,
    with a lower RMS tip."""
    runs, out = summary["runs"], []
    mo = runs.get(open_name) if open_name else None
    if mo is None:
        return out
    for n, m in runs.items():
        r = m.get("ratios_to_open_loop")
        if n == open_name or m["structure"] == "open loop" or r is None:
            continue
        limited = m["voltage_limit_v"] is not None
        checks = []
        st = r.get("settling_time")
        if limited:
            checks.append(("settles >= 20% sooner", st is not None and st <= ACCEPT_SETTLE_RATIO,
                           "settling %s x open loop" % fnum(st)))
        else:
            checks.append(("settles sooner", st is not None and st < 1, "settling %s x open loop" % fnum(st)))
        checks.append(("lower RMS tip", r["rms_tip"] is not None and r["rms_tip"] < 1, "RMS tip %s x" % fnum(r["rms_tip"])))
        if limited:
            sr = r.get("rms_sensor_after_pulse") or {}
            worst = max(sr.values()) if sr and all(v is not None for v in sr.values()) else None
            checks.append(("no sensor RMS after the pulse above open loop", worst is not None and worst <= 1,
                           "sensor RMS after the pulse " + chan_list(sr)))
            sat = m["actuators"]["saturation_time_s"]
            checks.append(("saturated at most %g s" % ACCEPT_SATURATED_S, sat is not None and sat <= ACCEPT_SATURATED_S,
                           "saturated %s s" % fnum(sat)))
        out.append({"run": n, "limited": limited, "passed": all(c[1] for c in checks),
                    "checks": [{"check": c[0], "passed": bool(c[1]), "measured": c[2]} for c in checks]})
    return out


def ratios_to_open(m, mo):
    r = {"peak_tip": ratio(m["tip"]["peak_m"], mo["tip"]["peak_m"]),
         "rms_tip": ratio(m["tip"]["rms_m"], mo["tip"]["rms_m"]),
         "settling_time": ratio(m["tip"]["settling_time_s"], mo["tip"]["settling_time_s"]),
         "rms_sensor_after_pulse": {}}
    for n, v in m["sensors"]["rms_after_pulse_v"].items():
        r["rms_sensor_after_pulse"][n] = ratio(v, mo["sensors"]["rms_after_pulse_v"].get(n))
    return r


# ----------------------------------------------------------------------------------------------
# Plots

COLORS = {"open_loop": "black", "siso": "tab:orange", "mimo": "tab:blue", "siso_unlimited": "tab:red",
          "mimo_unlimited": "tab:green"}
EXTRA_COLORS = ["tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray"]


def color_of(name, order):
    if name in COLORS:
        return COLORS[name]
    extras = [n for n in order if n not in COLORS]
    return EXTRA_COLORS[extras.index(name) % len(EXTRA_COLORS)] if name in extras else "tab:gray"


def is_unlimited(run):
    return not run.is_open and run.limit is None


def _finish(fig, path, dpi):
    fig.savefig(path, dpi=dpi)
    import matplotlib.pyplot as plt
    plt.close(fig)
    log("wrote plot %s" % path)


def _no_data(ax, text="no data"):
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", color="gray")


def _pulse(ax, pulse_end):
    ax.axvspan(0, pulse_end, color="0.9", zorder=0, label=None)


def channel_union(runs, attr):
    names = []
    for r in runs:
        for n in getattr(r, attr):
            if n not in names:
                names.append(n)
    return names


def make_plots(runs, outdir, pulse_end, dpi, summary):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    order = [r.name for r in runs]
    good = [r for r in runs if r.truth is not None or r.sensors is not None or r.cmd is not None]
    closed = [r for r in good if not r.is_open]
    opens = [r for r in good if r.is_open]
    groups = [("with the actuator limit", [r for r in closed if not is_unlimited(r)]),
              ("without actuator limit", [r for r in closed if is_unlimited(r)])]
    groups = [g for g in groups if g[1]] or [("closed loop", [])]
    files = []

    def lab(r, extra=""):
        f = " [failed run]" if r.failed else ""
        if r.is_open:
            return r.name + extra + f
        return r.name + (" (±%g V)" % r.limit if r.limit else " (no limit)") + extra + f

    # 1. control inputs
    acts = channel_union([r for r in closed if r.cmd is not None], "act_names") or ["A1", "A2"]
    fig, axes = plt.subplots(len(acts), len(groups), figsize=(max(6.5 * len(groups), 10), 3.2 * len(acts)), squeeze=False)
    for j, (gname, rs) in enumerate(groups):
        for i, a in enumerate(acts):
            ax = axes[i][j]
            _pulse(ax, pulse_end)
            drawn = False
            for r in rs:
                if r.cmd is None or a not in r.act_names:
                    continue
                k = r.act_names.index(a)
                t = r.cmd["period"] * r.tau
                ax.step(t, r.cmd.indexed("u")[:, k], where="post", lw=0.8, color=color_of(r.name, order), label=lab(r))
                drawn = True
            lims = sorted({r.limit for r in rs if r.limit})
            for L in lims:
                ax.axhline(L, color="red", ls="--", lw=0.7)
                ax.axhline(-L, color="red", ls="--", lw=0.7, label="limit ±%g V" % L)
            if not drawn:
                _no_data(ax, "no closed-loop run drives %s" % a)
            ax.set_title("u%d (actuator %s), %s" % (i + 1, a, gname))
            ax.set_xlabel("time [s]")
            ax.set_ylabel("u%d [V]" % (i + 1))
            ax.grid(True, alpha=0.4)
            if drawn:
                ax.legend(fontsize=8, loc="upper right")
    fig.suptitle("Control inputs (commanded actuator voltage, held over each period); grey: disturbance pulse")
    fig.tight_layout()
    _finish(fig, os.path.join(outdir, "control_inputs.png"), dpi)

    # 2. sensor outputs
    sens = channel_union([r for r in good if r.sensors is not None], "sens_names") or ["S1", "S2"]
    fig, axes = plt.subplots(len(sens), len(groups), figsize=(max(6.5 * len(groups), 10), 3.2 * len(sens)), squeeze=False)
    for j, (gname, rs) in enumerate(groups):
        for i, s in enumerate(sens):
            ax = axes[i][j]
            _pulse(ax, pulse_end)
            drawn = False
            for r in opens + rs:
                if r.sensors is None or s not in r.sens_names:
                    continue
                k = r.sens_names.index(s)
                ax.plot(r.sensors["t_s"], r.sensors.indexed("y")[:, k], lw=0.7, color=color_of(r.name, order),
                        label=lab(r), alpha=0.9 if not r.is_open else 0.7)
                drawn = True
            if not drawn:
                _no_data(ax)
            ax.set_title("y%d (sensor %s): open loop and closed loop %s" % (i + 1, s, gname))
            ax.set_xlabel("time [s]")
            ax.set_ylabel("y%d [V]" % (i + 1))
            ax.grid(True, alpha=0.4)
            if drawn:
                ax.legend(fontsize=8, loc="upper right")
    fig.suptitle("Sensor outputs (conditioned sensor volts); grey: disturbance pulse")
    fig.tight_layout()
    _finish(fig, os.path.join(outdir, "sensor_outputs.png"), dpi)

    # 3. sliding functions with the band, 4. |S|/band on a log scale
    with_status = [r for r in closed if r.status is not None]
    mmax = max([r.status.indexed("S").shape[1] for r in with_status] or [2])
    rows = max(len(with_status), 1)
    fig, axes = plt.subplots(rows, mmax, figsize=(6.2 * mmax, 2.9 * rows), squeeze=False)
    fig2, axes2 = plt.subplots(1, mmax, figsize=(6.2 * mmax, 4.2), squeeze=False)
    for i, r in enumerate(with_status):
        S, band = r.status.indexed("S"), r.status.indexed("band")
        t = r.status["period"] * r.tau
        sl = summary["runs"][r.name].get("sliding") or {}
        k_from = sl.get("check_from_period")
        # the open loop seen through this run's surface (S_y of its gains, u = 0)
        S_open = None
        g = r.gains or {}
        if opens and opens[0].sensors is not None and g.get("S_y") is not None and r.sens_names \
                and all(n in opens[0].sens_names for n in r.sens_names) and g.get("N"):
            o = opens[0]
            cols = [o.sens_names.index(n) for n in r.sens_names]
            ko, So = sliding_from_samples(o.sensors["sample"], o.sensors.indexed("y")[:, cols], g["S_y"], int(g["N"]))
            if So.shape[1] == S.shape[1] and ko.size:
                S_open = (ko * o.tau, So)
        for c in range(mmax):
            ax = axes[i][c]
            ax2 = axes2[0][c]
            if c >= S.shape[1]:
                _no_data(ax, "%s has %d surface component(s): no S%d" % (r.name, S.shape[1], c + 1))
                ax.set_title("%s: S%d" % (r.name, c + 1))
                ax.set_axis_off()
                continue
            _pulse(ax, pulse_end)
            ax.fill_between(t, -band[:, c], band[:, c], step="post", color="tab:green", alpha=0.25,
                            label="band ±(δζ+δo) = ±%.3g" % np.median(band[:, c]))
            if S_open is not None:
                ax.plot(S_open[0], S_open[1][:, c], lw=0.6, color="black", alpha=0.6,
                        label="open loop, same surface (S_y y, u = 0)")
            ax.plot(t, S[:, c], lw=0.8, color=color_of(r.name, order), label="S%d, %s" % (c + 1, r.name))
            if k_from is not None:
                ax.axvline(k_from * r.tau, color="k", ls=":", lw=0.8, label="check from k0+max(n*,2)")
            title = "%s: sliding function S%d" % (r.name, c + 1) + (" [failed run]" if r.failed else "")
            if k_from is not None:
                # scale to the checked window (and the band), so that a large reaching-phase or
                # pulse value does not flatten the band; the log plot shows everything.
                win = r.status["period"] >= k_from
                top = max(np.nanmax(np.abs(S[win, c])) if win.any() else 0.0, np.nanmax(band[:, c]))
                if np.nanmax(np.abs(S[:, c])) > 1.3 * top > 0:
                    ax.set_ylim(-1.3 * top, 1.3 * top)
                    title += " (y clipped: see the log plot)"
            ax.set_title(title)
            ax.set_xlabel("time [s]")
            ax.set_ylabel("S%d [surface units]" % (c + 1))
            ax.grid(True, alpha=0.4)
            ax.legend(fontsize=7, loc="upper right")
            with np.errstate(divide="ignore", invalid="ignore"):
                q = np.abs(S[:, c]) / band[:, c]
            q = np.where(np.isfinite(q) & (q > 0), q, np.nan)
            ax2.semilogy(t, q, lw=0.7, color=color_of(r.name, order), label=r.name)
    for c in range(mmax):
        ax2 = axes2[0][c]
        ax2.axhline(1.0, color="red", ls="--", lw=0.9, label="band edge")
        _pulse(ax2, pulse_end)
        ax2.set_title("|S%d| / band%d (below 1 = inside the quasi-sliding band)" % (c + 1, c + 1))
        ax2.set_xlabel("time [s]")
        ax2.set_ylabel("|S%d| / (delta_zeta+delta_o) [-]" % (c + 1))
        ax2.grid(True, which="both", alpha=0.3)
        ax2.legend(fontsize=8, loc="upper right")
    if not with_status:
        for ax in list(axes[0]) + list(axes2[0]):
            _no_data(ax, "no controller status recorded")
    fig.suptitle("Sliding functions and the quasi-sliding band; grey: disturbance pulse")
    fig.tight_layout()
    _finish(fig, os.path.join(outdir, "sliding_functions.png"), dpi)
    fig2.tight_layout()
    _finish(fig2, os.path.join(outdir, "sliding_ratio.png"), dpi)

    # 5. tip displacement, and its envelope on a log scale
    with_truth = [r for r in good if r.truth is not None]
    fig, (ax, axl) = plt.subplots(2, 1, figsize=(11, 8))
    _pulse(ax, pulse_end)
    _pulse(axl, pulse_end)
    floor = None
    for r in with_truth:
        t, w = r.truth["t_s"], r.truth["tip_w_m"]
        col = color_of(r.name, order)
        ax.plot(t, w * 1e6, lw=0.7, color=col, label=lab(r))
        e = envelope(w)
        axl.semilogy(t, np.where(e > 0, e, np.nan), lw=1.0, color=col, label=lab(r, " envelope"))
        tip = summary["runs"][r.name]["tip"]
        if tip["peak_m"]:
            axl.axhline(SETTLE_FRACTION * tip["peak_m"], color=col, ls=":", lw=0.7)
            f = tip["peak_m"] * 1e-7
            floor = f if floor is None else min(floor, f)
        if tip["settling_time_s"] is not None:
            axl.plot([tip["settling_time_s"]], [SETTLE_FRACTION * tip["peak_m"]], "o", color=col, ms=5)
    if floor:
        axl.set_ylim(bottom=floor)
    if not with_truth:
        _no_data(ax)
        _no_data(axl)
    ax.set_title("Tip displacement")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("tip w [um]")
    ax.grid(True, alpha=0.4)
    axl.set_title("Envelope max |w(t')| for t' >= t (log); dotted: 2% of each run's peak, dot: 2% settling time")
    axl.set_xlabel("time [s]")
    axl.set_ylabel("|tip w| envelope [m]")
    axl.grid(True, which="both", alpha=0.3)
    if with_truth:
        ax.legend(fontsize=8, loc="upper right")
        axl.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    _finish(fig, os.path.join(outdir, "tip_displacement.png"), dpi)

    # 6. the first 0.2 s
    zoom = 0.2
    fig, axs = plt.subplots(3, 1, figsize=(11, 9.5), sharex=True)
    for ax in axs:
        _pulse(ax, pulse_end)
        ax.grid(True, alpha=0.4)
    for r in with_truth:
        t, w = r.truth["t_s"], r.truth["tip_w_m"]
        s = t <= zoom
        axs[0].plot(t[s], w[s] * 1e6, lw=0.9, color=color_of(r.name, order), label=lab(r))
    a0 = acts[0]
    for r in closed:
        if r.cmd is None or a0 not in r.act_names:
            continue
        t = r.cmd["period"] * r.tau
        s = t <= zoom
        axs[1].step(t[s], r.cmd.indexed("u")[s, r.act_names.index(a0)], where="post", lw=0.9,
                    color=color_of(r.name, order), label=lab(r))
    zl = sorted({r.limit for r in closed if r.limit})
    for L in zl:
        axs[1].axhline(L, color="red", ls="--", lw=0.7)
        axs[1].axhline(-L, color="red", ls="--", lw=0.7, label="limit ±%g V" % L)
    axs[1].set_yscale("symlog", linthresh=max(zl or [200.0]))
    s0 = sens[0]
    for r in good:
        if r.sensors is None or s0 not in r.sens_names:
            continue
        t = r.sensors["t_s"]
        s = t <= zoom
        axs[2].plot(t[s], r.sensors.indexed("y")[s, r.sens_names.index(s0)], lw=0.7, color=color_of(r.name, order),
                    label=lab(r))
    axs[0].set_title("First %.1f s: tip displacement" % zoom)
    axs[0].set_ylabel("tip w [um]")
    axs[1].set_title("control input u1 (actuator %s; symlog scale: linear within ±%g V)" % (a0, max(zl or [200.0])))
    axs[1].set_ylabel("u1 [V]")
    axs[2].set_title("sensor output y1 (sensor %s)" % s0)
    axs[2].set_ylabel("y1 [V]")
    axs[2].set_xlabel("time [s]")
    axs[2].set_xlim(0, zoom)
    for ax in axs:
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8, loc="upper right")
        else:
            _no_data(ax)
    fig.tight_layout()
    _finish(fig, os.path.join(outdir, "zoom_first_0.2s.png"), dpi)
    return [p for p, _ in PLOTS]


# ----------------------------------------------------------------------------------------------
# Claims: every sentence is made from the numbers, the comparison in code


def fnum(x, digits=3):
    if x is None:
        return "n/a"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if x == 0:
        return "0"
    if math.isinf(x):
        return "inf"
    a = abs(x)
    if 100 <= a < 1e6:
        return "%.0f" % x
    if 1e-3 <= a < 100:
        return ("%." + str(digits) + "g") % x
    return ("%." + str(digits - 1) + "e") % x


def fsec(x):
    return "not settled" if x is None else "%.3f s" % x


def pct_change(r):
    """'reduced ... by 12.3%' / 'increased ... by 4.0%' from a ratio."""
    if r is None:
        return None
    d = (1.0 - r) * 100.0
    return ("reduced %s by %.1f%%" if d >= 0 else "increased %s by %.1f%%") , abs(d)


def changed(what, r):
    pc = pct_change(r)
    return "n/a" if pc is None else pc[0] % (what, pc[1])


def total_rms(d):
    v = [x for x in d.values() if x is not None]
    return float(np.sqrt(np.sum(np.square(v)))) if v else None


def max_of(d):
    v = [x for x in d.values() if x is not None]
    return max(v) if v else None


def settle_compare(a, b, tol=1e-3):
    """-1 a settles sooner, 0 same (within tol, one period) or both unsettled, +1 later or not at all."""
    if a is None and b is None:
        return 0
    if a is None:
        return 1
    if b is None:
        return -1
    return 0 if abs(a - b) <= tol else (-1 if a < b else 1)


def _rms_word(r):
    if r is None:
        return None
    if r < 1 - CHANGE_THRESHOLD:
        return "lower"
    if r > 1 + CHANGE_THRESHOLD:
        return "higher"
    return "same"


def overall_verdict(verdicts):
    n, h = len(verdicts), sum(v == "holds" for v in verdicts)
    p = sum(v.startswith("partly") for v in verdicts)
    if h == n:
        return "holds"
    if h == 0 and p == 0:
        return "does not hold"
    if h == 0:
        return "does not hold in any comparison (partly in %d of %d)" % (p, n)
    return "holds in %d of %d comparisons%s" % (h, n, ", partly in %d" % p if p else "")


def damping_verdict(rms_ratio, settle_cmp):
    """Closed against open loop. rms_ratio = closed/open RMS tip; settle_cmp from settle_compare."""
    w = _rms_word(rms_ratio)
    if w is None:
        return "not measured"
    rms_txt = {"lower": "RMS down by more than %d%%", "same": "RMS change within %d%%",
               "higher": "RMS up by more than %d%%"}[w] % (100 * CHANGE_THRESHOLD)
    st_txt = {-1: "settles sooner", 0: "settles no sooner", 1: "settles later or not within the run"}[settle_cmp]
    if w == "lower" and settle_cmp <= 0:
        return "holds"
    if w == "lower" or settle_cmp < 0:
        return "partly (%s, %s)" % (rms_txt, st_txt)
    if w == "same":
        return "does not hold (%s, %s)" % (rms_txt, st_txt)
    return "does not hold (worse than open loop: %s, %s)" % (rms_txt, st_txt)


def mimo_siso_verdict(rms_ratio, settle_cmp):
    """MIMO against SISO. rms_ratio = MIMO/SISO RMS tip; settle_cmp: -1 MIMO settles sooner."""
    w = _rms_word(rms_ratio)
    if w is None:
        return "not measured"
    st_txt = {-1: "MIMO settles sooner", 0: "same settling", 1: "MIMO settles later"}[settle_cmp]
    if w == "lower" and settle_cmp <= 0:
        return "holds"
    if w == "higher" and settle_cmp >= 0:
        return "does not hold (SISO better: MIMO RMS more than %d%% higher, %s)" % (100 * CHANGE_THRESHOLD, st_txt)
    if w == "same" and settle_cmp == 0:
        return "does not hold (no measurable difference: RMS within %d%%, %s)" % (100 * CHANGE_THRESHOLD, st_txt)
    rms_txt = {"lower": "MIMO RMS lower", "same": "RMS within %d%%" % (100 * CHANGE_THRESHOLD),
               "higher": "MIMO RMS higher"}[w]
    return "partly (%s, %s)" % (rms_txt, st_txt)


def claims(summary, open_name):
    # A failed run (a file missing or empty) is left out of every comparison: a claim must not rest on it.
    runs = {n: m for n, m in summary["runs"].items() if m["status"] == "ok"}
    ok = {n: m for n, m in runs.items() if m["tip"]["rms_m"] is not None}
    out = []
    mo = ok.get(open_name)

    # 1. the controller damps the vibration
    lines, verdicts = [], []
    closed = [n for n in ok if n != open_name]
    if mo is None or not closed:
        out.append({"claim": "The controller damps the vibration (closed loop against open loop).",
                    "verdict": "not measured", "measured": ["No usable open-loop run or no usable closed-loop run."]})
    else:
        so = mo["tip"]["settling_time_s"]
        for n in closed:
            m = ok[n]
            rr = m["ratios_to_open_loop"]["rms_tip"]
            sc = settle_compare(m["tip"]["settling_time_s"], so, max(m["tau_s"] or 1e-3, mo["tau_s"] or 1e-3))
            v = damping_verdict(rr, sc)
            verdicts.append(v)
            lines.append("%s: %s: the controller %s (%s m against %s m open loop); peak tip %s m against %s m; "
                         "2%% settling time %s against %s open loop." % (
                             n, v, changed("the RMS tip displacement", rr), fnum(m["tip"]["rms_m"]),
                             fnum(mo["tip"]["rms_m"]), fnum(m["tip"]["peak_m"]), fnum(mo["tip"]["peak_m"]),
                             fsec(m["tip"]["settling_time_s"]), fsec(so)))
        overall = overall_verdict(verdicts)
        out.append({"claim": "The controller damps the vibration (closed loop against open loop).",
                    "verdict": overall, "measured": lines,
                    "criterion": "holds when the RMS tip displacement falls by more than %d%% and the settling "
                                 "time is not longer; changes within %d%% count as no change."
                                 % (100 * CHANGE_THRESHOLD, 100 * CHANGE_THRESHOLD)})

    # 2. MIMO beats SISO
    pairs = [(a, b) for a, b in (("mimo", "siso"), ("mimo_unlimited", "siso_unlimited")) if a in ok and b in ok]
    if not pairs:
        out.append({"claim": "MIMO control beats SISO control.", "verdict": "not measured",
                    "measured": ["No usable MIMO/SISO pair of runs."]})
    else:
        lines, verdicts = [], []
        for a, b in pairs:
            ma, mb = ok[a], ok[b]
            rr = ratio(ma["tip"]["rms_m"], mb["tip"]["rms_m"])
            sc = settle_compare(ma["tip"]["settling_time_s"], mb["tip"]["settling_time_s"],
                                max(ma["tau_s"] or 1e-3, mb["tau_s"] or 1e-3))
            v = mimo_siso_verdict(rr, sc)
            verdicts.append(v)
            lines.append("%s against %s: %s: RMS tip displacement %s m against %s m (MIMO/SISO = %s); "
                         "2%% settling time %s against %s." % (
                             a, b, v, fnum(ma["tip"]["rms_m"]), fnum(mb["tip"]["rms_m"]), fnum(rr),
                             fsec(ma["tip"]["settling_time_s"]), fsec(mb["tip"]["settling_time_s"])))
        overall = overall_verdict(verdicts)
        out.append({"claim": "MIMO control beats SISO control.", "verdict": overall, "measured": lines,
                    "criterion": "holds when MIMO's RMS tip displacement is more than %d%% below SISO's and it "
                                 "settles no later." % (100 * CHANGE_THRESHOLD)})

    # 3. MIMO control inputs ~10x smaller than SISO
    lines, verdicts = [], []
    for a, b in (("mimo_unlimited", "siso_unlimited"), ("mimo", "siso")):
        if a not in runs or b not in runs:
            continue
        ua, ub = runs[a]["actuators"], runs[b]["actuators"]
        pa, pb = max_of(ua["peak_v"]), max_of(ub["peak_v"])
        ra, rb = total_rms(ua["rms_v"]), total_rms(ub["rms_v"])
        da, db = max_of(ua["demanded_peak_v"]), max_of(ub["demanded_peak_v"])
        if pa is None or pb is None:
            continue
        lim_a, lim_b = runs[a]["voltage_limit_v"], runs[b]["voltage_limit_v"]
        q_peak, q_rms, q_dem = ratio(pb, pa), ratio(rb, ra), ratio(db, da)
        q = q_rms if q_rms is not None else q_peak
        if q is None:
            v = "not measured"
        elif q >= 5:
            v = "holds"
        elif q > 1 + CHANGE_THRESHOLD:
            v = "partly (MIMO smaller, but by %s x, not ~10 x)" % fnum(q)
        else:
            v = "does not hold"
        verdicts.append(v)
        s = ("%s against %s: %s: peak |u| %s V against %s V (SISO/MIMO = %s), RMS over channels %s V against "
             "%s V (SISO/MIMO = %s); the law demanded up to %s V against %s V (SISO/MIMO = %s)." % (
                 a, b, v, fnum(pa), fnum(pb), fnum(q_peak), fnum(ra), fnum(rb), fnum(q_rms),
                 fnum(da), fnum(db), fnum(q_dem)))
        sat_a, sat_b = ua["saturation_time_s"] or 0, ub["saturation_time_s"] or 0
        if lim_a is not None and lim_b is not None and (sat_a > 0 or sat_b > 0):
            s += (" With the +-%s V limit both commands are clipped (saturated %s s and %s s), so this pair "
                  "compares the limit more than the laws." % (fnum(lim_a), fnum(sat_a), fnum(sat_b)))
        lines.append(s)
    if not lines:
        out.append({"claim": "The MIMO control inputs are about 10 times smaller than the SISO ones.",
                    "verdict": "not measured", "measured": ["No MIMO/SISO pair with commands."]})
    else:
        out.append({"claim": "The MIMO control inputs are about 10 times smaller than the SISO ones.",
                    "verdict": verdicts[0], "measured": lines,
                    "criterion": "holds when SISO/MIMO of the RMS voltage (over all channels) is 5 or more; the "
                                 "first line (unconstrained runs if present) decides."})

    # 4. sensor at FE 6 about 10 times the one at FE 10 (open loop)
    if mo is not None and len(mo["sensors"]["rms_after_pulse_v"]) >= 2:
        names = mo["sensors"]["names"]
        v1, v2 = mo["sensors"]["rms_after_pulse_v"][names[0]], mo["sensors"]["rms_after_pulse_v"][names[1]]
        p1, p2 = mo["sensors"]["peak_v"][names[0]], mo["sensors"]["peak_v"][names[1]]
        q = ratio(v1, v2)
        v = ("not measured" if q is None else "holds" if q >= 5 else
             "partly (%s x)" % fnum(q) if q > 1 + CHANGE_THRESHOLD else "does not hold")
        out.append({"claim": "The sensor output at FE 6 is about 10 times the one at FE 10.", "verdict": v,
                    "measured": ["open loop: RMS after the pulse y1 (%s) %s V, y2 (%s) %s V, ratio %s; peaks %s V "
                                 "and %s V (ratio %s)." % (names[0], fnum(v1), names[1], fnum(v2), fnum(q),
                                                           fnum(p1), fnum(p2), fnum(ratio(p1, p2)))],
                    "criterion": "holds when the open-loop RMS ratio y1/y2 after the pulse is 5 or more."})

    # 5. actuator authority: demanded voltage and what the limit costs (the paper gives no voltages)
    lines, verdicts, done = [], [], set()

    def tip_part(m):
        ro = m.get("ratios_to_open_loop") or {}
        if not ro:
            return "had no open loop to compare with"
        return "%s (2%% settling time %s against %s open loop)" % (
            changed("the RMS tip displacement", ro.get("rms_tip")), fsec(m["tip"]["settling_time_s"]),
            fsec(mo["tip"]["settling_time_s"]) if mo else "n/a")

    def demanded(m):
        d = max_of(m["actuators"]["demanded_peak_v"])
        return d if d is not None else max_of(m["actuators"]["peak_v"])

    for lim_name in [n for n in runs if n != open_name]:
        unl_name = lim_name + "_unlimited"
        ml, mu = runs[lim_name], runs.get(unl_name)
        if lim_name.endswith("_unlimited") or mu is None or ml["voltage_limit_v"] is None:
            continue
        if not ml["actuators"]["peak_v"] or not mu["actuators"]["peak_v"]:
            continue
        done.update((lim_name, unl_name))
        L, du = ml["voltage_limit_v"], demanded(mu)
        lines.append("The unconstrained %s law (%s) demanded up to %s V and %s; with the +-%s V limit (%s) the "
                     "controller saturated for %s s of the %s s run (its law demanded up to %s V before clamping) "
                     "and %s." % ((mu["structure"] or lim_name).upper(), unl_name, fnum(du), tip_part(mu), fnum(L),
                                  lim_name, fnum(ml["actuators"]["saturation_time_s"]), fnum(ml.get("duration_s")),
                                  fnum(demanded(ml)), tip_part(ml)))
        rl = (ml.get("ratios_to_open_loop") or {}).get("rms_tip")
        ru = (mu.get("ratios_to_open_loop") or {}).get("rms_tip")
        q = ratio(du, L)
        part = ["%s: the unconstrained law asks for %s x the limit" % (lim_name, fnum(q))]
        if rl is not None:
            part.append("the limited run gains %s" % ("little or nothing (RMS change within %d%%)" % (
                100 * CHANGE_THRESHOLD) if abs(1 - rl) <= CHANGE_THRESHOLD else
                "%.1f%% in RMS" % (100 * (1 - rl))))
        if ru is not None:
            part.append("the unlimited run %.1f%%" % (100 * (1 - ru)))
        verdicts.append(", ".join(part))
    for n, m in runs.items():
        if n == open_name or n in done or not m["actuators"]["peak_v"]:
            continue
        if m["voltage_limit_v"] is None:
            lines.append("%s: the unconstrained %s law demanded up to %s V and %s." % (
                n, (m["structure"] or "").upper(), fnum(demanded(m)), tip_part(m)))
        else:
            lines.append("%s: the %s law demanded up to %s V; with the +-%s V limit the controller saturated for "
                         "%s s of the %s s run and %s." % (
                             n, (m["structure"] or "").upper(), fnum(demanded(m)), fnum(m["voltage_limit_v"]),
                             fnum(m["actuators"]["saturation_time_s"]), fnum(m.get("duration_s")), tip_part(m)))
    if lines:
        out.append({"claim": "Actuator authority (the paper gives no voltages; with its thick steel faces the shear "
                             "actuators are weak): the demanded voltage and what the limit costs.",
                    "verdict": "; ".join(verdicts) if verdicts else "measured", "measured": lines})

    # 6. quasi-sliding band after n*
    lines = []
    for n, m in runs.items():
        sl = m.get("sliding")
        if not sl or sl.get("inside") is None:
            continue
        lines.append("%s: |S| %s inside the band from period %d on (n* = %s): %.1f%% of %d periods inside, max "
                     "|S_i|/band_i = %s%s." % (
                         n, "stayed" if sl["inside"] else "did not stay", sl["check_from_period"], sl["n_star"],
                         100 * sl["fraction_inside"], sl["checked_periods"],
                         ", ".join(fnum(x) for x in sl["max_abs_S_over_band"]),
                         "" if sl["inside"] else " (first outside at period %d)" % sl["first_exit_period"]))
    if lines:
        allin = all(m["sliding"]["inside"] for m in runs.values() if m.get("sliding") and
                    m["sliding"].get("inside") is not None)
        out.append({"claim": "The quasi-sliding mode: |S_i| <= delta_zeta_i + delta_o_i after max(n*, 2) periods "
                             "(Bartoszewicz's reaching law, SPEC section 5).",
                    "verdict": "holds" if allin else "does not hold in every run", "measured": lines,
                    "criterion": "the bound assumes the commanded voltage is applied; a saturated run is outside "
                                 "the theorem and may honestly leave the band."})
    return out


# ----------------------------------------------------------------------------------------------
# Writing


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


def chan_list(d, digits=3):
    return ", ".join("%s %s" % (k, fnum(v, digits)) for k, v in d.items()) if d else "n/a"


def write_report(path, summary, plots, args_text):
    runs = summary["runs"]
    L = ["# Smart sandwich beam, MROF-DSMC: runs and measurements", "",
         "Generated by `smartbeam.report` from the runs' CSV files (beamlog) - %s." % args_text, "",
         "Disturbance pulse ends at %s s; 2%% settling on the tip envelope; tau and n* from each run's gains."
         % fnum(summary["pulse_end_s"]), ""]
    failed = [n for n, m in runs.items() if m["status"] != "ok"]
    L += ["## Runs", "", "| run | status | structure | limit [V] | duration [s] | folder |", "|---|---|---|---|---|---|"]
    for n, m in runs.items():
        st = "ok" if m["status"] == "ok" else "**FAILED**: " + "; ".join(m["problems"])
        lim = "-" if m["structure"] == "open loop" else ("none" if m["voltage_limit_v"] is None else fnum(m["voltage_limit_v"]))
        L.append("| %s | %s | %s | %s | %s | `%s` |" % (n, st, m["structure"] or "?", lim, fnum(m.get("duration_s")), m["dir"]))
    if failed:
        L += ["", "Failed runs (%s): their metrics below are what their remaining files allow; missing values "
              "are n/a." % ", ".join(failed)]
    L += ["", "## Metrics", "",
          "| run | peak tip [m] | RMS tip [m] | 2% settling [s] | RMS y after pulse [V] | peak u [V] | RMS u [V] | "
          "peak demanded [V] | saturated [s] | inside band after n* | missed / NO_COMMAND / rejected |",
          "|---|---|---|---|---|---|---|---|---|---|---|"]
    for n, m in runs.items():
        a, sl, d = m["actuators"], m.get("sliding"), m["deadlines"]
        band = "-" if not sl or sl.get("inside") is None else "%s (%.1f%%, max %s)" % (
            "yes" if sl["inside"] else "no", 100 * sl["fraction_inside"], fnum(max_of(dict(enumerate(sl["max_abs_S_over_band"])))))
        dl = "-" if m["structure"] == "open loop" else "%s / %s / %s" % (d.get("missed", "n/a"), d.get("no_command_periods", "n/a"),
                                                                        d.get("rejected", "n/a"))
        settle = m["tip"]["settling_time_s"]
        applied = " (applied, from BEAM_TRUTH)" if a["source"] and a["source"] != "BEAM_CMD" else ""
        L.append("| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |" % (
            n, fnum(m["tip"]["peak_m"]), fnum(m["tip"]["rms_m"]),
            fnum(settle) if settle is not None else ("not settled" if m["tip"]["rms_m"] is not None else "n/a"),
            chan_list(m["sensors"]["rms_after_pulse_v"]),
            chan_list(a["peak_v"]) + applied if m["structure"] != "open loop" else "-",
            chan_list(a["rms_v"]) + applied if m["structure"] != "open loop" else "-",
            chan_list(a["demanded_peak_v"]) if a["demanded_peak_v"] else "-",
            fnum(a["saturation_time_s"]) if a["saturation_time_s"] is not None else "-", band, dl))
    rr = [(n, m["ratios_to_open_loop"]) for n, m in runs.items() if m.get("ratios_to_open_loop")]
    if rr:
        L += ["", "Ratios closed loop / open loop (`%s`; below 1 = better):" % summary["open_loop_run"], "",
              "| run | peak tip | RMS tip | settling time | RMS y after pulse |", "|---|---|---|---|---|"]
        for n, r in rr:
            L.append("| %s | %s | %s | %s | %s |" % (n, fnum(r["peak_tip"]), fnum(r["rms_tip"]), fnum(r["settling_time"]),
                                                  chan_list(r["rms_sensor_after_pulse"])))
    unsettled = [n for n, m in runs.items() if m["tip"]["rms_m"] is not None and m["tip"]["settling_time_s"] is None]
    for n in unsettled:
        L += ["", "- %s: settling time null: %s." % (n, runs[n]["tip"]["settling_note"])]
    vers, seen = [], set()
    for n, m in runs.items():
        v = m.get("verification")
        if v and v.get("cases"):
            key = json.dumps(v["cases"], sort_keys=True)
            if key in seen:
                continue
            seen.add(key)
            vers.append((n, m["gains"], v))
    if vers:
        L += ["", "## Verification of the gain table (beamgen, SPEC.md section 8)", "",
              "Spectral radius of the sampled linear closed loop (sliding phase, no saturation) on each truth "
              "plant; below 1 the loop is stable on that plant, the table is deployable when every radius is "
              "below verify.max_radius.", ""]
        for n, gp, v in vers:
            L += ["Table of `%s` (`%s`): **%s** (worst %s on %s, limit %s)." % (
                n, gp, "verified, deployable" if v.get("passed") else "NOT verified: not deployable",
                fnum(v.get("worst_radius"), 4), v.get("worst_case"), fnum(v.get("max_radius"))), "",
                "| truth plant | command delay [us] | spectral radius | |", "|---|---|---|---|"]
            for c in v["cases"]:
                L.append("| %s | %s | %s | %s |" % (c.get("plant"), fnum(1e6 * (c.get("command_delay_s") or 0)),
                                                    fnum(c.get("radius"), 4),
                                                    "stable" if (c.get("radius") or 9) < 1 else "**unstable**"))
            L.append("")
    acc = summary.get("acceptance") or []
    if acc:
        L += ["## At the voltage limit and without it (acceptance of the design)", "",
              "Limited runs: settle at least %d%% sooner than open loop with a lower RMS tip, no sensor's RMS after "
              "the pulse above open loop, saturated at most %g s. Unlimited runs: settle sooner with a lower RMS "
              "tip." % (round(100 * (1 - ACCEPT_SETTLE_RATIO)), ACCEPT_SATURATED_S), ""]
        for a in acc:
            L.append("- **%s**: %s - %s" % (a["run"], "PASS" if a["passed"] else "**FAIL**", "; ".join(
                "%s %s (%s)" % (c["check"], "yes" if c["passed"] else "NO", c["measured"]) for c in a["checks"])))
        L.append("")
    tims = [(n, m) for n, m in runs.items() if (m.get("timing") or {}).get("slack_ns")]
    if tims:
        L += ["## Timing contract (SPEC.md section 8)", "",
              "Slack = deadline (the plant's latch at k tau) minus the time the command was sent; late = commands "
              "after their deadline (the plant held the previous voltages instead).", "",
              "| run | plant clock | slack median [us] | slack p1 [us] | slack min [us] | late (controller) | "
              "latched on time (plant) | latch margin median / p1 [us] (plant) | LATE / NO_COMMAND periods (plant) | "
              "echo mismatches |",
              "|---|---|---|---|---|---|---|---|---|---|"]
        for n, m in tims:
            t, d = m["timing"]["slack_ns"], m["deadlines"]
            rt = d.get("plant_clock") != "lockstep"
            cm = m["timing"].get("cmd_margin_ns")
            L.append("| %s | %s | %s | %s | %s | %s | %s | %s | %s / %s | %s |" % (
                n, d.get("plant_clock", "?"), fnum(t["median"] / 1e3) if rt else "-", fnum(t["p1"] / 1e3) if rt else "-",
                fnum(t["min"] / 1e3) if rt else "-", d.get("late", "n/a") if rt else "-",
                "%d of %d" % (cm["latched_own"], cm["periods"]) if cm else "n/a",
                "%s / %s" % (fnum(cm["median"] / 1e3), fnum(cm["p1"] / 1e3)) if cm and rt else "-",
                d.get("late_periods", "n/a"), d.get("no_command_periods", "n/a"), d.get("echo_mismatch", "n/a")))
        L += ["", "In lockstep the plant waits for each command: the controller's slack there is an estimate against "
              "a deadline nobody enforces (left out). The controller's slack is itself an estimate (from the data's "
              "arrival, without the transport's time); the plant's counts and latch margins are the measurement."]
        L.append("")
    trues = [(n, m["sliding"]["true"]) for n, m in runs.items() if m.get("sliding") and m["sliding"].get("true")]
    if trues:
        L += ["## Band check with the true S = P x (plant truth)", "",
              "The band check above uses the law's reconstructed S (from the samples); here S = P x from the "
              "plant's true state at k tau (the full plant's state projected on the retained modes).", "",
              "| run | inside band (true S) | max abs(S)/band (true) | max abs(true S - reconstructed S) |", "|---|---|---|---|"]
        for n, tr in trues:
            L.append("| %s | %s | %s | %s |" % (
                n, "-" if tr.get("inside") is None else "%s (%.1f%%)" % ("yes" if tr["inside"] else "no", 100 * tr["fraction_inside"]),
                fnum(max_of(dict(enumerate(tr["max_abs_S_over_band"])))) if tr.get("max_abs_S_over_band") else "-",
                ", ".join(fnum(v) for v in tr["max_abs_true_minus_reconstructed"]) if tr.get("max_abs_true_minus_reconstructed") else "-"))
        L.append("")
    L += ["", "## What the paper claims and what we measured", "",
          "Each verdict below is computed from the numbers of this report (criteria stated); nothing is written "
          "in advance.", ""]
    if summary.get("claims_leave_out"):
        L += ["Failed runs are left out of these comparisons: %s." % ", ".join(summary["claims_leave_out"]), ""]
    for c in summary["claims"]:
        L.append("**%s** - measured: **%s**." % (c["claim"], c["verdict"]))
        L.append("")
        for s in c["measured"]:
            L.append("- " + s)
        if c.get("criterion"):
            L.append("- Criterion: " + c["criterion"])
        L.append("")
    L += ["## Figures", ""]
    for f, title in PLOTS:
        if f in plots:
            L += ["### " + title, "", "![%s](%s)" % (title, f), ""]
    L += ["## Definitions", ""]
    for k, v in summary["definitions"].items():
        L.append("- **%s**: %s" % (k, v))
    L.append("")
    with open(path, "w") as f:
        f.write("\n".join(L))


DEFINITIONS = {
    "tip peak / RMS": "max |tip_w| and sqrt(mean tip_w^2) over every period of BEAM_TRUTH (the whole run) [m].",
    "sensor RMS after the pulse": "sqrt(mean y_i^2) over the sensor samples with t_s > pulse_end, per channel [V].",
    "settling time": "envelope e(t) = max |tip_w(t')| for t' >= t; the smallest truth time t >= pulse_end with "
                     "e(t) <= 2% of the run's own peak |tip_w| [s]; null when never reached within the run, or "
                     "reached less than settle_min_tail_s before the end of the record.",
    "actuator peak / RMS": "max |u_i| and sqrt(mean u_i^2) over the commanded periods of BEAM_CMD (held one period "
                           "each) [V].",
    "demanded peak": "max |demanded_i| of BEAM_CTRL_STATUS: the law's output before clamping [V].",
    "saturation time": "number of periods whose command carries the SATURATED flag, times tau [s].",
    "band check": "status rows in state RUNNING without SAFE/SHUTDOWN: k0 = first period of the last reaching "
                  "phase (REACHING flag or Sd != 0), else the first period; checked for k >= k0 + max(n*, 2): "
                  "inside when |S_i(k)| <= band_i(k) = delta_zeta_i + delta_o_i for every i. fraction_inside = "
                  "share of checked periods with every component inside.",
    "deadlines": "final missed, rejected, faults, dropped/duplicate samples of the status; NO_COMMAND periods "
                 "(plant held 0 V) and gaps in the periods of BEAM_TRUTH.",
    "ratios": "closed / open loop: peak tip, RMS tip, settling time, RMS sensor voltage after the pulse (by "
              "sensor name).",
}


def parse_args(argv):
    ap = argparse.ArgumentParser(prog="python3 -m smartbeam.report", description=__doc__.split("\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__.split("\n", 2)[2])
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
    summary = {"format": "smartbeam-report", "version": 1, "generator": "smartbeam.report",
               "pulse_end_s": a.pulse_end, "settle_fraction": SETTLE_FRACTION, "settle_min_tail_s": a.settle_tail,
               "open_loop_run": open_name, "definitions": DEFINITIONS, "runs": {}}
    for r in runs:
        summary["runs"][r.name] = compute_metrics(r, a.pulse_end, a.settle_tail)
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
    summary["claims"] = claims(summary, open_name)
    summary["acceptance"] = acceptance(summary, open_name)
    summary["claims_leave_out"] = [n for n, m in summary["runs"].items() if m["status"] != "ok"]
    summary = clean_json(summary)
    plots = []
    if not a.no_plots:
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
