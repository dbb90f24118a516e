"""A problem made concrete: corrected initial state, the target orbit or halo manifold and its target set.
Built once per process (a second or two) and cached."""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from core.config import ConfigError
from core.problem import Problem, load_problem

from . import orbits
from .targets import TargetSet


@dataclass(frozen=True)
class Scenario:
    problem: Problem
    x0: np.ndarray                       # initial (r, v)
    target: TargetSet
    initial_orbit: orbits.PeriodicOrbit | None
    target_orbit: orbits.PeriodicOrbit
    manifold: orbits.Manifold | None

    def initial_full_state(self, lam0) -> np.ndarray:
        """14-D initial vector (r0, v0, m0 = 1, lambda_r0, lambda_v0, lambda_m0) from lam0 (7,)."""
        return np.concatenate([self.x0, [1.0], np.asarray(lam0, dtype=float)])


def _orbit(problem: Problem, key: str, seed: np.ndarray, settings: dict) -> orbits.PeriodicOrbit:
    """The periodic orbit through a seed state; a seed that does not give one is a config error naming it."""
    try:
        return orbits.correct_orbit(settings["family"], seed, problem.mu, settings.get("table_energy"),
                                    settings.get("table_period"))
    except orbits.OrbitError as exc:
        raise ConfigError(f"{problem.source}: key '{key}.table_state' = {seed.tolist()}: {exc}") from None


def build_scenario(problem: Problem, samples: int | None = None) -> Scenario:
    s = problem.target_settings
    n = samples or s["samples"]
    initial_orbit = None
    x0 = problem.initial_table_state.copy()
    if problem.initial_orbit is not None:
        initial_orbit = _orbit(problem, "initial", x0, problem.initial_orbit)
        x0 = initial_orbit.state.copy()
    target_orbit = _orbit(problem, "target", problem.target_table_state, s)
    if problem.target_kind == "periodic_orbit":
        target = TargetSet(target_orbit.state, (0.0, target_orbit.period), n, problem.mu,
                           period=target_orbit.period)
        return Scenario(problem, x0, target, initial_orbit, target_orbit, None)
    try:
        manifold = orbits.stable_manifold(target_orbit, problem.target_table_state, s["epsilon"], s["branch"])
    except orbits.OrbitError as exc:
        raise ConfigError(f"{problem.source}: key 'target.kind' = 'stable_manifold': {exc}") from None
    target = TargetSet(manifold.reference, s["tau_f_range"], n, problem.mu)
    return Scenario(problem, x0, target, initial_orbit, target_orbit, manifold)


@lru_cache(maxsize=4)
def scenario_for(name_or_path: str) -> Scenario:
    return build_scenario(load_problem(name_or_path))
