"""Training data from the store: the problem's features (configs/problems/*.yaml `model.features`) of the
solutions of chosen samplers, with their alpha; and the way back from features to initial costates."""
from __future__ import annotations

import numpy as np

from store.zarr_store import SAMPLERS, SOLUTION_COLUMNS, SolutionStore
from workers.problem import Problem, load_problem

_COL = {n: i for i, n in enumerate(SOLUTION_COLUMNS)}
LAMBDA = ("lr1", "lr2", "lr3", "lv1", "lv2", "lv3")


def training_data(url: str, samplers: tuple[str, ...] = ("act",), max_violation: float | None = None):
    """(features (n, L), alphas (n,), problem) of the committed solutions in the store at url."""
    store = SolutionStore.open(url)
    problem = load_problem(store.problem_id)
    rows = store.solutions()
    mask = np.isin(rows[:, _COL["sampler"]], [SAMPLERS.index(s) for s in samplers])
    if max_violation is not None:
        mask &= rows[:, _COL["violation"]] <= max_violation
    rows = rows[mask]
    if len(rows) == 0:
        raise ValueError(f"store {url}: no solutions from samplers {', '.join(samplers)}")
    return rows[:, [_COL[f] for f in problem.features]], rows[:, _COL["alpha"]], problem


def costates_from_features(problem: Problem, x: np.ndarray) -> np.ndarray:
    """lambda0 (n, 7) from model features (missing costates are 0: planar; lambda_m0 = -1)."""
    lam = np.zeros((len(x), 7))
    lam[:, 6] = -1.0
    for j, name in enumerate(problem.features):
        if name in LAMBDA:
            lam[:, LAMBDA.index(name)] = x[:, j]
    return lam
