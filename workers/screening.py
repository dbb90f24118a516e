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
from .batch_flow import BatchFlow
from .propagator import DONE, OptimalFlow
from .scenario import Scenario

RESULT_FIELDS = ("delta_min", "tau_s", "tau_f", "m_f", "dv_mps", "impact", "feasible")
SUB_BATCH = 64             # samples screened together: 16-64 cost ~0.5 ms each in matching, 2,048 cost 1.4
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
                 exact: bool = False, lanes: int | None = None):
        """exact=True refines every candidate run (no linearised pre-filter): the slow reference mode.
        lanes: SIMD lanes of the coarse pass (default: the problem's; 1: the scalar integrator). The
        refinement always uses the scalar flow at the same tolerance."""
        self.scenario = scenario
        self.exact = exact
        self.problem = scenario.problem
        self.flow = OptimalFlow(self.problem, tol)
        lanes = self.problem.lanes if lanes is None else lanes
        self.batch = BatchFlow(self.problem, lanes, tol) if lanes > 1 else None
        self.grid_dt = grid_dt or self.problem.grid_dt
        self._grids: dict[float, np.ndarray] = {}

    def grid(self, tau_s_max: float) -> np.ndarray:
        """The coarse time grid 0, grid_dt, ..., tau_s_max."""
        if tau_s_max not in self._grids:
            self._grids[tau_s_max] = np.append(np.arange(0.0, tau_s_max, self.grid_dt), tau_s_max)
        return self._grids[tau_s_max]

    # -- one sample ------------------------------------------------------------------------------------------
    def _rates(self, states: np.ndarray, tmax: float) -> np.ndarray:
        return cr3bp.state_rate(states, self.problem.mu, tmax, self.problem.c)

    def refine(self, states: np.ndarray, times: np.ndarray, t_lo: float, t_hi: float, tau_s: float, tau_f: float,
               tmax: float, delta: float, iters: int = 25) -> Match:
        """Local refinement of (tau_s, tau_f) from a coarse match, tau_s in [t_lo, t_hi]; the trajectory at tau_s
        restarts from the sample's last grid state (states at times) at or before it: a co-orbiting run is tens
        of TU long (~34 on Europa's model samples), and restarting from its head made each of ~45 evaluations
        integrate across it (77 ms per refinement). Gauss-Newton on the 2-norm first (cheap); then, unless the
        linearised bound min |.|_inf >= |residual|_2 / sqrt(6) already rules out delta, minimax steps on the inf-norm (in a
        flat co-orbiting valley the inf-norm has many shallow local minima: 6 steps stop short, 25 converge)."""
        target = self.scenario.target
        # along a co-orbiting valley tau_f moves with tau_s: the same trust range for both
        box = np.full(2, max(t_hi - t_lo, self.grid_dt))

        def evaluate(ts, tf):
            i = min(max(int(np.searchsorted(times, ts, side="right")) - 1, 0), len(states) - 1)
            y = self.flow.state_at(states[i], float(times[i]), ts, tmax)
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
                    # shrink below the step that failed: once converged, the step is rounding noise far inside
                    # the trust range, and quartering only the range re-tried that same step ~20 times
                    trust = trust * min(1.0, float(np.max(np.abs(step) / trust))) / 4
                    if trust[0] < 1e-12:
                        break
            return y, term, res, tau_s, tau_f

        state = evaluate(tau_s, tau_f) + (tau_s, tau_f)
        keep_best(*state)
        state = iterate(lambda r, A, _: np.linalg.lstsq(A, -r, rcond=None)[0], np.linalg.norm, *state)
        if np.linalg.norm(state[2]) / np.sqrt(6) < delta:
            iterate(minimax_step, lambda r: np.max(np.abs(r)), *best[1].state_tuple())
        return best[1]

    def propagate(self, lam0: np.ndarray, tmax: float, times: np.ndarray) -> list[tuple[np.ndarray, float, str]]:
        """The coarse pass: each initial costate's states on the grid, its stop time and status."""
        y0s = [self.scenario.initial_full_state(lam) for lam in lam0]
        if self.batch is not None:
            return self.batch.grids(np.array(y0s), times, tmax)
        return [self.flow.grid(y0, times, tmax)[:3] for y0 in y0s]

    def candidates(self, arcs: list[tuple[np.ndarray, float, str]], times: np.ndarray, tmax: float,
                   delta: float) -> Candidates:
        """The runs of grid points of every propagated sample that could hide a match below delta (coarse
        distance minus the grid's discretisation bound), over the whole batch at once."""
        target = self.scenario.target
        n = len(arcs)
        lens = np.array([len(a[0]) for a in arcs], dtype=int)
        start = np.concatenate([[0], np.cumsum(lens)])
        states = np.concatenate([a[0] for a in arcs]) if n else np.zeros((0, 14))
        sample_of = np.repeat(np.arange(n), lens)
        local = np.arange(len(states)) - start[sample_of]             # grid index of each state
        cand = Candidates(states, start, np.array([a[2] for a in arcs], dtype=object), np.full(n, np.inf))
        g = np.flatnonzero(local >= 1)                                 # tau_s > 0
        half = GRID_SAFETY * self.grid_dt / 2
        # A match between grid points i-1/2 and i+1/2 is at most this much closer than grid point i, per
        # coordinate: the positions move with the velocities (in the states), the velocities with the
        # accelerations (the costly half of the rates), which are therefore computed only where the positions
        # pass (~15 % of the grid points on Europa) and at the neighbours the interpolation uses.
        v = _abs_max(states[:, 3:6])
        placed = target.near_box(states[g, 0:3], delta + half * np.maximum(v[g], v[g - 1]) + target.spacing_bound,
                                 coords=slice(0, 3))
        g = g[placed]
        rates, speed = np.full((len(states), 6), np.nan), np.full(len(states), np.nan)    # NaN: never needed
        # the interpolation's intervals around a point reach from its predecessor to two points after it
        need = np.zeros(len(states) + 2, dtype=bool)
        for shift in (-1, 0, 1, 2):
            need[g + shift] = True
        need = np.flatnonzero(need[:len(states)])
        rates[need] = self._rates(states[need], tmax)
        speed[need] = _abs_max(rates[need, 3:6])
        margin = delta + half * np.maximum(np.maximum(v[g], v[g - 1]), np.maximum(speed[g], speed[g - 1])) \
            + target.spacing_bound
        inside = target.near_box(states[g, 0:6], margin)
        near, margin = g[inside], margin[inside]
        if len(near) == 0:
            return cand
        d, j = target.query(states[near, 0:6], upper=margin)
        keep = d < margin
        np.minimum.at(cand.coarse_min, sample_of[near[keep]], d[keep])
        near, d, j = near[keep], d[keep], j[keep]
        if len(near) == 0:
            return cand
        # Each candidate grid point: the nearest match on the interpolated trajectory and target within a grid
        # step either side, from its k-d tree neighbour. Free of the target set's spacing, that distance shows
        # every valley of a long run (a trajectory co-orbiting with the target stays near it for many grid
        # steps, with several local minima: one refinement from the run's nearest point finds only one).
        s_pt, loc = sample_of[near], local[near]
        t_stop = np.array([a[1] for a in arcs])[s_pt]
        last = lens[s_pt] - 1
        lo = times[loc - 1]
        hi = np.minimum(times[np.minimum(loc + 1, last)], t_stop)
        e, tau_s, tau_f = self.interpolated_match(times, states, rates, start[s_pt], last - 1, lo, hi,
                                                  times[loc], target.tau_f[j])
        # One refinement per valley of e (runs of consecutive points split at interior local maxima), from its
        # lowest point's match, free to move over its whole run (near tangency the valley is long and flat, and
        # the inf-norm's minimum need not lie in the 2-norm's valley).
        new_run = np.concatenate([[True], np.diff(near) > 1])
        run = np.cumsum(new_run) - 1
        run_heads = np.flatnonzero(new_run)
        run_tails = np.append(run_heads[1:], len(near)) - 1
        if len(near) > 2:
            up = np.concatenate([[False], (e[1:] > e[:-1]) & ~new_run[1:]])
            down = np.concatenate([(e[1:] < e[:-1]) & ~new_run[1:], [False]])
            new_run[1:] |= up[:-1] & down[:-1]
        valley = np.cumsum(new_run) - 1
        heads = np.flatnonzero(new_run)
        order = np.lexsort((e, valley))
        best = order[np.searchsorted(valley[order], np.arange(len(heads)))]
        r = run[heads]
        cand.sample = s_pt[heads]
        cand.lo, cand.hi = lo[run_heads[r]], hi[run_tails[r]]
        cand.start_s, cand.start_f, cand.bound = tau_s[best], tau_f[best], e[best]
        return cand

    def interpolated_match(self, times, X, F, offset, last_k, lo, hi, tau_s, tau_f, iters: int = 6):
        """Gauss-Newton (Levenberg-damped, as a trajectory running alongside the target orbit makes the problem
        nearly singular) for the nearest (tau_s in [lo, hi], tau_f) on the cubic Hermite interpolant of grid
        states X (rates F; a sample's states start at offset, its last interval at offset + last_k), vectorised
        over every start at once so numpy overheads are paid once. Returns |r|_2 / sqrt(6) <= min |r|_inf (the
        interpolant is within ~1e-7 of the trajectory, far below delta) and the (tau_s, tau_f) reached."""
        target = self.scenario.target
        X, F = X[:, 0:6], F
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
        return np.linalg.norm(r, axis=1) / np.sqrt(6), tau_s, tau_f

    # -- batches ---------------------------------------------------------------------------------------------
    def screen(self, lam0: np.ndarray, alpha: float, delta: float | None = None,
               tau_s_max: float | None = None) -> dict:
        """Screen initial costates lam0 (n, 7) at thrust level alpha; returns a dict of arrays."""
        p = self.problem
        delta = p.delta if delta is None else delta
        tmax = p.tmax(alpha)
        times = self.grid(p.tau_s_max(alpha) if tau_s_max is None else tau_s_max)
        lam0 = np.atleast_2d(np.asarray(lam0, dtype=float))
        bad = ~np.all(np.isfinite(lam0), axis=1)
        if bad.any():                      # NaN/inf costates (from a model, say): status nan, never propagated
            out = _unscreened(lam0, "nan")
            if not bad.all():
                good = self.screen(lam0[~bad], alpha, delta, tau_s_max)
                for k, v in good.items():
                    out[k][~bad] = v
            return out
        if len(lam0) > SUB_BATCH:          # the candidate search's arrays stay in cache
            parts = [self.screen(lam0[i:i + SUB_BATCH], alpha, delta, tau_s_max)
                     for i in range(0, len(lam0), SUB_BATCH)]
            return {k: np.concatenate([q[k] for q in parts]) for k in parts[0]}
        c = self.candidates(self.propagate(lam0, tmax, times), times, tmax, delta)
        keep = np.ones(c.nruns, dtype=bool) if self.exact else c.bound < delta
        out = _unscreened(lam0, "")
        out["coarse_min"] = c.coarse_min
        out["status"] = c.status
        out["impact"] = np.array([st.startswith("impact") for st in c.status], dtype=bool)
        for q in np.flatnonzero(keep):
            k = c.sample[q]
            m = self.refine(c.states[c.start[k]:c.start[k + 1]], times, c.lo[q], c.hi[q], float(c.start_s[q]),
                            float(c.start_f[q]), tmax, delta)
            if m.delta < out["delta_min"][k]:
                out["delta_min"][k], out["tau_s"][k], out["tau_f"][k] = m.delta, m.tau_s, m.tau_f
                out["m_f"][k], out["terminal"][k] = m.y_tau_s[6], m.terminal
        out["dv_mps"] = p.dv_mps(out["m_f"])
        out["feasible"] = out["delta_min"] < delta
        return out


