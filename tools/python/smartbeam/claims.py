"""Verdicts: the paper's claims and the design's acceptance, each sentence made from the numbers of
the summary, the comparison in code (nothing is written in advance)."""

import numpy as np

from .metrics import ratio
from .numfmt import chan_list, fnum, fsec


# Item 4 of the verified design (README, "At the voltage limit"): limits of the acceptance check.
ACCEPT_SETTLE_RATIO, ACCEPT_SATURATED_S = 0.8, 0.2


# A relative change smaller than this is "no measurable change" in the claims section.
CHANGE_THRESHOLD = 0.05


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


def claim_damping(ok, mo, open_name):
    """Claim 1: the controller damps the vibration (each usable closed loop against the open loop)."""
    lines, verdicts = [], []
    closed = [n for n in ok if n != open_name]
    if mo is None or not closed:
        return [{"claim": "The controller damps the vibration (closed loop against open loop).",
                 "verdict": "not measured", "measured": ["No usable open-loop run or no usable closed-loop run."]}]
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
    return [{"claim": "The controller damps the vibration (closed loop against open loop).",
             "verdict": overall, "measured": lines,
             "criterion": "holds when the RMS tip displacement falls by more than %d%% and the settling "
                          "time is not longer; changes within %d%% count as no change."
                          % (100 * CHANGE_THRESHOLD, 100 * CHANGE_THRESHOLD)}]


def claim_mimo_beats_siso(ok):
    """Claim 2: MIMO beats SISO (each usable MIMO/SISO pair, limited and unlimited)."""
    pairs = [(a, b) for a, b in (("mimo", "siso"), ("mimo_unlimited", "siso_unlimited")) if a in ok and b in ok]
    if not pairs:
        return [{"claim": "MIMO control beats SISO control.", "verdict": "not measured",
                 "measured": ["No usable MIMO/SISO pair of runs."]}]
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
    return [{"claim": "MIMO control beats SISO control.", "verdict": overall, "measured": lines,
             "criterion": "holds when MIMO's RMS tip displacement is more than %d%% below SISO's and it "
                          "settles no later." % (100 * CHANGE_THRESHOLD)}]


def claim_smaller_inputs(runs):
    """Claim 3: the MIMO control inputs are about 10 times smaller than the SISO ones."""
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
        return [{"claim": "The MIMO control inputs are about 10 times smaller than the SISO ones.",
                 "verdict": "not measured", "measured": ["No MIMO/SISO pair with commands."]}]
    return [{"claim": "The MIMO control inputs are about 10 times smaller than the SISO ones.",
             "verdict": verdicts[0], "measured": lines,
             "criterion": "holds when SISO/MIMO of the RMS voltage (over all channels) is 5 or more; the "
                          "first line (unconstrained runs if present) decides."}]


def claim_sensor_ratio(mo):
    """Claim 4: the sensor at FE 6 reads about 10 times the one at FE 10 (open loop); nothing
    without an open loop of two sensors."""
    if mo is None or len(mo["sensors"]["rms_after_pulse_v"]) < 2:
        return []
    names = mo["sensors"]["names"]
    v1, v2 = mo["sensors"]["rms_after_pulse_v"][names[0]], mo["sensors"]["rms_after_pulse_v"][names[1]]
    p1, p2 = mo["sensors"]["peak_v"][names[0]], mo["sensors"]["peak_v"][names[1]]
    q = ratio(v1, v2)
    v = ("not measured" if q is None else "holds" if q >= 5 else
         "partly (%s x)" % fnum(q) if q > 1 + CHANGE_THRESHOLD else "does not hold")
    return [{"claim": "The sensor output at FE 6 is about 10 times the one at FE 10.", "verdict": v,
             "measured": ["open loop: RMS after the pulse y1 (%s) %s V, y2 (%s) %s V, ratio %s; peaks %s V "
                          "and %s V (ratio %s)." % (names[0], fnum(v1), names[1], fnum(v2), fnum(q),
                                                    fnum(p1), fnum(p2), fnum(ratio(p1, p2)))],
             "criterion": "holds when the open-loop RMS ratio y1/y2 after the pulse is 5 or more."}]


def _tip_part(m, mo):
    """What run m did to the tip against the open loop mo, as a sentence part of claim 5."""
    ro = m.get("ratios_to_open_loop") or {}
    if not ro:
        return "had no open loop to compare with"
    return "%s (2%% settling time %s against %s open loop)" % (
        changed("the RMS tip displacement", ro.get("rms_tip")), fsec(m["tip"]["settling_time_s"]),
        fsec(mo["tip"]["settling_time_s"]) if mo else "n/a")


