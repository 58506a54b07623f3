"""gains.json (format smartbeam-mrof-gains, version 2), the gain table beamgen writes for beamctl:
loaded, its shapes and values checked, and its gains_sha256 recomputed (the canonical text of
controller/law/mrof_gains_load.h), as beamctl does. Every refusal is a FileFormatError naming the file
and the key, e.g. "out/gains.json: F_y: expected 2 x 32 matrix, got 3 rows".

    from smartbeam.gains import load_gains
    g = load_gains("out/gains.json")        # g.F_y (m x N p), g.tau_s, g.voltage_limit_v (None: none), ...
    g                                       # <Gains out/gains.json: mimo n=12 m=2 p=2 N=16, tau=1 ms, ...>
    g.to_scipy()                            # the lifted system over tau (Phi_tau, Gamma_tau, C0, D0)
"""

import hashlib

import numpy as np

from .jsonfile import Fields, FileFormatError, canonical_matrix, read_json
from .numfmt import fduration
from .systems import Matrices, Systems, modal_state_names, short, verdict

FORMAT = "smartbeam-mrof-gains"
VERSION = 2  # 2: latch_periods, F_ahead, f0_second
MAX_BYTES = 16 << 20  # as beamctl's loader (MROF_GAINS_MAX_BYTES)
TAU_RANGE_S = (1e-6, 1.0)  # the loaders' bounds (README, "Outputs")
MIN_DELTA_S = 1e-7

# (name, rows, cols) of the law's matrices, in the order of the hash text; n, m, p, Np, q below.
MATRICES = (("Phi_tau", "n", "n"), ("Gamma_tau", "n", "m"), ("C0", "Np", "n"), ("D0", "Np", "m"),
            ("Ly", "n", "Np"), ("Lu", "n", "m"), ("P", "m", "n"), ("PGamma_inv", "m", "m"), ("F_y", "m", "Np"),
            ("F_u", "m", "m"), ("F_ahead", "m", "m"), ("F_x", "m", "n"), ("S_y", "m", "Np"), ("S_u", "m", "m"))
VECTORS = ("f0", "f0_first", "f0_second", "zeta0", "o0", "delta_zeta", "delta_o")


class Gains(Systems):
    """A checked gain table. Matrices and vectors are float numpy arrays named as in the file
    (Phi_tau, Gamma_tau, GammaE_tau, C0, D0, Ly, Lu, P, PGamma_inv, F_y, F_u, F_ahead, F_x, S_y, S_u;
    f0, f0_first, f0_second, zeta0, o0, delta_zeta, delta_o); n, m, p, N, Np the dimensions; tau_s,
    delta_s [s]; latch_periods the timing contract (the command computed from the samples of
    period k-1 is latched at (k + latch_periods) tau);
    voltage_limit_v [V] or None (no limit); sliding_poles, equivalent_control_poles (complex
    arrays, z-plane); verification (the file's object, or None); raw: the whole parsed file.
    to_scipy() / to_control(): the plant as the law sees it (matrices())."""

    def matrices(self):
        """The plant as the law sees it, as Matrices: over the control period, x(k+1) = Phi_tau
        x(k) + Gamma_tau u(k), and the N samples of period k stacked, y(k) = C0 x(k) + D0 u(k)
        (Np = N p outputs, sample-major: "S1[0]", "S2[0]", "S1[1]", ...; u(k) the voltages held
        over period k), dt = tau_s. (A gain table has no continuous model: Model.matrices has it.)"""
        outputs = ["%s[%d]" % (s, j) for j in range(self.N) for s in self.sensors]
        return Matrices(self.Phi_tau.copy(), self.Gamma_tau.copy(), self.C0.copy(), self.D0.copy(), self.tau_s,
                        list(self.actuators), outputs, modal_state_names(self.n))

    def _system_name(self):
        return "beam over tau"

    def __repr__(self):
        limit = "no limit" if self.voltage_limit_v is None else "limit %g V" % self.voltage_limit_v
        return ("<Gains %s: %s n=%d m=%d p=%d N=%d, tau=%s, latch_periods=%d, %s, n*=%d, model %s config %s gains %s, %s>" % (
            self.path, self.structure, self.n, self.m, self.p, self.N, fduration(self.tau_s), self.latch_periods, limit,
            self.n_star,
            short(self.model_sha256), short(self.config_sha256), short(self.gains_sha256), verdict(self.verification)))


def gains_hash(g):
    """gains_sha256 of a table: SHA-256 of the canonical text beamgen hashes (output.cpp gains_hash)."""
    def num(x):
        return "inf" if x is None else "%.17g" % x
    t = "model_sha256:%s;structure:%s;dims:%d,%d,%d,%d;" % (g.model_sha256, g.structure, g.n, g.m, g.p, g.N)
    t += "tau_s:%s;delta_s:%s;observability_index:%d;n_star:%d;rearm:%d;voltage_limit_v:%s;" % (
        num(g.tau_s), num(g.delta_s), g.observability_index, g.n_star, 1 if g.rearm else 0, num(g.voltage_limit_v))
    t += "latch_periods:%d;" % g.latch_periods
    for name, _, _ in MATRICES:
        t += canonical_matrix(name, getattr(g, name))
    for name in VECTORS:
        t += canonical_matrix(name, getattr(g, name).reshape(-1, 1))
    return hashlib.sha256(t.encode()).hexdigest()


