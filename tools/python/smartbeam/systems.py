"""The state-space systems of a Model or a Gains as scipy.signal or python-control objects, and the
one-line summaries (repr) of both. Neither library is needed to import smartbeam: each is
imported when a conversion asks for it.

    mo = load_model("out/x/mimo/gen/model.json")
    mo.to_scipy()                        # continuous (A, B, C, D): scipy.signal.StateSpace
    mo.to_scipy("delta")                 # the zero-order hold over Delta (Phi, Gamma), dt = Delta
    mo.to_scipy("tau", disturbance=True) # over tau (the table's Phi_tau, [Gamma_tau GammaE_tau])
    mo.to_control("delta")               # the same as a python-control StateSpace, signals named
    g = load_gains("out/x/mimo/gen/gains.json")
    g.to_scipy()                         # the controller's lifted view over tau: the N samples of
                                         # a period, (Phi_tau, Gamma_tau, C0, D0), dt = tau
"""

from collections import namedtuple

import numpy as np

SAMPLINGS = ("continuous", "delta", "tau")

Matrices = namedtuple("Matrices", "A B C D dt inputs outputs states")
Matrices.__doc__ = """A state-space system as arrays: x' = A x + B u (dt None) or x(k+1) = A x(k) + B u(k)
(dt in s), y = C x + D u; the names of its inputs, outputs and states."""


def to_scipy(s):
    """scipy.signal.StateSpace of Matrices s (continuous when s.dt is None, else discrete with dt)."""
    import scipy.signal
    if s.dt is None:
        return scipy.signal.StateSpace(s.A, s.B, s.C, s.D)
    return scipy.signal.StateSpace(s.A, s.B, s.C, s.D, dt=s.dt)


def to_control(s, name=None):
    """python-control StateSpace of Matrices s, its inputs, outputs and states named (dt 0:
    continuous)."""
    import control
    return control.ss(s.A, s.B, s.C, s.D, 0 if s.dt is None else s.dt, inputs=s.inputs, outputs=s.outputs,
                      states=s.states, name=name)


class Systems:
    """to_scipy() and to_control() of a class whose matrices(...) gives Matrices."""

    def to_scipy(self, *args, **kwargs):
        """This system as a scipy.signal.StateSpace (the arguments: those of matrices())."""
        return to_scipy(self.matrices(*args, **kwargs))

    def to_control(self, *args, **kwargs):
        """This system as a python-control StateSpace, inputs, outputs and states named (the
        arguments: those of matrices())."""
        return to_control(self.matrices(*args, **kwargs), name=self._system_name())

    def _system_name(self):
        return None


def modal_state_names(n):
    """a1 .. ar, da1 .. dar: the modal coordinates and their rates (x = [a; da/dt])."""
    r = n // 2
    return ["a%d" % (i + 1) for i in range(r)] + ["da%d" % (i + 1) for i in range(r)]


def disturbance_names(q):
    """r (the tip force) for one disturbance input, r1 .. rq for more."""
    return ["r"] if q == 1 else ["r%d" % (i + 1) for i in range(q)]


def short(h, k=8):
    return h[:k] if isinstance(h, str) else "?"


def verdict(verification):
    """The verification of a gain table in words: 'verified: passed, deployable (radius 0.951 <=
    0.98)', 'verification FAILED: not deployable (radius 1.02 > 0.98)' (the worst case's spectral
    radius against verify.max_radius), 'not verified', 'no verification recorded'."""
    v = verification
    if not isinstance(v, dict):
        return "no verification recorded"
    if not v.get("verified"):
        return "not verified"
    worst, limit = v.get("worst_radius"), v.get("max_radius")
    tail = ""
    if isinstance(worst, (int, float)) and isinstance(limit, (int, float)):
        tail = " (radius %.3g %s %.3g)" % (worst, "<=" if worst <= limit else ">", limit)
    if v.get("passed"):
        return "verified: passed, %s%s" % ("deployable" if v.get("deployable") else "not deployable", tail)
    return "verification FAILED: not deployable%s" % tail


def frequency_range(hz):
    hz = np.asarray(hz, dtype=float)
    return "%.4g Hz" % hz[0] if hz.size == 1 else "%.4g-%.4g Hz" % (hz.min(), hz.max())
