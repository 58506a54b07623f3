#!/usr/bin/python3
"""Tests of smartbeam.report: its metric functions against closed forms, and a full run of the script
on synthetic run folders (beamlog's CSV columns) with one run missing a file and one with an empty file.

usage: test_report.py BUILD/python [unittest arguments, e.g. MetricTests]
(BUILD/python: the folder that holds the smartbeam package; tools/python works as well)
Exit status non-zero when a test fails (unittest's own)."""

import importlib
import json
import math
import os
import subprocess
import sys
import tempfile
import unittest

import numpy as np

PYDIR = None  # the folder that holds the smartbeam package
metrics = runs = plots = claims = wireflags = None  # the modules under test


def load(pydir):
    sys.dont_write_bytecode = True  # no __pycache__ in the source tree
    sys.path.insert(0, pydir)
    return [importlib.import_module("smartbeam." + m) for m in ("metrics", "runs", "plots", "claims", "flags")]


def report_cmd(*args):
    """The report command and its environment: python3 -m smartbeam.report with the package's folder first."""
    return [sys.executable, "-m", "smartbeam.report"] + list(args)


def report_env(**extra):
    return dict(os.environ, PYTHONPATH=PYDIR + os.pathsep + os.environ.get("PYTHONPATH", ""), **extra)


