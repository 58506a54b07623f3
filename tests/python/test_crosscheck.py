#!/usr/bin/python3
"""Cross-checks of beamgen's discrete tables with a control library, on beamgen's own output:

  c2d    the zero-order hold of the model's continuous (A, [B E]) over Delta (model.json
         state_space.zoh: Phi, Gamma, GammaE) and over tau (gains.json Phi_tau, Gamma_tau,
         GammaE_tau), and the output stack C0 (blocks C Phi^j). Compared in the states scaled by
         diag(omega, 1) that beamgen discretises in (entries of order 1; an input column scaled to
         unit norm): max abs difference <= C2D_TOL.
  dlqr   the LQR surface (surface.method = "lqr"): the regular form of the table's own Phi_tau,
         Gamma_tau built here (numpy QR of the scaled Gamma_tau), dlqr on the reduced sliding
         dynamics with the configuration's weights, the surface P = [K I] T_r S. P itself is
         defined up to an orthogonal m x m factor (the basis of the QR), the law is not:
         F_x = -(P Gamma_tau)^-1 P Phi_tau must equal the table's, max |difference| / max |F_x|
         <= LAW_TOL; the closed-loop poles of dlqr equal the table's sliding_poles within POLE_TOL.
  place  the paper's design (surface.method = "poles"): the wanted poles, computed here from the
         configuration and the model's omega, equal the table's sliding_poles within POLE_TOL;
         with one actuator (SISO) the placement is unique: F_x from place equals the table's
         within LAW_TOL; with two (MIMO) it is not, and both surfaces must give the same
         equivalent-control closed loop: the eigenvalues of Phi_tau + Gamma_tau F_x, place's and
         the table's, each the wanted poles and m zeros, within POLE_TOL.

  systems  Model.to_control() / to_scipy() (continuous, over Delta, over tau, with and without the
         disturbance input) hold exactly the matrices of model.json and gains.json they came from,
         with their sampling time and (python-control) the signal names; the library's own ZOH of
         the continuous system is the Delta and the tau system within C2D_TOL; Gains.to_*()'s
         lifted system over tau (Phi_tau, Gamma_tau, C0, D0), simulated by the library, gives
         the same samples as the model's Delta system simulated sample by sample (SIM_TOL).

Backends: "control" (python-control from PyPI, in the project's .venv made by
tools/install_deps.sh: control.c2d, control.dlqr, control.place, control.forced_response; the
test exits 77, reported by ctest as skipped with the reason, when it is not importable) and
"scipy" (Debian's python3-scipy: scipy.signal.cont2discrete, solve_discrete_are,
scipy.signal.place_poles, dlsim; python-control calls the same routines when slycot is absent).

usage: test_crosscheck.py control|scipy BUILD/python BEAMGEN SOURCE_DIR [unittest arguments]
"""

import os
import shutil
import subprocess
import sys
import tempfile
import tomllib
from itertools import count
import unittest

import numpy as np

# Tolerances: measured (scipy 1.10.1, python-control 0.10.2, the shipped configurations) up to
# 2.4e-14 (c2d, Phi_tau), 7.2e-16 (F_x) and 3.0e-15 (poles); the margins of 40x and more leave room
# for another LAPACK. What they catch: lqr_q 1 % off moves F_x by 2.4e-3 (relative) and the poles
# by 1.4e-3; omega_1^2 off by 1e-9 (relative) moves the scaled Phi_tau by 8.8e-10.
C2D_TOL = 1e-12   # scaled ZOH matrices: beamgen's Pade in scaled states against the library's expm
LAW_TOL = 1e-10   # F_x, relative to its largest entry
POLE_TOL = 1e-11  # z-plane poles (|z| <= 1)
SIM_TOL = 1e-9    # 8 periods of the lifted system against 8 N steps over Delta, relative to the largest sample
SKIP = 77

BACKEND = PYDIR = BEAMGEN = SRC = None
lib = None  # the backend below
model = gains = None
WORK = None
RESULTS = []
RUN = count()


