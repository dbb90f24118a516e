"""Initial costates carried from one problem to another through the ACT controls: the transfer of a model trained
on one system (Jupiter-Europa) to another (Saturn-Titan).

A costate means nothing outside its problem: lambda_r has units of cost per length, and the same DRO sits at
0.02 DU from Europa and 0.04 DU from Titan. The ACT controls at t0 are the thrust direction in the spacecraft's
velocity frame and its rates (rad, rad/TU), the switching function S and its rate. In Hill's units (lengths in
Hill radii, one TU = 1 / n at both moons) two such problems are nearly the same problem, so the controls carry
over: phi, phi_dot, beta, beta_dot unchanged, and S c, S_dot c unchanged (S = |lambda_v| - 1 / c with lambda_m0 =
-1 is in units of 1 / c, and the exhaust velocity in each problem's units differs). The map is the source's
inverse ACT at its initial state, then the target's ACT at its own.
"""
from __future__ import annotations

import numpy as np

from core.config import ConfigError

from core.problem import Problem

from .act import S, S_DOT, act_controls_of, act_costates
from .scenario import Scenario


def check_carry(s: Problem, t: Problem) -> None:
    """ConfigError unless costates of problem s can be carried to problem t: both planar or both spatial, the
    same model features."""
    if s.planar != t.planar:
        raise ConfigError(f"a model of {s.id} ({'planar' if s.planar else 'spatial'}) cannot be carried to "
                          f"{t.id} ({'planar' if t.planar else 'spatial'})")
    if tuple(s.features) != tuple(t.features):
        raise ConfigError(f"a model of {s.id} (features {list(s.features)}) cannot be carried to {t.id} "
                          f"(features {list(t.features)})")


def carry_costates(lam: np.ndarray, source: Scenario, target: Scenario, alpha: float) -> np.ndarray:
    """Initial costates lam (n, 7) of source at thrust level alpha -> those of target with the same ACT controls
    (S and S_dot rescaled by the ratio of exhaust velocities)."""
    s, t = source.problem, target.problem
    controls = act_controls_of(lam, source.x0, s.tmax(alpha), s.c, s.mu)
    controls[:, [S, S_DOT]] *= s.c / t.c
    return act_costates(controls, target.x0, t.tmax(alpha), t.c, t.mu)
