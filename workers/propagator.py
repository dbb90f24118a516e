"""Fast propagation with heyoka Taylor integrators: the 14-D state+costate flow with every switch of S
located as an event, the 6-D ballistic flow, and the 6-D flow with its state transition matrix.

Switches: S = |lambda_v| + lambda_m m / c = 0 is a terminal event whose callback sets the throttle from the
crossing direction and lets integration continue. heyoka finds event roots from the Taylor polynomial of S over
each step, so short dips of S below zero inside a step are not missed (a step-end sign check misses them).
Impacts (inside a primary's radius) and reaching the dry mass stop the integration and are reported.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import heyoka as hy
import numpy as np

from core.problem import Problem

STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "m", "lrx", "lry", "lrz", "lvx", "lvy", "lvz", "lm")
DONE, IMPACT_PRIMARY, IMPACT_SECONDARY, DRY_MASS = "done", "impact_primary", "impact_secondary", "dry_mass"
OUT_OF_PLANE = (2, 5, 9, 12)     # z, vz, lambda_rz, lambda_vz: zero all along a planar problem's flow


def _gravity_exprs(r, v, mu):
    x, y, z = r
    rho1_2 = (x + mu) ** 2 + y**2 + z**2
    rho2_2 = (x - 1 + mu) ** 2 + y**2 + z**2
    k1 = (1 - mu) * rho1_2 ** (-1.5)
    k2 = mu * rho2_2 ** (-1.5)
    g = [2 * v[1] + x - k1 * (x + mu) - k2 * (x - 1 + mu), -2 * v[0] + y - k1 * y - k2 * y, -k1 * z - k2 * z]
    return g, rho1_2, rho2_2


def _gradient_exprs(r, mu):
    x, y, z = r
    p1, p2 = (x + mu, y, z), (x - 1 + mu, y, z)
    rho1_2 = p1[0] ** 2 + y**2 + z**2
    rho2_2 = p2[0] ** 2 + y**2 + z**2
    a1, b1 = (1 - mu) * rho1_2 ** (-1.5), 3 * (1 - mu) * rho1_2 ** (-2.5)
    a2, b2 = mu * rho2_2 ** (-1.5), 3 * mu * rho2_2 ** (-2.5)
    G = [[None] * 3 for _ in range(3)]
    for i in range(3):
        for j in range(i, 3):
            e = b1 * p1[i] * p1[j] + b2 * p2[i] * p2[j]
            if i == j:
                e = e - a1 - a2 + (1.0 if i < 2 else 0.0)
            G[i][j] = G[j][i] = e
    return G


@dataclass
class Arc:
    """A propagated optimal arc: dense output over [0, t_end] plus what happened along it."""
    c_out: object
    t_end: float
    status: str
    switch_times: np.ndarray
    sigma0: float

    def __call__(self, t) -> np.ndarray:
        return np.asarray(self.c_out(np.atleast_1d(np.asarray(t, dtype=float)))).copy()


START_FAULTS = ("initial state/costate must be 14 finite numbers",
                "a planar problem's start needs z = vz = lambda_rz = lambda_vz = 0",
                "lambda_v = 0: the thrust direction is undefined")


def initial_throttles(y0s: np.ndarray, c: float, planar: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """For starts y0s (n, 14): each row's fault (-1: none, else an index into START_FAULTS) and its throttle
    sigma0 (1 where S0 > 0, 0 also for a faulty row); ValueError where the rows are not 14-D starts."""
    y0s = np.asarray(y0s, dtype=float)
    if y0s.ndim != 2 or y0s.shape[1] != 14:
        raise ValueError(START_FAULTS[0])
    fault = np.full(len(y0s), -1)
    nlv = np.linalg.norm(y0s[:, 10:13], axis=1)
    fault[nlv == 0.0] = 2
    if planar:
        fault[np.any(y0s[:, list(OUT_OF_PLANE)] != 0.0, axis=1)] = 1
    fault[~np.all(np.isfinite(y0s), axis=1)] = 0
    with np.errstate(invalid="ignore"):
        sigma = np.where((fault < 0) & (nlv + y0s[:, 13] * y0s[:, 6] / c > 0), 1.0, 0.0)
    return fault, sigma


def initial_throttle(y0, c: float, planar: bool = False) -> tuple[np.ndarray, float]:
    """The checked 14-D start y0 and its throttle sigma0 (1 where S0 > 0); ValueError for a degenerate start, or
    for one out of the plane of a planar problem (whose flow leaves the out-of-plane terms out)."""
    y0 = np.asarray(y0, dtype=float)
    if y0.shape != (14,):
        raise ValueError(START_FAULTS[0])
    fault, sigma = initial_throttles(y0[None], c, planar)
    if fault[0] >= 0:
        raise ValueError(START_FAULTS[fault[0]])
    return y0, float(sigma[0])


class OptimalFlow:
    """The 14-D indirect-method flow for one problem; one compiled integrator reused for every sample."""

    def __init__(self, problem: Problem, tol: float | None = None):
        self.problem = problem
        self.tol = problem.tol if tol is None else tol
        self.ta = _optimal_integrator(problem.mu, problem.c, problem.radii, problem.dry_mass, self.tol,
                                      problem.fast_math, problem.planar)
        self._events: dict = self.ta._lowthrust_events

    def _start(self, y0, tmax: float, t0: float) -> float:
        y0, sigma0 = initial_throttle(y0, self.problem.c, self.problem.planar)
        ta = self.ta
        ta.time = float(t0)
        ta.state[:] = y0
        ta.pars[:] = [tmax, sigma0]
        ta.reset_cooldowns()
        self._events["switches"] = []
        self._events["stop"] = DONE
        return sigma0

    def propagate(self, y0, t_end: float, tmax: float, t0: float = 0.0) -> Arc:
        """Propagate y0 (14,) from t0 to t_end with the bang-bang law (throttle from the sign of S);
        returns dense output."""
        sigma0 = self._start(y0, tmax, t0)
        res = self.ta.propagate_until(float(t_end), c_output=True)
        return Arc(c_out=res[4], t_end=float(self.ta.time), status=self._events["stop"],
                   switch_times=np.array(self._events["switches"]), sigma0=sigma0)

    def state_at(self, y0, t0: float, t: float, tmax: float) -> np.ndarray:
        """14-D state at t >= t0 starting from y0 at t0 (no dense output: building one costs ~1 ms)."""
        self._start(y0, tmax, t0)
        if t > t0:
            self.ta.propagate_until(float(t))
        return self.ta.state.copy()

    def states_at(self, y0s: np.ndarray, t0s: np.ndarray, ts: np.ndarray, tmax: float) -> np.ndarray:
        """state_at for each row: (n, 14) states at ts from y0s (n, 14) at t0s, states this flow reached (the
        screening's grid states), so the start checks of state_at are skipped: they cost more than a short
        propagation."""
        y0s = np.asarray(y0s, dtype=float)
        sigma = np.linalg.norm(y0s[:, 10:13], axis=1) + y0s[:, 13] * y0s[:, 6] / self.problem.c > 0
        out = y0s.copy()
        ta = self.ta
        self._events["switches"] = []
        for j in np.flatnonzero(ts > t0s):
            ta.time = float(t0s[j])
            ta.state[:] = y0s[j]
            ta.pars[:] = [tmax, 1.0 if sigma[j] else 0.0]
            ta.reset_cooldowns()
            ta.propagate_until(float(ts[j]))
            out[j] = ta.state
        self._events["stop"] = DONE
        return out

    def grid(self, y0, times: np.ndarray, tmax: float):
        """States (k, 14) at the first k grid times reached (times[0] = start), the stop time and status.
        Cheaper than dense output; used for the coarse screening scan."""
        sigma0 = self._start(y0, tmax, times[0])
        res = self.ta.propagate_grid(times)
        t_stop = float(self.ta.time)
        k = int(np.searchsorted(times, t_stop, side="right"))
        return res[-1][:k], t_stop, self._events["stop"], sigma0


def optimal_rhs_exprs(ys, mu: float, c: float, planar: bool = False):
    """Right-hand side of the 14-D flow in the variables ys (STATE_NAMES order) with par[0] = Tmax and
    par[1] = throttle sigma; returns (rhs, (rho1^2, rho2^2, |lambda_v|)) for the events. planar: the
    out-of-plane variables are 0 in the expressions and their rates 0, exactly what the full flow does from a
    planar start (every out-of-plane rate vanishes there); heyoka's expressions then fold the terms away (Europa:
    107 elementary operations against 143; a scalar propagation ~1.4x faster, the batch coarse pass ~1.2x)."""
    if planar:
        ys = [0.0 if i in OUT_OF_PLANE else y for i, y in enumerate(ys)]
    x, y, z, vx, vy, vz, m, lrx, lry, lrz, lvx, lvy, lvz, lm = ys
    r, v, lv = (x, y, z), (vx, vy, vz), (lvx, lvy, lvz)
    T = hy.par[0] * hy.par[1]
    g, rho1_2, rho2_2 = _gravity_exprs(r, v, mu)
    G = _gradient_exprs(r, mu)
    nlv = hy.sqrt(lvx**2 + lvy**2 + lvz**2)
    rhs = list(v) + [g[i] - T / m * lv[i] / nlv for i in range(3)] + [-T / c]
    rhs += [-(G[0][i] * lvx + G[1][i] * lvy + G[2][i] * lvz) for i in range(3)]
    rhs += [-lrx + 2 * lvy, -lry - 2 * lvx, -lrz, -nlv * T / m**2]
    if planar:
        for i in OUT_OF_PLANE:
            rhs[i] = hy.expression(0.0)
    return rhs, (rho1_2, rho2_2, nlv)


def event_exprs(ys, aux, c: float, radii: tuple, dry_mass: float):
    """The switching function S and the stops {status: expression falling through zero} of the 14-D flow,
    from optimal_rhs_exprs' auxiliary expressions."""
    rho1_2, rho2_2, nlv = aux
    m, lm = ys[6], ys[13]
    stops = {IMPACT_PRIMARY: rho1_2 - radii[0] ** 2, IMPACT_SECONDARY: rho2_2 - radii[1] ** 2,
             DRY_MASS: m - dry_mass}
    return nlv + lm * m / c, stops


