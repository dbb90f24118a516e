"""A problem made concrete: corrected initial state, the target orbit or halo manifold and its target set.
Built once per process (a second or two) and cached."""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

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


def build_scenario(problem: Problem, samples: int | None = None) -> Scenario:
    n = samples or problem.target_settings["samples"]
    initial_orbit = None
    x0 = problem.initial_table_state.copy()
    if problem.correct_initial:
        initial_orbit = orbits.correct_dro(x0, problem.mu)
        x0 = initial_orbit.state.copy()
    if problem.target_kind == "periodic_orbit":
        target_orbit = orbits.correct_dro(problem.target_table_state, problem.mu)
        target = TargetSet(target_orbit.state, (0.0, target_orbit.period), n, problem.mu,
                           period=target_orbit.period)
        return Scenario(problem, x0, target, initial_orbit, target_orbit, None)
    s = problem.target_settings
    halo = orbits.correct_halo(problem.target_table_state, s["table_energy"], problem.mu)
    manifold = orbits.stable_manifold(halo, problem.target_table_state, s["epsilon"], s["branch"])
    target = TargetSet(manifold.reference, s["tau_f_range"], n, problem.mu)
    return Scenario(problem, x0, target, initial_orbit, halo, manifold)


@lru_cache(maxsize=4)
def scenario_for(name_or_path: str) -> Scenario:
    return build_scenario(load_problem(name_or_path))
