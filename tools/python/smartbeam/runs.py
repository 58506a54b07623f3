"""Reading a run folder: the CSV files beamlog writes (one per LCM channel), found by name or by
header, the repeats of a period dropped, and the run's gains.json and model.json (beside it, in its
parent, or given), read leniently: a file that cannot be read is reported missing, not fatal."""

import json
import os

import numpy as np

from .flags import FLAG_SATURATED, TRUTH_STOPPED
from .metrics import flagged_periods
from .progress import log


FILES = {  # key: (standard file names, header prefix that identifies the type)
    "truth": (["BEAM_TRUTH.csv"], "log_utime,period,t_s,tip_w_m"),
    "tip": (["BEAM_TRUTH_tip.csv"], "log_utime,period,tip_sample,t_s,tip_w_m"),
    "sensors": (["BEAM_SENSORS.csv", "BEAM_SAMPLES.csv"], None),
    "cmd": (["BEAM_CMD.csv"], "log_utime,utime,period,answers,flags"),
    "status": (["BEAM_CTRL_STATUS.csv"], "log_utime,period,state,flags"),
}


SENSOR_HEADERS = ("log_utime,period,sample,t_s", "log_utime,sample,t_s")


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
        self.tip = None  # the truth's tip at every sample instant (BEAM_TRUTH_tip.csv), when the log has it
        self.plant = None  # run.json beside the CSVs (tools/run_one.sh): the plant's options, or None
        self.model_path = None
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

    def tip_series(self):
        """(t, tip_w) on the finest grid the log has: every sample instant, else every period; None."""
        if self.tip is not None and self.tip.n > 1:
            return self.tip["t_s"], self.tip["tip_w_m"]
        if self.truth is not None:
            return self.truth["t_s"], self.truth["tip_w_m"]
        return None


def is_open_name(name):
    return "open" in name.lower()


def read_run(name, folder, open_loop=None, gains=None, n_star=None):
    """A run folder read as the report reads it (a Run: truth, sensors, cmd, status as Tables,
    gains, tau, names, problems). open_loop: whether it is the reference open loop (None: when
    "open" is in its name); gains: a gains.json for a run that has none beside it."""
    is_open = is_open_name(name) if open_loop is None else open_loop
    return load_run(name, folder, name if is_open else None, load_json(gains) if gains else None, gains, n_star)


def load_run(name, folder, open_name, global_gains, global_gains_path, n_star_override):
    run = Run(name, folder)
    run.is_open = name == open_name
    folders = [folder, os.path.join(folder, "csv")]
    if not os.path.isdir(folder):
        run.problems.append("run folder %s does not exist" % folder)
    expected = ("truth", "sensors") if run.is_open else ("truth", "sensors", "cmd", "status")
    for key in ("truth", "tip", "sensors", "cmd", "status"):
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
        elif key == "tip":
            idx = unique_last(tab["tip_sample"])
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
        run.model_path = mp if run.model is not None else None
    for d in folders:  # how the plant ran (tools/run_one.sh writes it beside the CSVs)
        pj = load_json(os.path.join(d, "run.json")) if os.path.isfile(os.path.join(d, "run.json")) else None
        if isinstance(pj, dict) and pj.get("format") == "smartbeam-run":
            run.plant = pj
            break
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
