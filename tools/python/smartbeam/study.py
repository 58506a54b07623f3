"""smartbeam.study - a design study over the geometry and the hardware of the smart beam.

usage:
  python3 -m smartbeam.study SPEC.toml --out DIR [--scheduler ADDRESS | --workers N | --serial]
                             [--max-candidates N] [--no-progress] [--beamgen PATH] [--beamloop PATH]

SPEC.toml (tools/config/study-example.toml, tools/config/study-voltage.toml; docs/study.md) names a
base beamgen configuration and the axes of the study: actuator patches (how many, their lengths in
elements, where they may start, at most how many elements in all), sensor placements, voltage
limits and any beamgen keys ([design], each a list of values). Every combination of patches that
lies inside the beam on element boundaries with no two patches overlapping is a candidate, in
every combination with the other axes. For each candidate: beamgen generates and verifies the
table on the truth set of the configuration's [verify] (an unverifiable candidate is listed with
its worst case and radius, never dropped; one beamgen refuses is listed with its message), then
beamloop runs, on the full plant at the candidate's voltage limit, the open loop, the verified
design's law, and the full-state bang-bang reference on the lowest one and two retained modes
(smartbeam.bound); the tip figures are measured on the fine grid (every sample instant).

Outputs in DIR: table.csv (one row per candidate, sorted by id, the same whatever ran it),
study.json (the spec, the counts, the timings, the best), pareto.png (settling against the voltage
limit and against the total patch length, the non-dominated candidates marked), voltage.png (when
a geometry was run at several limits), best/NN-ID.toml (the best candidates as ready beamgen
configurations, beamgen --write-config), report.md.

Engines: the default is a Dask local cluster on all cores (one single-threaded worker process per
core, no set-up); --workers N sets the count; --scheduler ADDRESS runs on an existing Dask cluster
(tcp://host:8786: its workers need this package importable and beamgen and beamloop at the same
paths or on their PATH); --serial runs in this process. A progress bar goes to stderr.

Exit status: 0 done (whatever the candidates' verdicts); 1 a bad spec, or the engine could not be
started; 2 bad command line.
"""

import argparse
import csv
import itertools
import json
import math
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

from . import bound as bound_mod
from .loop import LoopError, find_beamloop, run_loop
from .metrics import rms, tip_figures
from .version import add_version_option

try:
    import tomllib
except ImportError:  # Python < 3.11
    tomllib = None


class SpecError(ValueError):
    """A study spec that cannot be run: the message names the file and the key."""


# beamgen keys that change the law but not the plant: the open loop and the reference of a candidate
# do not depend on them (a worker computes those once per plant and limit)
LAW_ONLY_PREFIXES = ("surface.", "control.n_star", "control.rearm", "model.modes", "verify.", "disturbance.")


# ---- the spec ----

def _need(d, key, kind, where, default=None):
    if key not in d:
        if default is not None:
            return default
        raise SpecError("%s: %s: missing" % (where, key))
    v = d[key]
    if kind is float and isinstance(v, int) and not isinstance(v, bool):
        v = float(v)
    if not isinstance(v, kind):
        raise SpecError("%s: %s = %r: expected %s" % (where, key, v, kind.__name__))
    return v


def _patch_list(v, where):
    if not isinstance(v, list) or not all(isinstance(p, list) and len(p) == 2 and all(isinstance(x, int) for x in p)
                                          for p in v):
        raise SpecError("%s = %r: expected a list of [first element, length]" % (where, v))
    return [tuple(p) for p in v]