class MetricTests(unittest.TestCase):
    """Each metric function against a closed form, with the tolerance stated."""

    def test_rms_of_sine_is_amplitude_over_sqrt2(self):
        # 64 samples per period, 10 whole periods: the sampled mean of sin^2 is exactly 1/2.
        A = 3.7
        t = np.arange(640) / 64.0
        self.assertAlmostEqual(metrics.rms(A * np.sin(2 * np.pi * t + 0.3)), A / math.sqrt(2), places=12)
        self.assertAlmostEqual(metrics.rms(np.full(10, -2.0)), 2.0, places=14)
        self.assertIsNone(metrics.rms([]))

    def test_peak_abs(self):
        self.assertEqual(metrics.peak_abs([1.0, -5.0, 3.0]), 5.0)
        self.assertIsNone(metrics.peak_abs([]))

    def test_envelope_is_running_max_to_the_end(self):
        x = np.array([1.0, -3.0, 2.0, -0.5, 0.25, 0.0])
        np.testing.assert_array_equal(metrics.envelope(x), [3.0, 3.0, 2.0, 0.5, 0.25, 0.0])

    def test_settling_of_a_pure_exponential_is_T_ln50(self):
        # |x| = exp(-t/T) is monotone: the 2% time is T ln 50, on the sample grid: within one sample.
        T, dt = 0.05, 1e-4
        t = np.arange(0, 1.0, dt)
        ts, note = metrics.settling_time(t, np.exp(-t / T))
        self.assertEqual(note, "settled")
        exact = T * math.log(50.0)
        self.assertGreaterEqual(ts, exact - 1e-12)
        self.assertLess(ts, exact + dt)

    def test_settling_of_a_decaying_sinusoid(self):
        # x = exp(-t/T) sin(w t), A = max |x|: the envelope crosses 2% A at t_env = T ln(1/(0.02 A));
        # the last |x| above the threshold is within half an oscillation period before t_env.
        # Tolerance: [t_env - pi/w - dt, t_env + dt]; t_env itself is T ln 50 + T ln(1/A).
        T, w, dt = 0.05, 2 * np.pi * 500.0, 1e-5
        t = np.arange(0, 1.0, dt)
        x = np.exp(-t / T) * np.sin(w * t)
        A = np.max(np.abs(x))
        t_env = T * math.log(1.0 / (0.02 * A))
        ts, _ = metrics.settling_time(t, x)
        self.assertGreaterEqual(ts, t_env - np.pi / w - dt)
        self.assertLessEqual(ts, t_env + dt)
        # and against T ln 50 (A is within 0.2% of 1 here): within half a period and a sample
        self.assertLess(abs(ts - T * math.log(50.0)), np.pi / w + T * abs(math.log(A)) + dt)

    def test_settling_at_beam_rate(self):
        # the plant's truth rate (tau = 1 ms) and the first mode (110 Hz): tolerance one period of
        # the oscillation around T ln 50, as above.
        T, w, dt = 0.042, 2 * np.pi * 110.0, 1e-3
        t = dt * np.arange(1, 1001)
        x = np.exp(-t / T) * np.sin(w * t)
        A = np.max(np.abs(x))
        t_env = T * math.log(1.0 / (0.02 * A))
        ts, _ = metrics.settling_time(t, x, t_from=0.06)
        self.assertGreaterEqual(ts, t_env - np.pi / w - dt)
        self.assertLessEqual(ts, t_env + dt)

    def test_never_settled_is_none(self):
        t = np.arange(0, 1.0, 1e-3)
        ts, note = metrics.settling_time(t, np.sin(2 * np.pi * 10 * t))
        self.assertIsNone(ts)
        self.assertIn("not settled", note)

    def test_settling_not_before_pulse_end(self):
        T, dt = 0.01, 1e-3
        t = np.arange(0, 1.0, dt)
        ts, _ = metrics.settling_time(t, np.exp(-t / T), t_from=0.5)
        self.assertAlmostEqual(ts, 0.5, places=12)

    def test_settling_too_close_to_the_end_is_none(self):
        # below 2% only over the last 10 ms of the record: not settled with a 50 ms tail required
        t = np.arange(0, 1.0, 1e-3)
        x = np.where(t < 0.99, np.sin(2 * np.pi * 10 * t) + 2.0, 0.0)
        self.assertIsNone(metrics.settling_time(t, x, min_tail=0.05)[0])
        self.assertAlmostEqual(metrics.settling_time(t, x, min_tail=0.0)[0], 0.99, places=9)

    def test_time_in_saturation_from_flags(self):
        F = wireflags
        flags = [0, F.FLAG_SATURATED, F.FLAG_SATURATED | F.FLAG_SAFE, F.FLAG_REACHING,
                 F.FLAG_REACHING | F.FLAG_SATURATED, F.FLAG_SATURATED | F.FLAG_REJECTED, F.FLAG_FAULT]
        self.assertEqual(metrics.flagged_periods(flags, F.FLAG_SATURATED), 4)
        self.assertAlmostEqual(metrics.saturation_time(flags, 1e-3), 4e-3, places=15)
        self.assertEqual(metrics.saturation_time([], 1e-3), 0.0)

    def test_band_check_start(self):
        p = np.arange(100)
        none = np.zeros(100, bool)
        self.assertEqual(metrics.band_check_start(p, none, 10), 10)      # no reaching: max(n*, 2)
        self.assertEqual(metrics.band_check_start(p, none, 1), 2)        # n* = 1: still 2
        reach = none.copy()
        reach[0:10] = True
        reach[40:50] = True                                         # a second reaching phase at k = 40
        self.assertEqual(metrics.band_check_start(p, reach, 10), 50)
        self.assertEqual(metrics.band_check_start(p + 7, reach, 3), 50)  # periods need not start at 0

    def test_band_check(self):
        K = 200
        p = np.arange(K)
        band = np.column_stack([np.full(K, 0.1), np.full(K, 2.0)])
        S = np.column_stack([0.05 * np.sin(0.3 * p), 1.0 * np.cos(0.2 * p)])
        S[5, 0] = 7.0                                  # before the start: not counted
        r = metrics.band_check(p, S, band, 10)
        self.assertTrue(r["inside"])
        self.assertEqual(r["fraction_inside"], 1.0)
        self.assertEqual(r["checked_periods"], K - 10)
        self.assertIsNone(r["first_exit_period"])
        self.assertAlmostEqual(r["max_abs_S_over_band"][1], np.max(np.abs(S[10:, 1])) / 2.0, places=14)
        S[50, 0] = 0.25                                # 2.5 band
        S[120, 1] = -3.0                               # 1.5 band
        S[121, 0] = 0.1                                # on the edge: inside (<=)
        r = metrics.band_check(p, S, band, 10)
        self.assertFalse(r["inside"])
        self.assertAlmostEqual(r["fraction_inside"], (K - 10 - 2) / (K - 10), places=14)
        self.assertAlmostEqual(r["fraction_inside_per_component"][0], (K - 11) / (K - 10), places=14)
        self.assertAlmostEqual(r["max_abs_S_over_band"][0], 2.5, places=14)
        self.assertAlmostEqual(r["max_abs_S_over_band"][1], 1.5, places=14)
        self.assertEqual(r["first_exit_period"], 50)

    def test_open_loop_sliding_from_samples(self):
        # S(k) = S_y y_k with y_k the N samples of period k-1, oldest first, p values each
        N, p = 3, 2
        sample = np.arange(9)
        y = np.column_stack([10.0 * sample, 10.0 * sample + 1])
        S_y = np.array([[1.0, 2, 3, 4, 5, 6], [0, 0, 0, 0, 0, 1]])
        k, S = metrics.sliding_from_samples(sample, y, S_y, N)
        np.testing.assert_array_equal(k, [1, 2, 3])
        for i, kk in enumerate(k):
            stack = y[(kk - 1) * N:kk * N].reshape(-1)
            np.testing.assert_allclose(S[i], S_y @ stack, rtol=1e-15)
        keep = sample != 4                                  # a lost sample: period 1 is not used
        k, S = metrics.sliding_from_samples(sample[keep], y[keep], S_y, N)
        np.testing.assert_array_equal(k, [1, 3])

    def test_unique_last_and_truncated_csv(self):
        idx = runs.unique_last(np.array([0, 1, 1, 2, 4, 3, 4]))
        np.testing.assert_array_equal(idx, [0, 2, 3, 5, 6])
        with tempfile.TemporaryDirectory() as d:
            p = os.path.join(d, "x.csv")
            with open(p, "w") as f:
                f.write("a,b\n1,2\n3,4\n5,6,7\n8,x\n9")      # ragged, unparsable, cut mid-line
            t = runs.read_csv(p)
            self.assertEqual(t.n, 2)
            self.assertEqual(t.skipped, 3)
            np.testing.assert_array_equal(t["b"], [2, 4])
            self.assertIsNone(runs.read_csv(os.path.join(d, "none.csv")))
            open(os.path.join(d, "empty.csv"), "w").close()
            self.assertEqual(runs.read_csv(os.path.join(d, "empty.csv")).n, 0)

    def test_true_states_projects_the_full_state_on_the_retained_modes(self):
        # A 3-DOF "full plant" with M-orthonormal modes Phi (Phi^T M Phi = I); a state built from
        # known modal coordinates a, a' must come back exactly (1e-12): a = Phi_r^T M d.
        rng = np.random.default_rng(3)
        A = rng.standard_normal((3, 3))
        M = A @ A.T + 3 * np.eye(3)
        L = np.linalg.cholesky(M)
        Q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
        Phi = np.linalg.solve(L.T, Q)  # M-orthonormal columns
        np.testing.assert_allclose(Phi.T @ M @ Phi, np.eye(3), atol=1e-12)
        a, ad = rng.standard_normal((5, 3)), rng.standard_normal((5, 3))
        d, dd = a @ Phi.T, ad @ Phi.T
        names = ["period"] + ["x%d" % i for i in range(6)]
        rows = np.hstack([np.arange(5)[:, None], d, dd])
        truth = runs.Table(names, rows, 0)
        model = {"full": {"written": True, "M": M.tolist()}, "mode_shapes": Phi[:, :2].tolist()}
        X = metrics.true_states(truth, model, 4)
        np.testing.assert_allclose(X, np.hstack([a[:, :2], ad[:, :2]]), atol=1e-12)
        # the reduced plant's state is x itself; a state of another size is not guessed at
        np.testing.assert_array_equal(metrics.true_states(runs.Table(names, rows, 0), None, 6), rows[:, 1:])
        self.assertIsNone(metrics.true_states(truth, model, 8))

    def test_acceptance_criteria(self):
        def run(structure, limit, rms_tip, settle, sens, sat):
            return {"structure": structure, "voltage_limit_v": limit, "actuators": {"saturation_time_s": sat},
                    "ratios_to_open_loop": None if structure == "open loop" else
                    {"rms_tip": rms_tip, "settling_time": settle, "rms_sensor_after_pulse": sens}}
        s = {"runs": {"open_loop": run("open loop", None, 1, 1, {}, None),
                      "good": run("mimo", 200.0, 0.97, 0.79, {"S1": 0.9, "S2": 1.0}, 0.2),
                      "slow": run("mimo", 200.0, 0.97, 0.81, {"S1": 0.9, "S2": 0.9}, 0.1),
                      "ringing": run("mimo", 200.0, 0.97, 0.7, {"S1": 0.9, "S2": 1.001}, 0.1),
                      "cycling": run("mimo", 200.0, 0.97, 0.7, {"S1": 0.9, "S2": 0.9}, 0.25),
                      "free": run("mimo", None, 0.9, 0.99, {"S2": 3.0}, 0.0),
                      "diverged": run("mimo", None, 1.5, None, {"S2": 3.0}, 0.0)}}
        got = {a["run"]: a["passed"] for a in claims.acceptance(s, "open_loop")}
        self.assertEqual(got, {"good": True, "slow": False, "ringing": False, "cycling": False, "free": True,
                               "diverged": False})


