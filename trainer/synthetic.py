"""A synthetic conditional distribution for testing the model: three Gaussian clusters in 6-D whose means move
linearly and whose weights change smoothly with alpha, and the statistics to compare samples against it."""
from __future__ import annotations

import numpy as np

CENTRES = np.array([[0.0, 0, 0, 0, 0, 0], [1, 1, 0, 0, 0, 0], [0, -1, 1, 0, 1, 0]])
DRIFT = np.array([[1.0, 0, 0, 0, 0, 0], [0, 0, 0, 1, 0, 0], [0, 0, 0, 0, 0, -1]])
SPREAD = 0.05


def means(alpha: float) -> np.ndarray:
    return CENTRES + alpha * DRIFT


def weights(alpha: float) -> np.ndarray:
    w = np.exp(np.array([0.0, 1.0, -1.0]) * alpha)
    return w / w.sum()


def sample(alpha: float, n: int, rng: np.random.Generator) -> np.ndarray:
    k = rng.choice(3, n, p=weights(alpha))
    return means(alpha)[k] + SPREAD * rng.normal(size=(n, 6))


def cluster_stats(x: np.ndarray, alpha: float):
    """(weights (3,), means (3, 6), spreads (3,)) of samples assigned to the nearest true mean."""
    mu = means(alpha)
    k = np.argmin(((x[:, None, :] - mu[None]) ** 2).sum(-1), axis=1)
    w = np.bincount(k, minlength=3) / len(x)
    m = np.array([x[k == j].mean(0) if np.any(k == j) else np.full(6, np.nan) for j in range(3)])
    s = np.array([x[k == j].std(0).mean() if np.sum(k == j) > 1 else np.nan for j in range(3)])
    return w, m, s


def energy_distance(x: np.ndarray, y: np.ndarray, rng: np.random.Generator, n: int = 2000) -> float:
    """Energy distance 2E|X-Y| - E|X-X'| - E|Y-Y'| on random subsets of n points."""
    x = x[rng.choice(len(x), min(n, len(x)), replace=False)]
    y = y[rng.choice(len(y), min(n, len(y)), replace=False)]

    def mean_dist(a, b):
        return np.sqrt(((a[:, None, :] - b[None]) ** 2).sum(-1)).mean()

    return float(2 * mean_dist(x, y) - mean_dist(x, x) - mean_dist(y, y))
