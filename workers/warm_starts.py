"""Initial guesses at a thrust level from solutions stored at other levels: the baselines a user can run without a
model. All are plain functions of arrays; `pool` rows are solution-table rows (core.records.SOLUTION_COLUMNS).

  neighbour_levels  the two training levels around alpha (the two nearest on one side at the ends)
  us_box            the min/max box of the pool's costates (the paper's uniform-sampling baseline)
  reuse_costates    every pool solution once (re-screened at the new alpha)
  jitter_costates   pool solutions plus Gaussian noise of `bandwidth` times each costate's range: a kernel
                    density estimate on the stored set
  walk_costates     the front walk: Gaussian steps of `bandwidth` times each costate's range from the first
                    Pareto layers (dv against tau_s) of the solutions found at the level itself
  continuation_starts  (lambda0, tau_s, tau_f, terminal) of pool solutions, the initial guesses of a solve at the
                    new alpha (continuation in thrust)
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.config import Section
from core.records import SOL, by_id

LAM = [SOL[c] for c in ("lr1", "lr2", "lr3", "lv1", "lv2", "lv3", "lm")]
START = LAM + [SOL["tau_s"], SOL["tau_f"]] + [SOL[c] for c in ("rf1", "rf2", "rf3", "vf1", "vf2", "vf3")]


def neighbour_levels(levels, alpha: float) -> tuple[float, float]:
    """The training levels just below and above alpha; at either end the two nearest levels."""
    lv = np.unique(np.round(np.asarray(levels, dtype=float), 9))
    if len(lv) < 2:
        raise ValueError(f"need at least two training levels, got {lv.tolist()}")
    below, above = lv[lv < alpha], lv[lv > alpha]
    if len(below) and len(above):
        return float(below[-1]), float(above[0])
    near = lv[np.argsort(np.abs(lv - alpha), kind="stable")[:2]]
    return float(near.min()), float(near.max())


def neighbour_pool(rows: np.ndarray, alpha: float, exclude: tuple[float, ...] = ()) -> np.ndarray:
    """Solution rows of the two training levels around alpha (levels in `exclude` are not training levels), in
    the order of their ids: JITTER and CONTINUATION draw from the pool by position."""
    a = np.round(rows[:, SOL["alpha"]], 9)
    levels = [x for x in np.unique(a) if not np.any(np.isclose(x, exclude))]
    lo, hi = neighbour_levels(levels, alpha)
    return by_id(rows[np.isclose(a, lo) | np.isclose(a, hi)])


def free_costates(pool: np.ndarray) -> np.ndarray:
    """Indices (into lambda0's 7) of the costates that vary in the pool (planar problems keep z at 0; lm = -1)."""
    lam = pool[:, LAM]
    return np.flatnonzero(np.ptp(lam, axis=0) > 0)


def us_box(pool: np.ndarray) -> np.ndarray:
    """(6, 2) min/max of lambda_r0, lambda_v0 over the pool."""
    lam = pool[:, LAM[:6]]
    return np.column_stack([lam.min(axis=0), lam.max(axis=0)])


def reuse_costates(pool: np.ndarray) -> np.ndarray:
    return pool[:, LAM].copy()


def jitter_costates(pool: np.ndarray, bandwidth: float, n: int, rng: np.random.Generator,
                    span: np.ndarray | None = None) -> np.ndarray:
    """n draws from the kernel density of the pool's costates: a pool solution chosen at random plus
    N(0, (bandwidth * range)^2) in every free costate; range: span (7,) where given, else the pool's own."""
    lam = pool[rng.integers(0, len(pool), n)][:, LAM]
    free = free_costates(pool)
    width = (np.ptp(pool[:, LAM], axis=0) if span is None else np.asarray(span, float))[free]
    lam[:, free] += bandwidth * width * rng.standard_normal((n, len(free)))
    return lam


@dataclass(frozen=True)
class WalkSettings:
    """The front walk (walk_costates) after a model's samples: `share` of the budget in `iterations` rounds of
    steps, each from the first `layers` Pareto layers of the solutions found by then, N(0, (bandwidth * range)^2)
    in every free costate (range: the training set's 1-99 % span)."""
    share: float
    bandwidth: float
    layers: int
    iterations: int


def load_walk(section: Section, shares: bool = False) -> WalkSettings:
    """A front-walk section (a front's, an evaluation's): share (unless the caller sweeps shares itself: 0 then),
    bandwidth, layers, iterations."""
    known = {"bandwidth", "layers", "iterations"} | ({"share"} if not shares else set())
    unknown = sorted(set(section.data) - known)
    if unknown:
        raise section.fail(unknown[0], section.data[unknown[0]], f"unknown key (known: {', '.join(sorted(known))})")
    return WalkSettings(0.0 if shares else section.number("share", 0, 0.9), section.number("bandwidth", 0, 0.1,
                                                                                            lo_open=True),
                        section.integer("layers", 1, 1000), section.integer("iterations", 1, 1000))


def walk_costates(rows: np.ndarray, span: np.ndarray, bandwidth: float, layers: int, n: int,
                  rng: np.random.Generator) -> np.ndarray:
    """The front walk: n steps N(0, (bandwidth * span)^2) from solutions of the first `layers` Pareto layers (dv
    against tau_s) of rows, the solutions found so far at one level. Why: the cheap edge of an unseen level is a
    thin rim of the feasible set that the model's samples rarely land on (Europa 0.9, the demo store: 0.3-0.7 %
    of them within 2 m/s of the reference front), but a step of 1e-3 of the span from a point near it stays
    feasible 65-75 % of the time and moves along it (measured there: +0.5 % hypervolume for a third of the
    distinct solutions per core-minute, so off in the shipped configs; docs/notes.md "The model's cheap edge")."""
    from core.metrics import pareto_layers
    layer = pareto_layers(rows[:, SOL["tau_s"]], rows[:, SOL["dv_mps"]], layers)
    return jitter_costates(rows[layer >= 0], bandwidth, n, rng, span)


def continuation_starts(pool: np.ndarray) -> np.ndarray:
    """(n, 15) starts for Searcher.continue_from."""
    return pool[:, START].copy()