def load_spec(path):
    """The study spec (a dict, JSON-ready) from SPEC.toml, with the base configuration's text."""
    if tomllib is None:
        raise SpecError("%s: reading TOML needs Python 3.11 (tomllib)" % path)
    try:
        with open(path, "rb") as f:
            raw = tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise SpecError("%s: %s" % (path, e))
    st = raw.get("study", {})
    base = os.path.join(os.path.dirname(os.path.abspath(path)), _need(st, "base_config", str, path + ": [study]"))
    try:
        with open(base) as f:
            base_text = f.read()
        base_cfg = tomllib.loads(base_text)
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise SpecError("%s: [study] base_config: %s" % (path, e))
    beam = base_cfg.get("beam", {})
    spec = {"file": os.path.abspath(path), "title": st.get("title", os.path.basename(path)),
            "base_config": base, "base_text": base_text,
            "elements": int(beam.get("elements", 0)), "length_m": float(beam.get("length_m", 0)),
            "plant": _need(st, "plant", str, path + ": [study]", "full"),
            "duration_s": _need(st, "duration_s", float, path + ": [study]", 1.0),
            "pulse_end_s": _need(st, "pulse_end_s", float, path + ": [study]", 0.06),
            "settle_tail_s": _need(st, "settle_tail_s", float, path + ": [study]", 0.05),
            "best": _need(st, "best", int, path + ": [study]", 5),
            "sample": _need(st, "sample", int, path + ": [study]", 0),
            "seed": _need(st, "seed", int, path + ": [study]", 1)}
    if spec["elements"] < 1 or spec["length_m"] <= 0:
        raise SpecError("%s: [beam] elements and length_m are needed" % base)
    a = raw.get("actuators", {})
    spec["actuators"] = {"count": _need(a, "count", int, path + ": [actuators]"),
                         "lengths": _need(a, "lengths", list, path + ": [actuators]"),
                         "first": _need(a, "first", list, path + ": [actuators]", []),
                         "max_total_elements": _need(a, "max_total_elements", int, path + ": [actuators]", 10 ** 6)}
    s = raw.get("sensors", {})
    spec["sensors"] = [_patch_list(p, path + ": [sensors] placements") for p in
                       _need(s, "placements", list, path + ": [sensors]")]
    hw = raw.get("hardware", {})
    spec["voltage_limit_v"] = [float(v) for v in _need(hw, "voltage_limit_v", list, path + ": [hardware]")]
    spec["design"] = {k: v if isinstance(v, list) else [v] for k, v in raw.get("design", {}).items()}
    g = raw.get("goal", {})
    spec["goal"] = {"settling_ratio": g.get("settling_ratio"), "voltage_limit_v": g.get("voltage_limit_v"),
                    "max_actuator_elements": g.get("max_actuator_elements")}
    spec["compare"] = {}
    for name, c in raw.get("compare", {}).items():
        spec["compare"][name] = {"actuators": _patch_list(c.get("actuators"), "%s: [compare.%s] actuators" % (path, name)),
                                 "sensors": _patch_list(c.get("sensors"), "%s: [compare.%s] sensors" % (path, name))}
    if spec["actuators"]["count"] < 1 or not spec["actuators"]["lengths"] or not spec["sensors"]:
        raise SpecError("%s: at least one actuator patch, one length and one sensor placement are needed" % path)
    if not spec["voltage_limit_v"] or any(not (v > 0 and math.isfinite(v)) for v in spec["voltage_limit_v"]):
        raise SpecError("%s: [hardware] voltage_limit_v: a list of finite limits > 0 V" % path)
    return spec


def _elements(patches):
    """The set of elements (1-based) the patches cover."""
    return {e for f, n in patches for e in range(f, f + n)}


def _inside(patches, E):
    return all(f >= 1 and n >= 1 and f + n - 1 <= E for f, n in patches)


def _disjoint(patches):
    return sum(n for _, n in patches) == len(_elements(patches))


def actuator_placements(spec):
    """Every placement of the actuator patches: count patches of the allowed lengths, starting where
    allowed, inside the beam, ordered from the root, no two overlapping, at most max_total_elements."""
    a, E = spec["actuators"], spec["elements"]
    firsts = a["first"] or list(range(1, E + 1))
    out = []
    for lens in itertools.product(a["lengths"], repeat=a["count"]):
        if sum(lens) > a["max_total_elements"]:
            continue
        for fs in itertools.combinations(sorted(firsts), a["count"]):
            p = list(zip(fs, lens))
            if _inside(p, E) and _disjoint(p):
                out.append(p)
    return sorted(out)


def candidates(spec):
    """The study's candidates (JSON-ready dicts, ids in a fixed order), the comparison designs first;
    with [study] sample = N > 0 a seeded random subset of N of the others."""
    out = []
    keys = sorted(spec["design"])
    designs = [dict(zip(keys, vals)) for vals in itertools.product(*(spec["design"][k] for k in keys))]
    for name, c in sorted(spec["compare"].items()):
        for v in spec["voltage_limit_v"]:
            out.append({"label": name, "actuators": c["actuators"], "sensors": c["sensors"], "limit_v": v,
                        "design": {}})
    rest = []
    for sens in spec["sensors"]:
        for acts in actuator_placements(spec):
            if _elements(acts) & _elements(sens) or not _inside(sens, spec["elements"]):
                continue
            for v in spec["voltage_limit_v"]:
                for d in designs:
                    rest.append({"label": "", "actuators": acts, "sensors": sens, "limit_v": v, "design": d})
    if spec["sample"] > 0 and len(rest) > spec["sample"]:
        rest = random.Random(spec["seed"]).sample(rest, spec["sample"])
    out += rest
    for i, c in enumerate(out):
        c["id"] = "c%04d" % i
        c["actuators"] = [list(p) for p in c["actuators"]]
        c["sensors"] = [list(p) for p in c["sensors"]]
    return out