class ControlBackend:
    def __init__(self):
        import control
        self.control = control
        self.name = "python-control %s" % control.__version__

    def c2d(self, A, B, dt):
        n, m = B.shape
        d = self.control.c2d(self.control.ss(A, B, np.eye(n), np.zeros((n, m))), dt, method="zoh")
        return np.asarray(d.A), np.asarray(d.B)

    def dlqr(self, A, B, Q, R):
        K, _, E = self.control.dlqr(A, B, Q, R)
        return np.asarray(K), np.asarray(E)

    def place(self, A, B, poles):
        return np.asarray(self.control.place(A, B, poles))

    def system(self, obj, *args, **kwargs):
        """(A, B, C, D, dt (None: continuous), (input, output, state names)) of obj.to_control()."""
        s = obj.to_control(*args, **kwargs)
        return (np.asarray(s.A), np.asarray(s.B), np.asarray(s.C), np.asarray(s.D), None if s.dt == 0 else s.dt,
                (s.input_labels, s.output_labels, s.state_labels)), s

    def discretize(self, s, dt):
        d = s.sample(dt, method="zoh")
        return np.asarray(d.A), np.asarray(d.B)

    def simulate(self, s, u, x0):
        return np.asarray(self.control.forced_response(s, U=u.T, X0=x0, squeeze=False).outputs).T


class ScipyBackend:
    def __init__(self):
        import scipy
        import scipy.linalg
        import scipy.signal
        self.linalg, self.signal = scipy.linalg, scipy.signal
        self.name = "scipy %s" % scipy.__version__

    def c2d(self, A, B, dt):
        n, m = B.shape
        Ad, Bd, _, _, _ = self.signal.cont2discrete((A, B, np.eye(n), np.zeros((n, m))), dt, method="zoh")
        return Ad, Bd

    def dlqr(self, A, B, Q, R):
        X = self.linalg.solve_discrete_are(A, B, Q, R)
        K = np.linalg.solve(R + B.T @ X @ B, B.T @ X @ A)
        return K, np.linalg.eigvals(A - B @ K)

    def place(self, A, B, poles):
        return self.signal.place_poles(A, B, poles).gain_matrix

    def system(self, obj, *args, **kwargs):
        """(A, B, C, D, dt (None: continuous), None (no names)) of obj.to_scipy()."""
        s = obj.to_scipy(*args, **kwargs)
        return (s.A, s.B, s.C, s.D, s.dt if isinstance(s, self.signal.dlti) else None, None), s

    def discretize(self, s, dt):
        d = s.to_discrete(dt, method="zoh")
        return d.A, d.B

    def simulate(self, s, u, x0):
        return self.signal.dlsim(s, u, x0=x0)[1]


def generate(name, config, sets, allow=False):
    d = os.path.join(WORK, name)
    cmd = [BEAMGEN, "--out", d, "--quiet", "--config", config] + [a for k, v in sets.items() for a in ("--set", "%s=%s" % (k, v))]
    if allow:
        cmd.append("--allow-unverified")
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    if p.returncode != 0:
        raise RuntimeError("beamgen %s: exit %d: %s" % (" ".join(cmd), p.returncode, p.stderr))
    with open(config, "rb") as f:
        cfg = tomllib.load(f)
    for k, v in sets.items():  # the same overrides in the parsed configuration
        sec, key = k.split(".")
        cfg[sec][key] = tomllib.loads("v = %s" % v)["v"] if not v.isidentifier() else v
    return cfg, model.load_model(os.path.join(d, "model.json")), gains.load_gains(os.path.join(d, "gains.json"))


