"""model.json (format smartbeam-model, version 1), the beam model beamgen writes for beamsim and for
people: loaded, its shapes and values checked, its model_sha256 recomputed over A, B, C, E (the
canonical text of plant/sim/plant_model.h), and the gain table under "controller" loaded as a Gains.
Every refusal is a FileFormatError naming the file and the key, e.g.
"out/model.json: state_space.B: expected 6 x 2 matrix, got 5 rows".

    from smartbeam.model import load_model
    mo = load_model("out/model.json")   # mo.A, mo.B, mo.C, mo.E (continuous), mo.Phi, mo.Gamma (ZOH over Delta),
                                        # mo.tau_s, mo.N, mo.omega [rad/s], mo.full (dict or None), mo.gains
    mo                                  # <Model out/model.json: n=12 m=2 p=2 q=1, 6 modes ..., tau=1 ms N=16, ...>
    mo.to_scipy()                       # scipy.signal.StateSpace(A, B, C, D); "delta", "tau": discrete
    mo.to_control("tau", disturbance=True)  # python-control, over tau, inputs [u, r]
"""

import hashlib

import numpy as np

from .gains import MIN_DELTA_S, TAU_RANGE_S, gains_from_json
from .jsonfile import Fields, FileFormatError, canonical_matrix, read_json
from .numfmt import fduration
from .systems import SAMPLINGS, Matrices, Systems, disturbance_names, frequency_range, modal_state_names, short, verdict

FORMAT = "smartbeam-model"
VERSION = 1
MAX_BYTES = 512 << 20  # as beamsim's loader (PLANT_MODEL_MAX_BYTES)


class Model(Systems):
    """A checked model. n, m, p, q: states, actuators, sensors, disturbance inputs; A, B, C, E, D
    the continuous reduced model (x = [a; da/dt], a the mass-normalised modal coordinates);
    delta_s, Phi, Gamma, GammaE its exact zero-order hold over Delta; tau_s, N; omega [rad/s] and
    damping_ratios of the retained modes (omega from A: A = [0 I; -diag(omega^2) -C_r]);
    natural_frequencies_hz (all computed); mode_shapes (ndof x r) or None; full: {"ndof", "M",
    "K", "g", "b", "f", "alpha", "beta", "tip_dof"} as arrays when written, else None; gains: the
    table under "controller" (a smartbeam.gains.Gains); raw: the whole parsed file.
    to_scipy() / to_control(): its state-space systems (matrices() says which)."""

    def matrices(self, sampling="continuous", disturbance=False):
        """The model as Matrices (A, B, C, D, dt and the names), sampled as asked:
          "continuous"  x' = A x + B u, y = C x + D u (state_space.A, B, C, D), dt None;
          "delta"       the zero-order hold over Delta: x(k+1) = Phi x(k) + Gamma u(k), the same
                        C and D (state_space.zoh), dt = delta_s: y at each sample;
          "tau"         over the control period: the table's Phi_tau, Gamma_tau (controller.Phi_tau,
                        .Gamma_tau), the same C and D, dt = tau_s: y at each period's first sample.
        disturbance True: the disturbance (E, GammaE, GammaE_tau; input "r", the tip force [N])
        after the actuators' inputs, D padded with zeros. States a1..ar, da1..dar (x = [a; da/dt])."""
        if sampling not in SAMPLINGS:
            raise ValueError("sampling %r: expected one of %s" % (sampling, ", ".join(SAMPLINGS)))
        g = self.gains
        A, B, E, dt = {"continuous": (self.A, self.B, self.E, None), "delta": (self.Phi, self.Gamma, self.GammaE, self.delta_s),
                       "tau": (g.Phi_tau, g.Gamma_tau, g.GammaE_tau, self.tau_s)}[sampling]
        inputs, D = list(self.inputs), self.D
        if disturbance:
            B = np.hstack([B, E])
            D = np.hstack([D, np.zeros((self.p, self.q))])
            inputs += disturbance_names(self.q)
        return Matrices(A.copy(), B.copy(), self.C.copy(), D.copy(), dt, inputs, list(self.outputs), modal_state_names(self.n))

    def _system_name(self):
        return "beam"

    def __repr__(self):
        g = self.gains
        return ("<Model %s: n=%d m=%d p=%d q=%d, %d modes %s, tau=%s N=%d, model %s config %s, "
                "controller %s gains %s %s>" % (
                    self.path, self.n, self.m, self.p, self.q, self.n // 2, frequency_range(self.omega / (2 * np.pi)),
                    fduration(self.tau_s), self.N, short(self.model_sha256), short(self.config_sha256),
                    g.structure, short(g.gains_sha256), verdict(g.verification)))


def model_hash(A, B, C, E):
    """model_sha256: SHA-256 of A, B, C, E as beamgen prints them ("A:6x6:" then "%.17g," ... ";")."""
    t = canonical_matrix("A", A) + canonical_matrix("B", B) + canonical_matrix("C", C) + canonical_matrix("E", E)
    return hashlib.sha256(t.encode()).hexdigest()


