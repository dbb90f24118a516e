"""Independent slow reference propagator: scipy DOP853 (rtol 1e-12) on the numpy equations of cr3bp.py, with
switches located by scanning S on each step's dense output (a step-end sign check misses short dips of S
below zero) and bracketing the root. Used to cross-check the heyoka flow; never on a hot path."""
from __future__ import annotations

import numpy as np
from scipy.integrate import DOP853
from scipy.optimize import brentq

from . import cr3bp


def propagate(y0, t_end: float, mu: float, tmax: float, c: float, rtol: float = 1e-12, atol: float = 1e-13,
              scan: int = 32, t_eval=None):
    """Propagate the 14-D state+costate to t_end; returns (states at t_eval or [t_end], switch times)."""
    y = np.asarray(y0, dtype=float).copy()
    t = 0.0
    sigma = 1.0 if cr3bp.switching_function(y, c) > 0 else 0.0
    t_eval = np.atleast_1d(t_end if t_eval is None else np.asarray(t_eval, dtype=float))
    out = np.full((len(t_eval), 14), np.nan)
    switches = []
    while t < t_end:
        s = sigma
        solver = DOP853(lambda _t, x, s=s: cr3bp.optimal_rhs(x, mu, tmax, c, s), t, y, t_end,
                        rtol=rtol, atol=atol)
        switched = False
        while solver.status == "running" and not switched:
            solver.step()
            dense = solver.dense_output()
            grid = np.linspace(solver.t_old, solver.t, scan + 1)
            S = cr3bp.switching_function(dense(grid).T, c)
            wrong = (S <= 0) if sigma == 1.0 else (S > 0)
            wrong[0] = False
            hit = np.flatnonzero(wrong)
            t_stop = solver.t
            if len(hit):
                k = hit[0]
                t_stop = brentq(lambda tt, dense=dense: cr3bp.switching_function(dense(tt), c),
                                grid[k - 1], grid[k], xtol=1e-15, rtol=1e-15)
                switched = True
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


def terminal_violation(scenario, alpha: float, lam0, tau_s: float, terminal) -> float:
    """Re-check of a stored solution: inf-norm distance between the reference propagation of lam0 to tau_s
    and the terminal point the solution claims."""
    p = scenario.problem
    ref, _ = propagate(scenario.initial_full_state(lam0), tau_s, p.mu, p.tmax(alpha), p.c)
    return float(np.max(np.abs(ref[0, 0:6] - np.asarray(terminal))))