@lru_cache(maxsize=8)
def _optimal_integrator(mu: float, c: float, radii: tuple, dry_mass: float, tol: float, fast_math: bool,
                        planar: bool):
    ys = hy.make_vars(*STATE_NAMES)
    rhs, aux = optimal_rhs_exprs(ys, mu, c, planar)
    switch, stops = event_exprs(ys, aux, c, radii, dry_mass)
    events: dict = {"switches": [], "stop": DONE}

    def on_switch(ta, d_sgn):
        # d_sgn is the sign of dS/dt at the root: upward turns the engine on, downward off; a tangency
        # (d_sgn == 0) changes nothing.
        if d_sgn != 0:
            ta.pars[1] = 1.0 if d_sgn > 0 else 0.0
        events["switches"].append(ta.time)
        return True

    def stopper(reason):
        def cb(ta, d_sgn):
            events["stop"] = reason
            return False
        return cb

    t_events = [hy.t_event(switch, callback=on_switch)] + [
        hy.t_event(e, callback=stopper(reason), direction=hy.event_direction.negative)
        for reason, e in stops.items()]
    ta = hy.taylor_adaptive(list(zip(ys, rhs)), [1.0] * 14, t_events=t_events,
                            pars=[0.0, 0.0], tol=tol, fast_math=fast_math)
    ta._lowthrust_events = events
    return ta


