#!/usr/bin/python3
"""cloop.reference: the full-state bang-bang reference (beamloop --run NAME=bangbangK, the bound of
the report and of the study) against a closed form and against an independent simulation.

    test_reference.py BUILD_DIR

1. Closed form. One undamped mode, q'' + w^2 q = b u, with u = -U sign(q'): each half cycle is an
   oscillation about -+U b / w^2, so the amplitude falls by 2 U |b| / w^2 every half cycle, 4 U |b| / w^2
   every cycle, linearly. beamgen makes a model with one retained mode and no damping (reduced
   plant), an impulse sets it swinging, beamloop's bangbang1 brakes it; the turning points of the
   tip (T_tip q) must fall by T_tip 2 U |b| / w^2 per half cycle within 1 % (the switch is decided
   on the sample grid, Delta = tau / 64 here: an error of order (w Delta)^2), and the motion stops
   inside the dead band |q| <= U |b| / w^2.
2. Independent simulation. The default model's full 20-DOF plant integrated here from model.json's
   M, K, g, f and Rayleigh alpha, beta alone (scipy's expm of the continuous system over Delta; not
   beamgen's ZOH, not plant/sim), with the same law on the modal rates T' M d' of the lowest one
   and two retained modes and the paper's pulse: the tip at every sample instant within 1e-6 of
   the peak of beamloop's (exact to rounding but where a sign is decided on a rate within rounding
   of 0), and the RMS tip and settling time the report takes from it within 1e-6 and one sample.
"""
import json
import os
import subprocess
import sys
import tempfile
import unittest

import numpy as np
from scipy.linalg import expm

BUILD = sys.argv.pop(1)
sys.path.insert(0, os.path.join(BUILD, "python"))
from smartbeam.loop import run_loop  # noqa: E402
from smartbeam.metrics import tip_figures  # noqa: E402

BIN = os.path.join(BUILD, "bin")


def load(path):
    with open(path) as f:
        return json.load(f)


def beamgen(out, *sets, allow=False):
    cmd = [os.path.join(BIN, "beamgen"), "--out", out, "-q"] + (["--allow-unverified"] if allow else [])
    for s in sets:
        cmd += ["--set", s]
    subprocess.run(cmd, check=True)
    return os.path.join(out, "model.json")


class ClosedForm(unittest.TestCase):
    def test_one_undamped_mode(self):
        with tempfile.TemporaryDirectory() as d:
            model = beamgen(d, "model.modes=1", "damping.rayleigh_alpha=0", "damping.rayleigh_beta=0",
                            "control.structure=siso", "sampling.samples_per_period=64", "control.voltage_limit_v=inf",
                            allow=True)
            mo = load(model)
            w = 2 * np.pi * mo["natural_frequencies_hz"][0]
            b = mo["state_space"]["B"][1][0]            # Bq: the mode's input per volt
            e = mo["state_space"]["E"][1][0]            # its input per newton at the tip
            t_tip = mo["mode_shapes"][mo["full"]["tip_dof"]][0]
            delta = mo["sampling"]["delta_s"]
            amp_n = 1000.0                              # an impulse of amp_n * Delta N s at t = 0
            q0 = abs(e) * amp_n * delta / w             # the amplitude it gives
            U = q0 * w * w / (4 * abs(b) * 25)          # about 25 cycles to the dead band
            res = run_loop(model, runs={"bb": "bangbang1"}, plant="reduced", duration=0.4, limit="inf", bang_volts=U,
                           plant_args=["--disturbance", "impulse", "--dist-amplitude", repr(amp_n)])
            tip = res.runs["bb"]["tip_w"] / t_tip       # q itself
            # turning points: |q| at the samples where q' changes sign (the sample nearest the extreme)
            v = res.runs["bb"]["tip_v"] / t_tip
            turn = np.flatnonzero(np.sign(v[1:]) != np.sign(v[:-1])) + 1
            amps = np.abs(tip[turn])
            band = U * abs(b) / w ** 2
            live = amps > 3 * band                      # before the motion reaches the dead band
            self.assertGreater(live.sum(), 30, "too few half cycles to fit")
            k = np.arange(live.sum())
            slope = np.polyfit(k, amps[live], 1)[0]
            want = -2 * U * abs(b) / w ** 2
            print("one undamped mode: amplitude falls %.6g per half cycle, closed form %.6g (%.3g %% off); "
                  "dead band %.3g, final |q| %.3g" % (slope, want, 100 * (slope / want - 1), band, np.abs(tip[-200:]).max()))
            self.assertAlmostEqual(slope / want, 1.0, delta=0.01)
            self.assertLess(np.abs(tip[-200:]).max(), 1.5 * band)


