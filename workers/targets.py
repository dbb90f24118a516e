"""Target sets: dense samples of the target orbit or manifold arc, each with its final coast time tau_f, in a
k-d tree (infinity norm over (r, v)), plus the continuous arc for local refinement.

tau_f convention: the terminal point for a final coast tau_f is the reference state propagated backward by
tau_f along the ballistic flow, so that coasting tau_f after insertion reaches the reference state.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .propagator import CoastFlow, coast_rate

QUERY_GROUPS = 4            # per-point bounds: groups of similar bounds searched apart


class TargetSet:
    def __init__(self, reference, tau_f_range: tuple[float, float], samples: int, mu: float,
                 period: float | None = None):
        self.reference = np.asarray(reference, dtype=float)
        self.mu = mu
        self.coast = coast_rate(mu)               # the ballistic flow of 6-D states, compiled
        self.period = period                      # set for a periodic orbit: tau_f wraps modulo the period
        self.tau_f_range = (0.0, period) if period is not None else tuple(tau_f_range)
        lo, hi = self.tau_f_range
        self._c_out = CoastFlow(mu).dense(self.reference, -hi)
        self.tau_f = np.linspace(lo, hi, samples, endpoint=period is None)
        self.states = self.at(self.tau_f)
        # Sliding-midpoint splits into plain nodes: on a curve's samples (an orbit, a manifold arc) its cells hug
        # the curve, and the screening's queries of the model's co-orbiting samples (~490 near grid points each)
        # run 2.0-2.1x faster than in the default median-split, compacted tree, to the same answers
        # (973k queries of Europa's 0.75 samples: 1.22-1.36 s against 2.47-2.69 s).
        self.tree = cKDTree(self.states, balanced_tree=False, compact_nodes=False)
        self.lower = self.states.min(axis=0)
        self.upper = self.states.max(axis=0)
        # Largest inf-norm gap between a point of the arc and its nearest sample.
        self.rates = -self.coast(self.states)         # d(terminal point)/d(tau_f) at the samples
        step = self.tau_f[1] - self.tau_f[0]
        self.spacing_bound = float(np.max(np.abs(self.rates)) * step / 2)
        # Bound on |d^2 (terminal point) / d tau_f^2|_inf, for the linearised screening bound.
        self.curvature = float(np.max(np.abs(np.diff(self.rates, axis=0))) / step)

    def wrap(self, tau_f):
        """tau_f back into its range: modulo the period of a target orbit, clipped on a manifold arc."""
        if self.period is not None:
            return np.mod(tau_f, self.period)
        return np.clip(tau_f, *self.tau_f_range)

    def at(self, tau_f) -> np.ndarray:
        """Terminal point(s) for final coast tau_f."""
        t = np.atleast_1d(np.asarray(tau_f, dtype=float))
        if self.period is not None:
            t = np.mod(t, self.period)
        return np.asarray(self._c_out(-t)).copy()

    def rate(self, tau_f) -> np.ndarray:
        """d(terminal point)/d(tau_f) = -(ballistic flow) at that point: (6,) for a scalar tau_f, (n, 6) for n."""
        r = -self.coast(self.at(tau_f))
        return r[0] if np.ndim(tau_f) == 0 else r

    def near_box(self, points: np.ndarray, margin: np.ndarray | float, coords: slice = slice(None)) -> np.ndarray:
        """Mask of points whose inf-distance to the set's bounding box is below margin (exact pre-filter); points
        may hold only some coordinates of the states (coords)."""
        lower, upper = self.lower[coords], self.upper[coords]
        inside = np.ones(len(points), dtype=bool)
        for i in range(points.shape[1]):          # column by column: cheaper than a reduction over a short axis
            inside &= (points[:, i] > lower[i] - margin) & (points[:, i] < upper[i] + margin)
        return inside

    def query(self, points: np.ndarray, upper: np.ndarray | float = np.inf):
        """Nearest samples in the inf-norm: (distance, sample index); distance is inf (index = n) beyond upper,
        one bound for all points or one per point (then points are searched in QUERY_GROUPS groups of similar
        bounds, each within its largest: the search's cost grows with its bound)."""
        if len(points) == 0:
            return np.zeros(0), np.zeros(0, dtype=np.intp)
        if np.ndim(upper) == 0:
            return self.tree.query(points, p=np.inf, distance_upper_bound=upper)
        d, j = np.empty(len(points)), np.empty(len(points), dtype=np.intp)
        order = np.argsort(upper)
        for part in np.array_split(order, min(QUERY_GROUPS, len(order))):
            d[part], j[part] = self.tree.query(points[part], p=np.inf, distance_upper_bound=float(upper[part[-1]]))
        return d, j