class CompiledRate:
    """d(r, v)/dt compiled with heyoka's cfunc, called on one state (n,) or many (..., n), with an optional
    scalar parameter. The screening's refinement evaluates rates one state at a time, where numpy's per-call
    overheads cost ~10x (and ~5x over a batch)."""

    def __init__(self, cf):
        self.cf = cf

    def __call__(self, y: np.ndarray, par: float | None = None) -> np.ndarray:
        y = np.asarray(y, dtype=float)
        if y.ndim == 1:
            return self.cf(np.ascontiguousarray(y), pars=None if par is None else np.array([par]))
        flat = y.reshape(-1, y.shape[-1])
        pars = None if par is None else np.full((1, len(flat)), par)
        return self.cf(np.ascontiguousarray(flat.T), pars=pars).T.reshape(y.shape[:-1] + (6,))


@lru_cache(maxsize=8)
def state_rate(mu: float, c: float) -> CompiledRate:
    """d(r, v)/dt of full 14-D states under the bang-bang law (thrust par[0] = Tmax where S > 0): the compiled
    cr3bp.state_rate."""
    ys = hy.make_vars(*STATE_NAMES)
    r, v, m, lv, lm = ys[0:3], ys[3:6], ys[6], ys[10:13], ys[13]
    g, _, _ = _gravity_exprs(r, v, mu)
    nlv = hy.sqrt(lv[0] ** 2 + lv[1] ** 2 + lv[2] ** 2)
    T = hy.select(hy.gt(nlv + lm * m / c, 0.0), hy.par[0], 0.0)
    return CompiledRate(hy.cfunc(list(v) + [g[i] - T / m * lv[i] / nlv for i in range(3)], list(ys)))


