"""Independent slow reference propagator: DOP853 (rtol 1e-12) on the numpy equations of cr3bp.py, with switches
located by scanning S on each step's dense output (a step-end sign check misses short dips of S below zero) and
bracketing the root. Used to cross-check the heyoka flow and to re-check stored solutions; never on a hot path.

Many trajectories are integrated in lockstep, each with its own step size, step-size control, throttle and
switches, exactly as scipy's DOP853 would integrate each alone (its coefficients, error norm, step-size rule and
initial step): one numpy operation serves every trajectory, where scipy's per-step Python costs ~1 ms per step
and a Europa solution takes ~700 steps (a campaign's 5,000 solutions took 40 min on 2 cores).
"""
from __future__ import annotations

import numpy as np
from scipy.integrate._ivp import dop853_coefficients as dop
from scipy.optimize import brentq, minimize_scalar

from . import cr3bp

RESTART_GUARD = 1e-9     # [TU] after a switch S is ~0: sign noise there is not a new switch
N_STAGES = dop.N_STAGES
A, B = dop.A, dop.B                                        # (autonomous: the stages' C unused)
E3, E5, D = dop.E3, dop.E5, dop.D
SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0           # scipy's step-size rule
ERROR_EXPONENT = -1 / 8                                    # error estimator of order 7
ROOT_ITERS = 60          # most root-finding iterations in a scan interval (regula falsi, bisection where it stalls)
S_COMPONENTS = [cr3bp.M, *range(cr3bp.LV.start, cr3bp.LV.stop), cr3bp.LM]   # what S reads: m, lambda_v, lambda_m


def propagate(y0, t_end: float, mu: float, tmax: float, c: float, rtol: float = 1e-12, atol: float = 1e-13,
              scan: int = 64, t_eval=None):
    """One trajectory to t_end: (states at t_eval or [t_end], switch times)."""
    t_eval = np.atleast_1d(t_end if t_eval is None else np.asarray(t_eval, dtype=float))
    out, switches = propagate_many(np.atleast_2d(y0), [t_end], mu, tmax, c, rtol, atol, scan, t_eval[None])
    return out[0], switches[0]


