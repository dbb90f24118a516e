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

import numpy as np

from .batch_flow import BatchFlow
from .minimax import abs_max, least_squares_step, minimax_step
from .propagator import OptimalFlow, state_rate
from .scenario import Scenario
from .screen_batches import Candidates, Matches, unscreened

RESULT_FIELDS = ("delta_min", "tau_s", "tau_f", "m_f", "dv_mps", "impact", "feasible")
SUB_BATCH = 64             # samples screened together: 16-64 cost ~0.5 ms each in matching, 2,048 cost 1.4
REFINE_GROUP = 512         # samples whose refinements step together (their grid states kept until then: ~100 MB for
                           # the model's co-orbiting Europa samples), so a step's numpy overheads are shared by more
                           # runs: the model's 2,000 samples at 0.75 refine in 1.7 s against 3.2 in groups of 64
                           # (1,024 of them screened, three turns each: 2.9-3.7 against 3.5-4.0 s in all)
REFINE_GAIN = 1e-6         # a refinement stops once a step gains less than this share of delta
REFINE_TRUST = 1e-9        # ... or once its trust range [TU] is this small: the state moves < 1e-9 NU
GRID_SAFETY = 1.5          # the bound uses rates at grid points; rates between them may be a little larger
WEIGHT_FLOOR = 0.05        # share of uniform weights in the weighted 2-norm of a candidate's lower bound
WEIGHTED_ITERS = 3         # LM steps of that norm's minimisation, from the 2-norm's minimum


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
    def refine(self, c: "Candidates", runs: np.ndarray, times: np.ndarray, tmax: float, delta: float,
               iters: int = 25, first_match: bool = False) -> Matches:
        """Local refinement of (tau_s, tau_f) of candidate runs (indices into c), all at once: each from its
        coarse match, tau_s within its run; the trajectory at tau_s restarts from the sample's last grid state at
        or before it (a co-orbiting run is tens of TU long, ~34 on Europa's model samples, and restarting from its
        head made each of ~45 evaluations integrate across it). Gauss-Newton on the 2-norm first (cheap); then,
        where the linearised bound min |.|_inf >= |residual|_2 / sqrt(6) does not already rule out delta,
        minimax steps on the inf-norm (in a flat co-orbiting valley the inf-norm has many shallow local minima: 6
        steps stop short, up to 25 converge). A run's phase stops when a step gains under REFINE_GAIN delta (run
        to 25 steps or a 1e-12 trust range instead, 40 % of ~38 evaluations went to gains of ~1e-15). The runs
        step in lockstep, so numpy's overheads are paid once per step, not per run (one run at a time, those
        overheads were ~3.4 ms of each refinement of the model's samples, half the screening). first_match: a run
        stops once its match is below delta (see screen)."""
        target = self.scenario.target
        k = c.sample[runs]
        first, count = c.start[k], c.start[k + 1] - c.start[k]
        lo, hi = c.lo[runs], c.hi[runs]
        # along a co-orbiting valley tau_f moves with tau_s: the same trust range for both
        box = np.repeat(np.maximum(hi - lo, self.grid_dt)[:, None], 2, axis=1)

        def evaluate(idx, ts, tf):
            i = np.clip(np.searchsorted(times, ts, side="right") - 1, 0, count[idx] - 1)
            y = self.flow.states_at(c.states[first[idx] + i], times[i], ts, tmax)
            term = target.at(tf)
            return y, term, y[:, 0:6] - term

        def keep_best(idx, y, term, res, ts, tf):
            d = np.max(np.abs(res), axis=1)
            better = d < best.delta[idx]
            j = idx[better]
            best.delta[j], best.tau_s[j], best.tau_f[j] = d[better], ts[better], tf[better]
            best.y_tau_s[j], best.terminal[j] = y[better], term[better]

        def iterate(step_fn, norm, idx, y, term, res, ts, tf):
            trust, current = box[idx].copy(), norm(res)
            active = np.ones(len(idx), dtype=bool)
            for _ in range(iters):
                a = np.flatnonzero(active)
                if not len(a):
                    break
                A = np.stack([self._rates(y[a], tmax), -target.rate(tf[a])], axis=2)
                step = np.clip(step_fn(res[a], A, trust[a]), -trust[a], trust[a])
                ts_new = np.clip(ts[a] + step[:, 0], lo[idx[a]], hi[idx[a]])
                tf_new = target.wrap(tf[a] + step[:, 1])
                y_new, term_new, res_new = evaluate(idx[a], ts_new, tf_new)
                keep_best(idx[a], y_new, term_new, res_new, ts_new, tf_new)
                gain = current[a] - norm(res_new)
                up = gain > 0
                u = a[up]
                y[u], term[u], res[u], ts[u], tf[u] = y_new[up], term_new[up], res_new[up], ts_new[up], tf_new[up]
                current[u] -= gain[up]
                active[u[gain[up] < REFINE_GAIN * delta]] = False     # converged (the tail gained ~1e-9 a step)
                if first_match:
                    active[best.delta[idx] < delta] = False
                # shrink below the step that failed: once converged, the step is rounding noise far inside the
                # trust range, and quartering only the range re-tried that same step ~20 times
                f = a[~up]
                trust[f] *= np.minimum(1.0, np.max(np.abs(step[~up]) / trust[f], axis=1))[:, None] / 4
                active[f[trust[f, 0] < REFINE_TRUST]] = False
            return res

        n = len(runs)
        ts0, tf0 = c.start_s[runs].astype(float), c.start_f[runs].astype(float)
        y, term, res = evaluate(np.arange(n), ts0, tf0)
        best = Matches(np.max(np.abs(res), axis=1), ts0.copy(), tf0.copy(), y.copy(), term.copy())
        res = iterate(least_squares_step, lambda r: np.linalg.norm(r, axis=1), np.arange(n), y, term, res, ts0,
                      tf0)
        near = np.flatnonzero(np.linalg.norm(res, axis=1) / np.sqrt(6) < delta)
        if first_match:
            near = near[best.delta[near] >= delta]
        if len(near):
            iterate(minimax_step, lambda r: np.max(np.abs(r), axis=1), near, *best.take(near))
        return best

    def propagate(self, lam0: np.ndarray, tmax: float, times: np.ndarray) -> list[tuple[np.ndarray, float, str]]:
        """The coarse pass: each initial costate's states on the grid, its stop time and status."""
        y0s = [self.scenario.initial_full_state(lam) for lam in lam0]
        if self.batch is not None:
            return self.batch.grids(np.array(y0s), times, tmax)
        return [self.flow.grid(y0, times, tmax)[:3] for y0 in y0s]

    def candidates(self, arcs: list[tuple[np.ndarray, float, str]], times: np.ndarray, tmax: float,
                   delta: float, closest: bool = False) -> Candidates:
        """The runs of grid points of every propagated sample that could hide a match below delta (coarse
        distance minus the grid's discretisation bound), over the whole batch at once. closest: also each
        sample's closest grid point to the target set, searched without bound (the pilot search's score)."""
        target = self.scenario.target
        n = len(arcs)
        lens = np.array([len(a[0]) for a in arcs], dtype=int)
        start = np.concatenate([[0], np.cumsum(lens)])
        states = np.concatenate([a[0] for a in arcs]) if n else np.zeros((0, 14))
        sample_of = np.repeat(np.arange(n), lens)
        local = np.arange(len(states)) - start[sample_of]             # grid index of each state
        cand = Candidates(states, start, np.array([a[2] for a in arcs], dtype=object), np.full(n, np.inf))
        if closest:
            cand.closest = np.full(n, np.inf)
            if len(states):
                np.minimum.at(cand.closest, sample_of, target.query(states[:, 0:6])[0])
        g = np.flatnonzero(local >= 1)                                 # tau_s > 0
        half = GRID_SAFETY * self.grid_dt / 2
        # A match between grid points i-1/2 and i+1/2 is at most this much closer than grid point i, per
        # coordinate: the positions move with the velocities (in the states), the velocities with the
        # accelerations (the costly half of the rates), which are therefore computed only where the positions
        # pass (~15 % of the grid points on Europa) and at the neighbours the interpolation uses.
        v = abs_max(states[:, 3:6])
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
        speed[need] = abs_max(rates[need, 3:6])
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
               tau_s_max: float | None = None, first_match: bool = False, closest: bool = False) -> dict:
        """Screen initial costates lam0 (n, 7) at thrust level alpha; returns a dict of arrays. first_match (the
        upper path, where a solve follows): a sample's refinement stops at its first match below delta, so
        delta_min is that match, not the least; the feasible set is the same (a sample above delta is refined as
        before). closest: out["closest"] holds each sample's closest coarse approach to the target set (inf-norm
        over (r, v), unbounded; workers.pilot). GTO, the model's samples at delta 0.1 (a /tmp script, the screening then the lockstep solves):
        the screening 1.0-1.4 -> 0.6-0.75 ms per sample, the solves as costly (more evaluations at 0.5, the same
        at 0.8), converged per CPU-minute 1.07-1.26x at 0.5 and 1.15-1.17x at 0.8."""
        p = self.problem
        delta = p.delta if delta is None else delta
        tmax = p.tmax(alpha)
        times = self.grid(p.tau_s_max(alpha) if tau_s_max is None else tau_s_max)
        lam0 = np.atleast_2d(np.asarray(lam0, dtype=float))
        if len(lam0) == 0:                 # a model batch whose samples were all dropped as too close
            return unscreened(lam0.reshape(0, 7), "")
        bad = ~np.all(np.isfinite(lam0), axis=1)
        if bad.any():                      # NaN/inf costates (from a model, say): status nan, never propagated
            out = unscreened(lam0, "nan")
            if not bad.all():
                good = self.screen(lam0[~bad], alpha, delta, tau_s_max, first_match, closest)
                for k, v in good.items():
                    out[k][~bad] = v
            return out
        if len(lam0) > REFINE_GROUP:
            parts = [self.screen(lam0[i:i + REFINE_GROUP], alpha, delta, tau_s_max, first_match, closest)
                     for i in range(0, len(lam0), REFINE_GROUP)]
            return {k: np.concatenate([q[k] for q in parts]) for k in parts[0]}
        # the candidate search's arrays stay in cache in sub-batches
        c = Candidates.join([self.candidates(self.propagate(lam0[i:i + SUB_BATCH], tmax, times), times, tmax, delta,
                                             closest) for i in range(0, len(lam0), SUB_BATCH)])
        keep = np.ones(c.nruns, dtype=bool) if self.exact else c.bound < delta
        out = unscreened(lam0, "")
        out["coarse_min"] = c.coarse_min
        if closest:
            out["closest"] = c.closest
        out["status"] = c.status
        out["impact"] = np.array([st.startswith("impact") for st in c.status], dtype=bool)
        # Each sample's runs from the lowest bound up, a run skipped once the sample's best match is below its
        # bound (it cannot hold a closer one): a co-orbiting model sample has ~3 runs below delta, and refining
        # all of them cost 3x the one that decides. Only feasible samples skip runs, so feasibility is unchanged.
        # Round r refines every sample's r-th run together.
        order = np.lexsort((c.bound, c.sample))
        order = order[keep[order]]
        rank = np.arange(len(order)) - np.searchsorted(c.sample[order], c.sample[order])
        for r in range(int(rank.max()) + 1 if len(order) else 0):
            q = order[rank == r]
            if not self.exact:
                q = q[c.bound[q] < out["delta_min"][c.sample[q]]]
            if first_match:                # the sample already has its start for the solver
                q = q[out["delta_min"][c.sample[q]] >= delta]
            if not len(q):
                continue
            m = self.refine(c, q, times, tmax, delta, first_match=first_match)
            k = c.sample[q]
            better = m.delta < out["delta_min"][k]
            k = k[better]
            out["delta_min"][k], out["tau_s"][k], out["tau_f"][k] = m.delta[better], m.tau_s[better], m.tau_f[better]
            out["m_f"][k], out["terminal"][k] = m.y_tau_s[better, 6], m.terminal[better]
        out["dv_mps"] = p.dv_mps(out["m_f"])
        out["feasible"] = out["delta_min"] < delta
        return out


