"""Initial guesses at a thrust level from solutions stored at other levels: the baselines a user can run without a
model. All are plain functions of arrays; `pool` rows are solution-table rows (store.zarr_store.SOLUTION_COLUMNS).

  neighbour_levels  the two training levels around alpha (the two nearest on one side at the ends)
  us_box            the min/max box of the pool's costates (the paper's uniform-sampling baseline)
  reuse_costates    every pool solution once (re-screened at the new alpha)
  jitter_costates   pool solutions plus Gaussian noise of `bandwidth` times each costate's range: a kernel
                    density estimate on the stored set
  continuation_starts  (lambda0, tau_s, tau_f, terminal) of pool solutions, the initial guesses of a solve at the
                    new alpha (continuation in thrust)
"""
from __future__ import annotations

import numpy as np

from store.zarr_store import SOLUTION_COLUMNS, by_id

_COL = {n: i for i, n in enumerate(SOLUTION_COLUMNS)}
LAM = [_COL[c] for c in ("lr1", "lr2", "lr3", "lv1", "lv2", "lv3", "lm")]
START = LAM + [_COL["tau_s"], _COL["tau_f"]] + [_COL[c] for c in ("rf1", "rf2", "rf3", "vf1", "vf2", "vf3")]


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
    a = np.round(rows[:, _COL["alpha"]], 9)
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


def jitter_costates(pool: np.ndarray, bandwidth: float, n: int, rng: np.random.Generator) -> np.ndarray:
    """n draws from the kernel density of the pool's costates: a pool solution chosen at random plus
    N(0, (bandwidth * range)^2) in every free costate."""
    lam = pool[rng.integers(0, len(pool), n)][:, LAM]
    free = free_costates(pool)
    span = np.ptp(pool[:, LAM], axis=0)[free]
    lam[:, free] += bandwidth * span * rng.standard_normal((n, len(free)))
    return lam


def continuation_starts(pool: np.ndarray) -> np.ndarray:
    """(n, 15) starts for Searcher.continue_from."""
    return pool[:, START].copy()
