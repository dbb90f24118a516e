"""The 14-D optimal flow with its sensitivity to the free initial costates: y(t) and Phi(t) = dy(t)/dlambda_0
(14 x k) in one heyoka integration, for the SLSQP Jacobian.

Between switches Phi follows the variational equations dPhi/dt = (df/dy) Phi, with df/dy differentiated
symbolically from the same right-hand side the propagator integrates. At a switch of the bang-bang law (S = 0,
throttle sigma jumping by dsigma) the flow is not differentiable across the event and Phi jumps by the saltation
matrix,

    Phi+ = Phi- + (f+ - f-) (grad S . Phi-) / (dS/dt),    f+ - f- = dsigma * Tmax * df/dT,

which accounts for the switch time moving with lambda_0. dS/dt is the same on both sides (S = 0 makes the
throttle terms of dS/dt cancel), so the denominator is unambiguous; it vanishes only where S grazes zero, where
the flow's derivative does not exist.
"""
from __future__ import annotations

from functools import lru_cache

import heyoka as hy
import numpy as np

from core.problem import Problem

from .batch_flow import until_in_lanes
from .propagator import STATE_NAMES, event_exprs, initial_throttle, optimal_rhs_exprs

LAMBDA0_ROW = 7               # lambda_r0 is y[7]; the decision costates are rows 7 + free


class SensitivityFlow:
    """y(t) and dy(t)/dlambda_0[free] for one problem and one set of free costates (indices into the 7-vector
    lambda_0 = (lambda_r, lambda_v, lambda_m)); one compiled integrator per (problem, free, tol, compact), and
    one on heyoka's SIMD batch integrator with `lanes` lanes for `states_and_jacobians`, each compiled on first
    use.

    compact: heyoka's compact mode, which compiles the 14 + 14k equations in ~1 s instead of 40-130 s (a cold
    disk cache, this 2-core machine) and integrates them ~1.3x slower: for a few Jacobians in a fresh process,
    not for a worker's thousands of solves."""

    def __init__(self, problem: Problem, free, tol: float, compact: bool = False, lanes: int = 1):
        self.problem = problem
        self.free = tuple(int(i) for i in free)
        self.k = len(self.free)
        self.lanes = lanes
        self._key = (problem.mu, problem.c, problem.radii, problem.dry_mass, tol, self.free, compact, problem.planar)
        self.phi0 = np.zeros((14, self.k))
        self.phi0[[LAMBDA0_ROW + i for i in self.free], range(self.k)] = 1.0

    @property
    def ta(self):
        return _sensitivity_integrator(*self._key, 1)

    def state_and_jacobian(self, y0, t: float, tmax: float) -> tuple[np.ndarray, np.ndarray]:
        """(y(t) (14,), Phi(t) (14, k)) from y0 at time 0, or at the stop (impact, dry mass) as the propagator's
        state_at does; raises ValueError for a degenerate start."""
        y0, sigma0 = initial_throttle(y0, self.problem.c, self.problem.planar)
        ta = self.ta
        ta.time = 0.0
        ta.state[:14] = y0
        ta.state[14:] = self.phi0.ravel()
        ta.pars[:] = [tmax, sigma0]
        ta.reset_cooldowns()
        if t > 0:
            ta.propagate_until(float(t))
        return ta.state[:14].copy(), ta.state[14:].reshape(14, self.k).copy()

    def states_and_jacobians(self, y0s: np.ndarray, ts: np.ndarray, tmax: float) -> tuple[np.ndarray, np.ndarray]:
        """state_and_jacobian for every row, `lanes` at a time on the batch integrator: (n, 14) and (n, 14, k);
        rows whose start is degenerate or whose integration fails are NaN."""
        k = self.k
        ta, lane = _sensitivity_integrator(*self._key, self.lanes)
        ys, phis = np.full((len(y0s), 14), np.nan), np.full((len(y0s), 14, k), np.nan)

        def fill(js, y):
            state = ta.state
            state[:14, js] = y.T
            state[14:, js] = self.phi0.ravel()[:, None]
            lane["home"][:, js] = state[:, js]
            lane["stopped"][js] = False

        def read(rows, js):
            s = np.where(lane["stopped"][js][None, :], lane["at_stop"][:, js], ta.state[:, js]).T
            ys[rows], phis[rows] = s[:, :14], s[:, 14:].reshape(len(rows), 14, k)

        until_in_lanes(ta, self.problem, y0s, ts, tmax, fill, read)
        return ys, phis


