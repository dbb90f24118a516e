"""The states of one solution along its arcs, from the independent DOP853 reference (workers/reference.py), in
the rotating frame [NU]: each thrust or coast arc of the shooting phase [0, tau_s], split at its switches, then
the final coast tau_f that ends on the target (the orbit's reference point, or the halo through its manifold)."""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from . import cr3bp
from .reference import propagate, propagate_many


@dataclass(frozen=True)
class Arc:
    kind: str                 # thrust | coast | final coast
    t: np.ndarray             # [TU] from the start
    states: np.ndarray        # (n, 6) rotating frame [NU]
    mass: np.ndarray          # (n,) normalised by m0


def solution_arcs(scenario, alpha: float, lam0, tau_s: float, tau_f: float, terminal, step: float) -> list[Arc]:
    """Arcs of the solution (lambda0 (7,), tau_s, tau_f, terminal point (6,)) at about `step` TU spacing, every
    arc's ends included. The shooting phase is propagated from the start; the final coast from the terminal
    point (the solution's claim, which a re-check compares with the propagated end)."""
    p = scenario.problem
    y0 = scenario.initial_full_state(lam0)
    _, switches = propagate(y0, tau_s, p.mu, p.tmax(alpha), p.c)
    bounds = np.r_[0.0, [s for s in switches if 0.0 < s < tau_s], tau_s]
    grids = [np.unique(np.r_[np.arange(a, b, step), b]) for a, b in itertools.pairwise(bounds)]
    t_all = np.concatenate(grids)
    y, _ = propagate_many(y0[None], [tau_s], p.mu, p.tmax(alpha), p.c, t_eval=t_all[None])
    y = y[0]
    arcs, k = [], 0
    for g in grids:
        part = y[k:k + len(g)]
        mid = part[len(part) // 2] if len(part) > 2 else 0.5 * (part[0] + part[-1])
        kind = "thrust" if cr3bp.switching_function(mid[None], p.c)[0] > 0 else "coast"
        arcs.append(Arc(kind, g, part[:, 0:6], part[:, 6]))
        k += len(g)
    if tau_f > 0:
        g = np.unique(np.r_[np.arange(0.0, tau_f, step), tau_f])
        # lambda_r = 0, lambda_v ~ 1e-12, lambda_m = -1: S ~ -m / c < 0 all along, a coast (S = 0 would read as a
        # switch at every step, lambda_v = 0 as a thrust direction 0 / 0)
        coast0 = np.r_[np.asarray(terminal, float), y[-1, 6], np.zeros(3), 1e-12, 0.0, 0.0, -1.0]
        c, _ = propagate_many(coast0[None], [tau_f], p.mu, 0.0, p.c, t_eval=g[None])
        arcs.append(Arc("final coast", tau_s + g, c[0][:, 0:6], c[0][:, 6]))
    return arcs
