"""What the screening carries between its passes: the coarse pass's candidates (every sample's grid states and
its valleys of candidate grid points), the refinements' closest matches, and the result of unscreened samples."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Matches:
    """The closest match found by each refinement (arrays, one entry per refined run)."""
    delta: np.ndarray         # |residual|_inf
    tau_s: np.ndarray
    tau_f: np.ndarray
    y_tau_s: np.ndarray       # (n, 14) state+costate at tau_s
    terminal: np.ndarray      # (n, 6) target point (r_f, v_f) used

    def take(self, idx: np.ndarray):
        """(y, terminal, residual, tau_s, tau_f) of runs idx, as refine()'s iterations carry them."""
        return (self.y_tau_s[idx].copy(), self.terminal[idx].copy(), self.y_tau_s[idx, 0:6] - self.terminal[idx],
                self.tau_s[idx].copy(), self.tau_f[idx].copy())


def unscreened(lam0: np.ndarray, status: str) -> dict:
    """The screening result of samples not (yet) screened: no match, the given status."""
    n = len(lam0)
    out = {k: np.full(n, np.nan) for k in ("tau_s", "tau_f", "m_f", "dv_mps")}
    out.update({"delta_min": np.full(n, np.inf), "coarse_min": np.full(n, np.inf), "closest": np.full(n, np.inf),
                "terminal": np.full((n, 6), np.nan), "status": np.full(n, status, dtype=object),
                "impact": np.zeros(n, dtype=bool), "feasible": np.zeros(n, dtype=bool), "lam0": lam0.copy()})
    return out


class _Rows:
    """Consecutive arrays indexed as their concatenation, by integer arrays of rows, without the copy: joining
    the grid states of 512 of the model's samples (~100 MB) cost ~0.5 s of fresh pages on this VM, all that the
    refinements in lockstep saved."""

    def __init__(self, arrays: list[np.ndarray]):
        self.arrays = arrays
        self.offsets = np.cumsum([0] + [len(a) for a in arrays])

    def __len__(self) -> int:
        return int(self.offsets[-1])

    def __getitem__(self, rows: np.ndarray) -> np.ndarray:
        part = np.searchsorted(self.offsets, rows, side="right") - 1
        out = np.empty((len(rows),) + self.arrays[0].shape[1:])
        for p in np.unique(part):
            here = part == p
            out[here] = self.arrays[p][rows[here] - self.offsets[p]]
        return out


@dataclass
class Candidates:
    """The coarse pass of a batch: every sample's grid states end to end, and its valleys of candidate grid
    points (arrays, one entry per valley, called runs)."""
    states: np.ndarray | _Rows         # (N, 14): sample 0's grid states, then sample 1's, ...
    start: np.ndarray                  # (n + 1,) index of each sample's first state; start[n] = N
    status: np.ndarray                 # (n,) how each propagation ended
    coarse_min: np.ndarray             # (n,) smallest coarse distance of a grid point searched within its
                                       # margin (inf: none, the sample has no candidate)
    sample: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))   # the run's sample
    lo: np.ndarray = field(default_factory=lambda: np.zeros(0))                   # tau_s range of the run
    hi: np.ndarray = field(default_factory=lambda: np.zeros(0))
    start_s: np.ndarray = field(default_factory=lambda: np.zeros(0))              # its nearest match
    start_f: np.ndarray = field(default_factory=lambda: np.zeros(0))              # and its tau_f
    bound: np.ndarray = field(default_factory=lambda: np.zeros(0))                # lower bound on its delta
    closest: np.ndarray | None = None  # (n,) closest grid point to the target set, unbounded (if asked for)

    @property
    def nruns(self) -> int:
        return len(self.sample)

    @staticmethod
    def join(parts: list["Candidates"]) -> "Candidates":
        """The candidates of consecutive sub-batches as those of one batch."""
        if len(parts) == 1:
            return parts[0]
        states = _Rows([p.states for p in parts])
        first = np.cumsum([0] + [len(p.coarse_min) for p in parts])
        cat = np.concatenate
        return Candidates(states, cat([p.start[:-1] + o for p, o in zip(parts, states.offsets)]
                                      + [states.offsets[-1:]]),
                          cat([p.status for p in parts]), cat([p.coarse_min for p in parts]),
                          cat([p.sample + f for p, f in zip(parts, first)]), cat([p.lo for p in parts]),
                          cat([p.hi for p in parts]), cat([p.start_s for p in parts]), cat([p.start_f for p in parts]),
                          cat([p.bound for p in parts]),
                          None if parts[0].closest is None else cat([p.closest for p in parts]))
