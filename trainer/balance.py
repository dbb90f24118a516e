"""Per-level weights and ranks of the training rows over a binned feature: the balance that draws a level's rows
flat over its tau_s, and each row's dv rank within its level and tau_s bin (the dv-rank condition)."""
from __future__ import annotations

import numpy as np


def level_bins(values: np.ndarray, alphas: np.ndarray, bins: int):
    """Per level: (its row indices, each row's bin among `bins` equal-width bins of the level's range of values)."""
    for level in np.unique(alphas):
        on = np.flatnonzero(alphas == level)
        v = values[on]
        lo, hi = v.min(), v.max()
        yield on, (np.minimum(((v - lo) / (hi - lo) * bins).astype(int), bins - 1) if hi > lo
                   else np.zeros(len(v), int))


def balance_weights(values: np.ndarray, alphas: np.ndarray, bins: int, power: float) -> np.ndarray:
    """Per-row draw weights that flatten each level's distribution of one feature: within a level, rows fall in
    `bins` equal-width bins of that level's range and weigh count^-power (0: all 1), scaled so that every level
    keeps its number of rows as its total weight. Why: one family can dominate a level (Europa's direct
    transfers, tau_s ~ 40 / alpha, are 75-80 % of the loop's rows), and a model trained on that spends most of its
    samples there, where at an unseen level they rarely convert."""
    w = np.ones(len(values))
    if power == 0:
        return w
    for on, b in level_bins(values, alphas, bins):
        counts = np.bincount(b, minlength=bins)
        wl = counts[b].astype(float) ** -power
        w[on] = wl * len(on) / wl.sum()
    return w


def dv_ranks(tau_s: np.ndarray, dv: np.ndarray, alphas: np.ndarray, bins: int) -> np.ndarray:
    """Each row's rank of dv among the rows of its level in its bin of tau_s (`bins` equal-width bins of the
    level's range), as (rank + 1/2) / count in (0, 1): 0 the bin's cheapest. Why a condition on it: the front a
    designer flies is each flight time's cheapest transfers, a few rows per bin that a model of the whole
    distribution rarely draws at an unseen level; conditioned on the rank, sampling at low ranks asks for them,
    and ranks uniform in [0, 1] give back the data's own distribution (the rank is uniform in every bin)."""
    q = np.zeros(len(dv))
    for on, b in level_bins(tau_s, alphas, bins):
        for k in np.unique(b):
            members = on[b == k]
            order = np.argsort(dv[members], kind="stable")
            q[members[order]] = (np.arange(len(members)) + 0.5) / len(members)
    return q