def gains_from_json(path, obj, prefix="", check_hash=True):
    """A Gains from the parsed JSON object obj of file path (prefix: its key in that file, e.g.
    "controller." inside model.json)."""
    f = Fields(path, obj, prefix)
    g = f.head(FORMAT, VERSION, Gains())
    g.gains_sha256 = f.hexdigest("gains_sha256")
    g.structure = f.string("structure", ("mimo", "siso"))
    d = f.sub("dims")
    g.n, g.m, g.p = d.integer("n", 1, 4096), d.integer("m", 1, 64), d.integer("p", 1, 64)
    g.N, g.Np = d.integer("N", 1, 4096), d.integer("Np", 1, 1 << 20)
    if g.Np != g.N * g.p:
        d.fail("Np", "%d: expected N * p = %d" % (g.Np, g.N * g.p))
    if g.m > g.n:
        d.fail("m", "%d: more actuators than states (n = %d)" % (g.m, g.n))
    if f.integer("N") != g.N:
        f.fail("N", "%d: differs from dims.N = %d" % (f.integer("N"), g.N))
    for key, count in (("actuators", g.m), ("sensors", g.p)):
        names = f.raw(key)
        if not isinstance(names, list) or len(names) != count or not all(isinstance(x, str) for x in names):
            f.fail(key, "expected %d names (strings), got %s" % (count, names))
        setattr(g, key, list(names))
    g.tau_s = f.number("tau_s", *TAU_RANGE_S)
    g.delta_s = f.number("delta_s", MIN_DELTA_S)
    if abs(g.delta_s - g.tau_s / g.N) > 1e-12 * g.tau_s:
        f.fail("delta_s", "%r: expected tau_s / N = %r" % (g.delta_s, g.tau_s / g.N))
    g.observability_index = f.integer("observability_index", 1, g.N)
    size = {"n": g.n, "m": g.m, "Np": g.Np}
    for name, r, c in MATRICES:
        setattr(g, name, f.matrix(name, size[r], size[c]))
    g.GammaE_tau = f.matrix("GammaE_tau", g.n, None)
    for name in VECTORS:
        setattr(g, name, f.vector(name, g.m))
    for name in ("delta_zeta", "delta_o"):
        v = getattr(g, name)
        if (v < 0).any():
            f.fail(name, "%s: a negative bound" % v.tolist())
    g.n_star = f.integer("n_star", 1)
    g.latch_periods = f.integer("latch_periods", 0, 1)
    if g.latch_periods == 0 and (g.F_ahead.any() or g.f0_second.any()):
        f.fail("F_ahead", "not zero with latch_periods = 0 (no command is sent ahead)")
    g.rearm = f.boolean("rearm")
    g.voltage_limit_v = f.number("voltage_limit_v", 0.0, null=True)
    if g.voltage_limit_v == 0.0:
        f.fail("voltage_limit_v", "0: expected a positive limit, or null for none")
    g.sliding_poles = f.complex_list("sliding_poles") if f.has("sliding_poles") else None
    g.equivalent_control_poles = (f.complex_list("equivalent_control_poles")
                                  if f.has("equivalent_control_poles") else None)
    g.surface_design = f.string("surface_design") if f.has("surface_design") else None
    g.verification = None
    if f.has("verification"):
        v = f.sub("verification")
        if v.boolean("verified"):
            v.boolean("passed")
            v.boolean("deployable")
            v.number("max_radius", 0.0)
        g.verification = v.obj
    # the law's own identity: P Gamma_tau PGamma_inv = I (beamctl's check, MROF_PGAMMA_TOL 1e-6)
    err = np.abs(g.P @ g.Gamma_tau @ g.PGamma_inv - np.eye(g.m)).max()
    if not err <= 1e-6:
        f.fail("PGamma_inv", "P Gamma_tau PGamma_inv differs from I by %.3g (tolerance 1e-6)" % err)
    if check_hash:
        h = gains_hash(g)
        if h != g.gains_sha256:
            f.fail("gains_sha256", "the file says %s, but its tables hash to %s (edited after beamgen wrote it?)"
                   % (g.gains_sha256, h))
    return g


def load_gains(path, check_hash=True):
    """The checked gain table of file path (gains.json). check_hash False: a table whose
    gains_sha256 no longer matches (edited by hand) is loaded all the same."""
    return gains_from_json(path, read_json(path, MAX_BYTES), check_hash=check_hash)


__all__ = ["Gains", "FileFormatError", "load_gains", "gains_from_json", "gains_hash", "FORMAT", "VERSION"]