def _saltation(state: np.ndarray, k: int, c: float, tmax: float, dsigma: float) -> None:
    """Apply the switch's saltation matrix to Phi (state[14:], row-major 14 x k) in place."""
    y, phi = state[:14], state[14:].reshape(14, k)
    m, lr, lv, lm = y[6], y[7:10], y[10:13], y[13]
    nlv = np.linalg.norm(lv)
    grad_s = np.zeros(14)
    grad_s[6], grad_s[10:13], grad_s[13] = lm / c, lv / nlv, m / c
    # dS/dt: only lambda_v moves S at a switch (the mass and lambda_m terms cancel where S = 0)
    dlv = np.array([-lr[0] + 2 * lv[1], -lr[1] - 2 * lv[0], -lr[2]])
    s_dot = float(lv @ dlv) / nlv
    df_dt = np.zeros(14)
    df_dt[3:6], df_dt[6], df_dt[13] = -lv / (m * nlv), -1.0 / c, -nlv / m**2
    state[14:] = (phi + np.outer(dsigma * tmax * df_dt, grad_s @ phi / s_dot)).ravel()


@lru_cache(maxsize=8)
def _sensitivity_integrator(mu: float, c: float, radii: tuple, dry_mass: float, tol: float, free: tuple,
                            compact: bool, planar: bool, lanes: int):
    """The scalar integrator (lanes = 1), or (batch integrator, its per-lane stop record) where lanes > 1: a stop
    would end every lane's integration, so it records the lane's state and parks the lane on a coast from its
    start, as workers/batch_flow.py does."""
    ys = hy.make_vars(*STATE_NAMES)
    rhs, aux = optimal_rhs_exprs(ys, mu, c, planar)
    k = len(free)
    phi = [[hy.make_vars(f"phi_{i}_{j}") for j in range(k)] for i in range(14)]
    zero = hy.expression(0.0)
    A = [[hy.diff(rhs[i], ys[l]) for l in range(14)] for i in range(14)]
    dphi = []
    for i in range(14):
        for j in range(k):
            terms = [A[i][l] * phi[l][j] for l in range(14) if A[i][l] != zero]
            dphi.append(hy.sum(terms) if terms else zero)
    sys = list(zip(ys, rhs)) + [(phi[i][j], dphi[k * i + j]) for i in range(14) for j in range(k)]
    switch, stops = event_exprs(ys, aux, c, radii, dry_mass)

    def on_switch(ta, d_sgn):
        if d_sgn != 0:
            new = 1.0 if d_sgn > 0 else 0.0
            dsigma = new - ta.pars[1]
            if dsigma:
                _saltation(ta.state, k, c, ta.pars[0], dsigma)
                ta.pars[1] = new
        return True

    def stop(ta, d_sgn):
        return False

    down = hy.event_direction.negative          # impacts and the dry mass stop it, as in the propagator
    if lanes == 1:
        t_events = [hy.t_event(switch, callback=on_switch)] + [
            hy.t_event(e, callback=stop, direction=down) for e in stops.values()]
        return hy.taylor_adaptive(sys, [1.0] * len(sys), t_events=t_events, pars=[0.0, 0.0], tol=tol,
                                  compact_mode=compact)
    lane = {"home": np.zeros((len(sys), lanes)), "at_stop": np.zeros((len(sys), lanes)),
            "stopped": np.zeros(lanes, dtype=bool)}

    def on_switch_lane(ta, d_sgn, j):
        if d_sgn != 0:
            new = 1.0 if d_sgn > 0 else 0.0
            dsigma = new - ta.pars[1, j]
            if dsigma:
                state = ta.state[:, j].copy()
                _saltation(state, k, c, ta.pars[0, j], dsigma)
                ta.state[:, j] = state
                ta.pars[1, j] = new
        return True

    def park(ta, d_sgn, j):
        if not lane["stopped"][j]:
            lane["stopped"][j] = True
            lane["at_stop"][:, j] = ta.state[:, j]
            ta.state[:, j] = lane["home"][:, j]
            ta.pars[0, j] = 0.0
        return True

    t_events = [hy.t_event_batch(switch, callback=on_switch_lane)] + [
        hy.t_event_batch(e, callback=park, direction=down) for e in stops.values()]
    ta = hy.taylor_adaptive_batch(sys, np.ones((len(sys), lanes)), t_events=t_events, pars=np.zeros((2, lanes)),
                                  tol=tol, compact_mode=compact)
    return ta, lane


__all__ = ["SensitivityFlow"]