def _toml(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v) if math.isfinite(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    raise SpecError("a design value %r is not a TOML scalar or list" % (v,))


def _patches_toml(patches, prefix, el):
    return "[" + ", ".join('{name = "%s%d", from_m = %r, to_m = %r}' % (prefix, i + 1, (f - 1) * el, (f - 1 + n) * el)
                           for i, (f, n) in enumerate(patches)) + "]"


def beamgen_sets(spec, cand):
    """The --set overrides of a candidate."""
    el = spec["length_m"] / spec["elements"]
    sets = ["actuators=" + _patches_toml(cand["actuators"], "A", el), "sensors=" + _patches_toml(cand["sensors"], "S", el),
            "control.voltage_limit_v=%r" % cand["limit_v"]]
    sets += ["%s=%s" % (k, _toml(v)) for k, v in sorted(cand["design"].items())]
    return sets


def _span(patches, el):
    return " ".join("%.2f-%.2f" % ((f - 1) * el, (f - 1 + n) * el) for f, n in patches)


# ---- one candidate (runs on a worker) ----

_REFERENCE_CACHE = {}


def _tools(ctx):
    """beamgen and beamloop on this worker: the paths the client found, else the PATH's."""
    bg = ctx["beamgen"] if ctx.get("beamgen") and os.path.isfile(ctx["beamgen"]) else shutil.which("beamgen")
    bl = ctx["beamloop"] if ctx.get("beamloop") and os.path.isfile(ctx["beamloop"]) else find_beamloop()
    if not bg or not bl:
        raise RuntimeError("beamgen or beamloop not found on this worker (%s, %s)" % (bg, bl))
    return bg, bl


def _scratch():
    return "/dev/shm" if os.path.isdir("/dev/shm") and os.access("/dev/shm", os.W_OK) else None


def _row(spec, cand):
    el = spec["length_m"] / spec["elements"]
    row = {"id": cand["id"], "label": cand["label"], "actuators": _span(cand["actuators"], el),
           "actuator_elements": sum(n for _, n in cand["actuators"]), "sensors": _span(cand["sensors"], el),
           "voltage_limit_v": cand["limit_v"]}
    for k in sorted(spec["design"]):
        row["design." + k] = cand["design"].get(k)
    return row


def _ratio(a, b):
    return None if a is None or b is None or b == 0 else a / b


def _after_pulse_rms(t, y, pulse_end):
    sel = t > pulse_end
    return [rms(y[sel, i]) for i in range(y.shape[1])]


def evaluate(cand, ctx):
    """One candidate: generate, verify, simulate; its row of table.csv and its timings."""
    spec = ctx["spec"]
    row = _row(spec, cand)
    row.update(status=None, worst_radius=None, worst_case=None, message="")
    timing = {"generate_s": 0.0, "simulate_s": 0.0}
    bg, bl = _tools(ctx)
    work = tempfile.mkdtemp(prefix="study-", dir=_scratch())
    try:
        base = os.path.join(work, "base.toml")
        with open(base, "w") as f:
            f.write(spec["base_text"])
        t0 = time.perf_counter()
        cmd = [bg, "--config", base, "--out", work, "--quiet", "--allow-unverified"]
        for s in beamgen_sets(spec, cand):
            cmd += ["--set", s]
        p = subprocess.run(cmd, capture_output=True, text=True)
        timing["generate_s"] = time.perf_counter() - t0
        if p.returncode != 0:
            row["status"] = "not generated" if p.returncode == 1 else "generator failed"
            row["message"] = " ".join(x.replace("beamgen: error: ", "") for x in p.stderr.strip().splitlines()
                                      if "nothing written" not in x)[:300].replace(base + ": ", "")
            return row, timing
        with open(os.path.join(work, "gains.json")) as f:
            gj = json.load(f)
        ver, nmodes = gj["verification"], gj["dims"]["n"] // 2
        row["worst_radius"], row["worst_case"] = ver.get("worst_radius"), ver.get("worst_case")
        verified = bool(ver.get("passed") and ver.get("deployable"))
        row["status"] = "verified" if verified else "unverifiable"
        model = os.path.join(work, "model.json")
        t0 = time.perf_counter()
        key = reference_key(spec, cand)
        runs = {} if key in _REFERENCE_CACHE else dict(bound_mod.reference_runs(nmodes))
        if verified:
            runs["mrof"] = "mrof"
        res = run_loop(model, runs=runs, plant=spec["plant"], duration=spec["duration_s"], limit=cand["limit_v"],
                       beamloop=bl) if runs else None
        timing["simulate_s"] = time.perf_counter() - t0
        pe, tail = spec["pulse_end_s"], spec["settle_tail_s"]
        if key not in _REFERENCE_CACHE:
            figs = {n: tip_figures(res.t, r["tip_w"], pe, tail) for n, r in res.runs.items() if n != "mrof"}
            o = figs.pop("open")
            refs = {n: dict(f, rms_tip_ratio=_ratio(f["rms_m"], o["rms_m"]),
                            settling_ratio=_ratio(f["settling_time_s"], o["settling_time_s"])) for n, f in figs.items()}
            _REFERENCE_CACHE[key] = {"open": o, "open_y_rms": _after_pulse_rms(res.t, res.runs["open"]["y"], pe),
                                     "refs": refs}
        ref = _REFERENCE_CACHE[key]
        o = ref["open"]
        row.update(open_settling_s=o["settling_time_s"], open_rms_m=o["rms_m"])
        rr = min(((v["rms_tip_ratio"], n) for n, v in ref["refs"].items() if v["rms_tip_ratio"] is not None),
                 default=(None, None))
        sr = min(((v["settling_ratio"], n) for n, v in ref["refs"].items() if v["settling_ratio"] is not None),
                 default=(None, None))
        row.update(ref_rms_ratio=rr[0], ref_rms_from=rr[1], ref_settling_ratio=sr[0], ref_settling_from=sr[1])
        if verified:
            r = res.runs["mrof"]
            f = tip_figures(res.t, r["tip_w"], pe, tail)
            ys = _after_pulse_rms(res.t, r["y"], pe)
            lr = res.summary["runs"]["mrof"]
            row.update(settling_ratio=_ratio(f["settling_time_s"], o["settling_time_s"]),
                       rms_ratio=_ratio(f["rms_m"], o["rms_m"]), settling_s=f["settling_time_s"],
                       sensor_rms_ratio_max=max((_ratio(a, b) for a, b in zip(ys, ref["open_y_rms"])
                                                 if _ratio(a, b) is not None), default=None),
                       saturated_s=lr["saturated_commands"] * res.summary["tau_s"], peak_demand_v=lr["peak_demand_v"])
            row["realised_settling"] = bound_mod.realised_fraction(row["settling_ratio"], sr[0])
            row["realised_rms"] = bound_mod.realised_fraction(row["rms_ratio"], rr[0])
        return row, timing
    except (LoopError, OSError, ValueError, KeyError) as e:
        row["status"], row["message"] = "failed", str(e)[:300]
        return row, timing
    finally:
        shutil.rmtree(work, ignore_errors=True)


COLUMNS = ["id", "label", "status", "actuators", "actuator_elements", "sensors", "voltage_limit_v", "worst_radius",
           "worst_case", "settling_ratio", "rms_ratio", "settling_s", "sensor_rms_ratio_max", "saturated_s",
           "peak_demand_v", "open_settling_s", "open_rms_m", "ref_settling_ratio", "ref_settling_from", "ref_rms_ratio",
           "ref_rms_from", "realised_settling", "realised_rms", "meets_goal", "message"]


def meets_goal(row, goal):
    if row.get("status") != "verified" or row.get("settling_ratio") is None or goal.get("settling_ratio") is None:
        return False
    if goal.get("voltage_limit_v") is not None and row["voltage_limit_v"] > goal["voltage_limit_v"]:
        return False
    if goal.get("max_actuator_elements") is not None and row["actuator_elements"] > goal["max_actuator_elements"]:
        return False
    return row["settling_ratio"] <= goal["settling_ratio"]


# ---- engines ----

class Progress:
    """A text progress bar on stderr (a line per 10 % when stderr is not a terminal)."""

    def __init__(self, total, enabled=True):
        self.total, self.done, self.t0, self.enabled = total, 0, time.perf_counter(), enabled
        self.tty, self.last_decile = sys.stderr.isatty(), -1

    def step(self, n=1):
        self.done += n
        if not self.enabled:
            return
        el = time.perf_counter() - self.t0
        rate = self.done / el if el > 0 else 0.0
        frac = self.done / self.total if self.total else 1.0
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        line = "study: [%s] %d/%d candidates, %.0f s, %.1f per s" % (bar, self.done, self.total, el, rate)
        if self.tty:
            sys.stderr.write("\r" + line + ("\n" if self.done == self.total else ""))
            sys.stderr.flush()
        elif int(10 * frac) > self.last_decile or self.done == self.total:
            self.last_decile = int(10 * frac)
            sys.stderr.write(line + "\n")


def run_serial(cands, ctx, progress):
    out = []
    for c in cands:
        out.append(evaluate(c, ctx))
        progress.step()
    return out


def reference_key(spec, cand):
    """What a candidate's open loop and bound depend on: the plant (geometry and the keys that change
    it) and the limit, not the law's design keys (LAW_ONLY_PREFIXES)."""
    return json.dumps([cand["actuators"], cand["sensors"], cand["limit_v"], spec["plant"], spec["duration_s"],
                       {k: v for k, v in cand["design"].items() if not k.startswith(LAW_ONLY_PREFIXES)}])


def evaluate_group(cands, ctx):
    """Candidates that share a plant and a limit, on one worker (their open loop and bound once)."""
    return [evaluate(c, ctx) for c in cands]


def run_dask(cands, ctx, progress, scheduler=None, workers=None):
    """The candidates on a Dask cluster: an existing one (scheduler ADDRESS) or a local one of
    `workers` single-threaded processes (default: every core)."""
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError as e:
        raise RuntimeError("Dask distributed is not importable (%s): run with the project's .venv (tools/install_deps.sh "
                           "installs it, pinned in tools/python/requirements-venv.txt) or with --serial" % e)
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        n = workers or os.cpu_count() or 1
        # on this host only (the loopback), any free ports: no set-up, nothing reachable from elsewhere
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                               scheduler_port=0, dashboard_address="127.0.0.1:0", silence_logs=40)
        client = Client(cluster)
    try:
        progress.t0 = t0 = time.perf_counter()  # the cluster's start-up is not the candidates' time
        # one task per plant and limit: its design variants share the open loop and the bound
        groups = {}
        for i, c in enumerate(cands):
            groups.setdefault(reference_key(ctx["spec"], c), []).append(i)
        idx = list(groups.values())
        futs = client.map(evaluate_group, [[cands[i] for i in g] for g in idx], ctx=ctx, pure=False)
        where = {f.key: g for f, g in zip(futs, idx)}
        out = [None] * len(cands)
        for fut in as_completed(futs):
            for i, res in zip(where[fut.key], fut.result()):
                out[i] = res
            progress.step(len(where[fut.key]))
        return out, {"engine": "dask", "scheduler": scheduler or "local", "workers": len(client.scheduler_info()["workers"]),
                     "compute_s": time.perf_counter() - t0}
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# ---- outputs ----

