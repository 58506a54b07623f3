"""Metrics of one run: pure functions (arrays in, numbers out; tests/report checks them against
closed forms), the metrics of a run read by smartbeam.runs, and their definitions."""

import numpy as np

from .flags import (FLAG_REACHING, FLAG_REJECTED, FLAG_SAFE, FLAG_SATURATED, FLAG_SHUTDOWN, STATE_RUNNING,
                    TRUTH_CLAMPED, TRUTH_LATE, TRUTH_NO_COMMAND, TRUTH_WATCHDOG)


SETTLE_FRACTION = 0.02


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


def tip_figures(t, w, pulse_end, settle_tail):
    """Peak, RMS and 2 % settling time of a tip record w(t) (any grid): the definitions of the
    report (DEFINITIONS), for a run's truth and for the bound's reference alike."""
    ts, note = settling_time(t, w, pulse_end, SETTLE_FRACTION, settle_tail)
    return {"peak_m": peak_abs(w), "rms_m": rms(w), "settling_time_s": ts, "settled": ts is not None,
            "settling_note": note}


def tip_metrics(run, pulse_end, settle_tail):
    """Peak, RMS and 2 % settling time of the tip displacement: on the fine grid (the plant's tip at
    every sample instant, BEAM_TRUTH_tip.csv) when the log has it, else on the period grid
    (BEAM_TRUTH, once per period); `grid` says which, `period_grid` keeps the period grid's figures
    beside the fine ones."""
    tip = {"peak_m": None, "rms_m": None, "settling_time_s": None, "settled": False, "settling_note": "no truth data",
           "grid": None, "grid_dt_s": None, "period_grid": None}
    period = tip_figures(run.truth["t_s"], run.truth["tip_w_m"], pulse_end, settle_tail) if run.truth is not None else None
    if run.tip is not None and run.tip.n > 1:
        tip.update(tip_figures(run.tip["t_s"], run.tip["tip_w_m"], pulse_end, settle_tail))
        tip.update(grid="fine", grid_dt_s=float(np.median(np.diff(run.tip["t_s"]))), period_grid=period)
    elif period is not None:
        tip.update(period)
        tip.update(grid="period", grid_dt_s=run.tau)
    return tip


def sensor_metrics(run, pulse_end):
    """Per sensor: RMS after the pulse and peak of its output."""
    sens = {"names": list(run.sens_names), "rms_after_pulse_v": {}, "peak_v": {}}
    if run.sensors is not None:
        y = run.sensors.indexed("y")
        after = run.sensors["t_s"] > pulse_end
        for i, n in enumerate(run.sens_names):
            sens["rms_after_pulse_v"][n] = rms(y[after, i])
            sens["peak_v"][n] = peak_abs(y[:, i])
    return sens


def actuator_metrics(run):
    """Per actuator: peak and RMS of the commanded (else applied) voltage, the law's demanded peak,
    the saturation time and the periods the plant clamped."""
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
    return act


def _true_band_check(run, periods, S, band, start):
    """The band check of the true S = P x(k tau) from the plant's truth (row k - 1 ends at k tau),
    on the periods and bands of the reconstructed check; None when not possible."""
    P = np.asarray(run.gains.get("P"), dtype=float) if run.gains and run.gains.get("P") else None
    X = true_states(run.truth, run.model, P.shape[1]) if P is not None else None
    if X is None or start is None:
        return None
    tp = run.truth["period"].astype(np.int64)
    row_of = {int(k): i for i, k in enumerate(tp)}
    rows = [row_of.get(int(k) - 1) for k in periods]
    keep = np.array([r is not None for r in rows], dtype=bool)
    St = X[[r for r in rows if r is not None]] @ P.T
    tr = band_check(periods[keep], St, band[keep], start)
    dif = np.abs(St - S[keep])
    tr["max_abs_true_minus_reconstructed"] = [float(v) for v in dif.max(axis=0)] if dif.size else None
    return tr


