"""Periodic orbits and invariant manifolds: differential correction of planar x-axis-symmetric orbits (DROs,
Lyapunov orbits: x fixed, Newton on vy) and of 3-D halo orbits at fixed energy, the checks that a seed state
corrected to an orbit of the family asked for, monodromy matrices, stable eigenvectors and stable-manifold
arcs."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from . import cr3bp
from .propagator import CoastFlow, CoastSTM


CLOSURE_TOL = 1e-8          # |x(T) - x(0)|_inf of a corrected orbit
SEED_SHIFT = 0.25           # the correction may move the seed's vy (or halo x0, z0, vy0) this share, no more
PERIOD_SHARE = 0.05         # a table period may differ from the corrected one by this share
STABLE_MARGIN = 0.99        # a stable manifold needs a monodromy eigenvalue of modulus below this


class OrbitError(ValueError):
    """A seed state that does not correct to a usable periodic orbit; the message says why."""


@dataclass(frozen=True)
class PeriodicOrbit:
    state: np.ndarray        # a state on the orbit at a y = 0 crossing
    period: float
    mu: float

    def monodromy(self, tol: float = 1e-14, start: np.ndarray | None = None) -> np.ndarray:
        x0 = self.state if start is None else start
        return CoastSTM(self.mu, tol)(x0, self.period)[1]

    def closure_error(self, tol: float = 1e-14) -> float:
        """|x(T) - x(0)|_inf after one period (<= 1e-10 for a corrected orbit)."""
        return float(np.max(np.abs(CoastFlow(self.mu, tol)(self.state, self.period) - self.state)))

    def sample(self, n: int, tol: float = 1e-14) -> tuple[np.ndarray, np.ndarray]:
        """n states evenly spaced in time over one period, and their times."""
        c_out = CoastFlow(self.mu, tol).dense(self.state, self.period)
        t = np.linspace(0.0, self.period, n, endpoint=False)
        return np.asarray(c_out(t)), t


def _half_period(stm: CoastSTM, state, t_max):
    t, xf, phi = stm.to_crossing(state, t_max)
    xdot = cr3bp.coast_rhs(xf, stm.mu)
    # Sensitivity of the crossing state with the crossing time adjusted to keep y = 0.
    dxf = phi - np.outer(xdot, phi[1]) / xdot[1]
    return t, xf, dxf


def correct_planar(table_state, mu: float, t_max: float = 20.0, tol: float = 1e-14, iters: int = 30) -> PeriodicOrbit:
    """Planar orbit symmetric about the x-axis through (x0, 0, 0, 0, vy0, 0): x0 fixed, Newton on vy0 until the
    next y = 0 crossing is perpendicular (vx = 0)."""
    stm = CoastSTM(mu, tol)
    x = np.array([table_state[0], 0.0, 0.0, 0.0, table_state[4], 0.0])
    for _ in range(iters):
        t, xf, dxf = _half_period(stm, x, t_max)
        if abs(xf[3]) < 1e-13:
            return PeriodicOrbit(x, 2 * t, mu)
        x[4] -= xf[3] / dxf[3, 4]
    raise OrbitError(f"the correction did not converge in {iters} iterations (vx at the half period {xf[3]:.3e})")


def correct_halo(seed, energy: float, mu: float, t_max: float = 10.0, tol: float = 1e-14,
                 iters: int = 40) -> PeriodicOrbit:
    """Halo orbit at fixed energy E: start from the seed's next xz-plane crossing, then Newton on
    (x0, z0, vy0) so that the following crossing is perpendicular (vx = vz = 0) and E(x0) = energy."""
    stm = CoastSTM(mu, tol)
    _, xc, _ = stm.to_crossing(np.asarray(seed, dtype=float), t_max)
    x = np.array([xc[0], 0.0, xc[2], 0.0, xc[4], 0.0])
    free = [0, 2, 4]
    for _ in range(iters):
        t, xf, dxf = _half_period(stm, x, t_max)
        e = float(cr3bp.energy(x, mu))
        res = np.array([xf[3], xf[5], e - energy])
        if np.max(np.abs(res)) < 1e-13:
            return PeriodicOrbit(x, 2 * t, mu)
        g = cr3bp.gravity(x[0:3], x[3:6], mu)
        dE = np.array([-(g[0] - 2 * x[4]), -g[2], x[4]])   # dE/d(x0, z0, vy0) with vx = vz = 0
        J = np.vstack([dxf[3, free], dxf[5, free], dE])
        x[free] -= np.linalg.solve(J, res)
    raise OrbitError(f"the halo correction did not converge in {iters} iterations "
                     f"(residual {np.max(np.abs(res)):.3e})")


def correct_orbit(family: str, seed, mu: float, table_energy: float | None = None,
                  table_period: float | None = None) -> PeriodicOrbit:
    """The periodic orbit of `family` (dro, lyapunov, halo) through a seed state, checked: the correction
    converges without moving the seed far, the orbit closes, a DRO circles the secondary retrograde, a
    Lyapunov orbit does not, a halo leaves the plane, a table period matches. Raises OrbitError saying which failed."""
    seed = np.asarray(seed, dtype=float)
    try:
        if family == "halo":
            orbit = correct_halo(seed, table_energy, mu)
            # the seed need not be a crossing: its distance to the orbit against the orbit's size
            states, _ = orbit.sample(2000)
            moved = np.min(np.max(np.abs(states - seed), axis=1)) / np.ptp(states[:, 0:3], axis=0).max()
            if abs(orbit.state[2]) < 1e-6:
                raise OrbitError("the halo correction converged to a planar orbit (z0 = 0): family lyapunov?")
        else:
            if np.any(np.abs(seed[[1, 2, 3, 5]]) > 0):
                raise OrbitError("the seed of a planar symmetric orbit is an x-axis crossing (x, 0, 0, 0, vy, 0)")
            orbit = correct_planar(seed, mu)
            moved = np.abs(orbit.state[4] - seed[4]) / max(abs(seed[4]), 1e-9)
            dx = orbit.state[0] - (1 - mu)
            x_half = CoastFlow(mu)(orbit.state, orbit.period / 2)[0]
            encircles = dx * (x_half - (1 - mu)) < 0          # its two x-axis crossings straddle the secondary
            where = f"(crossings at x = {orbit.state[0]:.6g} and {x_half:.6g}, vy0 = {orbit.state[4]:.6g})"
            if family == "dro" and not (encircles and dx * orbit.state[4] < 0):
                raise OrbitError(f"the corrected orbit {where} does not circle the secondary retrograde: not a DRO")
            if family == "lyapunov" and encircles:
                raise OrbitError(f"the corrected orbit {where} circles the secondary: not a Lyapunov orbit "
                                 f"(family dro?)")
    except RuntimeError as exc:           # the propagation found no crossing: no orbit near the seed
        raise OrbitError(f"the correction failed ({exc}): the seed is far from any periodic orbit") from None
    if np.max(moved) > SEED_SHIFT:
        raise OrbitError(f"the correction moved the seed by {100 * np.max(moved):.0f} % (more than "
                         f"{100 * SEED_SHIFT:.0f} %): the seed is far from any periodic {family} orbit")
    err = orbit.closure_error()
    if not err < CLOSURE_TOL:
        raise OrbitError(f"the corrected orbit does not close: |x(T) - x(0)| = {err:.2e} after one period "
                         f"T = {orbit.period:.6g} (tolerance {CLOSURE_TOL:g})")
    if table_period is not None and abs(orbit.period - table_period) > PERIOD_SHARE * orbit.period:
        raise OrbitError(f"the corrected orbit's period is {orbit.period:.6g}, not the table's {table_period:g} "
                         f"(more than {100 * PERIOD_SHARE:.0f} % off): the seed corrected to another orbit")
    return orbit


def closest_point(orbit: PeriodicOrbit, point, n: int = 20000) -> tuple[float, np.ndarray]:
    """Phase time and state of the orbit point nearest (Euclidean in 6-D) to `point`."""
    states, times = orbit.sample(n)
    i = int(np.argmin(np.linalg.norm(states - point, axis=1)))
    flow = CoastFlow(orbit.mu)
    h = orbit.period / n
    res = minimize_scalar(lambda t: np.linalg.norm(flow(orbit.state, t) - point),
                          bounds=(times[i] - h, times[i] + h), method="bounded", options={"xatol": 1e-12})
    return float(res.x), flow(orbit.state, res.x)


def stable_direction(monodromy: np.ndarray, branch: str) -> tuple[float, np.ndarray]:
    """Eigenvalue of smallest modulus and its eigenvector scaled to unit position norm, signed so that its
    x-component is negative (interior branch, toward the primary) or positive (exterior)."""
    w, vecs = np.linalg.eig(monodromy)
    k = int(np.argmin(np.abs(w)))
    vs = np.real(vecs[:, k])
    vs = vs / np.linalg.norm(vs[0:3])
    if (vs[0] > 0) == (branch == "interior"):
        vs = -vs
    return float(np.real(w[k])), vs


@dataclass(frozen=True)
class Manifold:
    orbit: PeriodicOrbit
    base: np.ndarray          # halo point the manifold starts from
    base_phase: float
    eigenvalue: float
    direction: np.ndarray     # stable eigenvector at the base point
    epsilon: float

    @property
    def reference(self) -> np.ndarray:
        """Insertion-side reference state: coasting tau_f from manifold point(tau_f) reaches it."""
        return self.base + self.epsilon * self.direction


def stable_manifold(orbit: PeriodicOrbit, seed, epsilon: float, branch: str) -> Manifold:
    phase, base = closest_point(orbit, np.asarray(seed, dtype=float))
    lam, vs = stable_direction(orbit.monodromy(start=base), branch)
    if not abs(lam) < STABLE_MARGIN:
        raise OrbitError(f"the orbit has no stable manifold to target: its smallest monodromy eigenvalue has "
                         f"modulus {abs(lam):.4f} (a stable orbit; needs < {STABLE_MARGIN})")
    return Manifold(orbit, base, phase, lam, vs, epsilon)