# ------------------------------------------------------------------------------------------------
# Synthetic run folders, in beamlog's columns

TAU, N, T_RUN, PULSE = 1e-3, 10, 1.0, 0.06
T_OPEN, T_CLOSED, F_TIP = 0.05, 0.02, 110.0
A_TIP = 1e-4
Y_AMP = {"open_loop": (2e-3, 2e-4), "mimo": (1e-3, 1e-4), "siso": (1.5e-3,)}


def tip(t, T):
    return A_TIP * np.exp(-t / T) * np.sin(2 * np.pi * F_TIP * t)


def write(path, header, rows):
    with open(path, "w") as f:
        f.write(",".join(header) + "\n")
        for r in rows:
            f.write(",".join(repr(float(v)) if isinstance(v, float) else str(v) for v in r) + "\n")


def make_run(folder, name, m, p, T, closed, skip=()):
    """A run: tip exp(-t/T) sin(2 pi 110 t); sensors sines of known amplitude; for a closed loop a
    command 300 sin clipped to +-200 V (SATURATED flag where clipped), 2 rejected and 3 missed
    periods, 2 NO_COMMAND periods, S inside a band of 0.1 except at two known periods. Returns the
    values the report must find."""
    os.makedirs(folder, exist_ok=True)
    K = int(round(T_RUN / TAU))
    k = np.arange(K)
    exp = {}
    if "BEAM_SENSORS.csv" not in skip:
        rows = []
        amps = Y_AMP[name]
        for j in range(K * N):
            ts = j * TAU / N
            rows.append([1000 + j, j // N, j, "%.9f" % ts] + [amps[c] * math.sin(2 * math.pi * 50 * ts + c)
                                                            for c in range(p)])
        rows.insert(500, rows[499])                                 # a repeated sample: dropped
        write(os.path.join(folder, "BEAM_SENSORS.csv"),
              ["log_utime", "period", "sample", "t_s"] + ["y%d" % c for c in range(p)], rows)
        tt = np.arange(K * N) * TAU / N
        tt = np.array([float("%.9f" % v) for v in tt])
        exp["rms_y"] = [float(np.sqrt(np.mean((amps[c] * np.sin(2 * np.pi * 50 * tt[tt > PULSE] + c)) ** 2)))
                        for c in range(p)]
    t_end = (k + 1) * TAU
    w = tip(t_end, T)
    exp["peak"], exp["rms"] = float(np.max(np.abs(w))), float(np.sqrt(np.mean(w ** 2)))
    # settling computed here independently: last index with |w| > 2% peak, + 1
    above = np.flatnonzero(np.abs(w) > 0.02 * exp["peak"])
    exp["settle"] = float(t_end[above[-1] + 1])
    no_cmd = {300, 301} if closed else set()
    u = np.column_stack([300 * np.sin(2 * np.pi * 5 * k * TAU + c) * np.exp(-k * TAU / 0.1) for c in range(m)])
    uc = np.clip(u, -200, 200)
    sat = np.any(u != uc, axis=1)
    if "BEAM_TRUTH.csv" not in skip:
        rows = [[2000 + i, i, "%.9f" % t_end[i], w[i], 0.0, 10.0 if i * TAU < PULSE else 0.0,
                 1 if i in no_cmd else 0] + list(uc[i] if closed else np.zeros(m)) for i in k]
        write(os.path.join(folder, "BEAM_TRUTH.csv"),
              ["log_utime", "period", "t_s", "tip_w_m", "tip_v_m_s", "force_n", "flags"] + ["u%d" % c for c in range(m)],
              [] if "empty:BEAM_TRUTH.csv" in skip else rows)
    if not closed:
        return exp
    exp["sat_periods"] = int(sat.sum())
    exp["peak_u"] = [float(np.max(np.abs(uc[:, c]))) for c in range(m)]
    exp["rms_u"] = [float(np.sqrt(np.mean(uc[:, c] ** 2))) for c in range(m)]
    exp["demanded"] = [float(np.max(np.abs(u[:, c]))) for c in range(m)]
    reaching = k < 10
    flags = (sat * wireflags.FLAG_SATURATED) | (reaching * wireflags.FLAG_REACHING)
    if "BEAM_CMD.csv" not in skip:
        rows = [[3000 + i, 3000 + i, i, i - 1, int(flags[i])] + list(uc[i]) for i in k]
        rows.insert(100, rows[99])                                  # the answer to a repeated batch
        write(os.path.join(folder, "BEAM_CMD.csv"),
              ["log_utime", "utime", "period", "answers", "flags"] + ["u%d" % c for c in range(m)], rows)
    band = 0.1
    S = np.column_stack([0.05 * np.sin(0.7 * k + c) for c in range(m)])
    S[700, 0] = 0.3                                                 # outside: 3 x the band
    S[800, m - 1] = -0.15                                           # outside: 1.5 x
    S[3, 0] = 5.0                                                   # inside the reaching phase: not checked
    checked = k >= 10                                               # reaching phase 0..9, n* = 10: k0 + 10 = 10
    exp["fraction_inside"] = (checked.sum() - 2) / checked.sum()
    exp["max_ratio"] = [3.0] + ([1.5] if m > 1 else [])
    if m == 1:
        exp["max_ratio"] = [3.0]
    if "BEAM_CTRL_STATUS.csv" not in skip:
        rows = []
        for i in k:
            rows.append([4000 + i, i, 1, int(flags[i])] + list(S[i]) + [0.01 * (10 - i) if i < 10 else 0.0] * m
                        + [band] * m + list(u[i]) + [i + 1, 2 if i >= 500 else 0, 3 if i >= 600 else 0,
                                                      int(sat[:i + 1].sum()), 0, 0, 0, 20000 + i, 1500])
        write(os.path.join(folder, "BEAM_CTRL_STATUS.csv"),
              ["log_utime", "period", "state", "flags"] + ["S%d" % c for c in range(m)] + ["Sd%d" % c for c in range(m)]
              + ["band%d" % c for c in range(m)] + ["demanded%d" % c for c in range(m)]
              + ["periods", "rejected", "missed", "saturated", "faults", "dropped_samples", "duplicate_samples",
                 "wake_latency_ns", "compute_ns"], rows)
    return exp