def propagate_many(y0, t_end, mu: float, tmax, c: float, rtol: float = 1e-12, atol: float = 1e-13, scan: int = 64,
                   t_eval=None):
    """Trajectories y0 (n, 14) to t_end (n,) at thrust tmax (scalar or (n,)): (states (n, k, 14) at t_eval
    (n, k), default t_end; NaN where a step fell below scipy's minimum, switch times per trajectory).
    Inside, states are component-major, (14, n): each component of every trajectory one contiguous array."""
    y0 = np.array(y0, dtype=float)
    n = len(y0)
    t_end = np.broadcast_to(np.asarray(t_end, dtype=float), (n,)).copy()
    tmax = np.broadcast_to(np.asarray(tmax, dtype=float), (n,)).copy()
    t_eval = t_end[:, None] if t_eval is None else np.atleast_2d(np.asarray(t_eval, dtype=float))
    out = np.full((n, t_eval.shape[1], 14), np.nan)
    at_start = t_eval <= 0.0
    out[at_start] = np.repeat(y0[:, None], t_eval.shape[1], axis=1)[at_start]
    switches: list[list[float]] = [[] for _ in range(n)]

    def rhs(y, rows, sigma):
        return np.stack(cr3bp.optimal_rhs_components(y, mu, tmax[rows], c, sigma))

    t = np.zeros(n)
    y = np.ascontiguousarray(y0.T)
    sigma = (cr3bp.switching_function(y0, c) > 0).astype(float)
    f = rhs(y, np.arange(n), sigma)
    h_abs = _initial_step(y, f, t_end - t, rhs, np.arange(n), sigma, rtol, atol)
    rejected = np.zeros(n, dtype=bool)
    skip_until = np.full(n, RESTART_GUARD)
    active = t < t_end
    while active.any():
        a = np.flatnonzero(active)
        ta, ya, fa, sa = t[a], y[:, a], f[:, a], sigma[a]
        min_step = 10 * np.abs(np.nextafter(ta, np.inf) - ta)
        failed = rejected[a] & (h_abs[a] < min_step)
        if failed.any():                       # scipy gives up here: the trajectory's states stay NaN
            active[a[failed]] = False
            continue
        t_new = np.minimum(ta + np.where(rejected[a], h_abs[a], np.maximum(h_abs[a], min_step)), t_end[a])
        h = t_new - ta
        K = np.empty((dop.N_STAGES_EXTENDED, 14, len(a)))
        K[0] = fa
        for s in range(1, N_STAGES):
            K[s] = rhs(ya + h * _combine(A[s, :s], K[:s]), a, sa)
        y_new = ya + h * _combine(B, K[:N_STAGES])
        K[N_STAGES] = f_new = rhs(y_new, a, sa)
        scale = atol + np.maximum(np.abs(ya), np.abs(y_new)) * rtol
        err5 = np.sum((_combine(E5, K[:N_STAGES + 1]) / scale) ** 2, axis=0)
        err3 = np.sum((_combine(E3, K[:N_STAGES + 1]) / scale) ** 2, axis=0)
        denom = np.where(err5 + err3 > 0, err5 + 0.01 * err3, 1.0)
        error = np.abs(h) * err5 / np.sqrt(denom * 14)
        ok = error < 1
        with np.errstate(divide="ignore"):
            factor = SAFETY * error ** ERROR_EXPONENT
        grow = np.where(error == 0, MAX_FACTOR, np.minimum(MAX_FACTOR, factor))
        grow = np.where(rejected[a], np.minimum(1.0, grow), grow)
        h_abs[a] = h * np.where(ok, grow, np.maximum(MIN_FACTOR, factor))
        rejected[a] = ~ok
        if not ok.any():
            continue
        # accepted steps: dense output, the switch scan, outputs, then the next state
        g = np.flatnonzero(ok)
        rows = a[g]
        Kg = K[:, :, g]
        hg = h[g]
        y_old = ya[:, g]
        for s in range(N_STAGES + 1, dop.N_STAGES_EXTENDED):
            Kg[s] = rhs(y_old + hg * _combine(A[s, :s], Kg[:s]), rows, sa[g])
        dy = y_new[:, g] - y_old
        F = np.empty((dop.INTERPOLATOR_POWER, 14, len(g)))
        F[0] = dy
        F[1] = hg * Kg[0] - dy
        F[2] = 2 * dy - hg * (f_new[:, g] + Kg[0])
        F[3:] = hg * _combine(D, Kg)
        dense = _Dense(ta[g], hg, y_old, F)
        t_stop, switched = _switches(dense, ta[g], t_new[g], sa[g], skip_until[rows], c, scan)
        i, k = np.nonzero((t_eval[rows] > ta[g, None]) & (t_eval[rows] <= t_stop[:, None]))  # outputs in the step
        if len(i):
            out[rows[i], k] = dense.subset(i).at(t_eval[rows[i], k])
        t[rows] = t_stop
        y[:, rows] = y_new[:, g]
        f[:, rows] = f_new[:, g]
        sw = np.flatnonzero(switched)
        if len(sw):                            # a new integration from the switch, with the other throttle
            r = rows[sw]
            y[:, r] = dense.subset(sw).at(t_stop[sw]).T
            sigma[r] = 1.0 - sigma[r]
            f[:, r] = rhs(y[:, r], r, sigma[r])
            h_abs[r] = _initial_step(y[:, r], f[:, r], t_end[r] - t[r], rhs, r, sigma[r], rtol, atol)
            rejected[r] = False
            skip_until[r] = t[r] + RESTART_GUARD
            for j, ts in zip(r, t_stop[sw]):
                switches[j].append(float(ts))
        active[rows] = t[rows] < t_end[rows]
    return out, [np.array(s) for s in switches]


def _combine(w: np.ndarray, K: np.ndarray) -> np.ndarray:
    """sum_s w[s] K[s] over the leading axis of K (s, ...) (or rows of w (r, s): (r, ...)), as one BLAS call."""
    return (w @ K.reshape(len(K), -1)).reshape(w.shape[:-1] + K.shape[1:])


