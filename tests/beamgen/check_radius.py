#!/usr/bin/python3
"""Analysis against simulation: every spectral radius beamgen's verification reports (gains.json
"verification".cases) against the decay or growth of a simulated closed loop on that truth plant.

The simulation is a second method, written from the model's matrices alone: the truth plant's modes
from model.json's full-order M, K (Cholesky and a symmetric eigensolver, numpy), each mode sampled
exactly over Delta on its own (2x2 blocks, Rayleigh damping), stepped sample by sample with the
table's linear sliding-phase law u(k) = F_y y_k + F_u u(k-1) (latched one period later: u(k+1) =
F_y y_k + F_u u(k-1) + F_ahead u(k); f0 = 0 for symmetric bounds, no limit)
and, for a declared command delay d, the previous command held over [0, d) of each period (the
sample interval that holds d split there, each piece sampled exactly). The growth factor per period of the state norm over a window after the transient is
compared with the radius: |measured / radius - 1| <= --rtol (default 0.01).

usage: check_radius.py --gains G.json --model M.json [--model-fine M40.json] [--rtol 0.01]
                       [--require NAME ...]
M.json is the model.json of the same run (full matrices written); M40.json the model.json of the
4x finer mesh for the case "mesh_x4". Exit 0 when every case matches, 1 otherwise (each printed).
"""
import argparse
import json
import sys

import numpy as np


def expm(a):
    """Matrix exponential: scaling and squaring with a Taylor series (small matrices)."""
    nrm = np.linalg.norm(a, 1)
    s = max(0, int(np.ceil(np.log2(nrm / 0.25))) if nrm > 0.25 else 0)
    x = a / (2.0 ** s)
    term = np.eye(a.shape[0])
    out = term.copy()
    for k in range(1, 30):
        term = term @ x / k
        out = out + term
    for _ in range(s):
        out = out @ out
    return out


def zoh(a, b, dt):
    """Exact ZOH of x' = a x + b u over dt: (e^{a dt}, int_0^dt e^{a s} ds b)."""
    n, m = a.shape[0], b.shape[1]
    big = np.zeros((n + m, n + m))
    big[:n, :n] = a * dt
    big[:n, n:] = b * dt
    e = expm(big)
    return e[:n, :n], e[:n, n:]


class Modal:
    """A truth plant as independent 2x2 modal blocks: eta'' + (alpha + beta w^2) eta' + w^2 eta = phi^T g u,
    y = b phi eta'. State per mode: (w eta, eta') (scaled, as beamgen's truth)."""

    def __init__(self, M, K, g, b, alpha, beta, dt, kscale=1.0, beta_scale=1.0, max_modes=200):
        L = np.linalg.cholesky(M)
        Li = np.linalg.inv(L)
        w2, psi = np.linalg.eigh(Li @ (kscale * K) @ Li.T)
        phi = Li.T @ psi  # mass-normalised mode shapes
        r = min(len(w2), max_modes)
        self.w = np.sqrt(w2[:r])
        phi = phi[:, :r]
        gm = phi.T @ g  # r x m
        self.cy = b @ phi  # p x r (on the modal velocities)
        beta = beta * beta_scale
        self.blocks = []
        for i, w in enumerate(self.w):
            c = alpha + beta * w * w
            a = np.array([[0.0, w], [-w, -c]])  # on (w eta, eta')
            bb = np.vstack([np.zeros((1, g.shape[1])), gm[i:i + 1, :]])
            self.blocks.append((a, bb))
        self.r, self.m, self.p = r, g.shape[1], b.shape[0]
        self.cache = {}
        self.E, self.G = self.sampled(dt)

    def sampled(self, dt):
        if dt not in self.cache:
            E = np.zeros((self.r, 2, 2))
            G = np.zeros((self.r, 2, self.m))
            for i, (a, bb) in enumerate(self.blocks):
                E[i], G[i] = zoh(a, bb, dt)
            self.cache[dt] = (E, G)
        return self.cache[dt]

    def step_dt(self, x, u, dt):
        E, G = self.sampled(dt)
        return np.einsum('rij,rj->ri', E, x) + G @ u

    def init(self, rng):
        return rng.standard_normal((self.r, 2))

    def step(self, x, u):
        return np.einsum('rij,rj->ri', self.E, x) + self.G @ u

    def output(self, x):
        return self.cy @ x[:, 1]


class Dense:
    """The design model as beamgen wrote it (state_space A, B, C), sampled exactly over Delta."""

    def __init__(self, A, B, C, dt):
        self.A, self.B = A, B
        self.cache = {}
        self.E, self.G = self.sampled(dt)
        self.C = C
        self.m, self.p = B.shape[1], C.shape[0]

    def sampled(self, dt):
        if dt not in self.cache:
            self.cache[dt] = zoh(self.A, self.B, dt)
        return self.cache[dt]

    def init(self, rng):
        return rng.standard_normal(self.E.shape[0])

    def step(self, x, u):
        return self.E @ x + self.G @ u

    def output(self, x):
        return self.C @ x

    def step_dt(self, x, u, dt):
        E, G = self.sampled(dt)
        return E @ x + G @ u


