"""Independent slow reference propagator: scipy DOP853 (rtol 1e-12) on the numpy equations of cr3bp.py, with
switches located by scanning S on each step's dense output (a step-end sign check misses short dips of S
below zero) and bracketing the root. Used to cross-check the heyoka flow; never on a hot path."""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import DOP853
from scipy.optimize import brentq, minimize_scalar

from . import cr3bp


def propagate(y0, t_end: float, mu: float, tmax: float, c: float, rtol: float = 1e-12, atol: float = 1e-13,
              scan: int = 64, t_eval=None):
    """Propagate the 14-D state+costate to t_end; returns (states at t_eval or [t_end], switch times)."""
    y = np.asarray(y0, dtype=float).copy()
    t = 0.0
    sigma = 1.0 if cr3bp.switching_function(y, c) > 0 else 0.0
    t_eval = np.atleast_1d(t_end if t_eval is None else np.asarray(t_eval, dtype=float))
    out = np.full((len(t_eval), 14), np.nan)
    switches = []
    while t < t_end:
        s = sigma
        solver = DOP853(lambda _t, x, s=s: optimal_rhs_1d(x, mu, tmax, c, s), t, y, t_end,
                        rtol=rtol, atol=atol)
        switched = False
        while solver.status == "running" and not switched:
            solver.step()
            dense = solver.dense_output()
            t_stop = solver.t
            root = _first_root(dense, solver.t_old, solver.t, sigma, c, scan, skip_until=t + RESTART_GUARD)
            if root is not None:
                t_stop, switched = root, True
            sel = (t_eval > solver.t_old) & (t_eval <= t_stop) | ((t_eval == 0.0) & (solver.t_old == 0.0))
            if sel.any():
                out[sel] = dense(t_eval[sel]).T
            if switched:
                y, t = dense(t_stop), t_stop
                sigma = 1.0 - sigma
                switches.append(t_stop)
        if not switched:
            t = t_end
    return out, np.array(switches)


def optimal_rhs_1d(y: np.ndarray, mu: float, tmax: float, c: float, sigma: float) -> np.ndarray:
    """cr3bp.optimal_rhs for one 14-vector in plain float arithmetic: numpy's per-call overhead on 3-vectors made
    it 80 us per call, 5x the integration itself (tests/workers/test_reference.py keeps the two equal)."""
    x, yy, z, vx, vy, vz, m, lrx, lry, lrz, lvx, lvy, lvz, _ = y.tolist()
    T = sigma * tmax
    nlv = math.sqrt(lvx * lvx + lvy * lvy + lvz * lvz)
    ax, ay, az = x + 2 * vy, yy - 2 * vx, 0.0                     # centrifugal + Coriolis
    gx, gy, gz = lvx, lvy, 0.0                                    # -G lambda_v: the diag(1, 1, 0) part
    for cx, k in ((-mu, 1 - mu), (1 - mu, mu)):
        px = x - cx
        rho2 = px * px + yy * yy + z * z
        a3 = k / (rho2 * math.sqrt(rho2))
        ax, ay, az = ax - a3 * px, ay - a3 * yy, az - a3 * z
        b = 3 * a3 / rho2 * (px * lvx + yy * lvy + z * lvz)
        gx, gy, gz = gx - a3 * lvx + b * px, gy - a3 * lvy + b * yy, gz - a3 * lvz + b * z
    f = T / (m * nlv)
    return np.array([vx, vy, vz, ax - f * lvx, ay - f * lvy, az - f * lvz, -T / c,
                     -gx, -gy, -gz, -lrx + 2 * lvy, -lry - 2 * lvx, -lrz, -nlv * T / (m * m)])


RESTART_GUARD = 1e-9     # [TU] after a switch S is ~0: sign noise there is not a new switch


def _first_root(dense, t0: float, t1: float, sigma: float, c: float, scan: int, skip_until: float):
    """First time in (t0, t1] where S leaves the sign the throttle sigma assumes, from the step's dense output:
    sign changes on a scan grid, plus a bounded search of every interior extremum of S on the grid that comes
    close to zero (a dip between two scan points that a sign check misses)."""
    def S(tt):
        return cr3bp.switching_function(dense(tt).T, c)       # dense() gives (14,) or (14, n)

    grid = np.linspace(max(t0, skip_until), t1, scan + 1)
    if grid[0] >= t1:
        return None
    vals = S(grid)

    def bad(v):
        return v <= 0 if sigma == 1.0 else v > 0

    wrong = bad(vals)
    wrong[0] = False
    hit = np.flatnonzero(wrong)
    last = hit[0] if len(hit) else len(grid) - 1
    # Interior extrema before the first sign change where S turns back toward zero and comes close to it.
    toward = -1.0 if sigma == 1.0 else 1.0          # the direction of a dip that would switch the engine
    d = np.diff(vals[:last + 1])
    for i in np.flatnonzero(toward * d[:-1] > 0) + 1:
        if toward * d[i] < 0 and abs(vals[i]) < 4 * max(abs(d[i - 1]), abs(d[i])) and not bad(vals[i - 1]):
            res = minimize_scalar(lambda tt: -toward * S(tt), bounds=(grid[i - 1], grid[i + 1]),
                                  method="bounded", options={"xatol": 1e-13})
            if bad(S(res.x)):
                return brentq(S, grid[i - 1], res.x, xtol=1e-15, rtol=1e-15)
    if len(hit):
        return brentq(S, grid[hit[0] - 1], grid[hit[0]], xtol=1e-15, rtol=1e-15)
    return None


def terminal_violation(scenario, alpha: float, lam0, tau_s: float, terminal) -> float:
    """Re-check of a stored solution: inf-norm distance between the reference propagation of lam0 to tau_s
    and the terminal point the solution claims."""
    p = scenario.problem
    ref, _ = propagate(scenario.initial_full_state(lam0), tau_s, p.mu, p.tmax(alpha), p.c)
    return float(np.max(np.abs(ref[0, 0:6] - np.asarray(terminal))))