def gains(m, limit):
    return {"format": "smartbeam-mrof-gains", "version": 1, "tau_s": TAU, "N": N, "n_star": 10,
            "dims": {"m": m, "p": m, "N": N, "n": 6, "Np": m * N}, "structure": "mimo" if m == 2 else "siso",
            "actuators": ["A1", "A2"][:m], "sensors": ["S1", "S2"][:m], "voltage_limit_v": limit,
            "delta_zeta": [0.05] * m, "delta_o": [0.05] * m,
            "S_y": (np.ones((m, N * m)) / (N * m)).tolist(), "S_u": np.zeros((m, m)).tolist()}


class ScriptTests(unittest.TestCase):
    """python3 -m smartbeam.report run as a process on synthetic folders."""

    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        d = cls.tmp.name
        cls.exp = {}
        root = os.path.join(d, "runs")
        cls.exp["open_loop"] = make_run(os.path.join(root, "open_loop"), "open_loop", 2, 2, T_OPEN, False)
        cls.exp["mimo"] = make_run(os.path.join(root, "mimo"), "mimo", 2, 2, T_CLOSED, True)
        # a failed SISO run: no command file (the controller never started)
        cls.exp["siso"] = make_run(os.path.join(root, "siso"), "siso", 1, 1, T_CLOSED, True, skip=("BEAM_CMD.csv",))
        with open(os.path.join(root, "siso", "gains.json"), "w") as f:
            json.dump(gains(1, 200.0), f)
        # a failed unlimited run: a header-only truth file and nothing else
        os.makedirs(os.path.join(root, "mimo_unlimited"))
        write(os.path.join(root, "mimo_unlimited", "BEAM_TRUTH.csv"), ["log_utime", "period", "t_s", "tip_w_m"], [])
        with open(os.path.join(root, "gains.json"), "w") as f:        # shared in the parent folder
            json.dump(gains(2, 200.0), f)
        cls.out = os.path.join(d, "out")
        env = report_env(MPLCONFIGDIR=os.path.join(d, "mpl"))
        cmd = report_cmd("--out", cls.out, "--gains", os.path.join(root, "gains.json"))
        for n in ("open_loop", "siso", "mimo", "mimo_unlimited"):
            cmd += ["--run", "%s=%s" % (n, os.path.join(root, n))]
        cls.proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
        sys.stderr.write(cls.proc.stderr)
        with open(os.path.join(cls.out, "summary.json")) as f:
            cls.summary = json.load(f)

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_exit_status_and_progress(self):
        self.assertEqual(self.proc.returncode, 0, self.proc.stderr)
        for n in ("open_loop", "siso", "mimo", "mimo_unlimited"):
            self.assertIn("read run %s" % n, self.proc.stderr)
        for f, _ in plots.PLOTS:
            self.assertIn("wrote plot %s" % os.path.join(self.out, f), self.proc.stderr)

    def test_every_output_is_written(self):
        for f, _ in plots.PLOTS:
            p = os.path.join(self.out, f)
            self.assertTrue(os.path.isfile(p), p)
            with open(p, "rb") as fh:
                self.assertEqual(fh.read(8), b"\x89PNG\r\n\x1a\n", p)
            self.assertGreater(os.path.getsize(p), 10000, p)
        with open(os.path.join(self.out, "report.md")) as f:
            md = f.read()
        self.assertIn("## What the paper claims and what we measured", md)
        for f, _ in plots.PLOTS:
            self.assertIn("](%s)" % f, md)
        self.assertIn("**FAILED**: BEAM_CMD.csv missing", md)
        self.assertIn("**FAILED**: BEAM_TRUTH.csv empty", md)

    def test_failed_runs(self):
        runs = self.summary["runs"]
        self.assertEqual(runs["open_loop"]["status"], "ok")
        self.assertEqual(runs["mimo"]["status"], "ok")
        self.assertEqual(runs["siso"]["status"], "failed")
        self.assertIn("BEAM_CMD.csv missing", runs["siso"]["problems"])
        self.assertEqual(runs["mimo_unlimited"]["status"], "failed")
        self.assertIsNone(runs["mimo_unlimited"]["tip"]["peak_m"])
        # what the failed SISO run still has is measured: truth, sensors, status
        self.assertAlmostEqual(runs["siso"]["tip"]["rms_m"], self.exp["siso"]["rms"], delta=1e-15)
        self.assertAlmostEqual(runs["siso"]["actuators"]["saturation_time_s"],
                               self.exp["siso"]["sat_periods"] * TAU, places=12)

    def test_tip_metrics(self):
        for n in ("open_loop", "mimo"):
            tip, e = self.summary["runs"][n]["tip"], self.exp[n]
            self.assertAlmostEqual(tip["peak_m"], e["peak"], delta=1e-12 * e["peak"])
            self.assertAlmostEqual(tip["rms_m"], e["rms"], delta=1e-12 * e["rms"])
            self.assertAlmostEqual(tip["settling_time_s"], e["settle"], places=9)
        # against the closed form T ln 50, within one oscillation period (9 ms) and a sample
        for n, T in (("open_loop", T_OPEN), ("mimo", T_CLOSED)):
            ts = self.summary["runs"][n]["tip"]["settling_time_s"]
            self.assertLess(abs(ts - T * math.log(50.0)), 1.0 / F_TIP + TAU, n)

    def test_sensor_rms_after_pulse(self):
        for n in ("open_loop", "mimo"):
            got = self.summary["runs"][n]["sensors"]["rms_after_pulse_v"]
            for c, name in enumerate(["S1", "S2"]):
                self.assertAlmostEqual(got[name], self.exp[n]["rms_y"][c], delta=1e-12 * self.exp[n]["rms_y"][c])
                # and A / sqrt(2) of the sine, within 0.5% (0.94 s is not a whole number of 20 ms periods)
                self.assertAlmostEqual(got[name] / (Y_AMP[n][c] / math.sqrt(2)), 1.0, delta=5e-3)

    def test_actuators_and_saturation(self):
        a, e = self.summary["runs"]["mimo"]["actuators"], self.exp["mimo"]
        self.assertEqual(a["names"], ["A1", "A2"])
        for c, name in enumerate(a["names"]):
            self.assertAlmostEqual(a["peak_v"][name], e["peak_u"][c], places=9)
            self.assertAlmostEqual(a["rms_v"][name], e["rms_u"][c], places=9)
            self.assertAlmostEqual(a["demanded_peak_v"][name], e["demanded"][c], places=9)
        self.assertGreater(e["sat_periods"], 0)
        self.assertEqual(a["saturated_periods"], e["sat_periods"])     # the repeated command counted once
        self.assertAlmostEqual(a["saturation_time_s"], e["sat_periods"] * TAU, places=12)
        self.assertEqual(self.summary["runs"]["mimo"]["voltage_limit_v"], 200.0)

    def test_band_check_in_summary(self):
        sl = self.summary["runs"]["mimo"]["sliding"]
        self.assertEqual(sl["n_star"], 10)
        self.assertEqual(sl["check_from_period"], 10)
        self.assertFalse(sl["inside"])
        self.assertAlmostEqual(sl["fraction_inside"], self.exp["mimo"]["fraction_inside"], places=12)
        for got, want in zip(sl["max_abs_S_over_band"], self.exp["mimo"]["max_ratio"]):
            self.assertAlmostEqual(got, want, places=12)
        self.assertEqual(sl["first_exit_period"], 700)

    def test_deadlines(self):
        d = self.summary["runs"]["mimo"]["deadlines"]
        self.assertEqual(d["missed"], 3)
        self.assertEqual(d["rejected"], 2)
        self.assertEqual(d["no_command_periods"], 2)
        self.assertEqual(d["truth_period_gaps"], 0)

    def test_ratios_to_open_loop(self):
        r = self.summary["runs"]["mimo"]["ratios_to_open_loop"]
        eo, em = self.exp["open_loop"], self.exp["mimo"]
        self.assertAlmostEqual(r["peak_tip"], em["peak"] / eo["peak"], places=9)
        self.assertAlmostEqual(r["rms_tip"], em["rms"] / eo["rms"], places=9)
        self.assertAlmostEqual(r["settling_time"], em["settle"] / eo["settle"], places=9)
        self.assertAlmostEqual(r["rms_sensor_after_pulse"]["S2"], em["rms_y"][1] / eo["rms_y"][1], places=9)
        self.assertIsNone(self.summary["runs"]["open_loop"]["ratios_to_open_loop"])

    def test_claims_are_computed(self):
        c = {x["claim"]: x for x in self.summary["claims"]}
        damp = [x for k, x in c.items() if k.startswith("The controller damps")][0]
        # mimo: RMS well down (T 20 ms against 50 ms) and it settles sooner: holds
        self.assertTrue(any(s.startswith("mimo: holds") for s in damp["measured"]), damp)
        band = [x for k, x in c.items() if k.startswith("The quasi-sliding")][0]
        self.assertTrue(any("mimo: |S| did not stay inside" in s for s in band["measured"]), band)
        # the failed runs (siso, mimo_unlimited) are left out of every comparison
        self.assertEqual(self.summary["claims_leave_out"], ["siso", "mimo_unlimited"])
        self.assertFalse(any(s.startswith("siso") for s in damp["measured"]), damp)
        mimo_siso = [x for k, x in c.items() if k.startswith("MIMO control beats")][0]
        self.assertEqual(mimo_siso["verdict"], "not measured")