def growth(plant, Fy, Fu, N, delay, dt, periods, rng, Fa=None):
    """Per-period growth factor of the closed loop's state norm, from the transient's end on.
    Fa None: latched at the boundary after the samples, u(k+1) = Fy y + Fu u(k); else latched one
    period later, u(k+2) = Fy y + Fu u(k) + Fa u(k+1) (u(k) held over the samples' period k, u(k+1)
    already sent)."""
    x = plant.init(rng)
    u_prev = np.zeros(plant.m)  # u(k-1)
    u_prev2 = np.zeros(plant.m)  # u(k-2)
    u_next = np.zeros(plant.m)  # latched one period later: the command already sent for the next period
    logs = []  # log of the state norm's growth over each period
    for k in range(periods):
        y = np.empty(N * plant.p)
        for j in range(N):
            y[j * plant.p:(j + 1) * plant.p] = plant.output(x)
            t0, t1 = j * dt, (j + 1) * dt
            if delay >= t1 - 1e-15 * dt:  # u(k-2) over the whole sample interval
                x = plant.step(x, u_prev2)
            elif delay <= t0 + 1e-15 * dt:  # u(k-1)
                x = plant.step(x, u_prev)
            else:  # the command changes inside: u(k-2) until the delay, then u(k-1)
                x = plant.step_dt(plant.step_dt(x, u_prev2, delay - t0), u_prev, t1 - delay)
        # y holds the samples of this period; the command for the next period (or the one after)
        if Fa is None:
            u_new = Fy @ y + Fu @ u_prev
            u_prev2, u_prev = u_prev, u_new
        else:
            u_new = Fy @ y + Fu @ u_prev + Fa @ u_next
            u_prev2, u_prev, u_next = u_prev, u_next, u_new
        nrm = np.linalg.norm(x)
        scale = nrm if nrm > 0 else 1.0  # renormalise: only the ratios matter
        x = x / scale
        u_prev = u_prev / scale
        u_prev2 = u_prev2 / scale
        u_next = u_next / scale
        logs.append(np.log(scale))
    logs = np.cumsum(logs)  # log of the norm after each period
    a, b = periods // 3, periods
    # Least squares slope of log |x| over [a, b): the per-period growth factor; the dominant
    # eigenvalue's oscillation averages out over many periods.
    k = np.arange(a, b)
    slope = np.polyfit(k, logs[a:b], 1)[0]
    return float(np.exp(slope))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--gains', required=True)
    ap.add_argument('--model', required=True)
    ap.add_argument('--model-fine', help='model.json of the 4x finer mesh (case mesh_x4)')
    ap.add_argument('--rtol', type=float, default=0.01)
    ap.add_argument('--periods', type=int, default=150)
    ap.add_argument('--require', nargs='*', default=[], help='case names that must be present')
    a = ap.parse_args()
    g = json.load(open(a.gains))
    mj = json.load(open(a.model))
    ver = g.get('verification')
    if not ver or not ver.get('cases'):
        print(f'check_radius: {a.gains}: no verification cases', file=sys.stderr)
        return 1
    N, dt = g['N'], g['tau_s'] / g['N']
    Fy, Fu = np.array(g['F_y']), np.array(g['F_u'])
    Fa = np.array(g['F_ahead']) if g.get('latch_periods', 0) else None  # latched one period later
    if any(abs(v) > 0 for v in g['f0']):
        print(f'check_radius: {a.gains}: f0 = {g["f0"]} is not 0 (use symmetric disturbance bounds)', file=sys.stderr)
        return 1
    full = mj['full']
    if not full.get('written'):
        print(f'check_radius: {a.model}: the full matrices are not written', file=sys.stderr)
        return 1
    M, K = np.array(full['M']), np.array(full['K'])
    gg, bb = np.array(full['g']), np.array(full['b'])
    alpha, beta = full['rayleigh_alpha'], full['rayleigh_beta']
    ss = mj['state_space']
    rng = np.random.default_rng(1)
    names = [c['name'] for c in ver['cases']]
    missing = [n for n in a.require if n not in names]
    bad = 0
    if missing:
        print(f'check_radius: cases missing from {a.gains}: {missing}')
        bad += 1
    print(f'{"case":26s} {"radius":>10s} {"simulated":>10s} {"ratio":>7s}')
    for c in ver['cases']:
        name, rho, d = c['name'], c['radius'], c.get('command_delay_s', 0.0)
        if name == 'design' or (name.startswith('delay') and c['plant'].startswith('design')):
            plant = Dense(np.array(ss['A']), np.array(ss['B']), np.array(ss['C']), dt)
        elif name.startswith('mesh'):
            if not a.model_fine:
                print(f'{name:26s} skipped: no --model-fine')
                bad += 1
                continue
            ff = json.load(open(a.model_fine))['full']
            plant = Modal(np.array(ff['M']), np.array(ff['K']), np.array(ff['g']), np.array(ff['b']),
                          ff['rayleigh_alpha'], ff['rayleigh_beta'], dt)
        else:
            ks = float(name.split('_x')[1]) if name.startswith('stiffness_x') else 1.0
            bs = float(name.split('_x')[1]) if name.startswith('beta_x') else 1.0
            plant = Modal(M, K, gg, bb, alpha, beta, dt, kscale=ks, beta_scale=bs)
        sim = growth(plant, Fy, Fu, N, d, dt, a.periods, rng, Fa)
        ok = abs(sim / rho - 1) <= a.rtol
        bad += not ok
        print(f'{name:26s} {rho:10.4f} {sim:10.4f} {sim / rho:7.4f} {"ok" if ok else "MISMATCH"}')
    return 1 if bad else 0


if __name__ == '__main__':
    sys.exit(main())