def sliding_metrics(run):
    """The band check of the sliding function (BEAM_CTRL_STATUS), reconstructed and true."""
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
    sl["true"] = _true_band_check(run, periods, S[use], band[use], start)
    return sl


def deadline_metrics(run):
    """(deadlines, timing): the final counters of the status, the flagged commands and truth periods,
    the plant's clock; timing spreads (None when there is neither a status nor a latch margin)."""
    dl, tim = {}, None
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
                tim = {} if tim is None else tim
                tim["cmd_margin_ns"] = dict(spread(v), latched_own=int(own.sum()), periods=int(run.truth.n))
    return dl, tim


def compute_metrics(run, pulse_end, settle_tail):
    """The metrics of one run (summary.json's runs.NAME), keys in the summary's order."""
    m = {"dir": run.dir, "status": "failed" if run.failed else "ok", "problems": list(run.problems),
         "files": dict(run.files), "structure": run.structure, "gains": run.gains_path,
         "tau_s": run.tau, "n_star": run.n_star,
         "voltage_limit_v": None if run.is_open else run.limit}
    if run.truth is not None:
        m["duration_s"] = float(run.truth["t_s"][-1])
        m["periods"] = int(run.truth.n)
    m["tip"] = tip_metrics(run, pulse_end, settle_tail)
    m["sensors"] = sensor_metrics(run, pulse_end)
    m["actuators"] = actuator_metrics(run)
    m["sliding"] = sliding_metrics(run) if run.status is not None else None
    dl, tim = deadline_metrics(run)
    if tim is not None:
        m["timing"] = tim
    m["deadlines"] = dl
    ver = (run.gains or {}).get("verification")
    m["verification"] = None if run.is_open or not isinstance(ver, dict) else {
        k: ver.get(k) for k in ("passed", "deployable", "max_radius", "worst_case", "worst_radius", "cases")}
    return m


def ratios_to_open(m, mo):
    r = {"peak_tip": ratio(m["tip"]["peak_m"], mo["tip"]["peak_m"]),
         "rms_tip": ratio(m["tip"]["rms_m"], mo["tip"]["rms_m"]),
         "settling_time": ratio(m["tip"]["settling_time_s"], mo["tip"]["settling_time_s"]),
         "rms_sensor_after_pulse": {}}
    for n, v in m["sensors"]["rms_after_pulse_v"].items():
        r["rms_sensor_after_pulse"][n] = ratio(v, mo["sensors"]["rms_after_pulse_v"].get(n))
    return r


DEFINITIONS = {
    "tip grid": "the tip metrics use the plant's tip at every sample instant t = i Delta (BEAM_TRUTH_tip.csv, "
                "the truth's fine grid) when the log carries it, else the state at the end of each period "
                "(BEAM_TRUTH, t = (k+1) tau: 3 samples per cycle of a 110 Hz mode at tau = 2.96 ms); each run "
                "says which (tip.grid), and keeps the period grid's figures beside the fine ones (tip.period_grid).",
    "tip peak / RMS": "max |tip_w| and sqrt(mean tip_w^2) over every sample of the tip grid (the whole run) [m].",
    "sensor RMS after the pulse": "sqrt(mean y_i^2) over the sensor samples with t_s > pulse_end, per channel [V].",
    "settling time": "envelope e(t) = max |tip_w(t')| for t' >= t on the tip grid; the smallest time t >= pulse_end with "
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
    "bound": "for a run with a voltage limit U: the full-state bang-bang reference on the same plant, disturbance "
             "and duration (beamloop, exact ZOH): before every sample interval each actuator at -U sign(s_q), "
             "s_q = sum_i Bq[i][q] a'_i over the lowest K retained modes' true modal rates, K = 1 and 2; its "
             "tip figures on the fine grid against its own open loop, the better K per metric.",
    "realised fraction": "(1 - r_run) / (1 - r_ref), r = metric / its open loop, for RMS tip and settling time: "
                         "the share of the reference's reduction that the run achieved (1 = all of it; above 1: "
                         "the run beat the greedy reference on that metric).",
}
