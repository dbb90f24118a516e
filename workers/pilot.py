"""The pilot search behind `act: auto`: ACT ranges found from the problem itself, level by level.

At one thrust level, a cross-entropy search over the ACT controls (phi, phi_dot, beta, beta_dot, S, S_dot). The
first generation is uniform in a wide prior box scaled by the initial state: the angles over their whole range,
S in units of 1 / c, the rates up to a few times the initial state's angular rate omega = |v| / r about the
nearer primary, uniform in asinh(rate / (rate_floor omega)), so that every decade of rate above the floor gets
the same share (the rates that reach a target span decades between problems: Europa's hand-tuned phi_dot is
within 0.01 omega, GTO's up to 3 omega). Each generation screens its samples, scores each by its closest
approach to the target set (the inf-norm over (r, v) the screening's delta measures) and fits a Gaussian to the
best share, until enough samples screen feasible. The range at that level is the box of the central feasible
samples, padded, and of the last generation's mean +- one standard deviation. A search that stalls with none
restarts from a prior widened `widen` times. The cost (samples, CPU seconds) is counted.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from core.pilot_settings import PilotSettings

from .act import ACT_NAMES, BETA_DOT, PHI, PHI_DOT, S_DOT, act_costates
from .scenario import Scenario
from .screening import Screener



@dataclass(frozen=True)
class LevelRange:
    """What the pilot found at one thrust level."""
    alpha: float
    low: np.ndarray           # (6,) in ACT_NAMES order; nan where nothing was found
    high: np.ndarray
    feasible: int             # samples of the pilot that screened feasible
    samples: int              # samples screened
    cpu_s: float
    generations: int
    controls: np.ndarray | None = None    # (feasible, 6) the feasible samples' controls

    @property
    def found(self) -> bool:
        return self.feasible > 0


def angular_rate(scenario: Scenario) -> float:
    """|v| / r of the initial state about the nearer primary [rad/TU]: the prior's scale of the rates."""
    mu, x0 = scenario.problem.mu, scenario.x0
    r = min(np.linalg.norm(x0[0:3] - [-mu, 0, 0]), np.linalg.norm(x0[0:3] - [1 - mu, 0, 0]))
    return float(np.linalg.norm(x0[3:6]) / r)


class Prior:
    """The first generation's box in search coordinates z in [0, 1]^6 and its map to the controls (ACT_NAMES
    order): linear in the angles and S, asinh-scaled in the rates; beta, beta_dot pinned to 0 when planar."""

    RATES = np.array([PHI_DOT, BETA_DOT, S_DOT])

    def __init__(self, scenario: Scenario, settings: PilotSettings, scale: float = 1.0):
        p = scenario.problem
        omega = angular_rate(scenario)
        s_lo, s_hi = settings.s_range
        planar = 0.0 if p.planar else 1.0
        self.free = np.array([True, True, not p.planar, not p.planar, True, True])
        self.low = np.array([0.0, 0, -planar * np.pi / 2, 0, s_lo / p.c, 0])
        self.high = np.array([2 * np.pi, 0, planar * np.pi / 2, 0, s_hi / p.c, 0])
        self.floor = settings.rate_floor * omega * np.array([1.0, 1.0, 1 / p.c])      # phi_dot, beta_dot, S_dot
        top = np.arcsinh(settings.rate_scale * scale / settings.rate_floor)
        self.low[self.RATES], self.high[self.RATES] = -top, top
        self.low[~self.free] = self.high[~self.free] = 0.0

    def controls(self, z: np.ndarray) -> np.ndarray:
        x = self.low + (self.high - self.low) * z
        x[:, self.RATES] = self.floor * np.sinh(x[:, self.RATES])
        return x

    def z_of(self, controls: np.ndarray) -> np.ndarray:
        """The inverse of controls (pinned coordinates give 0)."""
        x = np.array(controls, dtype=float, ndmin=2)
        x[:, self.RATES] = np.arcsinh(x[:, self.RATES] / self.floor)
        width = np.where(self.free, self.high - self.low, 1.0)
        return np.where(self.free, (x - self.low) / width, 0.0)


