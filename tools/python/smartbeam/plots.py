"""The report's figures (matplotlib): control inputs, sensor outputs, sliding functions with the
band, |S|/band, tip displacement with its envelope, and a zoom on the first 0.2 s.

Each plot_* function returns its matplotlib Figure (made with pyplot, so that Jupyter shows it
inline and plt.show() shows it in a window) and writes it to its first argument, path, when that
is not None. The module never chooses a backend: the report's command does (Agg), a notebook or a
script uses its own. figures(runs) makes them all for runs read with smartbeam.runs.read_run.

    from smartbeam import plots, runs
    r = [runs.read_run("open_loop", "out/x/open_loop/csv"), runs.read_run("mimo", "out/x/mimo/csv")]
    figs = plots.figures(r)                   # {"tip_displacement.png": Figure, ...}
    figs["tip_displacement.png"]              # shown inline in Jupyter
    plots.figures(r, outdir="out/x/figs")     # the same, each also written there as PNG
"""

import os

import numpy as np

from .metrics import SETTLE_FRACTION, envelope, sliding_from_samples
from .progress import log


PLOTS = [
    ("control_inputs.png", "Control inputs u1, u2 (paper Fig. 2): SISO against MIMO"),
    ("sensor_outputs.png", "Sensor outputs y1, y2 (paper Fig. 3): open loop against SISO and MIMO"),
    ("sliding_functions.png", "Sliding functions S1, S2 with the quasi-sliding band (paper Fig. 4)"),
    ("sliding_ratio.png", "|S_i| / band_i on a log scale (inside the band below 1)"),
    ("tip_displacement.png", "Tip displacement and its envelope (log scale)"),
    ("zoom_first_0.2s.png", "The first 0.2 s: tip displacement, control input u1 and sensor output y1"),
]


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
    """The figure, written to path first when there is one."""
    if path is not None:
        fig.savefig(path, dpi=dpi)
        log("wrote plot %s" % path)
    return fig


def _panels(names, groups, pulse_end):
    """A figure of one row per channel name and one column per group of runs, the disturbance
    pulse shaded in each panel: (fig, [(ax, row, name, group name, its runs), ...]), column by column."""
    import matplotlib.pyplot as plt  # imported where it is used: importing smartbeam needs no matplotlib
    fig, axes = plt.subplots(len(names), len(groups), figsize=(max(6.5 * len(groups), 10), 3.2 * len(names)), squeeze=False)
    panels = []
    for j, (gname, rs) in enumerate(groups):
        for i, name in enumerate(names):
            _pulse(axes[i][j], pulse_end)
            panels.append((axes[i][j], i, name, gname, rs))
    return fig, panels


def _time_axes(ax, title, ylabel, legend):
    """Title, time axis, y label, grid and (when something was drawn) the legend of a time plot."""
    ax.set_title(title)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.4)
    if legend:
        ax.legend(fontsize=8, loc="upper right")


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


def _label(r, extra=""):
    """A run's legend label: its name, its limit (closed loop), extra, and [failed run] when it failed."""
    f = " [failed run]" if r.failed else ""
    if r.is_open:
        return r.name + extra + f
    return r.name + (" (±%g V)" % r.limit if r.limit else " (no limit)") + extra + f


def _run_sets(runs):
    """(good, closed, opens, groups): the runs with any data, its closed and open loops, and the
    closed loops grouped by the actuator limit (one column each in the panel figures)."""
    good = [r for r in runs if r.truth is not None or r.sensors is not None or r.cmd is not None]
    closed = [r for r in good if not r.is_open]
    opens = [r for r in good if r.is_open]
    groups = [("with the actuator limit", [r for r in closed if not is_unlimited(r)]),
              ("without actuator limit", [r for r in closed if is_unlimited(r)])]
    groups = [g for g in groups if g[1]] or [("closed loop", [])]
    return good, closed, opens, groups


def plot_control_inputs(path, closed, groups, acts, order, pulse_end, dpi):
    """Figure 1: the control inputs, one row per actuator and one column per group of runs."""
    fig, panels = _panels(acts, groups, pulse_end)
    for ax, i, a, gname, rs in panels:
        drawn = False
        for r in rs:
            if r.cmd is None or a not in r.act_names:
                continue
            k = r.act_names.index(a)
            t = r.cmd["period"] * r.tau
            ax.step(t, r.cmd.indexed("u")[:, k], where="post", lw=0.8, color=color_of(r.name, order), label=_label(r))
            drawn = True
        lims = sorted({r.limit for r in rs if r.limit})
        for L in lims:
            ax.axhline(L, color="red", ls="--", lw=0.7)
            ax.axhline(-L, color="red", ls="--", lw=0.7, label="limit ±%g V" % L)
        if not drawn:
            _no_data(ax, "no closed-loop run drives %s" % a)
        _time_axes(ax, "u%d (actuator %s), %s" % (i + 1, a, gname), "u%d [V]" % (i + 1), drawn)
    fig.suptitle("Control inputs (commanded actuator voltage, held over each period); grey: disturbance pulse")
    fig.tight_layout()
    return _finish(fig, path, dpi)