class PlotTests(unittest.TestCase):
    """smartbeam.plots as a library (a notebook's use): each figure function returns its Figure,
    writes a file only when given a path, and never chooses matplotlib's backend; the report's
    make_plots writes and closes them all. In a fresh interpreter whose backend is not Agg (the
    template backend: no display needed), so that a call of matplotlib.use would show."""

    CHILD = r"""
import json, os, sys
sys.path.insert(0, sys.argv[1])
import matplotlib
matplotlib.use("template")
import matplotlib.pyplot as plt
from matplotlib.figure import Figure
from smartbeam import plots, report, runs
root, out = sys.argv[2], sys.argv[3]
r = [runs.read_run("open_loop", os.path.join(root, "open_loop")),
     runs.read_run("mimo", os.path.join(root, "mimo"), gains=os.path.join(root, "gains.json"))]
res = {"backend_before": matplotlib.get_backend()}
figs = plots.figures(r)
res["names"] = list(figs)
res["figures"] = all(isinstance(f, Figure) for f in figs.values())
res["open_after_figures"] = len(plt.get_fignums())
res["files_without_path"] = sorted(os.listdir(out))
f = plots.plot_tip_displacement(os.path.join(out, "tip.png"), [x for x in r if x.truth is not None],
                                [x.name for x in r], 0.06, 50, report.summarize(r))
res["single"] = isinstance(f, Figure) and os.path.isfile(os.path.join(out, "tip.png"))
plt.close("all")
written = plots.make_plots(r, out, 0.06, 50, report.summarize(r))
res["written"] = written
res["files"] = sorted(os.listdir(out))
res["open_after_make_plots"] = len(plt.get_fignums())
res["backend_after"] = matplotlib.get_backend()
print(json.dumps(res))
"""

    def test_figures_returned_backend_left_alone(self):
        with tempfile.TemporaryDirectory() as d:
            root = os.path.join(d, "runs")
            make_run(os.path.join(root, "open_loop"), "open_loop", 2, 2, T_OPEN, False)
            make_run(os.path.join(root, "mimo"), "mimo", 2, 2, T_CLOSED, True)
            with open(os.path.join(root, "gains.json"), "w") as f:
                json.dump(gains(2, 200.0), f)
            out = os.path.join(d, "out")
            os.makedirs(out)
            p = subprocess.run([sys.executable, "-c", self.CHILD, PYDIR, root, out], capture_output=True, text=True,
                               timeout=300, env=dict(os.environ, MPLCONFIGDIR=os.path.join(d, "mpl")))
            self.assertEqual(p.returncode, 0, p.stderr)
            res = json.loads(p.stdout.splitlines()[-1])
        names = [f for f, _ in plots.PLOTS]
        self.assertEqual(res["names"], names)
        self.assertTrue(res["figures"])
        self.assertEqual(res["open_after_figures"], len(names))   # pyplot's: Jupyter shows them inline
        self.assertEqual(res["files_without_path"], [])           # no path, no file
        self.assertTrue(res["single"])
        self.assertEqual(res["written"], names)
        self.assertEqual(res["files"], sorted(names + ["tip.png"]))
        self.assertEqual(res["open_after_make_plots"], 0)
        self.assertEqual(res["backend_before"], "template")
        self.assertEqual(res["backend_after"], "template")


