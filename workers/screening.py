"""Preliminary screening (the paper's pseudo-code figure), made exact and fast.

For each initial costate: propagate states and costates for tau_s,max under the bang-bang law; for the points of
a coarse time grid near the target set (every other one along a stretch near it) query its k-d tree; every grid
point whose distance could hide a match below delta (distance minus the grid's discretisation bound) is matched
on the interpolated trajectory, and each valley of those matches whose lower bound is below delta starts a local
refinement of (tau_s, tau_f) on the continuous trajectory and target arc (lowest bound first; none whose bound
the sample's best match already beats). The result per sample: delta_c,min, tau_s, tau_f,
terminal point, m_f, dv, impact flag; feasible if delta_c,min < delta. delta_c,min is exact (to the refinement's
precision) wherever it decides feasibility; for a sample ruled out early it is an upper estimate, and inf when no
grid point came within the search margin of the target.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from itertools import combinations

import numpy as np

from .batch_flow import BatchFlow
from .propagator import DONE, OptimalFlow, state_rate
from .scenario import Scenario

RESULT_FIELDS = ("delta_min", "tau_s", "tau_f", "m_f", "dv_mps", "impact", "feasible")
SUB_BATCH = 64             # samples screened together: 16-64 cost ~0.5 ms each in matching, 2,048 cost 1.4
REFINE_GAIN = 1e-6         # a refinement stops once a step gains less than this share of delta
REFINE_TRUST = 1e-9        # ... or once its trust range [TU] is this small: the state moves < 1e-9 NU
GRID_SAFETY = 1.5          # the bound uses rates at grid points; rates between them may be a little larger
WEIGHT_FLOOR = 0.05        # share of uniform weights in the weighted 2-norm of a candidate's lower bound
WEIGHTED_ITERS = 3         # LM steps of that norm's minimisation, from the 2-norm's minimum


def _vertex_candidates():
    """Index sets of the minimax LP's vertices, by which constraints are active. Interior of the box: three
    residuals of equal magnitude, f_i = s_j f_j = s_l f_l (f_k = c_k + a_k . p; one sign fixed, as the flipped
    system has the same p). On an edge p_e = +-box_e: two, f_i = s_k f_k. And the four corners."""
    tri = np.array(list(combinations(range(6), 3)))
    signs = np.array([(sj, sl) for sj in (1.0, -1.0) for sl in (1.0, -1.0)])
    interior = (np.repeat(tri, len(signs), axis=0), np.tile(signs, (len(tri), 1)))
    pairs = np.array(list(combinations(range(6), 2)))
    edges = np.array([(e, side, i, k, sk) for e in (0, 1) for side in (1.0, -1.0) for i, k in pairs
                      for sk in (1.0, -1.0)])
    corners = np.array([(a, b) for a in (1.0, -1.0) for b in (1.0, -1.0)])
    return interior, edges, corners


(_TRI, _TRI_SIGNS), _EDGES, _CORNERS = _vertex_candidates()
_I, _J, _L = _TRI.T
_SJ, _SL = _TRI_SIGNS.T
_E, _SIDE, _EI, _EK, _SK = _EDGES.T
_E, _EI, _EK = _E.astype(int), _EI.astype(int), _EK.astype(int)
_Q = 1 - _E                                            # the free variable along the edge


def minimax_step(c: np.ndarray, A: np.ndarray, box: np.ndarray) -> np.ndarray:
    """argmin_p max_k |c_k + (A p)_k| subject to |p_j| <= box_j, for c (6,), A (6, 2): a 3-variable LP
    (p, t) whose optimum lies at a vertex. Every vertex's p is computed at once (80 interior points, each a
    2x2 system by Cramer's rule; 120 edge points, each one division; 4 corners) and the objective evaluated at
    those inside the box: the smallest is the LP's optimum (204 candidates; enumerating all triples of the 16
    constraints with a feasibility test each cost 2.5x as much)."""
    u = A[_I] - _SJ[:, None] * A[_J]                 # f_i = s_j f_j  ->  u . p = g
    v = A[_I] - _SL[:, None] * A[_L]                 # f_i = s_l f_l  ->  v . p = h
    g, h = _SJ * c[_J] - c[_I], _SL * c[_L] - c[_I]
    det = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    ok = np.abs(det) > 1e-14
    inv = 1.0 / np.where(ok, det, 1.0)
    interior = np.stack([(g * v[:, 1] - u[:, 1] * h) * inv, (u[:, 0] * h - g * v[:, 0]) * inv], axis=1)[ok]
    fixed = _SIDE * box[_E]                          # on the edge p_e = fixed: f_i = s_k f_k in the free p_q
    coef = A[_EI, _Q] - _SK * A[_EK, _Q]
    rhs = _SK * (c[_EK] + A[_EK, _E] * fixed) - (c[_EI] + A[_EI, _E] * fixed)
    on = np.abs(coef) > 1e-14
    q = rhs[on] / coef[on]
    edge = np.where((_E[on] == 0)[:, None], np.stack([fixed[on], q], axis=1), np.stack([q, fixed[on]], axis=1))
    P = np.concatenate([interior, edge, _CORNERS * box])
    P = P[(np.abs(P[:, 0]) <= box[0] * (1 + 1e-12)) & (np.abs(P[:, 1]) <= box[1] * (1 + 1e-12))]
    F = np.abs(c + P @ A.T).max(axis=1)
    return P[np.argmin(F)]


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
                 exact: bool = False, lanes: int | None = None, weighted_bound: bool = True):
        """exact=True refines every candidate run (no linearised pre-filter): the slow reference mode.
        lanes: SIMD lanes of the coarse pass (default: the problem's; 1: the scalar integrator). The
        refinement always uses the scalar flow at the same tolerance. weighted_bound=False: candidates' lower
        bounds from |r|_2 / sqrt(6) alone (the baseline of benchmarks/screening.py --bound-baseline)."""
        self.scenario = scenario
        self.exact = exact
        self.weighted_iters = WEIGHTED_ITERS if weighted_bound else 0
        self.problem = scenario.problem
        self.flow = OptimalFlow(self.problem, tol)
        self._rates = state_rate(self.problem.mu, self.problem.c)      # d(r, v)/dt of full states, compiled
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
    def refine(self, states: np.ndarray, times: np.ndarray, t_lo: float, t_hi: float, tau_s: float, tau_f: float,
               tmax: float, delta: float, iters: int = 25) -> Match:
        """Local refinement of (tau_s, tau_f) from a coarse match, tau_s in [t_lo, t_hi]; the trajectory at tau_s
        restarts from the sample's last grid state (states at times) at or before it: a co-orbiting run is tens
        of TU long (~34 on Europa's model samples), and restarting from its head made each of ~45 evaluations
        integrate across it (77 ms per refinement). Gauss-Newton on the 2-norm first (cheap); then, unless the
        linearised bound min |.|_inf >= |residual|_2 / sqrt(6) already rules out delta, minimax steps on the
        inf-norm (in a flat co-orbiting valley the inf-norm has many shallow local minima: 6 steps stop short, up
        to 25 converge). Each phase stops when a step gains under REFINE_GAIN delta (run to 25 steps or a 1e-12
        trust range instead, 40 % of ~38 evaluations per refinement went to gains of ~1e-15)."""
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
            trust, current = box.copy(), norm(res)
            for _ in range(iters):
                A = np.stack([self._rates(y, tmax), -target.rate(tau_f)], axis=1)
                step = np.clip(step_fn(res, A, trust), -trust, trust)
                ts_new = float(np.clip(tau_s + step[0], t_lo, t_hi))
                tf_new = float(target.wrap(tau_f + step[1]))
                y_new, term_new, res_new = evaluate(ts_new, tf_new)
                keep_best(y_new, term_new, res_new, ts_new, tf_new)
                new = norm(res_new)
                gain = current - new
                if gain > 0:
                    y, term, res, tau_s, tau_f, current = y_new, term_new, res_new, ts_new, tf_new, new
                    if gain < REFINE_GAIN * delta:      # converged (the tail gained ~1e-9 each step)
                        break
                else:
                    # shrink below the step that failed: once converged, the step is rounding noise far inside
                    # the trust range, and quartering only the range re-tried that same step ~20 times
                    trust = trust * min(1.0, float(np.max(np.abs(step) / trust))) / 4
                    if trust[0] < REFINE_TRUST:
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
        near, d, j = self._query_covering(states, near, margin, local)
        np.minimum.at(cand.coarse_min, sample_of[near], d)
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
                                                  times[loc], target.tau_f[j], delta)
        # One refinement per valley of e (runs of consecutive points split at interior local maxima), from its
        # lowest point's match, free to move over its whole run (near tangency the valley is long and flat, and
        # the inf-norm's minimum need not lie in the 2-norm's valley).
        # a run: points whose intervals [t_i-1, t_i+1] overlap (every other point of a co-orbiting stretch)
        new_run = np.concatenate([[True], (np.diff(near) > 2) | (np.diff(s_pt) != 0)])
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

    def _query_covering(self, states: np.ndarray, near: np.ndarray, margin: np.ndarray, local: np.ndarray):
        """The k-d distances d and target samples j of the grid points among near (indices into the batch's
        states, ascending) that must be searched, those with d < margin kept. The interpolated match of a
        kept point i covers [t_i-1, t_i+1], so on a stretch near the target every other point suffices: even
        points first, then each odd point whose neighbours were not both kept (halves the cost of the ~500
        near points of a co-orbiting model sample)."""
        target = self.scenario.target

        def search(idx, upper):
            d, j = target.query(states[idx, 0:6], upper=upper)
            keep = d < upper
            return idx[keep], d[keep], j[keep]

        even = local[near] % 2 == 0
        kept, d, j = search(near[even], margin[even])
        covered = np.zeros(len(states) + 1, dtype=bool)
        covered[kept] = True
        odd = near[~even]
        own = ~(covered[odd - 1] & covered[odd + 1])
        k2, d2, j2 = search(odd[own], margin[~even][own])
        idx = np.concatenate([kept, k2])
        order = np.argsort(idx, kind="stable")
        return idx[order], np.concatenate([d, d2])[order], np.concatenate([j, j2])[order]

    def interpolated_match(self, times, X, F, offset, last_k, lo, hi, tau_s, tau_f, delta: float, iters: int = 6):
        """Levenberg-Marquardt for the nearest (tau_s in [lo, hi], tau_f) on the cubic Hermite interpolant of grid
        states X (rates F; a sample's states start at offset, its last interval at offset + last_k), vectorised
        over every start at once so numpy overheads are paid once. A step is kept only where it lowers the
        distance (else the damping grows tenfold): a trajectory running alongside the target orbit makes the
        problem nearly singular, and undamped steps along that valley bounce between the interval's ends,
        stopping far above a minimum a few thousandths of a TU away. Returns a lower bound on min |r|_inf (the
        interpolant is within ~1e-7 of the trajectory, far below delta) and the (tau_s, tau_f) reached.
        The bound: |r|_inf^2 >= sum_k w_k r_k^2 for any weights w >= 0 summing to 1, so the minimum of each such
        weighted 2-norm bounds the inf-norm's from below. Uniform weights give |r|_2 / sqrt(6); the residual of a
        near miss is mostly one or two coordinates, and that bound sits 1.4-2.1x below the inf-norm minimum
        (two in three of the model's refinements then ended above delta). A second pass minimises the weighted
        norm with w_k proportional to r_k^2 at the first pass's minimum, which brings the bound near the inf-norm."""
        target = self.scenario.target
        X = X[:, 0:6]

        def residual(ts, tf, w):
            kl = np.clip(np.searchsorted(times, ts, side="right") - 1, 0, last_k)
            k = offset + kl
            h = (times[kl + 1] - times[kl])[:, None]
            s = (ts[:, None] - times[kl][:, None]) / h
            s2, s3 = s * s, s * s * s
            x = ((2 * s3 - 3 * s2 + 1) * X[k] + (s3 - 2 * s2 + s) * h * F[k]
                 + (3 * s2 - 2 * s3) * X[k + 1] + (s3 - s2) * h * F[k + 1])
            xd = ((6 * s2 - 6 * s) / h * (X[k] - X[k + 1]) + (3 * s2 - 4 * s + 1) * F[k]
                  + (3 * s2 - 2 * s) * F[k + 1])
            y = target.at(tf)
            r = x - y
            return r, np.sum(w * r * r, 1), xd, -target.coast(y)

        def minimise(tau_s, tau_f, w, iters):
            """LM on sum_k w_k r_k^2 from (tau_s, tau_f): its value reached, the point, the residual."""
            r, n2, xd, yd = residual(tau_s, tau_f, w)
            damping = np.full(len(tau_s), 1e-3)
            for _ in range(iters):
                a11, a12, a22 = np.sum(w * xd * xd, 1), -np.sum(w * xd * yd, 1), np.sum(w * yd * yd, 1)
                b1, b2 = -np.sum(w * xd * r, 1), np.sum(w * yd * r, 1)
                d11, d22 = a11 * (1 + damping), a22 * (1 + damping)
                det = d11 * d22 - a12 * a12
                ds = np.clip((d22 * b1 - a12 * b2) / det, -self.grid_dt, self.grid_dt)
                df = np.clip((d11 * b2 - a12 * b1) / det, -self.grid_dt, self.grid_dt)
                ts_new, tf_new = np.clip(tau_s + ds, lo, hi), target.wrap(tau_f + df)
                r_new, n2_new, xd_new, yd_new = residual(ts_new, tf_new, w)
                ok = n2_new < n2
                tau_s, tau_f = np.where(ok, ts_new, tau_s), np.where(ok, tf_new, tau_f)
                n2 = np.where(ok, n2_new, n2)
                r, xd, yd = (np.where(ok[:, None], new, old) for new, old in ((r_new, r), (xd_new, xd), (yd_new, yd)))
                damping = np.where(ok, np.maximum(damping / 10, 1e-12), damping * 10)
            return n2, tau_s, tau_f, r

        n2, tau_s, tau_f, r = minimise(tau_s, tau_f, np.full((1, 6), 1 / 6), iters)
        bound = np.sqrt(n2)
        near = np.flatnonzero(bound < delta)               # the only points the tighter bound can rule out
        if self.weighted_iters and len(near):
            r2 = r[near] ** 2
            total = np.sum(r2, 1, keepdims=True)
            # a share of uniform weight keeps the 2x2 system regular where one coordinate dominates (or r = 0)
            w = (1 - WEIGHT_FLOOR) * np.divide(r2, total, out=np.full_like(r2, 1 / 6), where=total > 0) \
                + WEIGHT_FLOOR / 6
            lo, hi, offset, last_k = lo[near], hi[near], offset[near], last_k[near]   # what residual() reads
            n2w = minimise(tau_s[near], tau_f[near], w, self.weighted_iters)[0]
            bound[near] = np.maximum(bound[near], np.sqrt(n2w))
        return bound, tau_s, tau_f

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
        # Each sample's runs from the lowest bound up, a run skipped once the sample's best match is below its
        # bound (it cannot hold a closer one): a co-orbiting model sample has ~3 runs below delta, and refining
        # all of them cost 3x the one that decides. Only feasible samples skip runs, so feasibility is unchanged.
        order = np.lexsort((c.bound, c.sample))
        for q in order[keep[order]]:
            k = c.sample[q]
            if not self.exact and c.bound[q] >= out["delta_min"][k]:
                continue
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
    coarse_min: np.ndarray             # (n,) smallest coarse distance of a grid point searched within its
                                       # margin (inf: none, the sample has no candidate)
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