class _Dense:
    """DOP853's dense output of one accepted step of each of several trajectories (scipy's Horner form)."""

    def __init__(self, t_old, h, y_old, F):
        self.t_old, self.h, self.y_old, self.F = t_old, h, y_old, F      # y_old (14, m), F (7, 14, m)

    def subset(self, i, comps=slice(None)) -> _Dense:
        """The dense output of trajectories i (an index array), components comps only."""
        return _Dense(self.t_old[i], self.h[i], self.y_old[comps][:, i], self.F[:, comps][:, :, i])

    def at(self, tt) -> np.ndarray:
        """Each trajectory's state at its time(s) tt, (m,) or (m, k): (m, [k,] components)."""
        return np.stack(self.components(tt), axis=-1)

    def components(self, tt) -> list[np.ndarray]:
        """at(tt) component by component (arrays shaped as tt: a scan grid's stay in cache)."""
        tt = np.asarray(tt, dtype=float)
        col = (slice(None),) + (None,) * (tt.ndim - 1)
        x = (tt - self.t_old[col]) / self.h[col]
        xm = 1 - x
        out = []
        for j in range(self.F.shape[1]):
            F = self.F[:, j]
            y = F[-1][col] * x
            for k in range(1, len(F)):
                y += F[-1 - k][col]
                y *= x if k % 2 == 0 else xm
            out.append(y + self.y_old[j][col])
        return out


def _S(dense: _Dense, tt, c: float) -> np.ndarray:
    """The switching function at times tt of a dense output reduced to S_COMPONENTS."""
    m, lvx, lvy, lvz, lm = dense.components(tt)
    return np.sqrt(lvx * lvx + lvy * lvy + lvz * lvz) + lm * m / c


def _switches(dense: _Dense, t0, t1, sigma, skip_until, c: float, scan: int):
    """Per trajectory, the first time in (t0, t1] where S leaves the sign its throttle sigma assumes (t_stop, True),
    else (t1, False): sign changes on a scan grid of the step's dense output, plus a bounded search of every
    interior extremum of S on the grid that comes close to zero (a dip between two scan points that a sign check
    misses; rare, searched one trajectory at a time)."""
    m = len(t0)
    lo = np.maximum(t0, skip_until)
    t_stop, switched = t1.copy(), np.zeros(m, dtype=bool)
    live = np.flatnonzero(lo < t1)
    if len(live) == 0:
        return t_stop, switched
    ds = dense.subset(live, S_COMPONENTS)
    grid = lo[live, None] + (t1 - lo)[live, None] * np.linspace(0.0, 1.0, scan + 1)
    # g: S with the sign that keeps the throttle (S for an engine on, -S off); g <= 0 switches
    sign = np.where(sigma[live] == 1.0, 1.0, -1.0)
    g = sign[:, None] * _S(ds, grid, c)
    bad = g <= 0
    was_bad = bad[:, :-2].copy()                         # S's sign at the grid's start counts for a dip
    bad[:, 0] = False
    hit = bad.any(axis=1)
    last = np.where(hit, np.argmax(bad, axis=1), scan)
    d = np.diff(g, axis=1)
    k = np.arange(1, scan)[None]
    near_zero = np.abs(g[:, 1:-1]) < 4 * np.maximum(np.abs(d[:, :-1]), np.abs(d[:, 1:]))
    dip = (d[:, :-1] < 0) & (d[:, 1:] > 0) & near_zero & ~was_bad & (k <= last[:, None] - 1)
    dipping = dip.any(axis=1)
    for q in np.flatnonzero(dipping):
        root = _dip_root(ds.subset([q]), grid[q], np.flatnonzero(dip[q]) + 1, sign[q], c,
                         (grid[q, last[q] - 1], grid[q, last[q]]) if hit[q] else None)
        if root is not None:
            t_stop[live[q]], switched[live[q]] = root, True
    plain = np.flatnonzero(hit & ~dipping)
    if len(plain):
        rows = live[plain]
        t_stop[rows] = _first_roots(ds.subset(plain), grid[plain, last[plain] - 1], grid[plain, last[plain]],
                                    sign[plain], c)
        switched[rows] = True
    return t_stop, switched