class SubsetTests(unittest.TestCase):
    """Any subset of runs: only an open loop, named by its folder."""

    def test_open_loop_only(self):
        with tempfile.TemporaryDirectory() as d:
            run = os.path.join(d, "open_loop")
            make_run(run, "open_loop", 2, 2, T_OPEN, False)
            out = os.path.join(d, "out")
            env = report_env(MPLCONFIGDIR=os.path.join(d, "mpl"))
            p = subprocess.run(report_cmd("--run", run, "--out", out), env=env,
                               capture_output=True, text=True, timeout=300)
            self.assertEqual(p.returncode, 0, p.stderr)
            with open(os.path.join(out, "summary.json")) as f:
                s = json.load(f)
            self.assertEqual(list(s["runs"]), ["open_loop"])
            self.assertEqual(s["open_loop_run"], "open_loop")
            for f, _ in plots.PLOTS:
                self.assertTrue(os.path.isfile(os.path.join(out, f)), f)
            p = subprocess.run(report_cmd("--out", out), env=env, capture_output=True, text=True)
            self.assertEqual(p.returncode, 2)                          # no --run: bad command line


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit("usage: test_report.py BUILD/python [unittest args]")
    PYDIR = os.path.abspath(sys.argv[1])
    metrics, runs, plots, claims, wireflags = load(PYDIR)
    unittest.main(argv=[sys.argv[0]] + sys.argv[2:], verbosity=2)
