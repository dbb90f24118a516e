"""The 14-D optimal flow of propagator.OptimalFlow on heyoka's SIMD batch integrator: `lanes` samples
integrated side by side, one per SIMD lane, for the screening's coarse grid.

Per lane: the throttle parameter (set by that lane's switch crossings), Tmax, the time and the stop. A stop
that ends the integration (impact, dry mass) would end it for every lane of a batch integrator, so here it only
records the lane's stop time and parks the lane: its state is reset to its start and its thrust to zero (a
harmless coast) until the lane is refilled. The flow is autonomous, so a lane refilled with a new sample simply
restarts its own clock at 0 while the others run on. The grid is propagated in chunks that end where the
first lane finishes (or later: a chunk spans a quarter of the grid at least); finished lanes take the next
samples, so lanes stay busy whatever the trajectories' lengths. `states_at` is the local solve's propagation to
each sample's own end time, the state at a stop being the one the lane had when it stopped (as the scalar flow's).
"""
from __future__ import annotations

from functools import lru_cache

import heyoka as hy
import numpy as np

from core.problem import Problem

from .propagator import DONE, START_FAULTS, STATE_NAMES, event_exprs, initial_throttles, optimal_rhs_exprs

CHUNK = 0.25                  # chunks span at least this share of the grid: shorter ones cost more per step


class BatchFlow:
    """OptimalFlow.grid for many samples at once on `lanes` SIMD lanes; one compiled integrator per problem."""

    def __init__(self, problem: Problem, lanes: int, tol: float | None = None):
        self.problem = problem
        self.lanes = lanes
        self.tol = problem.tol if tol is None else tol
        self.ta, self._lane = _batch_integrator(problem.mu, problem.c, problem.radii, problem.dry_mass, self.tol,
                                                problem.fast_math, lanes, problem.planar)

    def grids(self, y0s: np.ndarray, times: np.ndarray, tmax: float) -> list[tuple[np.ndarray, float, str]]:
        """For every start y0s[i] (14,), what OptimalFlow.grid returns: the states at the grid times reached
        (times[0] = 0), the stop time and the status."""
        y0s = np.atleast_2d(np.asarray(y0s, dtype=float))
        n, B, G = len(y0s), self.lanes, len(times)
        fault, sigma0 = initial_throttles(y0s, self.problem.c, self.problem.planar)
        if np.any(fault >= 0):
            raise ValueError(START_FAULTS[fault[fault >= 0][0]])
        ta, lane = self.ta, self._lane
        dt_pad = times[1] - times[0] if G > 1 else 1.0
        sample = np.full(B, -1)                     # the sample each lane integrates (-1: idle)
        pos = np.zeros(B, dtype=int)                # index of the lane's current time in `times`
        rows: list[list[np.ndarray]] = [[] for _ in range(n)]
        out: list = [None] * n
        nxt = 0
        clock = np.zeros(B)

        def load(j: int) -> None:
            nonlocal nxt
            s = nxt if nxt < n else -1
            nxt += s >= 0
            y = y0s[s] if s >= 0 else y0s[0]
            sample[j], pos[j], clock[j] = s, 0, 0.0
            ta.state[:, j] = y
            lane["home"][:, j] = y
            ta.pars[0, j] = tmax if s >= 0 else 0.0
            ta.pars[1, j] = sigma0[s] if s >= 0 else 0.0
            lane["stop"][j], lane["t_stop"][j] = 0, np.inf
            if s >= 0:
                rows[s].append(y[None])

        for j in range(B):
            load(j)
        ta.set_time(clock)
        ta.reset_cooldowns()
        while (sample >= 0).any():
            active = sample >= 0
            k = int(max((G - 1 - pos[active]).min(), CHUNK * G, 1))
            idx = pos[:, None] + np.arange(1, k + 1)[None, :]                  # (B, k) grid indices
            grid_t = np.where(idx < G, times[np.minimum(idx, G - 1)], times[-1] + (idx - G + 1) * dt_pad)
            grid_t[~active] = clock[~active, None] + dt_pad * np.arange(1, k + 1)       # idle lanes coast on
            grid = np.vstack([clock, grid_t.T])
            res = ta.propagate_grid(grid)[-1]
            for outcome in ta.propagate_res:
                if outcome[0] != hy.taylor_outcome.time_limit:
                    raise RuntimeError(f"batch propagation failed: {outcome[0]}")
            clock = grid[-1].copy()
            refill = []
            for j in np.flatnonzero(active):
                s, code, t_stop = sample[j], lane["stop"][j], lane["t_stop"][j]
                keep = (idx[j] < G) & (grid_t[j] <= t_stop)
                rows[s].append(res[1:][keep, :, j])
                pos[j] += k
                if code or pos[j] >= G - 1:
                    out[s] = (np.concatenate(rows[s]), float(min(t_stop, times[-1])), lane["statuses"][code])
                    rows[s] = []
                    refill.append(j)
            for j in refill:
                load(j)
            if refill:
                clock[refill] = 0.0
                ta.set_time(clock)
                ta.reset_cooldowns()
        return out

    def states_at(self, y0s: np.ndarray, ts: np.ndarray, tmax: float) -> np.ndarray:
        """OptimalFlow.state_at(y0s[i], 0, ts[i], tmax) for every row, `lanes` at a time (n, 14); rows whose start
        is degenerate or whose integration fails are NaN."""
        ta, lane = self.ta, self._lane
        out = np.full((len(y0s), 14), np.nan)

        def fill(js, ys):
            ta.state[:, js] = lane["home"][:, js] = ys.T
            lane["stop"][js], lane["t_stop"][js] = 0, np.inf

        def read(rows, js):
            stopped = lane["stop"][js] != 0
            out[rows] = np.where(stopped[None, :], lane["y_stop"][:, js], ta.state[:, js]).T

        until_in_lanes(ta, self.problem, y0s, ts, tmax, fill, read)
        return out


