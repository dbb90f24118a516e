"""Training data from the store: the problem's features (configs/problems/*.yaml `model.features`) of the
solutions of chosen samplers, with their alpha; training on a store; and the way back from features to initial
costates."""
from __future__ import annotations

import sys

import numpy as np
import torch

from core.problem import COSTATE_FEATURES, Problem, load_problem
from core.records import SOL
from store.zarr_store import SolutionStore

from .rows import training_rows
from .train import fit


def training_data(url: str, samplers: tuple[str, ...] = ("act",), max_violation: float | None = None,
                  thin: float = 0.0, exclude: np.ndarray | None = None):
    """(features (n, L), alphas (n,), dv (n,), problem) of the committed solutions in the store at url that
    training_rows keeps (dv: the cost a dv-rank-conditioned model ranks them by)."""
    store = SolutionStore.open(url)
    problem = load_problem(store.problem_id)
    rows = training_rows(store.solutions(), samplers, max_violation, thin, exclude)
    if len(rows) == 0:
        raise ValueError(f"store {url}: no solutions from samplers {', '.join(samplers)}")
    return rows[:, [SOL[f] for f in problem.features]], rows[:, SOL["alpha"]], rows[:, SOL["dv_mps"]], problem


def fit_store(url: str, config="small", out: str | None = None, samplers: tuple[str, ...] = ("act",),
              resume: bool = False, epochs: int | None = None, progress=sys.stderr, thin: float = 0.0,
              warm_start: tuple[str, int] | None = None, exclude: np.ndarray | None = None):
    """Train on a store's solutions, checkpointing to `out` (path or URL) each epoch; (model, summary).
    warm_start (checkpoint, steps): see trainer.train.fit; thin, exclude: see training_data."""
    features, alphas, dv, problem = training_data(url, tuple(samplers), thin=thin, exclude=exclude)
    model = fit(features, alphas, config, alpha_range=problem.alpha_range, problem=problem.id,
                feature_names=list(problem.features), checkpoint=out, resume=resume, progress=progress,
                epochs=epochs, warm_start=warm_start, dv=dv)
    h = model.history
    return model, {"model": model.save(out) if out else None, "problem": problem.id, "samples": len(features),
                   "dropped_outliers": model.meta["dropped_outliers"], "epochs": len(h["val_loss"]),
                   "val_loss": h["val_loss"][-1], "val_loss_ma50": h["val_loss_ma50"][-1],
                   "train_s": round(float(sum(h["epoch_s"])), 1),
                   "device": str(next(model.net.parameters()).device), "threads": torch.get_num_threads()}


def costates_from_features(problem: Problem, x: np.ndarray) -> np.ndarray:
    """lambda0 (n, 7) from model features (missing costates are 0: planar; lambda_m0 = -1)."""
    lam = np.zeros((len(x), 7))
    lam[:, 6] = -1.0
    for j, name in enumerate(problem.features):
        if name in COSTATE_FEATURES:
            lam[:, COSTATE_FEATURES.index(name)] = x[:, j]
    return lam