def level_range(screener: Screener, alpha: float, settings: PilotSettings, seed: int,
                start: tuple[np.ndarray, np.ndarray] | None = None) -> LevelRange:
    """The pilot search at one thrust level (module docstring). start: a box (low, high) of controls to begin
    from instead of the prior (a level between levels that found solutions: their ranges interpolated); the
    restarts begin from the prior."""
    scenario = screener.scenario
    p = scenario.problem
    rng = np.random.default_rng(seed)
    c0 = time.process_time()
    tmax = p.tmax(alpha)
    found, samples, generations = [], 0, 0
    for attempt in range(settings.restarts + 1):
        prior = Prior(scenario, settings, settings.widen ** attempt)
        free = prior.free
        mean, std, seen_z, seen_score = None, None, None, None
        if start is not None and attempt == 0:
            ends = prior.z_of(np.array(start))
            mean, std = ends.mean(axis=0), np.maximum(np.abs(ends[1] - ends[0]) / 2, 1e-3)
        for _ in range(settings.generations):
            generations += 1
            if mean is None:
                z = rng.random((settings.samples, len(ACT_NAMES)))
            else:
                z = mean + std * rng.standard_normal((settings.samples, len(ACT_NAMES)))
            # phi is free to leave its range (a box may straddle phi = 0); the rest stay in the prior
            bounded = np.arange(len(ACT_NAMES)) != PHI
            z[:, bounded] = np.clip(z[:, bounded], 0.0, 1.0)
            controls = prior.controls(z)
            out = screener.screen(act_costates(controls, scenario.x0, tmax, p.c, p.mu), alpha, closest=True)
            samples += len(controls)
            ok = out["feasible"]
            found.append(controls[ok])
            if sum(len(f) for f in found) >= settings.min_feasible:
                break
            score = np.where(ok, -1.0, out["closest"])                # feasible samples rank first
            # the elite of every generation so far: a generation that strays loses no ground
            seen_z = z if seen_z is None else np.concatenate([seen_z, z])
            seen_score = score if seen_score is None else np.concatenate([seen_score, score])
            k = max(2, int(settings.elite * len(z)))
            best = seen_z[np.argsort(seen_score, kind="stable")[:k]]
            s = settings.smoothing if mean is not None else 1.0
            mean = best.mean(axis=0) if mean is None else (1 - s) * mean + s * best.mean(axis=0)
            fit = best.std(axis=0)
            std = fit if std is None else (1 - s) * std + s * fit
            std = np.maximum(std, 1e-3)                              # never collapse to a point
        feasible = np.concatenate(found) if found else np.zeros((0, len(ACT_NAMES)))
        if len(feasible):
            break
        found = []
    cpu = time.process_time() - c0
    if not len(feasible):
        nan = np.full(len(ACT_NAMES), np.nan)
        return LevelRange(alpha, nan, nan, 0, samples, cpu, generations)
    lo, hi = feasible_box(feasible, settings.quantile, settings.pad)
    if mean is not None:
        # with the last generation's mean +- one sd: a level that found few (Europa's 0.15: one in 10,240)
        # would otherwise get a box of zero width, one family's duplicates
        ends = prior.controls(np.array([mean - std, mean + std]))
        ends[:, PHI] += 2 * np.pi * np.round((lo[PHI] + hi[PHI] - ends[:, PHI].sum()) / (4 * np.pi))
        lo, hi = np.minimum(lo, ends.min(axis=0)), np.maximum(hi, ends.max(axis=0))
    lo[~free], hi[~free] = 0.0, 0.0
    return LevelRange(alpha, lo, hi, len(feasible), samples, cpu, generations, feasible)


def feasible_box(controls: np.ndarray, quantile: float, pad: float) -> tuple[np.ndarray, np.ndarray]:
    """The box of the central share of feasible controls (n, 6), each side `quantile` in, then widened by `pad`
    of its width each side: a hull would take in the stray samples of a broad last generation (on GTO, phi
    over the whole circle). phi is unwrapped about its circular mean first."""
    x = controls.copy()
    centre = np.angle(np.mean(np.exp(1j * x[:, PHI])))
    x[:, PHI] = centre + np.angle(np.exp(1j * (x[:, PHI] - centre)))
    lo, hi = np.quantile(x, quantile, axis=0), np.quantile(x, 1 - quantile, axis=0)
    w = hi - lo
    return lo - pad * w, hi + pad * w
