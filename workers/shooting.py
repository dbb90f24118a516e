"""The shooting map of the local solve: the decision vector x = (tau_s, tau_f, free lambda_r0, lambda_v0) to the
terminal constraint residuals c(x) = (r, v)(tau_s) - (r_f, v_f)(tau_f) and the final mass m_f, with their Jacobians
(the variational equations' state transition matrix, or central differences of the exact-switch flow), one
decision vector at a time or many in SIMD lanes on heyoka's batch integrators."""
from __future__ import annotations

import time

import numpy as np

from core.problem import Problem

from . import cr3bp
from .batch_flow import BatchFlow
from .propagator import OptimalFlow
from .scenario import Scenario
from .solve_run import charge
from .variational import SensitivityFlow

FD_STEP = 1e-7


class ShootingMap:
    """c(x), m_f(x) and their Jacobians for one scenario at one integrator tolerance. Planar problems keep the
    out-of-plane costates, position and velocity at zero (lam_idx, con_idx: the free costates and constraints)."""

    def __init__(self, scenario: Scenario, exact: Problem, tol: float, gradient: str, compact: bool, lanes: int):
        """exact: the problem without fast-math; gradient: variational or finite_differences; compact: the
        variational integrator in heyoka's compact mode; lanes: SIMD lanes of the many-at-once calls (1: scalar)."""
        self.scenario, self.problem, self.tol, self.lanes = scenario, exact, tol, lanes
        self.flow = OptimalFlow(exact, tol)
        self._batch: BatchFlow | None = None        # the lanes' integrator, compiled on first lockstep use
        self.lam_idx = np.array([0, 1, 3, 4] if exact.planar else [0, 1, 2, 3, 4, 5])
        self.con_idx = np.array([0, 1, 3, 4] if exact.planar else [0, 1, 2, 3, 4, 5])
        # At a looser tolerance the variational Jacobian is cheaper and as accurate (docs/numerics.md).
        self.sensitivity = (SensitivityFlow(exact, self.lam_idx, tol, compact, lanes)
                            if gradient == "variational" else None)

    def unpack(self, x, lam_base):
        lam = lam_base.copy()
        lam[self.lam_idx] = x[2:]
        return float(x[0]), float(x[1]), lam

    def state(self, tau_s, lam, tmax):
        return self.flow.state_at(self.scenario.initial_full_state(lam), 0.0, tau_s, tmax)

    def terminal_at(self, tau_f, terminal, free_tau_f):
        return self.scenario.target.at(tau_f)[0] if free_tau_f else terminal

    def _residual(self, x, y, terminal, free_tau_f):
        """(constraint residuals, m_f) at decision vector x from its state y (14,) at tau_s."""
        return (y[0:6] - self.terminal_at(float(x[1]), terminal, free_tau_f))[self.con_idx], y[6]

    def values(self, x, lam_base, terminal, tmax, free_tau_f):
        """(constraint residuals, m_f) at decision vector x: one propagation, no Jacobian."""
        tau_s, _, lam = self.unpack(x, lam_base)
        return self._residual(x, self.state(tau_s, lam, tmax), terminal, free_tau_f)

    def residuals(self, x, lam_base, terminal, tmax, free_tau_f):
        """(constraint residuals, m_f, their Jacobians) at decision vector x."""
        tau_s, _, lam = self.unpack(x, lam_base)
        if self.sensitivity is not None:
            y, phi = self.sensitivity.state_and_jacobian(self.scenario.initial_full_state(lam), tau_s, tmax)
        else:
            y, phi = self.state(tau_s, lam, tmax), self._finite_differences(x, lam_base, tau_s, tmax)
        return self._assemble(x, y, phi, terminal, tmax, free_tau_f)

    def _assemble(self, x, y, phi, terminal, tmax, free_tau_f):
        """(c, m_f, J, grad m_f) at x from the state y at tau_s and its derivatives phi (14, free costates)."""
        J = np.zeros((len(self.con_idx), len(x)))
        gm = np.zeros(len(x))
        J[:, 2:], gm[2:] = phi[0:6][self.con_idx], phi[6]
        c, m_f = self._residual(x, y, terminal, free_tau_f)
        rate = cr3bp.optimal_rhs(y, self.problem.mu, tmax, self.problem.c)
        J[:, 0], gm[0] = rate[0:6][self.con_idx], rate[6]
        if free_tau_f:
            J[:, 1] = -self.scenario.target.rate(float(x[1]))[self.con_idx]
        return c, m_f, J, gm

    @staticmethod
    def _perturbed(x):
        """The central differences' decision vectors around x (2 per free costate, + then -) and their steps."""
        xs, hs = [], []
        for i in range(2, len(x)):
            h = FD_STEP * max(1.0, abs(x[i]))
            for sign in (1, -1):
                xp = x.copy()
                xp[i] += sign * h
                xs.append(xp)
            hs.append(h)
        return xs, np.array(hs)

    @staticmethod
    def _central(ys: np.ndarray, hs: np.ndarray) -> np.ndarray:
        """dy/dlambda (14, free costates) from the states ys at _perturbed's decision vectors and their steps."""
        return ((ys[0::2] - ys[1::2]) / (2 * hs[:, None])).T

    def _finite_differences(self, x, lam_base, tau_s, tmax) -> np.ndarray:
        """Central differences of y(tau_s) (14, free costates) in the costates."""
        xs, hs = self._perturbed(x)
        return self._central(np.array([self.state(tau_s, self.unpack(xp, lam_base)[2], tmax) for xp in xs]), hs)

    # -- many decision vectors at once (the lockstep solves) ----------------------------------------------------
    def _states_many(self, xs, runs, tmax) -> np.ndarray:
        """y(tau_s) (k, 14) at decision vectors xs of `runs` (NaN where a propagation fails), in lanes."""
        if self._batch is None:
            self._batch = BatchFlow(self.problem, self.lanes, self.tol)
        return self._in_lanes(xs, runs, lambda y0s, ts: (self._batch.states_at(y0s, ts, tmax),))[0]

    def _in_lanes(self, xs, runs, propagate) -> tuple:
        """propagate(y0s, ts) over the starts and tau_s of decision vectors xs of `runs`, the rows sorted by tau_s
        so that a call's lanes end close together; its outputs in the order of xs (NaN starts where a start is
        degenerate)."""
        y0s = np.full((len(xs), 14), np.nan)
        for q, (x, run) in enumerate(zip(xs, runs)):
            try:
                y0s[q] = self.scenario.initial_full_state(self.unpack(x, run.lam0)[2])
            except ValueError:
                pass
        order = np.argsort(xs[:, 0], kind="stable")
        back = np.argsort(order)
        return tuple(out[back] for out in propagate(y0s[order], xs[order, 0]))

    def values_many(self, xs, runs, tmax, free_tau_f):
        """values() at each row of xs (k, n): residuals (k, m), m_f (k,), and which are finite; each run is
        charged its share of the time."""
        t0 = time.perf_counter()
        k = len(xs)
        c, m_f = np.full((k, len(self.con_idx)), np.nan), np.full(k, np.nan)
        if k == 1 or self.lanes == 1:
            for q, (x, run) in enumerate(zip(xs, runs)):
                try:
                    c[q], m_f[q] = self.values(x, run.lam0, run.terminal, tmax, free_tau_f)
                except (ValueError, RuntimeError):
                    pass
        else:
            ys = self._states_many(xs, runs, tmax)
            for q, (x, y, run) in enumerate(zip(xs, ys, runs)):
                c[q], m_f[q] = self._residual(x, y, run.terminal, free_tau_f)
        charge(runs, time.perf_counter() - t0)
        return c, m_f, np.all(np.isfinite(c), axis=1)

    def residuals_many(self, xs, runs, tmax, free_tau_f) -> list:
        """residuals() at each row of xs: (c, m_f, J, grad m_f), or None where not finite; each run is charged its
        share of the time."""
        t0 = time.perf_counter()
        k = len(xs)
        if k == 1 or self.lanes == 1:
            out = []
            for x, run in zip(xs, runs):
                try:
                    out.append(self.residuals(x, run.lam0, run.terminal, tmax, free_tau_f))
                except (ValueError, RuntimeError):
                    out.append(None)
        else:
            if self.sensitivity is not None:
                ys, phis = self._in_lanes(xs, runs, lambda y0s, ts: self.sensitivity.states_and_jacobians(y0s, ts,
                                                                                                             tmax))
            else:
                perturbed = [self._perturbed(x) for x in xs]
                ps = len(perturbed[0][0])
                all_x = np.vstack([xs] + [np.array(p[0]) for p in perturbed])
                all_runs = list(runs) + [run for run in runs for _ in range(ps)]
                all_y = self._states_many(all_x, all_runs, tmax)
                ys = all_y[:k]
                side = all_y[k:].reshape(k, ps, 14)
                phis = np.array([self._central(s, p[1]) for s, p in zip(side, perturbed)])
            out = []
            for x, y, phi, run in zip(xs, ys, phis, runs):
                out.append(self._assemble(x, y, phi, run.terminal, tmax, free_tau_f)
                           if np.all(np.isfinite(y)) and np.all(np.isfinite(phi)) else None)
        out = [v if v is not None and np.all(np.isfinite(v[2])) and np.all(np.isfinite(v[0])) else None for v in out]
        charge(runs, time.perf_counter() - t0)
        return out
