"""Initial-costate samplers: uniform in the ACT box mapped through the ACT, or uniform in a costate box (the US
baseline), both from sampling ranges (workers.ranges: the problem's own, or those the pilot found). Both
return lambda0 (n, 7) with lambda_m0 = -1."""
from __future__ import annotations

import numpy as np

from .act import act_costates
from .ranges import SamplingRanges, act_controls, problem_ranges
from .scenario import Scenario

DRAW_SAMPLERS = ("act", "us")          # the samplers `draw` knows: from the problem alone, no store or model
LAMBDA_M0 = -1.0                                    # the free scale k of J = -k m_f


def act_samples(scenario: Scenario, alpha: float, n: int, rng: np.random.Generator,
                ranges: SamplingRanges | None = None) -> np.ndarray:
    p = scenario.problem
    controls = act_controls(ranges or problem_ranges(scenario), alpha, n, rng)
    return act_costates(controls, scenario.x0, p.tmax(alpha), p.c, p.mu)


def uniform_costates(box: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Uniform lambda_r0, lambda_v0 in box (6, 2); lambda_m0 = -1."""
    lam = box[:, 0] + (box[:, 1] - box[:, 0]) * rng.random((n, 6))
    return np.concatenate([lam, np.full((n, 1), LAMBDA_M0)], axis=1)


def draw(sampler: str, scenario: Scenario, alpha: float, n: int, rng: np.random.Generator,
         ranges: SamplingRanges | None = None) -> np.ndarray:
    """n initial costates of a sampler at alpha; ranges: the sampling ranges (default: the problem's own)."""
    if sampler == "act":
        return act_samples(scenario, alpha, n, rng, ranges)
    if sampler == "us":
        return uniform_costates((ranges or problem_ranges(scenario)).uniform, n, rng)
    if sampler == "dm":
        raise ValueError("sampler 'dm' draws from a trained model: run it through the pipeline with `model:`")
    raise ValueError(f"unknown sampler '{sampler}'; known samplers: {', '.join(DRAW_SAMPLERS)}")
