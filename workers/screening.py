"""Preliminary screening (the paper's pseudo-code figure), made exact and fast.

For each initial costate: propagate states and costates for tau_s,max under the bang-bang law; for every point of
a coarse time grid query the k-d tree of the target set; every grid point whose distance could hide a match below
delta (distance minus the grid's discretisation bound) starts a local refinement of (tau_s, tau_f) on the
continuous trajectory and target arc. The result per sample: delta_c,min, tau_s, tau_f, terminal point, m_f, dv,
impact flag; feasible if delta_c,min < delta. delta_c,min is exact (to the refinement's precision) wherever it
decides feasibility; for a sample ruled out early it is an upper estimate, and inf when no grid point came within
the search margin of the target.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from itertools import combinations

import numpy as np

from . import cr3bp
from .propagator import DONE, OptimalFlow
from .scenario import Scenario

RESULT_FIELDS = ("delta_min", "tau_s", "tau_f", "m_f", "dv_mps", "impact", "feasible")
GRID_SAFETY = 1.5          # the bound uses rates at grid points; rates between them may be a little larger


def _vertex_triples() -> np.ndarray:
    return np.array(list(combinations(range(16), 3)))


_TRIPLES = _vertex_triples()


def minimax_step(c: np.ndarray, A: np.ndarray, box: np.ndarray) -> np.ndarray:
    """argmin_p max_k |c_k + (A p)_k| subject to |p_j| <= box_j, for c (6,), A (6, 2): a 3-variable LP
    (p, t) solved exactly by enumerating its vertices (three active constraints)."""
    rows = np.zeros((16, 3))
    rhs = np.zeros(16)
    rows[0:6, 0:2], rows[0:6, 2], rhs[0:6] = A, -1.0, -c          # c + A p <= t
    rows[6:12, 0:2], rows[6:12, 2], rhs[6:12] = -A, -1.0, c       # -(c + A p) <= t
    rows[12:16, 0:2] = [[1, 0], [-1, 0], [0, 1], [0, -1]]
    rhs[12:16] = [box[0], box[0], box[1], box[1]]
    M, b = rows[_TRIPLES], rhs[_TRIPLES]
    ok = np.abs(np.linalg.det(M)) > 1e-14
    sol = np.linalg.solve(M[ok], b[ok][..., None])[..., 0]
    feasible = np.all(sol @ rows.T <= rhs + 1e-12 * (1 + np.abs(rhs)), axis=1)
    if not feasible.any():
        return np.zeros(2)
    best = sol[feasible][np.argmin(sol[feasible, 2])]
    return best[0:2]


@dataclass
class Match:
    delta: float
    tau_s: float
    tau_f: float
    y_tau_s: np.ndarray       # 14-D state+costate at tau_s
    terminal: np.ndarray      # target point (r_f, v_f) used

    def state_tuple(self):
        return self.y_tau_s, self.terminal, self.y_tau_s[0:6] - self.terminal, self.tau_s, self.tau_f


class Screener:
    """Holds the compiled flow and the target set of one scenario; screens batches of initial costates."""

    def __init__(self, scenario: Scenario, tol: float | None = None, grid_dt: float | None = None,
                 exact: bool = False):
        """exact=True refines every candidate run (no linearised pre-filter): the slow reference mode."""
        self.scenario = scenario
        self.exact = exact
        self.problem = scenario.problem
        self.flow = OptimalFlow(self.problem, tol)
        self.grid_dt = grid_dt or self.problem.grid_dt
        self._grids: dict[float, np.ndarray] = {}

    def _grid(self, tau_s_max: float) -> np.ndarray:
        if tau_s_max not in self._grids:
            self._grids[tau_s_max] = np.append(np.arange(0.0, tau_s_max, self.grid_dt), tau_s_max)
        return self._grids[tau_s_max]

    # -- one sample ------------------------------------------------------------------------------------------
    def _rates(self, states: np.ndarray, tmax: float) -> np.ndarray:
        return cr3bp.state_rate(states, self.problem.mu, tmax, self.problem.c)

    def refine(self, y_lo: np.ndarray, t_lo: float, t_hi: float, tau_s: float, tau_f: float, tmax: float,
               delta: float, iters: int = 6) -> Match:
        """Local refinement of (tau_s, tau_f) from a coarse match; the trajectory restarts from y_lo at t_lo and
        tau_s stays in [t_lo, t_hi]. Gauss-Newton on the 2-norm first (cheap); then, unless the linearised
        bound min |.|_inf >= |residual|_2 / sqrt(6) already rules out delta, minimax steps on the inf-norm."""
        target = self.scenario.target
        box = np.array([t_hi - t_lo, self.grid_dt])

        def evaluate(ts, tf):
            y = self.flow.state_at(y_lo, t_lo, ts, tmax)
            term = target.at(tf)[0]
            return y, term, y[0:6] - term

        best = [np.inf, None]

        def keep_best(y, term, res, tau_s, tau_f):
            d = float(np.max(np.abs(res)))
            if d < best[0]:
                best[:] = [d, Match(d, tau_s, tau_f, y, term)]

        def iterate(step_fn, norm, y, term, res, tau_s, tau_f):
            trust = box.copy()
            for _ in range(iters):
                A = np.stack([self._rates(y, tmax), -target.rate(tau_f)], axis=1)
                step = np.clip(step_fn(res, A, trust), -trust, trust)
                ts_new = float(np.clip(tau_s + step[0], t_lo, t_hi))
                tf_new = float(target.wrap(tau_f + step[1]))
                y_new, term_new, res_new = evaluate(ts_new, tf_new)
                keep_best(y_new, term_new, res_new, ts_new, tf_new)
                if norm(res_new) < norm(res):
                    small = abs(ts_new - tau_s) + abs(tf_new - tau_f) < 1e-11
                    y, term, res, tau_s, tau_f = y_new, term_new, res_new, ts_new, tf_new
                    if small:
                        break
                else:
                    trust = trust / 4
                    if trust[0] < 1e-12:
                        break
            return y, term, res, tau_s, tau_f

        state = evaluate(tau_s, tau_f) + (tau_s, tau_f)
        keep_best(*state)
        state = iterate(lambda r, A, _: np.linalg.lstsq(A, -r, rcond=None)[0], np.linalg.norm, *state)
        if np.linalg.norm(state[2]) / np.sqrt(6) < delta:
            iterate(minimax_step, lambda r: np.max(np.abs(r)), *best[1].state_tuple())
        return best[1]

    def candidates(self, lam0, tmax: float, times: np.ndarray, delta: float) -> Candidates:
        """Propagate one initial costate on the grid and find its runs of grid points that could hide a
        match below delta (coarse distance minus the grid's discretisation bound)."""
        target = self.scenario.target
        states, t_stop, status, _ = self.flow.grid(self.scenario.initial_full_state(lam0), times, tmax)
        cand = Candidates(status, np.inf, states)
        if len(states) < 2:
            return cand
        times = times[:len(states)]
        rates = self._rates(states, tmax)
        cand.rates = rates
        speed = np.max(np.abs(rates), axis=1)
        # A match between grid points i-1/2 and i+1/2 is at most this much closer than grid point i.
        bound = GRID_SAFETY * self.grid_dt / 2 * np.maximum(speed[1:], speed[:-1]) + target.spacing_bound
        pts = states[1:, 0:6]                                  # tau_s > 0
        margin = delta + bound
        near = np.flatnonzero(target.near_box(pts, margin))
        if len(near) == 0:
            return cand
        d, j = target.query(pts[near], upper=float(margin[near].max()))
        cand.coarse_min = float(np.min(d))
        keep = d < margin[near]
        if not keep.any():
            return cand
        near, d, j = near[keep], d[keep], j[keep]
        # One refinement per run of consecutive candidate grid points, over the whole run plus a step each
        # side (near tangency the valley is long and flat), from the run's nearest point.
        runs = np.split(np.arange(len(near)), np.flatnonzero(np.diff(near) > 1) + 1)
        best_k = np.array([run[np.argmin(d[run])] for run in runs])
        cand.first = near[[run[0] for run in runs]]                     # indices into `times`/`states`
        last = np.minimum(near[[run[-1] for run in runs]] + 2, len(times) - 1)
        cand.lo, cand.hi = times[cand.first], np.minimum(times[last], t_stop)
        cand.start_s, cand.start_f = times[near[best_k] + 1], target.tau_f[j[best_k]]
        return cand

    def interpolated_bound(self, times, cands: list[Candidates], iters: int = 6) -> np.ndarray:
        """Lower bound |r|_2 / sqrt(6) <= min |r|_inf for every run of every sample at once, from Gauss-Newton
        (Levenberg-damped, as a trajectory running alongside the target orbit makes the problem nearly
        singular) on the cubic Hermite interpolant of the grid states; the interpolant is within ~1e-7 of
        the trajectory, far below delta. Vectorised over the whole batch so numpy overheads are paid once."""
        target = self.scenario.target
        with_runs = [c for c in cands if c.nruns]
        X = np.concatenate([c.states[:, 0:6] for c in with_runs])
        F = np.concatenate([c.rates for c in with_runs])
        offset = np.repeat(np.cumsum([0] + [len(c.states) for c in with_runs[:-1]]),
                           [c.nruns for c in with_runs])
        last_k = np.repeat([len(c.states) - 2 for c in with_runs], [c.nruns for c in with_runs])
        lo, hi, tau_s, tau_f = (np.concatenate([getattr(c, a) for c in with_runs])
                                for a in ("lo", "hi", "start_s", "start_f"))
        for it in range(iters + 1):
            kl = np.clip(np.searchsorted(times, tau_s, side="right") - 1, 0, last_k)
            k = offset + kl
            h = (times[kl + 1] - times[kl])[:, None]
            s = (tau_s[:, None] - times[kl][:, None]) / h
            s2, s3 = s * s, s * s * s
            x = ((2 * s3 - 3 * s2 + 1) * X[k] + (s3 - 2 * s2 + s) * h * F[k]
                 + (3 * s2 - 2 * s3) * X[k + 1] + (s3 - s2) * h * F[k + 1])
            y = target.at(tau_f)
            r = x - y
            if it == iters:
                break
            xd = ((6 * s2 - 6 * s) / h * (X[k] - X[k + 1]) + (3 * s2 - 4 * s + 1) * F[k]
                  + (3 * s2 - 2 * s) * F[k + 1])
            yd = -cr3bp.coast_rhs(y, self.problem.mu)
            a11, a12, a22 = np.sum(xd * xd, 1), -np.sum(xd * yd, 1), np.sum(yd * yd, 1)
            b1, b2 = -np.sum(xd * r, 1), np.sum(yd * r, 1)
            lam = 1e-6 * (a11 + a22)
            det = (a11 + lam) * (a22 + lam) - a12 * a12
            ds = ((a22 + lam) * b1 - a12 * b2) / det
            df = ((a11 + lam) * b2 - a12 * b1) / det
            tau_s = np.clip(tau_s + np.clip(ds, -self.grid_dt, self.grid_dt), lo, hi)
            tau_f = target.wrap(tau_f + np.clip(df, -self.grid_dt, self.grid_dt))
        return np.linalg.norm(r, axis=1) / np.sqrt(6)

    # -- batches ---------------------------------------------------------------------------------------------
    def screen(self, lam0: np.ndarray, alpha: float, delta: float | None = None,
               tau_s_max: float | None = None) -> dict:
        """Screen initial costates lam0 (n, 7) at thrust level alpha; returns a dict of arrays."""
        p = self.problem
        delta = p.delta if delta is None else delta
        tmax = p.tmax(alpha)
        times = self._grid(p.tau_s_max(alpha) if tau_s_max is None else tau_s_max)
        lam0 = np.atleast_2d(np.asarray(lam0, dtype=float))
        n = len(lam0)
        cands = [self.candidates(lam0[k], tmax, times, delta) for k in range(n)]
        runs = np.array([c.nruns for c in cands])
        keep = np.ones(runs.sum(), dtype=bool)
        if not self.exact and runs.sum():
            keep = self.interpolated_bound(times, cands) < delta
        out = {k: np.full(n, np.nan) for k in ("tau_s", "tau_f", "m_f")}
        out["delta_min"] = np.full(n, np.inf)
        out["coarse_min"] = np.array([c.coarse_min for c in cands])
        out["terminal"] = np.full((n, 6), np.nan)
        out["status"] = np.array([c.status for c in cands], dtype=object)
        out["impact"] = np.array([c.status.startswith("impact") for c in cands])
        for k, kept in zip(range(n), np.split(keep, np.cumsum(runs)[:-1])):
            c = cands[k]
            for q in np.flatnonzero(kept):
                m = self.refine(c.states[c.first[q]], c.lo[q], c.hi[q], float(c.start_s[q]),
                                float(c.start_f[q]), tmax, delta)
                if m.delta < out["delta_min"][k]:
                    out["delta_min"][k], out["tau_s"][k], out["tau_f"][k] = m.delta, m.tau_s, m.tau_f
                    out["m_f"][k], out["terminal"][k] = m.y_tau_s[6], m.terminal
        out["dv_mps"] = p.dv_mps(out["m_f"])
        out["feasible"] = out["delta_min"] < delta
        out["lam0"] = lam0
        return out


@dataclass
class Candidates:
    """Grid propagation of one sample and its runs of candidate grid points (arrays, one entry per run)."""
    status: str
    coarse_min: float
    states: np.ndarray
    rates: np.ndarray | None = None
    first: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    lo: np.ndarray = field(default_factory=lambda: np.zeros(0))
    hi: np.ndarray = field(default_factory=lambda: np.zeros(0))
    start_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    start_f: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def nruns(self) -> int:
        return len(self.first)


__all__ = ["DONE", "RESULT_FIELDS", "Candidates", "Match", "Screener", "minimax_step"]