def until_in_lanes(ta, problem: Problem, y0s: np.ndarray, ts: np.ndarray, tmax: float, fill, read) -> None:
    """Propagate each start y0s[i] (14,) from time 0 to its own ts[i] on the batch integrator ta, its lanes at a
    time: fill(js, ys) puts checked starts ys (k, 14) into lanes js (with whatever else of a lane's state the
    integrator carries) and clears their stop records, read(rows, js) takes rows' results from lanes js once the
    call ends. Idle lanes and rows with a degenerate start end where they start; those rows, and the rows of a
    call whose integration fails, are not read."""
    y0s = np.atleast_2d(np.asarray(y0s, dtype=float))
    ts = np.maximum(np.asarray(ts, dtype=float), 0.0)
    fault, sigma = initial_throttles(y0s, problem.c, problem.planar)
    B = ta.batch_size
    state, pars = ta.state, ta.pars                 # views of the integrator's buffers, taken once
    for lo in range(0, len(y0s), B):
        rows = np.arange(lo, min(lo + B, len(y0s)))
        js = np.flatnonzero(fault[rows] < 0)        # the lanes of the rows with a good start
        rows = rows[js]
        state[:] = 1.0
        pars[:] = 0.0
        fill(js, y0s[rows])
        pars[0, js], pars[1, js] = tmax, sigma[rows]
        t_end = np.zeros(B)
        t_end[js] = ts[rows]
        ta.set_time(np.zeros(B))
        ta.reset_cooldowns()
        try:
            ta.propagate_until(t_end)
        except (RuntimeError, ValueError):
            continue
        reached = np.array([ta.propagate_res[j][0] == hy.taylor_outcome.time_limit for j in js], dtype=bool)
        if reached.any():
            read(rows[reached], js[reached])


@lru_cache(maxsize=8)
def _batch_integrator(mu: float, c: float, radii: tuple, dry_mass: float, tol: float, fast_math: bool,
                      lanes: int, planar: bool):
    ys = hy.make_vars(*STATE_NAMES)
    rhs, aux = optimal_rhs_exprs(ys, mu, c, planar)
    switch, stops = event_exprs(ys, aux, c, radii, dry_mass)
    # per lane: the stop's code (index into statuses, 0 = running), its time and the start to park at
    # and the state it stopped at
    lane = {"stop": np.zeros(lanes, dtype=int), "t_stop": np.full(lanes, np.inf), "home": np.zeros((14, lanes)),
            "y_stop": np.zeros((14, lanes)), "statuses": (DONE, *stops)}

    def on_switch(ta, d_sgn, j):
        # as in the scalar flow: upward crossings turn the engine on, downward off, tangencies change nothing
        if d_sgn != 0:
            ta.pars[1, j] = 1.0 if d_sgn > 0 else 0.0
        return True

    def parker(code):
        def cb(ta, d_sgn, j):
            if lane["stop"][j] == 0:
                lane["stop"][j], lane["t_stop"][j] = code, ta.time[j]
                lane["y_stop"][:, j] = ta.state[:, j]
                ta.state[:, j] = lane["home"][:, j]
                ta.pars[0, j] = 0.0
            return True
        return cb

    t_events = [hy.t_event_batch(switch, callback=on_switch)]
    for code, e in enumerate(stops.values(), start=1):
        t_events.append(hy.t_event_batch(e, callback=parker(code), direction=hy.event_direction.negative))
    ta = hy.taylor_adaptive_batch(list(zip(ys, rhs)), np.ones((14, lanes)), t_events=t_events,
                                  pars=np.zeros((2, lanes)), tol=tol, fast_math=fast_math)
    return ta, lane


__all__ = ["BatchFlow", "until_in_lanes"]