def _fmt(v):
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def write_table(path, rows, spec):
    cols = COLUMNS[:7] + ["design." + k for k in sorted(spec["design"])] + COLUMNS[7:]
    with open(path, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(cols)
        for r in rows:
            w.writerow([_fmt(r.get(c)) for c in cols])


def pareto(rows):
    """The verified candidates not dominated in (settling ratio, voltage limit, actuator elements)."""
    pts = [r for r in rows if r.get("status") == "verified" and r.get("settling_ratio") is not None]
    keyf = lambda r: (r["settling_ratio"], r["voltage_limit_v"], r["actuator_elements"])  # noqa: E731
    front = []
    for r in pts:
        a = keyf(r)
        if not any(all(x <= y for x, y in zip(keyf(q), a)) and keyf(q) != a for q in pts):
            front.append(r)
    return sorted(front, key=keyf)


def plot_pareto(path, rows, front, spec):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ok = [r for r in rows if r.get("status") == "verified" and r.get("settling_ratio") is not None]
    fig, axs = plt.subplots(1, 2, figsize=(11, 4.5))
    ids = {r["id"] for r in front}
    goal = spec["goal"].get("settling_ratio")
    for ax, key, label in ((axs[0], "voltage_limit_v", "voltage limit [V]"),
                           (axs[1], "actuator_elements", "actuator patch in all [elements]")):
        x = np.array([r[key] for r in ok], dtype=float)
        y = np.array([r["settling_ratio"] for r in ok])
        jit = (np.arange(len(ok)) % 7 - 3) * (0.02 if key == "actuator_elements" else 0.0)
        ax.scatter(x + jit, y, s=12, c="0.6", label="verified candidates")
        refs = [(r[key], r["ref_settling_ratio"]) for r in ok if r.get("ref_settling_ratio") is not None]
        if refs:
            ax.scatter([a for a, _ in refs], [b for _, b in refs], s=14, marker="_", c="tab:green",
                       label="bang-bang reference (the bound)")
        f = [r for r in ok if r["id"] in ids]
        ax.scatter([r[key] for r in f], [r["settling_ratio"] for r in f], s=40, facecolors="none", edgecolors="tab:red",
                   label="Pareto front (settling, voltage, patch length)")
        for r in ok:
            if r["label"]:
                ax.scatter([r[key]], [r["settling_ratio"]], s=60, marker="*", c="tab:blue")
                ax.annotate(r["label"], (r[key], r["settling_ratio"]), fontsize=7, xytext=(4, 4),
                            textcoords="offset points")
        if goal is not None:
            ax.axhline(goal, color="tab:red", ls=":", lw=0.8, label="goal %.2f" % goal)
        ax.set_xlabel(label)
        ax.set_ylabel("2 % settling / open loop (fine grid)")
        ax.grid(alpha=0.3)
    axs[0].legend(fontsize=7, loc="upper right")
    fig.suptitle(spec["title"], fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def voltage_curves(rows, spec):
    """{(label or geometry, design): [(limit, settling ratio, reference settling ratio)]} for the
    geometries run at several limits."""
    groups = {}
    for r in rows:
        if r.get("status") != "verified":
            continue
        k = (r["label"] or "%s / %s" % (r["actuators"], r["sensors"]),
             json.dumps({c: r.get(c) for c in r if c.startswith("design.")}, sort_keys=True))
        groups.setdefault(k, []).append((r["voltage_limit_v"], r.get("settling_ratio"), r.get("ref_settling_ratio")))
    return {k: sorted(v) for k, v in groups.items() if len(v) > 1}


def plot_voltage(path, curves, spec, labels=()):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(8, 5))
    # the comparison designs, then the geometries that settle soonest: at most six curves
    order = sorted(curves.items(), key=lambda kv: (not kv[0][0] in labels,
                                                    min((p[1] for p in kv[1] if p[1] is not None), default=9)))
    for (name, design), pts in order[:6]:
        d = ", ".join("%s %s" % (k[7:], _f(v)) for k, v in sorted(json.loads(design).items()) if v is not None)
        name = "%s (%s)" % (name, d) if d else name
        v = [p[0] for p in pts]
        line, = ax.plot(v, [p[1] for p in pts], "o-", ms=4, label="%s: the law" % name)
        ax.plot(v, [p[2] for p in pts], "s--", ms=3, color=line.get_color(), alpha=0.6,
                label="%s: bang-bang reference" % name)
    ax.set_xlabel("voltage limit [V]")
    ax.set_ylabel("2 % settling / open loop (fine grid)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6)
    ax.set_title(spec["title"], fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_best(out, best, spec, ctx, folder="best", numbered=True):
    """FOLDER/NN-ID.toml (or ID.toml): each a ready beamgen configuration (beamgen --write-config),
    and the row's verification radii."""
    d = os.path.join(out, folder)
    os.makedirs(d, exist_ok=True)
    written = []
    bg, _ = _tools(ctx)
    with tempfile.TemporaryDirectory(dir=_scratch()) as work:
        base = os.path.join(work, "base.toml")
        with open(base, "w") as f:
            f.write(spec["base_text"])
        for i, (row, cand) in enumerate(best):
            path = os.path.join(d, ("%02d-%s.toml" % (i + 1, row["id"])) if numbered else row["id"] + ".toml")
            cmd = [bg, "--config", base, "--out", os.path.join(work, row["id"]), "--quiet", "--write-config", path]
            for s in beamgen_sets(spec, cand):
                cmd += ["--set", s]
            if subprocess.run(cmd, capture_output=True).returncode == 0:
                written.append(os.path.relpath(path, out))
                with open(os.path.join(work, row["id"], "gains.json")) as f:
                    row["verification_cases"] = [{"case": c.get("name"), "plant": c.get("plant"),
                                                  "radius": c.get("radius")}
                                                 for c in json.load(f)["verification"].get("cases", [])]
    return written


def _f(x, d=3):
    return "n/a" if x is None else ("%.*g" % (d, x) if isinstance(x, float) else str(x))


def _pct(x):
    return "n/a" if x is None else "%.0f %%" % (100 * x)


def write_report(path, spec, rows, front, best, configs, meta, has_voltage):
    n = len(rows)
    by = {}
    for r in rows:
        by.setdefault(r["status"], []).append(r)
    L = ["# Design study: %s" % spec["title"], "",
         "Spec `%s`, base configuration `%s`. %d candidates: %s. Each candidate generated and verified by beamgen on "
         "its configuration's truth set, then (verified ones) run at its voltage limit on the %s plant for %s s "
         "(beamloop: the law and the plant in one process, exact ZOH), with the open loop and the full-state "
         "bang-bang reference (the lowest one and two retained modes, the better per metric); tip metrics on the "
         "fine grid. Engine: %s; %.1f s wall (%.1f s of it the engine's start-up), %.1f candidates per s, %.2f per s "
         "per worker."
         % (os.path.basename(spec["file"]), os.path.basename(spec["base_config"]), n,
            ", ".join("%d %s" % (len(v), k) for k, v in sorted(by.items())), spec["plant"], _f(spec["duration_s"]),
            meta["engine"] if meta["engine"] == "serial" else "Dask (%s, %d workers)" % (meta["scheduler"], meta["workers"]),
            meta["wall_s"], meta["startup_s"], meta["rate"], meta["per_worker_rate"]), ""]
    g = spec["goal"]
    if g.get("settling_ratio") is not None:
        won = [r for r in rows if r.get("meets_goal")]
        cond = ["settling <= %s of its open loop on the fine grid" % _f(g["settling_ratio"])]
        if g.get("voltage_limit_v") is not None:
            cond.append("at most +-%s V" % _f(g["voltage_limit_v"]))
        if g.get("max_actuator_elements") is not None:
            cond.append("at most %d elements of actuator patch in all" % g["max_actuator_elements"])
        cond.append("verified")
        ok_rows = [r for r in rows if r.get("status") == "verified" and r.get("settling_ratio") is not None]
        top = min(ok_rows, key=lambda r: r["settling_ratio"]) if ok_rows else None
        L += ["## The goal", "", "Goal: %s." % ", ".join(cond), ""]
        if won:
            b = min(won, key=lambda r: r["settling_ratio"])
            L.append("**Reached** by %d candidate(s); the best, %s (actuators %s m, sensors %s m, +-%s V): settling %s of "
                     "its open loop (the bound there: %s), RMS tip %s, worst spectral radius %s on %s." % (
                         len(won), b["id"], b["actuators"], b["sensors"], _f(b["voltage_limit_v"]),
                         _f(b["settling_ratio"]), _f(b["ref_settling_ratio"]), _f(b["rms_ratio"]),
                         _f(b["worst_radius"], 4), b["worst_case"]))
        else:
            L.append("**Not reached.** The best verified candidate%s settles at %s of its open loop; the bang-bang "
                     "reference of the same geometry and limit at %s: %s." % (
                         " (%s)" % top["id"] if top else "", _f(top["settling_ratio"]) if top else "n/a",
                         _f(top["ref_settling_ratio"]) if top else "n/a",
                         "the structure allows no more at this limit" if top and top["ref_settling_ratio"] and
                         top["ref_settling_ratio"] > g["settling_ratio"] else "the law realises too little of what the "
                         "structure allows (see the realised fractions)"))
        L.append("")
    cmp_rows = [r for r in rows if r["label"]]
    top_cases = best[0][0].get("verification_cases") if best else None
    hdr = ("| id | actuators [m] | sensors [m] | limit [V] | design | verified (worst radius) | settling / open | "
           "RMS tip / open | bound: settling / open | realised, settling | realised, RMS | saturated [s] | peak demand [V] |")
    sep = "|" + "---|" * 13

    def line(r):
        design = ", ".join("%s %s" % (k[7:], _f(v)) for k, v in sorted(r.items()) if k.startswith("design.")
                           and v is not None) or "base"
        return "| %s%s | %s | %s | %s | %s | %s (%s) | %s | %s | %s | %s | %s | %s | %s |" % (
            r["id"], " (%s)" % r["label"] if r["label"] else "", r["actuators"], r["sensors"], _f(r["voltage_limit_v"]),
            design,
            r["status"], _f(r["worst_radius"], 4), _f(r.get("settling_ratio")), _f(r.get("rms_ratio")),
            _f(r.get("ref_settling_ratio")), _pct(r.get("realised_settling")), _pct(r.get("realised_rms")),
            _f(r.get("saturated_s")), _f(r.get("peak_demand_v"), 5))
    bc = [c for c in configs if c.startswith("best")]
    L += ["## The best candidates", "", "%s Ready configurations: %s (the Pareto front's in `pareto/`)." % (
        "Those that meet the goal, by settling." if any(r.get("meets_goal") for r, _ in best) else "By settling.",
        ", ".join("`%s`" % c for c in bc) or "none"), "", hdr, sep] + [line(r) for r, _ in best]
    if cmp_rows:
        L += ["", "For comparison:", "", hdr, sep] + [line(r) for r in cmp_rows]
    if top_cases:
        L += ["", "The best candidate's verification (beamgen, every truth plant of its [verify]):", "",
              "| truth plant | spectral radius |", "|---|---|"] + [
            "| %s | %s |" % (c["plant"] or c["case"], _f(c["radius"], 4)) for c in top_cases]
    L += ["", "## The Pareto front (settling against the voltage limit and the total patch length)", "",
          "![Pareto front](pareto.png)", "", hdr, sep] + [line(r) for r in front[:20]]
    if has_voltage:
        L += ["", "## Settling against the voltage limit", "", "![settling against voltage](voltage.png)"]
    bad = [r for r in rows if r["status"] != "verified"]
    if bad:
        L += ["", "## Candidates not verified (%d)" % len(bad), "",
              "Listed in table.csv with their status, worst case and radius (or beamgen's message); the first 15:", "",
              "| id | actuators [m] | sensors [m] | status | worst case | radius | message |", "|---|---|---|---|---|---|---|"]
        L += ["| %s | %s | %s | %s | %s | %s | %s |" % (r["id"], r["actuators"], r["sensors"], r["status"],
                                                      r["worst_case"] or "", _f(r["worst_radius"], 4),
                                                      r["message"][:120]) for r in bad[:15]]
    L += ["", "Columns of table.csv: docs/study.md. The bound is a greedy full-state reference, not a proof of "
          "optimality: a candidate's law may beat it on one metric (a realised fraction above 100 %)."]
    with open(path, "w") as f:
        f.write("\n".join(L) + "\n")


def run_study(spec_path, out, scheduler=None, workers=None, serial=False, max_candidates=None, progress=True,
              beamgen=None, beamloop=None):
    """The whole study: candidates, engine, outputs. Returns (rows, meta)."""
    spec = load_spec(spec_path)
    cands = candidates(spec)
    if max_candidates:
        cands = cands[:max_candidates]
    here = os.path.dirname(os.path.abspath(__file__))
    bg = beamgen or os.environ.get("SMARTBEAM_BEAMGEN") or (
        os.path.join(os.path.dirname(os.path.dirname(here)), "bin", "beamgen")
        if os.path.isfile(os.path.join(os.path.dirname(os.path.dirname(here)), "bin", "beamgen")) else shutil.which("beamgen"))
    ctx = {"spec": spec, "beamgen": bg, "beamloop": find_beamloop(beamloop)}
    _tools(ctx)
    os.makedirs(out, exist_ok=True)
    prog = Progress(len(cands), progress)
    t0 = time.perf_counter()
    if serial:
        results, meta = run_serial(cands, ctx, prog), {"engine": "serial", "scheduler": None, "workers": 1}
        meta["compute_s"] = time.perf_counter() - t0
    else:
        results, meta = run_dask(cands, ctx, prog, scheduler, workers)
    meta["wall_s"] = time.perf_counter() - t0
    meta["startup_s"] = meta["wall_s"] - meta["compute_s"]
    rows = [r for r, _ in results]
    for r in rows:
        r["meets_goal"] = meets_goal(r, spec["goal"])
    busy = sum(t["generate_s"] + t["simulate_s"] for _, t in results)
    meta.update(candidates=len(rows), generate_s=sum(t["generate_s"] for _, t in results),
                simulate_s=sum(t["simulate_s"] for _, t in results), busy_s=busy,
                rate=len(rows) / meta["compute_s"] if meta["compute_s"] else 0.0,
                per_worker_rate=len(rows) / meta["compute_s"] / meta["workers"] if meta["compute_s"] else 0.0)
    write_table(os.path.join(out, "table.csv"), rows, spec)
    front = pareto(rows)
    ok = sorted([(r, c) for r, c in zip(rows, cands) if r["status"] == "verified" and r.get("settling_ratio") is not None],
                key=lambda rc: (rc[0]["settling_ratio"], rc[0]["voltage_limit_v"], rc[0]["actuator_elements"], rc[0]["id"]))
    # the best: those that meet the goal when some do (the goal fixes the voltage and patch length they
    # may use), else every verified one, by settling; the Pareto front's get ready configurations too
    won = [rc for rc in ok if rc[0]["meets_goal"]]
    best = (won or ok)[:spec["best"]]
    configs = write_best(out, best, spec, ctx)
    ids = {r["id"] for r in front}
    configs += write_best(out, [rc for rc in ok if rc[0]["id"] in ids], spec, ctx, "pareto", numbered=False)
    if any(r["status"] == "verified" for r in rows):
        plot_pareto(os.path.join(out, "pareto.png"), rows, front, spec)
    curves = voltage_curves(rows, spec)
    if curves:
        plot_voltage(os.path.join(out, "voltage.png"), curves, spec, {r["label"] for r in rows if r["label"]})
    write_report(os.path.join(out, "report.md"), spec, rows, front, best, configs, meta, bool(curves))
    summary = {"format": "smartbeam-study", "version": 1, "spec": {k: v for k, v in spec.items() if k != "base_text"},
               "meta": meta, "counts": {s: sum(r["status"] == s for r in rows) for s in sorted({r["status"] for r in rows})},
               "goal_reached": any(r["meets_goal"] for r in rows), "best": [r for r, _ in best],
               "pareto": [r["id"] for r in front], "voltage_curves": [{"name": k[0], "design": k[1], "points": v}
                                                                      for k, v in sorted(curves.items())],
               "configs": configs}
    with open(os.path.join(out, "study.json"), "w") as f:
        json.dump(summary, f, indent=1, allow_nan=False, default=lambda x: None)
    return rows, meta


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python3 -m smartbeam.study", description=__doc__.split("\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__.split("\n", 2)[2])
    add_version_option(ap, "smartbeam.study")
    ap.add_argument("spec", help="the study spec (TOML)")
    ap.add_argument("--out", required=True, metavar="DIR", help="output folder (created)")
    eng = ap.add_mutually_exclusive_group()
    eng.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler (tcp://host:8786)")
    eng.add_argument("--serial", action="store_true", help="run the candidates in this process, one after the other")
    ap.add_argument("--workers", type=int, metavar="N", help="worker processes of the local cluster (default: every core)")
    ap.add_argument("--max-candidates", type=int, metavar="N", help="only the first N candidates")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--beamgen", metavar="PATH", help="the beamgen program (default: the build's or the PATH's)")
    ap.add_argument("--beamloop", metavar="PATH", help="the beamloop program (default: the build's or the PATH's)")
    a = ap.parse_args(sys.argv[1:] if argv is None else argv)
    if a.workers is not None and (a.workers < 1 or a.scheduler):
        ap.error("--workers N: N >= 1, for the local cluster only")
    try:
        rows, meta = run_study(a.spec, a.out, a.scheduler, a.workers, a.serial, a.max_candidates, not a.no_progress,
                               a.beamgen, a.beamloop)
    except (SpecError, RuntimeError, OSError) as e:
        sys.stderr.write("study: error: %s\n" % e)
        return 1
    won = sum(bool(r["meets_goal"]) for r in rows)
    sys.stderr.write("study: %d candidates in %.1f s (%s, %d workers: %.2f per s per worker after a start-up of %.1f s); "
                     "%d verified; goal met by %d; wrote %s\n" % (len(rows), meta["wall_s"], meta["engine"], meta["workers"],
                                            meta["per_worker_rate"], meta["startup_s"],
                                            sum(r["status"] == "verified" for r in rows), won,
                                            os.path.join(a.out, "report.md")))
    return 0


if __name__ == "__main__":
    sys.exit(main())