def simulate_full(mo, K, U, periods, N, pulse_n=10.0, pulse_s=0.06):
    """The bang-bang reference on the full plant, from model.json's M, K, g, f, alpha, beta only."""
    f_ = mo["full"]
    M, Kk = np.array(f_["M"]), np.array(f_["K"])
    g, fv = np.array(f_["g"]), np.array(f_["f"]).reshape(-1)
    C = f_["rayleigh_alpha"] * M + f_["rayleigh_beta"] * Kk
    nd, m = M.shape[0], g.shape[1]
    Mi = np.linalg.inv(M)
    A = np.block([[np.zeros((nd, nd)), np.eye(nd)], [-Mi @ Kk, -Mi @ C]])
    B = np.vstack([np.zeros((nd, m + 1)), Mi @ np.column_stack([g, fv])])
    delta = mo["sampling"]["delta_s"]
    Z = np.zeros((2 * nd + m + 1, 2 * nd + m + 1))
    Z[:2 * nd, :2 * nd], Z[:2 * nd, 2 * nd:] = A * delta, B * delta
    X = expm(Z)
    Phi, Gam = X[:2 * nd, :2 * nd], X[:2 * nd, 2 * nd:]
    T = np.array(mo["mode_shapes"])                 # ndof x r, mass-normalised
    Bq = T.T @ g                                    # r x m
    W = T[:, :K].T @ M                              # modal rates of the lowest K modes: W d'
    tip = mo["full"]["tip_dof"]
    j_off = int(round(pulse_s / delta))
    x = np.zeros(2 * nd)
    out = np.empty(periods * N)
    for i in range(periods * N):
        out[i] = x[tip]
        s = Bq[:K].T @ (W @ x[nd:])
        u = np.where(s > 0, -U, np.where(s < 0, U, 0.0))
        x = Phi @ x + Gam @ np.append(u, pulse_n if i < j_off else 0.0)
    return out


class Independent(unittest.TestCase):
    def test_full_plant(self):
        with tempfile.TemporaryDirectory() as d:
            model = beamgen(d)
            mo = load(model)
            res = run_loop(model, runs={"bb1": "bangbang1", "bb2": "bangbang2"}, plant="full", duration=1.0)
            N, periods = res.summary["N"], res.summary["periods"]
            U = mo["controller"]["voltage_limit_v"]
            for K in (1, 2):
                mine = simulate_full(mo, K, U, periods, N)
                theirs = res.runs["bb%d" % K]["tip_w"]
                peak = np.abs(theirs).max()
                dev = np.abs(mine - theirs).max() / peak
                fa = tip_figures(res.t, theirs, 0.06, 0.05)
                fb = tip_figures(res.t, mine, 0.06, 0.05)
                print("bangbang%d on the full plant: beamloop against numpy/scipy: max |difference| %.3g of the peak; "
                      "RMS %.6g / %.6g m, settling %s / %s s" % (K, dev, fa["rms_m"], fb["rms_m"], fa["settling_time_s"],
                                                                 fb["settling_time_s"]))
                self.assertLess(dev, 1e-6)
                self.assertAlmostEqual(fa["rms_m"] / fb["rms_m"], 1.0, delta=1e-6)
                self.assertAlmostEqual(fa["settling_time_s"], fb["settling_time_s"], delta=1.01 * res.delta_s)


if __name__ == "__main__":
    unittest.main(verbosity=2)