@lru_cache(maxsize=8)
def coast_rate(mu: float) -> CompiledRate:
    """The ballistic flow of 6-D states: the compiled cr3bp.coast_rhs."""
    x = hy.make_vars(*STATE_NAMES[0:6])
    g, _, _ = _gravity_exprs(x[0:3], x[3:6], mu)
    return CompiledRate(hy.cfunc(list(x[3:6]) + g, list(x)))


class CoastFlow:
    """6-D ballistic CR3BP flow (forward or backward in time)."""

    def __init__(self, mu: float, tol: float = 1e-14):
        self.ta = _coast_integrator(mu, tol)

    def dense(self, x0, t_end: float):
        """Dense output of the coast from x0 at t = 0 to t_end (negative for backward)."""
        ta = self.ta
        ta.time = 0.0
        ta.state[:] = np.asarray(x0, dtype=float)
        res = ta.propagate_until(float(t_end), c_output=True)
        return res[4]

    def __call__(self, x0, t: float) -> np.ndarray:
        ta = self.ta
        ta.time = 0.0
        ta.state[:] = np.asarray(x0, dtype=float)
        ta.propagate_until(float(t))
        return ta.state.copy()


@lru_cache(maxsize=8)
def _coast_integrator(mu: float, tol: float):
    x, y, z, vx, vy, vz = hy.make_vars("x", "y", "z", "vx", "vy", "vz")
    g, _, _ = _gravity_exprs((x, y, z), (vx, vy, vz), mu)
    sys = list(zip((x, y, z, vx, vy, vz), [vx, vy, vz] + g))
    return hy.taylor_adaptive(sys, [1.0, 0, 0, 0, 0, 0], tol=tol)


class CoastSTM:
    """6-D coast with its 6x6 state transition matrix (variational equations), with an optional
    terminal event on y = 0 crossings for periodic-orbit correction."""

    def __init__(self, mu: float, tol: float = 1e-14):
        self.mu = mu
        self.ta, self.crossing = _stm_integrator(mu, tol)

    def _reset(self, x0):
        ta = self.ta
        ta.time = 0.0
        ta.state[:6] = np.asarray(x0, dtype=float)
        ta.state[6:] = np.eye(6).ravel()
        ta.reset_cooldowns()

    def __call__(self, x0, t: float):
        """State and STM after time t."""
        self._reset(x0)
        self.ta.propagate_until(float(t))
        return self.ta.state[:6].copy(), self.ta.state[6:].reshape(6, 6).copy()

    def to_crossing(self, x0, t_max: float, skip: float = 1e-3):
        """Propagate to the first y = 0 crossing after `skip`; returns (t, state, STM)."""
        self._reset(x0)
        self.ta.propagate_until(skip)
        self.crossing["on"] = True
        try:
            self.ta.propagate_until(float(t_max))
        finally:
            self.crossing["on"] = False
        if self.ta.time >= t_max:
            raise RuntimeError("no y = 0 crossing found")
        return self.ta.time, self.ta.state[:6].copy(), self.ta.state[6:].reshape(6, 6).copy()


@lru_cache(maxsize=8)
def _stm_integrator(mu: float, tol: float):
    names = ("x", "y", "z", "vx", "vy", "vz")
    x, y, z, vx, vy, vz = hy.make_vars(*names)
    g, _, _ = _gravity_exprs((x, y, z), (vx, vy, vz), mu)
    G = _gradient_exprs((x, y, z), mu)
    H = [[0.0, 2.0, 0.0], [-2.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    phi = [[hy.make_vars(f"phi_{i}{j}") for j in range(6)] for i in range(6)]
    # A = [[0, I], [G, H]]; d(Phi)/dt = A Phi, row-major Phi.
    dphi = []
    for i in range(6):
        for j in range(6):
            if i < 3:
                dphi.append(phi[i + 3][j])
            else:
                k = i - 3
                e = sum(G[k][l] * phi[l][j] for l in range(3))
                e = e + sum(H[k][l] * phi[3 + l][j] for l in range(3) if H[k][l] != 0.0)
                dphi.append(e)
    sys = list(zip((x, y, z, vx, vy, vz), [vx, vy, vz] + g))
    sys += [(phi[i][j], dphi[6 * i + j]) for i in range(6) for j in range(6)]
    crossing = {"on": False}

    def on_cross(ta, d_sgn):
        return not crossing["on"]

    ta = hy.taylor_adaptive(sys, [1.0] + [0.0] * 41, tol=tol, t_events=[hy.t_event(y, callback=on_cross)])
    return ta, crossing
