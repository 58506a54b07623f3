"""What the actuators allow: the full-state bang-bang reference at a voltage limit, and the fraction
of its improvement over open loop that a controller realised.

The reference (tools/cloop, CLOOP_BANGBANG; run here through beamloop): before every sample interval
Delta, each actuator q at u_q = -U sign(s_q), s_q = sum_i Bq[i][q] a'_i over the lowest K retained
modes, a'_i their modal rates from the plant's true state (the full plant's state projected on the
mass-normalised modes). Each actuator then draws from those modes' energy the most power a limit of
+-U allows at that instant. It knows the whole state without delay, is updated every sample and
ignores the modes above K: a bound on what this structure, these actuators and this voltage allow,
not the law's target, and not a proof of optimality (it is greedy: a controller can beat it on one
metric, then the fraction below exceeds 1). It is run with K = 1 and K = 2 (the lowest one and two
retained modes) on the same plant, limit and disturbance as the run; each metric takes the better
of the two (`rms_from`, `settling_from` say which).

The realised fraction of a metric is (1 - r_ctl) / (1 - r_ref), r = metric / open loop, each against
its own open loop (the run's logged open loop; the reference's open loop from the same beamloop
call): 1 = the controller achieved all the reduction the reference achieves, 0 = none. None when the
reference achieves no reduction (r_ref >= 1) or a figure is missing (not settled)."""

from .loop import LoopError, run_loop
from .metrics import ratio, tip_figures

REFERENCE_MODES = (1, 2)


def reference_runs(modes_retained):
    """{name: beamloop law} of the reference: open loop and bangbangK for K in REFERENCE_MODES (at most
    the retained modes)."""
    runs = {"open": "open"}
    for k in REFERENCE_MODES:
        if k <= modes_retained:
            runs["bangbang%d" % k] = "bangbang%d" % k
    return runs


def _best(refs, key):
    """(the lowest ratio of key over the references, its name); a reference that never settled
    (None) is the worst."""
    have = [(v[key], n) for n, v in refs.items() if v.get(key) is not None]
    return min(have) if have else (None, None)


def reference(model, limit, modes_retained, plant="full", plant_args=(), duration=1.0, pulse_end=0.06,
              settle_tail=0.05, integrator="zoh", beamloop=None):
    """The bang-bang reference of model.json at +-limit V on `plant` with the disturbance options
    plant_args, its tip figures on the fine grid against its own open loop. Raises LoopError."""
    res = run_loop(model, runs=reference_runs(modes_retained), duration=duration, plant=plant,
                   integrator=integrator, limit=limit, plant_args=plant_args, beamloop=beamloop)
    figs = {n: tip_figures(res.t, r["tip_w"], pulse_end, settle_tail) for n, r in res.runs.items()}
    o = figs.pop("open")
    refs = {}
    for n, f in figs.items():
        f["rms_tip_ratio"] = ratio(f["rms_m"], o["rms_m"])
        f["settling_ratio"] = ratio(f["settling_time_s"], o["settling_time_s"])
        f["peak_tip_ratio"] = ratio(f["peak_m"], o["peak_m"])
        f["switches"] = res.summary["runs"][n]["switches"]
        refs[n] = f
    rr, rn = _best(refs, "rms_tip_ratio")
    sr, sn = _best(refs, "settling_ratio")
    return {"limit_v": float(limit), "plant": plant, "integrator": integrator, "grid": "fine",
            "grid_dt_s": res.delta_s, "duration_s": duration, "disturbance": res.summary["disturbance"],
            "open_loop": o, "references": refs, "rms_tip_ratio": rr, "rms_from": rn,
            "settling_ratio": sr, "settling_from": sn}


def realised_fraction(r_ctl, r_ref):
    """(1 - r_ctl) / (1 - r_ref); None when either is missing or the reference does not improve."""
    if r_ctl is None or r_ref is None or r_ref >= 1:
        return None
    return (1.0 - r_ctl) / (1.0 - r_ref)


def realised(ratios, ref):
    """The realised fractions of a run's ratios to open loop (ratios_to_open) against a reference."""
    return {"rms_tip": realised_fraction(ratios.get("rms_tip"), ref["rms_tip_ratio"]),
            "settling_time": realised_fraction(ratios.get("settling_time"), ref["settling_ratio"])}


__all__ = ["LoopError", "REFERENCE_MODES", "reference", "reference_runs", "realised", "realised_fraction"]
