"""Initial-costate samplers: uniform in the problem's ACT box mapped through the ACT, or uniform in a
costate box (the US baseline). Both return lambda0 (n, 7) with lambda_m0 = -1."""
from __future__ import annotations

import numpy as np

from .act import ACT_NAMES, act_costates
from .scenario import Scenario

DRAW_SAMPLERS = ("act", "us")          # the samplers `draw` knows: from the problem alone, no store or model
LAMBDA_M0 = -1.0                                    # the free scale k of J = -k m_f


def act_box_samples(box: dict, n: int, rng: np.random.Generator) -> np.ndarray:
    lo = np.array([box[k][0] for k in ACT_NAMES])
    hi = np.array([box[k][1] for k in ACT_NAMES])
    return lo + (hi - lo) * rng.random((n, len(ACT_NAMES)))


def act_samples(scenario: Scenario, alpha: float, n: int, rng: np.random.Generator) -> np.ndarray:
    p = scenario.problem
    controls = act_box_samples(p.act_box, n, rng)
    if p.act_s_shifted:
        controls[:, 4] += LAMBDA_M0 / p.c           # S0 = (S0 - lambda_m0 m0/c) + lambda_m0 m0/c, m0 = 1
    return act_costates(controls, scenario.x0, p.tmax(alpha), p.c, p.mu)


def uniform_costates(box: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Uniform lambda_r0, lambda_v0 in box (6, 2); lambda_m0 = -1."""
    lam = box[:, 0] + (box[:, 1] - box[:, 0]) * rng.random((n, 6))
    return np.concatenate([lam, np.full((n, 1), LAMBDA_M0)], axis=1)


def draw(sampler: str, scenario: Scenario, alpha: float, n: int, rng: np.random.Generator) -> np.ndarray:
    if sampler == "act":
        return act_samples(scenario, alpha, n, rng)
    if sampler == "us":
        return uniform_costates(scenario.problem.uniform_box, n, rng)
    if sampler == "dm":
        raise ValueError("sampler 'dm' draws from a trained model: run it through the pipeline with `model:`")
    raise ValueError(f"unknown sampler '{sampler}'; known samplers: {', '.join(DRAW_SAMPLERS)}")