def plot_sensor_outputs(path, opens, groups, sens, order, pulse_end, dpi):
    """Figure 2: the sensor outputs, one row per sensor and one column per group of runs, the open
    loop in every column."""
    fig, panels = _panels(sens, groups, pulse_end)
    for ax, i, s, gname, rs in panels:
        drawn = False
        for r in opens + rs:
            if r.sensors is None or s not in r.sens_names:
                continue
            k = r.sens_names.index(s)
            ax.plot(r.sensors["t_s"], r.sensors.indexed("y")[:, k], lw=0.7, color=color_of(r.name, order),
                    label=_label(r), alpha=0.9 if not r.is_open else 0.7)
            drawn = True
        if not drawn:
            _no_data(ax)
        _time_axes(ax, "y%d (sensor %s): open loop and closed loop %s" % (i + 1, s, gname), "y%d [V]" % (i + 1), drawn)
    fig.suptitle("Sensor outputs (conditioned sensor volts); grey: disturbance pulse")
    fig.tight_layout()
    return _finish(fig, path, dpi)


def _surface_components(with_status):
    """The number of columns of the sliding figures: the most surface components of any run (2 if none)."""
    return max([r.status.indexed("S").shape[1] for r in with_status] or [2])


def _open_loop_surface(r, opens, S):
    """The open loop seen through run r's surface (S_y of its gains, u = 0): (t, S) or None."""
    g = r.gains or {}
    if opens and opens[0].sensors is not None and g.get("S_y") is not None and r.sens_names \
            and all(n in opens[0].sens_names for n in r.sens_names) and g.get("N"):
        o = opens[0]
        cols = [o.sens_names.index(n) for n in r.sens_names]
        ko, So = sliding_from_samples(o.sensors["sample"], o.sensors.indexed("y")[:, cols], g["S_y"], int(g["N"]))
        if So.shape[1] == S.shape[1] and ko.size:
            return (ko * o.tau, So)
    return None


def _sliding_panel(ax, r, c, t, S, band, S_open, k_from, order, pulse_end):
    """One panel of figure 3: component c of run r's sliding function, its band, the open loop on
    the same surface and the start of the band check."""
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


def plot_sliding_functions(path, with_status, opens, order, pulse_end, dpi, summary):
    """Figure 3: the sliding functions with the quasi-sliding band, one row per run with a status
    record and one column per surface component."""
    import matplotlib.pyplot as plt
    mmax = _surface_components(with_status)
    rows = max(len(with_status), 1)
    fig, axes = plt.subplots(rows, mmax, figsize=(6.2 * mmax, 2.9 * rows), squeeze=False)
    for i, r in enumerate(with_status):
        S, band = r.status.indexed("S"), r.status.indexed("band")
        t = r.status["period"] * r.tau
        sl = summary["runs"][r.name].get("sliding") or {}
        k_from = sl.get("check_from_period")
        S_open = _open_loop_surface(r, opens, S)
        for c in range(mmax):
            ax = axes[i][c]
            if c >= S.shape[1]:
                _no_data(ax, "%s has %d surface component(s): no S%d" % (r.name, S.shape[1], c + 1))
                ax.set_title("%s: S%d" % (r.name, c + 1))
                ax.set_axis_off()
                continue
            _sliding_panel(ax, r, c, t, S, band, S_open, k_from, order, pulse_end)
    if not with_status:
        for ax in list(axes[0]):
            _no_data(ax, "no controller status recorded")
    fig.suptitle("Sliding functions and the quasi-sliding band; grey: disturbance pulse")
    fig.tight_layout()
    return _finish(fig, path, dpi)


def plot_sliding_ratio(path, with_status, order, pulse_end, dpi):
    """Figure 4: |S_i| / band_i on a log scale, one column per surface component, every run in it."""
    import matplotlib.pyplot as plt
    mmax = _surface_components(with_status)
    fig, axes = plt.subplots(1, mmax, figsize=(6.2 * mmax, 4.2), squeeze=False)
    for r in with_status:
        S, band = r.status.indexed("S"), r.status.indexed("band")
        t = r.status["period"] * r.tau
        for c in range(min(mmax, S.shape[1])):
            with np.errstate(divide="ignore", invalid="ignore"):
                q = np.abs(S[:, c]) / band[:, c]
            q = np.where(np.isfinite(q) & (q > 0), q, np.nan)
            axes[0][c].semilogy(t, q, lw=0.7, color=color_of(r.name, order), label=r.name)
    for c in range(mmax):
        ax = axes[0][c]
        ax.axhline(1.0, color="red", ls="--", lw=0.9, label="band edge")
        _pulse(ax, pulse_end)
        ax.set_title("|S%d| / band%d (below 1 = inside the quasi-sliding band)" % (c + 1, c + 1))
        ax.set_xlabel("time [s]")
        ax.set_ylabel("|S%d| / (delta_zeta+delta_o) [-]" % (c + 1))
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    if not with_status:
        for ax in list(axes[0]):
            _no_data(ax, "no controller status recorded")
    fig.tight_layout()
    return _finish(fig, path, dpi)