def _first_roots(ds: _Dense, a, b, sign, c: float):
    """The roots of S in brackets [a, b] (g = sign S > 0 at a, <= 0 at b), all at once: the Illinois variant of
    regula falsi (superlinear; ~8 evaluations where bisection to 1e-15 TU took 45), bisecting where an iterate
    falls outside the bracket."""
    ga, gb = sign * _S(ds, a, c), sign * _S(ds, b, c)
    side = np.zeros(len(a))
    for _ in range(ROOT_ITERS):
        open_ = (b - a > 1e-15 * (1 + np.abs(b))) & (gb != 0)
        if not open_.any():
            break
        with np.errstate(invalid="ignore", divide="ignore"):
            x = (a * gb - b * ga) / (gb - ga)
        x = np.where((x > a) & (x < b), x, 0.5 * (a + b))
        gx = sign * _S(ds, x, c)
        to_b = open_ & (gx <= 0)                          # the root lies in [a, x]
        to_a = open_ & (gx > 0)
        ga = np.where(to_b & (side == -1), ga / 2, ga)
        gb = np.where(to_a & (side == 1), gb / 2, gb)
        b, gb = np.where(to_b, x, b), np.where(to_b, gx, gb)
        a, ga = np.where(to_a, x, a), np.where(to_a, gx, ga)
        side = np.where(to_b, -1, np.where(to_a, 1, side))
    return np.where(gb == 0, b, 0.5 * (a + b))


def _dip_root(ds: _Dense, grid, extrema, sign: float, c: float, bracket):
    """The switch hidden in a dip of S between scan points of one trajectory (ds), else the root in bracket (the
    first sign change, or None)."""
    def g(tt):
        return float(sign * _S(ds, np.array([tt]), c)[0])

    for i in extrema:
        res = minimize_scalar(g, bounds=(grid[i - 1], grid[i + 1]), method="bounded", options={"xatol": 1e-13})
        if g(res.x) <= 0:
            return brentq(g, grid[i - 1], res.x, xtol=1e-15, rtol=1e-15)
    return brentq(g, *bracket, xtol=1e-15, rtol=1e-15) if bracket is not None else None


def _initial_step(y, f, interval, rhs, rows, sigma, rtol: float, atol: float):
    """scipy's select_initial_step (Hairer, Norsett & Wanner II.4) for each trajectory."""
    scale = atol + np.abs(y) * rtol
    d0 = np.sqrt(np.mean((y / scale) ** 2, axis=0))
    d1 = np.sqrt(np.mean((f / scale) ** 2, axis=0))
    h0 = np.minimum(np.where((d0 < 1e-5) | (d1 < 1e-5), 1e-6, 0.01 * d0 / np.maximum(d1, 1e-300)), interval)
    f1 = rhs(y + h0 * f, rows, sigma)
    d2 = np.sqrt(np.mean(((f1 - f) / scale) ** 2, axis=0)) / h0
    small = (d1 <= 1e-15) & (d2 <= 1e-15)
    h1 = np.where(small, np.maximum(1e-6, h0 * 1e-3), (0.01 / np.maximum(np.maximum(d1, d2), 1e-300)) ** (1 / 8))
    return np.minimum(np.minimum(100 * h0, h1), interval)


def terminal_violations(scenario, alpha, lam0, tau_s, terminal) -> np.ndarray:
    """Re-check of stored solutions (alpha, tau_s (n,), lam0 (n, 7), terminal (n, 6), or one of each): inf-norm
    distance between the reference propagation of lam0 to tau_s and the terminal point each claims."""
    p = scenario.problem
    lam0 = np.atleast_2d(np.asarray(lam0, dtype=float))
    n = len(lam0)
    tmax = np.array([p.tmax(a) for a in np.broadcast_to(np.asarray(alpha, dtype=float), (n,))])
    y0 = np.array([scenario.initial_full_state(lam) for lam in lam0])
    ref, _ = propagate_many(y0, np.broadcast_to(np.asarray(tau_s, dtype=float), (n,)), p.mu, tmax, p.c)
    return np.max(np.abs(ref[:, 0, 0:6] - np.atleast_2d(terminal)), axis=1)
