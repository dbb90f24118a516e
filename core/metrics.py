"""Metrics of a solution set, as the paper's result tables and beyond: distinct solutions (duplicates merged at a
fraction of the feature ranges, inf-norm), novelty against a reference set, the exact 95 % binomial interval of a
yield, the Pareto front in the (tau_s, dv) plane and its hypervolume against a fixed reference point.

Distances are measured in features scaled by `ranges` (one number per feature, e.g. the span of the training
solutions: `costate_space`), so "closer than f" means closer than f times every feature's range."""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree
from scipy.stats import beta

from .records import LAM


def _scaled(x: np.ndarray, ranges: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    r = np.where(np.asarray(ranges, dtype=float) > 0, ranges, 1.0)
    return x / r


def distinct_mask(x: np.ndarray, ranges: np.ndarray, fraction: float) -> np.ndarray:
    """A greedy representative set: row i is kept unless an earlier kept row lies within `fraction` of the
    ranges (inf-norm). The count of kept rows is the number of distinct solutions."""
    z = _scaled(x, ranges)
    keep = np.zeros(len(z), dtype=bool)
    if len(z) == 0:
        return keep
    tree = cKDTree(z)
    covered = np.zeros(len(z), dtype=bool)
    for i in range(len(z)):
        if covered[i]:
            continue
        keep[i] = True
        covered[tree.query_ball_point(z[i], fraction, p=np.inf)] = True
    return keep


def novel_mask(x: np.ndarray, reference: np.ndarray, ranges: np.ndarray, fraction: float) -> np.ndarray:
    """Rows of x farther than `fraction` of the ranges (inf-norm) from every row of `reference`."""
    z = _scaled(x, ranges)
    if len(z) == 0 or len(reference) == 0:
        return np.ones(len(z), dtype=bool)
    d, _ = cKDTree(_scaled(reference, ranges)).query(z, k=1, p=np.inf)
    return d > fraction


def novel_distinct_mask(x: np.ndarray, reference: np.ndarray, ranges: np.ndarray, fraction: float) -> np.ndarray:
    """The distinct representatives of x (distinct_mask) that are also novel against reference (novel_mask)."""
    return distinct_mask(x, ranges, fraction) & novel_mask(x, reference, ranges, fraction)


def binomial_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Exact (Clopper-Pearson) interval of the success probability after k successes in n trials. For rare
    successes it is the paper's Poisson (Garwood) interval divided by n; unlike that one it stays inside [0, 1]
    when most samples succeed (the DM at a level between close neighbours converts 97 % of its samples)."""
    a = 1.0 - confidence
    lo = 0.0 if k == 0 else beta.ppf(a / 2, k, n - k + 1)
    hi = 1.0 if k == n else beta.ppf(1 - a / 2, k + 1, n - k)
    return float(lo), float(hi)


def rate_ratio_interval(k1: int, t1: float, k2: int, t2: float, confidence: float = 0.95) -> tuple[float, float]:
    """Exact conditional interval of the ratio of two Poisson rates (k1 / t1) / (k2 / t2), counts k over costs t
    (core-minutes): given k1 + k2, k1 is binomial with p = r1 t1 / (r1 t1 + r2 t2), so the Clopper-Pearson
    interval of p maps to one of the ratio. With ACT's ~14 solutions at a level the factor "DM per minute over ACT
    per minute" is known to within ~2x either way; this says how far."""
    if k1 + k2 == 0:
        return 0.0, float("inf")
    lo, hi = binomial_interval(k1, k1 + k2, confidence)
    scale = t2 / t1

    def odds(p):
        return float("inf") if p >= 1.0 else p / (1.0 - p)
    return odds(lo) * scale, odds(hi) * scale


def pareto_mask(tof: np.ndarray, dv: np.ndarray) -> np.ndarray:
    """Solutions no other solution beats in both dv and time of flight."""
    order = np.lexsort((dv, tof))
    d = np.asarray(dv, dtype=float)[order]
    best_before = np.concatenate([[np.inf], np.minimum.accumulate(d)[:-1]])   # best dv of every faster one
    mask = np.zeros(len(d), dtype=bool)
    mask[order] = d < best_before
    return mask


def hypervolume(tof: np.ndarray, dv: np.ndarray, reference: tuple[float, float]) -> float:
    """Area dominated by the (tof, dv) points and bounded by the reference point (both minimised); points
    beyond the reference in either coordinate add nothing."""
    tof, dv = np.asarray(tof, float), np.asarray(dv, float)
    inside = (tof < reference[0]) & (dv < reference[1])
    if not inside.any():
        return 0.0
    t, v = tof[inside], dv[inside]
    front = pareto_mask(t, v)
    order = np.argsort(t[front])
    t, v = t[front][order], v[front][order]
    right = np.append(t[1:], reference[0])
    return float(np.sum((right - t) * (reference[1] - v)))


def front_coverage(tof: np.ndarray, dv: np.ndarray, ref_tof: np.ndarray, ref_dv: np.ndarray,
                   eps: tuple[float, float]) -> float:
    """Share of the reference front's points (ref_tof, ref_dv) that some (tof, dv) point matches or dominates
    within eps = (eps_tof, eps_dv): tof <= ref_tof + eps_tof and dv <= ref_dv + eps_dv. 0 for an empty set;
    NaN for an empty reference."""
    ref_t, ref_v = np.asarray(ref_tof, float), np.asarray(ref_dv, float)
    if len(ref_t) == 0:
        return float("nan")
    t, v = np.asarray(tof, float), np.asarray(dv, float)
    if len(t) == 0:
        return 0.0
    # the cheapest point no slower than each reference point's tof + eps (a sorted running minimum)
    order = np.argsort(t)
    best = np.minimum.accumulate(v[order])
    k = np.searchsorted(t[order], ref_t + eps[0], side="right")
    reached = np.where(k > 0, best[np.maximum(k - 1, 0)], np.inf)
    return float(np.mean(reached <= ref_v + eps[1]))


def front_gap(tof: np.ndarray, dv: np.ndarray, front_tof: np.ndarray, front_dv: np.ndarray) -> np.ndarray:
    """How far each point's dv lies above the cheapest front point no slower than it (0 on the front, < 0 below
    it; inf where the front has no point that fast)."""
    ft, fv = np.asarray(front_tof, float), np.asarray(front_dv, float)
    order = np.argsort(ft)
    ft, best = ft[order], np.minimum.accumulate(fv[order])
    k = np.searchsorted(ft, np.asarray(tof, float), side="right") - 1
    return np.asarray(dv, float) - np.where(k >= 0, best[np.maximum(k, 0)], -np.inf)


def knee_index(tof: np.ndarray, dv: np.ndarray) -> int:
    """Index of the knee of a front (tof, dv): the point farthest below the straight line joining its fastest
    and its cheapest point, both coordinates scaled to [0, 1] over the front (the most dv saved per unit of
    flight time given up). A front of one or two points: its cheapest."""
    t, v = np.asarray(tof, float), np.asarray(dv, float)
    if len(t) < 3:
        return int(np.argmin(v))
    ts = (t - t.min()) / max(np.ptp(t), 1e-300)
    vs = (v - v.min()) / max(np.ptp(v), 1e-300)
    fast, cheap = int(np.argmin(t)), int(np.argmin(v))
    d = np.array([ts[cheap] - ts[fast], vs[cheap] - vs[fast]])
    below = (ts - ts[fast]) * d[1] - (vs - vs[fast]) * d[0]     # cross product: > 0 below the line
    return int(np.argmax(below))


def pareto_layers(tof: np.ndarray, dv: np.ndarray, layers: int) -> np.ndarray:
    """Layer index (0: the front, 1: the front of the rest, ...) of every point, -1 beyond `layers`."""
    layer = np.full(len(tof), -1)
    left = np.arange(len(tof))
    for k in range(layers):
        if not len(left):
            break
        on = pareto_mask(tof[left], dv[left])
        layer[left[on]] = k
        left = left[~on]
    return layer


def front_candidates(tof: np.ndarray, dv: np.ndarray, layers: int, most: int) -> np.ndarray:
    """Indices of the points worth polishing: the first Pareto layers, the front first and each layer cheapest
    first, at most `most`; a front of more than `most` points is thinned evenly over its tof order (its fastest
    and cheapest ends kept)."""
    layer = pareto_layers(tof, dv, layers)
    idx = np.flatnonzero(layer >= 0)
    idx = idx[np.lexsort((dv[idx], layer[idx]))]
    if len(idx) <= most:
        return idx
    front = idx[layer[idx] == 0]
    if len(front) >= most:
        order = front[np.argsort(tof[front])]
        return order[np.unique(np.linspace(0, len(order) - 1, most).round().astype(int))]
    return idx[:most]


def costate_space(training: np.ndarray) -> tuple[list[int], np.ndarray]:
    """Columns of the costates that vary in the training set, and their ranges (1st-99th percentile span)."""
    lam = training[:, LAM]
    free = [c for c, j in zip(LAM, range(6)) if np.ptp(lam[:, j]) > 0]
    x = training[:, free]
    return free, np.percentile(x, 99, axis=0) - np.percentile(x, 1, axis=0)


def costate_span(rows: np.ndarray) -> np.ndarray:
    """costate_space's ranges as one span per initial costate lambda0 (7,), 0 where fixed: the front walk's step
    scale."""
    free, ranges = costate_space(rows)
    span = np.zeros(len(LAM) + 1)
    span[[LAM.index(c) for c in free]] = ranges
    return span