def plot_tip_displacement(path, with_truth, order, pulse_end, dpi, summary):
    """Figure 5: the tip displacement, and its envelope on a log scale with each run's 2 % line and
    settling time."""
    import matplotlib.pyplot as plt
    fig, (ax, axl) = plt.subplots(2, 1, figsize=(11, 8))
    _pulse(ax, pulse_end)
    _pulse(axl, pulse_end)
    floor = None
    for r in with_truth:
        t, w = r.tip_series()
        col = color_of(r.name, order)
        ax.plot(t, w * 1e6, lw=0.7, color=col, label=_label(r))
        e = envelope(w)
        axl.semilogy(t, np.where(e > 0, e, np.nan), lw=1.0, color=col, label=_label(r, " envelope"))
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
    return _finish(fig, path, dpi)


def plot_zoom(path, good, closed, with_truth, a0, s0, order, pulse_end, dpi, zoom=0.2):
    """Figure 6: the first `zoom` seconds: tip displacement, control input u1 (actuator a0) and
    sensor output y1 (sensor s0)."""
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(3, 1, figsize=(11, 9.5), sharex=True)
    for ax in axs:
        _pulse(ax, pulse_end)
        ax.grid(True, alpha=0.4)
    for r in with_truth:
        t, w = r.tip_series()
        s = t <= zoom
        axs[0].plot(t[s], w[s] * 1e6, lw=0.9, color=color_of(r.name, order), label=_label(r))
    for r in closed:
        if r.cmd is None or a0 not in r.act_names:
            continue
        t = r.cmd["period"] * r.tau
        s = t <= zoom
        axs[1].step(t[s], r.cmd.indexed("u")[s, r.act_names.index(a0)], where="post", lw=0.9,
                    color=color_of(r.name, order), label=_label(r))
    zl = sorted({r.limit for r in closed if r.limit})
    for L in zl:
        axs[1].axhline(L, color="red", ls="--", lw=0.7)
        axs[1].axhline(-L, color="red", ls="--", lw=0.7, label="limit ±%g V" % L)
    axs[1].set_yscale("symlog", linthresh=max(zl or [200.0]))
    for r in good:
        if r.sensors is None or s0 not in r.sens_names:
            continue
        t = r.sensors["t_s"]
        s = t <= zoom
        axs[2].plot(t[s], r.sensors.indexed("y")[s, r.sens_names.index(s0)], lw=0.7, color=color_of(r.name, order),
                    label=_label(r))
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
    return _finish(fig, path, dpi)


def figures(runs, pulse_end=0.06, summary=None, outdir=None, dpi=120):
    """The figures of PLOTS for runs (smartbeam.runs.Run), {file name: Figure} in that order;
    written into outdir as well when it is given. summary: the report's (its settling times and
    band checks); None: computed here with the report's defaults (smartbeam.report.summarize)."""
    if summary is None:
        from .report import summarize
        summary = summarize(runs, pulse_end)
    order = [r.name for r in runs]
    good, closed, opens, groups = _run_sets(runs)
    acts = channel_union([r for r in closed if r.cmd is not None], "act_names") or ["A1", "A2"]
    sens = channel_union([r for r in good if r.sensors is not None], "sens_names") or ["S1", "S2"]
    with_status = [r for r in closed if r.status is not None]
    with_truth = [r for r in good if r.truth is not None]

    def out(name):
        return None if outdir is None else os.path.join(outdir, name)

    makers = {
        "control_inputs.png": lambda p: plot_control_inputs(p, closed, groups, acts, order, pulse_end, dpi),
        "sensor_outputs.png": lambda p: plot_sensor_outputs(p, opens, groups, sens, order, pulse_end, dpi),
        "sliding_functions.png": lambda p: plot_sliding_functions(p, with_status, opens, order, pulse_end, dpi, summary),
        "sliding_ratio.png": lambda p: plot_sliding_ratio(p, with_status, order, pulse_end, dpi),
        "tip_displacement.png": lambda p: plot_tip_displacement(p, with_truth, order, pulse_end, dpi, summary),
        "zoom_first_0.2s.png": lambda p: plot_zoom(p, good, closed, with_truth, acts[0], sens[0], order, pulse_end, dpi),
    }
    return {name: makers[name](out(name)) for name, _ in PLOTS}


def make_plots(runs, outdir, pulse_end, dpi, summary):
    """Writes the figures of PLOTS into outdir, in that order, and closes them (the report's
    batch: nothing is left open); returns their file names. The backend is the caller's."""
    import matplotlib.pyplot as plt
    for fig in figures(runs, pulse_end, summary, outdir, dpi).values():
        plt.close(fig)
    return [p for p, _ in PLOTS]
