"""Which stored solution rows a model trains on: the samplers', the model's own thinned (the closed loop's collapse
guard) and those the campaign's overlap guard keeps out; torch-free, so that the campaign driver selects rows
without loading torch."""
from __future__ import annotations

import numpy as np

from core.records import SAMPLERS, SOL, by_id

TRAINING_SAMPLERS = ("act", "us", "dm", "continuation")   # the samplers whose rows a campaign's model trains on


def thin_model_rows(rows: np.ndarray, fraction: float) -> np.ndarray:
    """Mask of solution rows keeping every row of the other samplers and, per level, only the model's (sampler
    dm) rows farther than `fraction` of the costate ranges (inf-norm) from every row kept before them: a closed
    loop trained on all its own samples sharpens onto them and loses the unseen levels (docs: the campaign)."""
    from core.metrics import costate_space, distinct_mask
    model = rows[:, SOL["sampler"]] == SAMPLERS.index("dm")
    keep = ~model
    free, ranges = costate_space(rows)
    alphas = np.round(rows[:, SOL["alpha"]], 9)
    for a in np.unique(alphas[model]):
        level = np.flatnonzero(alphas == a)
        order = level[np.argsort(model[level], kind="stable")]          # the other samplers' rows first
        keep[order[distinct_mask(rows[order][:, free], ranges, fraction)]] = True
    return keep


def off_front_model_rows(rows: np.ndarray, gap_mps: float) -> np.ndarray:
    """Mask of the model's (sampler dm) rows whose dv lies more than gap_mps above their level's Pareto front of
    dv against tau_s (the front of every row of the level, all samplers). In the loop the model's rows fill the
    middle of the dv-tau_s cloud and bury the front-like ACT rows (the demo store of 2026-12-24: 7-22 % of the
    model's rows within 2 m/s of their level's front against 52-76 % of ACT's), and a model trained on them
    samples the middle (docs/notes.md, "The front")."""
    model = rows[:, SOL["sampler"]] == SAMPLERS.index("dm")
    return model & (front_gaps(rows) > gap_mps)


def front_gaps(rows: np.ndarray) -> np.ndarray:
    """Each solution row's dv (m/s) above its level's Pareto front of dv against tau_s (the front of every row of
    the level; 0 on it)."""
    from core.metrics import front_gap
    gaps = np.zeros(len(rows))
    alphas = np.round(rows[:, SOL["alpha"]], 9)
    for a in np.unique(alphas):
        level = np.flatnonzero(alphas == a)
        tau, dv = rows[level, SOL["tau_s"]], rows[level, SOL["dv_mps"]]
        gaps[level] = front_gap(tau, dv, tau, dv)
    return gaps


CARRY_LAYERS = 3            # carry_rows front: the first Pareto layers a carry starts from


def carry_rows(rows: np.ndarray, how: str, n: int, rng: np.random.Generator) -> np.ndarray:
    """The at most n rows of one level a carry in thrust starts from: drawn at random (how random), or its first
    CARRY_LAYERS Pareto layers of dv against tau_s, the front first and spread over its tau_s (front). Why front:
    at an unseen level between two training levels the cheap transfers are a family of one side (Europa 0.9: 45 of
    JITTER's 46 near-front solutions start at 0.8's), which the model's interpolation keeps only where the other
    side holds it too (docs/notes.md "The model's cheap edge")."""
    if how == "front":
        from core.metrics import front_candidates
        return rows[front_candidates(rows[:, SOL["tau_s"]], rows[:, SOL["dv_mps"]], CARRY_LAYERS, n)]
    if how != "random":
        raise ValueError(f"carry_from {how!r}: allowed values: random, front")
    return rows[rng.permutation(len(rows))[:n]]


def model_row_keys(rows: np.ndarray) -> np.ndarray:
    """The id (alpha, batch, sample) of each solution row (k, 3): unique among one sampler's rows of a store."""
    return np.column_stack([np.round(rows[:, SOL["alpha"]], 9), rows[:, SOL["batch"]], rows[:, SOL["sample"]]])


def excluded_mask(rows: np.ndarray, exclude: np.ndarray) -> np.ndarray:
    """Mask of the model's (sampler dm) rows whose id (model_row_keys) is one of exclude (k, 3)."""
    ids = {tuple(k) for k in np.asarray(exclude, float).reshape(-1, 3).tolist()}
    model = rows[:, SOL["sampler"]] == SAMPLERS.index("dm")
    return model & np.array([tuple(k) in ids for k in model_row_keys(rows).tolist()], dtype=bool)


def neighbour_screenings(alphas: np.ndarray, levels) -> list[tuple[np.ndarray, float]]:
    """Where the overlap guard screens rows at levels alphas (n,): (indices of the rows at a training level, a level
    next to it in `levels`, ascending) for each level and neighbour."""
    out = []
    for i, a in enumerate(levels):
        idx = np.flatnonzero(np.isclose(alphas, a))
        out += [(idx, float(levels[j])) for j in (i - 1, i + 1) if 0 <= j < len(levels) and len(idx)]
    return out


def training_rows(rows: np.ndarray, samplers: tuple[str, ...] = ("act",), max_violation: float | None = None,
                  thin: float = 0.0, exclude: np.ndarray | None = None) -> np.ndarray:
    """The solution rows a model trains on, in the order of their ids (alpha, sampler, batch, sample), not the
    store's (that follows the workers' commit order, and with it a training's batches, thinning and result: two
    campaign runs of one config trained different models on the same rows): those of the samplers, within
    max_violation; thin > 0: the model's own rows thinned as thin_model_rows does; exclude: ids (model_row_keys)
    of model rows left out after that."""
    rows = by_id(rows)
    mask = np.isin(rows[:, SOL["sampler"]], [SAMPLERS.index(s) for s in samplers])
    if max_violation is not None:
        mask &= rows[:, SOL["violation"]] <= max_violation
    rows = rows[mask]
    if thin > 0 and len(rows):
        rows = rows[thin_model_rows(rows, thin)]
    if exclude is not None and len(rows):        # after thinning: the campaign's guard screens the thinned rows
        rows = rows[~excluded_mask(rows, exclude)]
    return rows