def scaling(mo):
    return np.concatenate([mo.omega, np.ones(mo.n // 2)])


def scaled_diff(S, X, Y, inputs=False):
    """max |S (X - Y) S^-1| for a state matrix; for an input matrix, the columns of S X and S Y
    divided by the norms of S Y's."""
    if inputs:
        SY = S[:, None] * Y
        nrm = np.linalg.norm(SY, axis=0)
        nrm[nrm == 0] = 1
        return float(np.abs((S[:, None] * X - SY) / nrm).max())
    return float(np.abs(S[:, None] * (X - Y) / S[None, :]).max())


def regular_form(g, S):
    """T_r and the reduced sliding dynamics (P11, P12) of the table's Phi_tau, Gamma_tau in the
    scaled states: T_r = [Q2^T; Q1^T] from the QR of S Gamma_tau."""
    n, m = g.n, g.m
    Q, _ = np.linalg.qr(S[:, None] * g.Gamma_tau, mode="complete")
    Tr = np.vstack([Q[:, m:].T, Q[:, :m].T])
    Pb = Tr @ (S[:, None] * g.Phi_tau / S[None, :]) @ Tr.T
    q = n - m
    return Tr, Pb[:q, :q], Pb[:q, q:]


def law_of_surface(g, K, Tr, S):
    """F_x = -(P Gamma_tau)^-1 P Phi_tau of the surface P = [K I] T_r S."""
    P = np.hstack([K, np.eye(g.m)]) @ Tr @ np.diag(S)
    return -np.linalg.solve(P @ g.Gamma_tau, P @ g.Phi_tau)


def match_poles(a, b):
    """max over a of the distance to its nearest unused pole of b (same count)."""
    a, b = list(np.asarray(a, complex)), list(np.asarray(b, complex))
    assert len(a) == len(b), (len(a), len(b))
    worst = 0.0
    for z in a:
        i = int(np.argmin([abs(z - w) for w in b]))
        worst = max(worst, abs(z - b.pop(i)))
    return worst


def wanted_poles(cfg, mo, q):
    """The sliding poles beamgen places (tools/beamgen/mrof.cpp default_poles): damping ratio zeta
    at frequency_scale * omega_k of modes k = 1, 2, ..., z = exp(s tau); a real pole at the next
    mode when q is odd; explicit z-plane poles (conjugates implied) when given."""
    s = cfg["surface"]
    if s["poles"]:
        out = []
        for re, im in s["poles"]:
            out.append(complex(re, im))
            if im != 0:
                out.append(complex(re, -im))
        return np.array(out)
    zt, fs, tau, om = s["damping_ratio"], s["frequency_scale"], mo.tau_s, mo.omega
    z, k = [], 0
    while len(z) + 1 < q:
        w = fs * om[min(k, om.size - 1)]
        if zt < 1:
            s1 = complex(-zt * w, w * np.sqrt(1 - zt * zt))
            pair = (s1, s1.conjugate())
        else:
            pair = (-w * (zt - np.sqrt(zt * zt - 1)), -w * (zt + np.sqrt(zt * zt - 1)))
        z += [np.exp(x * tau) for x in pair]
        k += 1
    if len(z) < q:
        z.append(np.exp(-fs * om[min(len(z) // 2, om.size - 1)] * tau))
    return np.array(z)


def record(case, check, value, tol):
    RESULTS.append((case, check, value, tol))


class Crosscheck(unittest.TestCase):

    def check_c2d(self, case, mo, g):
        S = scaling(mo)
        BE = np.hstack([mo.B, mo.E])
        Phi, G = lib.c2d(mo.A, BE, mo.delta_s)
        Phit, Gt = lib.c2d(mo.A, BE, mo.tau_s)
        m = mo.m
        rows = [("Phi (Delta) vs model.json zoh.Phi", scaled_diff(S, Phi, mo.Phi)),
                ("Gamma (Delta) vs zoh.Gamma", scaled_diff(S, G[:, :m], mo.Gamma, True)),
                ("GammaE (Delta) vs zoh.GammaE", scaled_diff(S, G[:, m:], mo.GammaE, True)),
                ("Phi_tau vs gains.json Phi_tau", scaled_diff(S, Phit, g.Phi_tau)),
                ("Gamma_tau vs gains.json Gamma_tau", scaled_diff(S, Gt[:, :m], g.Gamma_tau, True)),
                ("GammaE_tau vs gains.json GammaE_tau", scaled_diff(S, Gt[:, m:], g.GammaE_tau, True))]
        # C0: blocks C Phi^j, relative to the largest entry of each block row's sensor
        C0 = np.vstack([mo.C @ np.linalg.matrix_power(Phi, j) for j in range(g.N)])
        rows.append(("C0 = [C; C Phi; ...] vs gains.json C0",
                     float(np.abs((C0 - g.C0) / S[None, :]).max() / np.abs(g.C0 / S[None, :]).max())))
        for what, v in rows:
            record(case, "c2d: " + what, v, C2D_TOL)
            self.assertLessEqual(v, C2D_TOL, "%s: %s" % (case, what))

    def test_lqr_surfaces(self):
        cfg_path = os.path.join(SRC, "tools", "config", "beam.toml")
        for case, sets in (("default (LQR, MIMO)", {}),
                           ("default, SISO on 3 modes", {"control.structure": "siso", "model.modes": "3"}),
                           ("default, mode weights [1, 4, 1, 1, 0.5, 1]",
                            {"surface.lqr_mode_weights": "[1.0, 4.0, 1.0, 1.0, 0.5, 1.0]"})):
            with self.subTest(case):
                cfg, mo, g = generate("lqr%d" % next(RUN), cfg_path, sets, allow="model.modes" in sets)
                self.assertEqual(cfg["surface"]["method"], "lqr")
                self.check_c2d(case, mo, g)
                S = scaling(mo)
                Tr, P11, P12 = regular_form(g, S)
                q, r = g.n - g.m, g.n // 2
                w = np.ones(g.n)
                for i, x in enumerate(cfg["surface"]["lqr_mode_weights"][:r]):
                    w[i] = w[r + i] = x
                Wz = Tr @ np.diag(w) @ Tr.T
                K, E = lib.dlqr(P11, P12, cfg["surface"]["lqr_q"] * Wz[:q, :q], cfg["surface"]["lqr_r"] * np.eye(g.m))
                Fx = law_of_surface(g, K, Tr, S)
                rel = float(np.abs(Fx - g.F_x).max() / np.abs(g.F_x).max())
                record(case, "dlqr: F_x = -(P Gamma_tau)^-1 P Phi_tau vs the table's", rel, LAW_TOL)
                self.assertLessEqual(rel, LAW_TOL, case)
                dp = match_poles(E, g.sliding_poles)
                record(case, "dlqr: closed-loop poles vs sliding_poles", dp, POLE_TOL)
                self.assertLessEqual(dp, POLE_TOL, case)

    def test_placed_surfaces(self):
        cfg_path = os.path.join(SRC, "tools", "config", "beam-paper.toml")
        for case, sets in (("paper (poles, MIMO)", {}), ("paper, SISO", {"control.structure": "siso"})):
            with self.subTest(case):
                cfg, mo, g = generate("poles%d" % next(RUN), cfg_path, sets, allow=True)
                self.assertEqual(cfg["surface"]["method"], "poles")
                self.check_c2d(case, mo, g)
                S = scaling(mo)
                Tr, P11, P12 = regular_form(g, S)
                want = wanted_poles(cfg, mo, g.n - g.m)
                dp = match_poles(want, g.sliding_poles)
                record(case, "poles: wanted (from the configuration) vs sliding_poles", dp, POLE_TOL)
                self.assertLessEqual(dp, POLE_TOL, case)
                K = lib.place(P11, P12, want)
                Fx = law_of_surface(g, K, Tr, S)
                if g.m == 1:
                    rel = float(np.abs(Fx - g.F_x).max() / np.abs(g.F_x).max())
                    record(case, "place: F_x (unique with one input) vs the table's", rel, LAW_TOL)
                    self.assertLessEqual(rel, LAW_TOL, case)
                # the equivalent-control closed loop, in the scaled states: the wanted poles and m zeros
                want0 = np.concatenate([want, np.zeros(g.m)])
                for who, F in (("place's", Fx), ("the table's", g.F_x)):
                    Acl = S[:, None] * (g.Phi_tau + g.Gamma_tau @ F) / S[None, :]
                    d = match_poles(np.linalg.eigvals(Acl), want0)
                    record(case, "place: eig(Phi_tau + Gamma_tau F_x), %s F_x, vs wanted + %d zeros" % (who, g.m), d,
                           POLE_TOL)
                    self.assertLessEqual(d, POLE_TOL, "%s: %s" % (case, who))

    def test_systems(self):
        cfg_path = os.path.join(SRC, "tools", "config", "beam.toml")
        _, mo, g = generate("systems%d" % next(RUN), cfg_path, {})
        case = "default (LQR, MIMO)"
        r = ["r"] if mo.q == 1 else ["r%d" % (i + 1) for i in range(mo.q)]
        states = ["a%d" % (i + 1) for i in range(mo.n // 2)] + ["da%d" % (i + 1) for i in range(mo.n // 2)]
        want = {"continuous": (mo.A, mo.B, mo.E, None), "delta": (mo.Phi, mo.Gamma, mo.GammaE, mo.delta_s),
                "tau": (g.Phi_tau, g.Gamma_tau, g.GammaE_tau, mo.tau_s)}
        made = {}
        for sampling, (A, B, E, dt) in want.items():
            for dist in (False, True):
                what = "%s%s" % (sampling, " with the disturbance" if dist else "")
                (sA, sB, sC, sD, sdt, names), made[sampling, dist] = lib.system(mo, sampling, disturbance=dist)
                np.testing.assert_array_equal(sA, A, err_msg=what)
                np.testing.assert_array_equal(sB, np.hstack([B, E]) if dist else B, err_msg=what)
                np.testing.assert_array_equal(sC, mo.C, err_msg=what)
                np.testing.assert_array_equal(sD, np.zeros((mo.p, mo.m + (mo.q if dist else 0))), err_msg=what)
                self.assertEqual(sdt, dt, what)
                if names is not None:
                    self.assertEqual(list(names[0]), mo.inputs + (r if dist else []), what)
                    self.assertEqual(list(names[1]), mo.outputs, what)
                    self.assertEqual(list(names[2]), states, what)
        with self.assertRaises(ValueError):
            mo.to_scipy("seconds")
        # the library's own zero-order hold of the continuous system: the Delta and the tau systems
        S = scaling(mo)
        for sampling in ("delta", "tau"):
            Ad, Bd = lib.discretize(made["continuous", True], want[sampling][3])
            for what, v in (("A", scaled_diff(S, Ad, want[sampling][0])),
                            ("B", scaled_diff(S, Bd, np.hstack(want[sampling][1:3]), True))):
                record(case, "to_*(): the library's ZOH of the continuous system vs %s (%s)" % (sampling, what), v, C2D_TOL)
                self.assertLessEqual(v, C2D_TOL, "%s %s" % (sampling, what))
        # the table's lifted system over tau against the model's over Delta, sample by sample
        (A, B, C, D, dt, names), lifted = lib.system(g)
        for got, exp, what in ((A, g.Phi_tau, "Phi_tau"), (B, g.Gamma_tau, "Gamma_tau"), (C, g.C0, "C0"), (D, g.D0, "D0")):
            np.testing.assert_array_equal(got, exp, err_msg=what)
        self.assertEqual(dt, g.tau_s)
        if names is not None:
            self.assertEqual(list(names[0]), g.actuators)
            self.assertEqual(list(names[1])[:g.p + 1], ["%s[0]" % s for s in g.sensors] + ["%s[1]" % g.sensors[0]])
        rng = np.random.default_rng(7)
        K = 8
        u = rng.standard_normal((K, g.m)) * 50.0
        x0 = rng.standard_normal(g.n) * 1e-4 / S
        y_lifted = lib.simulate(lifted, u, x0).reshape(K * g.N, g.p)
        y_delta = lib.simulate(made["delta", False], np.repeat(u, g.N, axis=0), x0)
        v = float(np.abs(y_lifted - y_delta).max() / np.abs(y_delta).max())
        record(case, "Gains.to_*() over tau vs Model.to_*('delta'), %d periods simulated" % K, v, SIM_TOL)
        self.assertLessEqual(v, SIM_TOL)


def setUpModule():
    global WORK
    WORK = tempfile.mkdtemp(prefix="smartbeam-crosscheck-")


def tearDownModule():
    print("\ncross-checks with %s (value / tolerance):" % lib.name)
    for case, check, v, tol in RESULTS:
        print("  %-44s %-74s %.3g  (<= %.0e)" % (case, check, v, tol))
    if WORK:
        shutil.rmtree(WORK, ignore_errors=True)


if __name__ == "__main__":
    if len(sys.argv) < 5 or sys.argv[1] not in ("control", "scipy"):
        sys.exit("usage: test_crosscheck.py control|scipy BUILD/python BEAMGEN SOURCE_DIR [unittest args]")
    BACKEND = sys.argv[1]
    PYDIR, BEAMGEN, SRC = (os.path.abspath(a) for a in sys.argv[2:5])
    sys.dont_write_bytecode = True
    sys.path.insert(0, PYDIR)
    from smartbeam import gains, model  # noqa: E402
    try:
        lib = ControlBackend() if BACKEND == "control" else ScipyBackend()
    except ImportError as e:
        print("SKIP: %s is not importable by %s (%s). Debian 12 has no python3-control; python-control "
              "comes from PyPI into the project's .venv: run tools/install_deps.sh (it says why it could not), "
              "then configure again (cmake -S . -B BUILD: the test takes .venv/bin/python3 where it exists; "
              "-DSMARTBEAM_PYTHON_CONTROL=PYTHON names another interpreter)." % (
                  "python-control" if BACKEND == "control" else "scipy", sys.executable, e))
        sys.exit(SKIP)
    print("backend: %s (%s)" % (lib.name, sys.executable))
    unittest.main(argv=[sys.argv[0]] + sys.argv[5:], verbosity=2)