def _demanded(m):
    """The largest voltage run m's law demanded (its applied peak when the demand was not recorded)."""
    d = max_of(m["actuators"]["demanded_peak_v"])
    return d if d is not None else max_of(m["actuators"]["peak_v"])


def _authority_pair(lim_name, unl_name, ml, mu, mo):
    """Claim 5 for a limited run and its unlimited twin: (measured line, verdict part)."""
    L, du = ml["voltage_limit_v"], _demanded(mu)
    line = ("The unconstrained %s law (%s) demanded up to %s V and %s; with the +-%s V limit (%s) the "
            "controller saturated for %s s of the %s s run (its law demanded up to %s V before clamping) "
            "and %s." % ((mu["structure"] or lim_name).upper(), unl_name, fnum(du), _tip_part(mu, mo), fnum(L),
                         lim_name, fnum(ml["actuators"]["saturation_time_s"]), fnum(ml.get("duration_s")),
                         fnum(_demanded(ml)), _tip_part(ml, mo)))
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
    return line, ", ".join(part)


def claim_authority(runs, mo, open_name):
    """Claim 5: actuator authority, the demanded voltage and what the limit costs (the paper gives
    no voltages); nothing without a closed loop with commands."""
    lines, verdicts, done = [], [], set()
    for lim_name in [n for n in runs if n != open_name]:
        unl_name = lim_name + "_unlimited"
        ml, mu = runs[lim_name], runs.get(unl_name)
        if lim_name.endswith("_unlimited") or mu is None or ml["voltage_limit_v"] is None:
            continue
        if not ml["actuators"]["peak_v"] or not mu["actuators"]["peak_v"]:
            continue
        done.update((lim_name, unl_name))
        line, verdict = _authority_pair(lim_name, unl_name, ml, mu, mo)
        lines.append(line)
        verdicts.append(verdict)
    for n, m in runs.items():
        if n == open_name or n in done or not m["actuators"]["peak_v"]:
            continue
        if m["voltage_limit_v"] is None:
            lines.append("%s: the unconstrained %s law demanded up to %s V and %s." % (
                n, (m["structure"] or "").upper(), fnum(_demanded(m)), _tip_part(m, mo)))
        else:
            lines.append("%s: the %s law demanded up to %s V; with the +-%s V limit the controller saturated for "
                         "%s s of the %s s run and %s." % (
                             n, (m["structure"] or "").upper(), fnum(_demanded(m)), fnum(m["voltage_limit_v"]),
                             fnum(m["actuators"]["saturation_time_s"]), fnum(m.get("duration_s")), _tip_part(m, mo)))
    if not lines:
        return []
    return [{"claim": "Actuator authority (the paper gives no voltages; with its thick steel faces the shear "
                      "actuators are weak): the demanded voltage and what the limit costs.",
             "verdict": "; ".join(verdicts) if verdicts else "measured", "measured": lines}]


def claim_band(runs):
    """Claim 6: the quasi-sliding band after n* (every run with a band check); nothing without one."""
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
    if not lines:
        return []
    allin = all(m["sliding"]["inside"] for m in runs.values() if m.get("sliding") and
                m["sliding"].get("inside") is not None)
    return [{"claim": "The quasi-sliding mode: |S_i| <= delta_zeta_i + delta_o_i after max(n*, 2) periods "
                      "(Bartoszewicz's reaching law, SPEC section 5).",
             "verdict": "holds" if allin else "does not hold in every run", "measured": lines,
             "criterion": "the bound assumes the commanded voltage is applied; a saturated run is outside "
                          "the theorem and may honestly leave the band."}]


def claims(summary, open_name):
    """The paper's claims and the actuator authority, in this order: damping, MIMO against SISO,
    the size of the control inputs, the sensor ratio, the authority, the quasi-sliding band."""
    # A failed run (a file missing or empty) is left out of every comparison: a claim must not rest on it.
    runs = {n: m for n, m in summary["runs"].items() if m["status"] == "ok"}
    ok = {n: m for n, m in runs.items() if m["tip"]["rms_m"] is not None}
    mo = ok.get(open_name)
    return (claim_damping(ok, mo, open_name) + claim_mimo_beats_siso(ok) + claim_smaller_inputs(runs)
            + claim_sensor_ratio(mo) + claim_authority(runs, mo, open_name) + claim_band(runs))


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