def _abs_max(a: np.ndarray) -> np.ndarray:
    """max |a[:, i]| over the few columns of a (elementwise: numpy's reduction along a short axis is slower)."""
    out = np.abs(a[:, 0])
    for i in range(1, a.shape[1]):
        np.maximum(out, np.abs(a[:, i]), out=out)
    return out


def _unscreened(lam0: np.ndarray, status: str) -> dict:
    """The screening result of samples not (yet) screened: no match, the given status."""
    n = len(lam0)
    out = {k: np.full(n, np.nan) for k in ("tau_s", "tau_f", "m_f", "dv_mps")}
    out.update({"delta_min": np.full(n, np.inf), "coarse_min": np.full(n, np.inf),
                "terminal": np.full((n, 6), np.nan), "status": np.full(n, status, dtype=object),
                "impact": np.zeros(n, dtype=bool), "feasible": np.zeros(n, dtype=bool), "lam0": lam0.copy()})
    return out


@dataclass
class Candidates:
    """The coarse pass of a batch: every sample's grid states end to end, and its valleys of candidate grid
    points (arrays, one entry per valley, called runs)."""
    states: np.ndarray                 # (N, 14): sample 0's grid states, then sample 1's, ...
    start: np.ndarray                  # (n + 1,) index of each sample's first state; start[n] = N
    status: np.ndarray                 # (n,) how each propagation ended
    coarse_min: np.ndarray             # (n,) smallest coarse distance of a grid point within its margin (inf:
                                       # none, the sample has no candidate)
    sample: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))   # the run's sample
    lo: np.ndarray = field(default_factory=lambda: np.zeros(0))                   # tau_s range of the run
    hi: np.ndarray = field(default_factory=lambda: np.zeros(0))
    start_s: np.ndarray = field(default_factory=lambda: np.zeros(0))              # its nearest match
    start_f: np.ndarray = field(default_factory=lambda: np.zeros(0))              # and its tau_f
    bound: np.ndarray = field(default_factory=lambda: np.zeros(0))                # lower bound on its delta

    @property
    def nruns(self) -> int:
        return len(self.sample)


__all__ = ["DONE", "RESULT_FIELDS", "Candidates", "Match", "Screener", "minimax_step"]