def model_from_json(path, obj, check_hash=True):
    f = Fields(path, obj)
    mo = f.head(FORMAT, VERSION, Model())
    ss = f.sub("state_space")
    mo.n, mo.m, mo.p = ss.integer("n", 2, 4096), ss.integer("m", 1, 64), ss.integer("p", 1, 64)
    if mo.n % 2:
        ss.fail("n", "%d: expected an even count (x = [a; da/dt])" % mo.n)
    r = mo.n // 2
    mo.A = ss.matrix("A", mo.n, mo.n)
    mo.B = ss.matrix("B", mo.n, mo.m)
    mo.C = ss.matrix("C", mo.p, mo.n)
    mo.E = ss.matrix("E", mo.n, None)
    mo.q = mo.E.shape[1]
    mo.D = ss.matrix("D", mo.p, mo.m)
    if np.any(mo.D != 0):
        ss.fail("D", "expected zeros (the sensors see modal velocities, no feedthrough)")
    for key, count in (("inputs", mo.m), ("outputs", mo.p)):
        names = ss.raw(key)
        if not isinstance(names, list) or len(names) != count or not all(isinstance(x, str) for x in names):
            ss.fail(key, "expected %d names (strings), got %s" % (count, names))
        setattr(mo, key, list(names))
    w2 = -np.diag(mo.A[r:, :r])
    if not (np.all(w2 > 0) and np.array_equal(mo.A[r:, :r], np.diag(-w2))):
        ss.fail("A", "the lower left block is not -diag(omega^2) with omega^2 > 0 (A = [0 I; -K_r -C_r])")
    mo.omega = np.sqrt(w2)
    zoh = ss.sub("zoh")
    mo.delta_s = zoh.number("delta_s", MIN_DELTA_S)
    mo.Phi = zoh.matrix("Phi", mo.n, mo.n)
    mo.Gamma = zoh.matrix("Gamma", mo.n, mo.m)
    mo.GammaE = zoh.matrix("GammaE", mo.n, mo.q)
    sa = f.sub("sampling")
    mo.tau_s = sa.number("tau_s", *TAU_RANGE_S)
    mo.N = sa.integer("N", 1, 4096)
    if abs(mo.delta_s - mo.tau_s / mo.N) > 1e-12 * mo.tau_s:
        zoh.fail("delta_s", "%r: expected sampling.tau_s / sampling.N = %r" % (mo.delta_s, mo.tau_s / mo.N))
    if f.integer("retained_modes", 1) != r:
        f.fail("retained_modes", "%d: expected state_space.n / 2 = %d" % (f.integer("retained_modes"), r))
    mo.natural_frequencies_hz = f.vector("natural_frequencies_hz")
    if mo.natural_frequencies_hz.size < r:
        f.fail("natural_frequencies_hz", "%d entries, fewer than the %d retained modes" % (mo.natural_frequencies_hz.size, r))
    mo.damping_ratios = f.vector("damping_ratios", r)
    mo.mode_shapes = f.matrix("mode_shapes", None, r) if f.has("mode_shapes") else None
    mo.full = None
    if f.has("full"):
        fu = f.sub("full")
        ndof = fu.integer("ndof", 1)
        if fu.has("written") and fu.boolean("written"):
            mo.full = {"ndof": ndof, "M": fu.matrix("M", ndof, ndof), "K": fu.matrix("K", ndof, ndof),
                       "g": fu.matrix("g", ndof, mo.m), "b": fu.matrix("b", mo.p, ndof),
                       "f": fu.vector("f", ndof), "alpha": fu.number("rayleigh_alpha", 0.0),
                       "beta": fu.number("rayleigh_beta", 0.0), "tip_dof": fu.integer("tip_dof", 0, ndof - 1)}
            if mo.mode_shapes is not None and mo.mode_shapes.shape[0] != ndof:
                f.fail("mode_shapes", "%d rows: expected full.ndof = %d" % (mo.mode_shapes.shape[0], ndof))
    if check_hash:
        h = model_hash(mo.A, mo.B, mo.C, mo.E)
        if h != mo.model_sha256:
            f.fail("model_sha256", "the file says %s, but A, B, C, E hash to %s (edited after beamgen wrote it?)"
                   % (mo.model_sha256, h))
    mo.gains = gains_from_json(path, f.raw("controller"), "controller.", check_hash=check_hash)
    g = mo.gains
    for key, mine, theirs in (("model_sha256", mo.model_sha256, g.model_sha256), ("tau_s", mo.tau_s, g.tau_s),
                              ("dims.N", mo.N, g.N), ("dims.n", mo.n, g.n), ("dims.m", mo.m, g.m),
                              ("dims.p", mo.p, g.p)):
        if mine != theirs:
            raise FileFormatError(path, "controller." + key, "%s: the model's own is %s" % (theirs, mine))
    return mo


def load_model(path, check_hash=True):
    """The checked model of file path (model.json). check_hash False: the hashes are not
    recomputed (a model edited by hand is loaded all the same)."""
    return model_from_json(path, read_json(path, MAX_BYTES), check_hash=check_hash)


__all__ = ["Model", "FileFormatError", "load_model", "model_from_json", "model_hash", "FORMAT", "VERSION"]
