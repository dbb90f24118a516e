"""The record schema every layer shares: the columns of a solution row and of a batch row, the codes of the
samplers, solver statuses and target paths, and the one index map per table (SOL, BAT). A worker turns its
search records into solution rows here (`solution_rows`); the writer appends them to the store as they are.

Codes are indices into their tuple, so the tuples are append-only: stores keep the codes."""
from __future__ import annotations

import numpy as np

# The solution CSV's fixed header (`lowthrust screen`, `search`, `export`): lambda at t0, the terminal point used,
# m_f in kg.
HEADER = ("alpha", "lr1", "lr2", "lr3", "lv1", "lv2", "lv3", "lm", "tau_s", "tau_f",
          "rf1", "rf2", "rf3", "vf1", "vf2", "vf3", "violation", "m_f", "dv_mps")
SAMPLERS = ("act", "us", "dm", "reuse", "jitter", "continuation", "walk")
STATUSES = ("screened", "converged", "infeasible", "time_limit", "eval_limit", "nan", "roundoff", "failed",
            "stalled")
PATHS = ("lower", "upper")
SOLUTION_COLUMNS = HEADER + ("sampler", "batch", "seed", "status", "sample", "screen_violation", "solve_s",
                             "iterations", "optimal", "run")
BATCH_COLUMNS = ("alpha", "sampler", "batch", "path", "seed", "samples", "passed", "attempts", "converged",
                 "feasible", "wall_s", "cpu_s", "worker")
COLUMNS = {"solutions": SOLUTION_COLUMNS, "batches": BATCH_COLUMNS}
SOL = {n: i for i, n in enumerate(SOLUTION_COLUMNS)}
BAT = {n: i for i, n in enumerate(BATCH_COLUMNS)}
HDR = {n: i for i, n in enumerate(HEADER)}
LAM = [SOL[c] for c in ("lr1", "lr2", "lr3", "lv1", "lv2", "lv3")]     # lambda_r0, lambda_v0
LAMBDA0 = LAM + [SOL["lm"]]                                         # and lambda_m0: a whole initial costate
# Columns no committed row leaves empty (others may be NaN by design, e.g. a continuation start's screening
# violation): NaN there is a fill value, i.e. damage.
KEY_COLUMNS = {"solutions": [SOL[c] for c in ("alpha", "sampler", "batch", "seed", "status", "sample")],
               "batches": [BAT[c] for c in ("alpha", "sampler", "batch", "samples", "feasible", "cpu_s")]}


def by_id(rows: np.ndarray) -> np.ndarray:
    """Solution rows in the order of their ids (alpha, sampler, batch, sample), not the store's: that follows the
    workers' commit order, so anything drawn from the rows by position (a training's batches, a baseline's pool)
    would differ between two runs of one config."""
    return rows[np.lexsort([rows[:, SOL[c]] for c in ("sample", "batch", "sampler", "alpha")])]


def batch_key(alpha: float, sampler_code: int, index: int) -> tuple[float, int, int]:
    """The id of a batch: (alpha, sampler code, batch index)."""
    return (round(float(alpha), 9), int(sampler_code), int(index))


def record_rows(records: dict, m0_kg: float, mask=None) -> np.ndarray:
    """Rows (k, len(HEADER)) of search records (workers.search), for those selected by mask (default all)."""
    mask = np.ones(len(records["status"]), dtype=bool) if mask is None else mask
    k = int(np.sum(mask))
    return np.column_stack([records["alpha"][mask], records["lam0"][mask], records["tau_s"][mask],
                            records["tau_f"][mask], records["terminal"][mask], records["violation"][mask],
                            records["m_f"][mask] * m0_kg, records["dv_mps"][mask]]).reshape(k, len(HEADER))


def solution_rows(records: dict, m0_kg: float, sampler: str, batch: int, seed: int, run: int,
                  mask) -> np.ndarray:
    """Store rows of search records (workers.search) selected by mask."""
    k = int(np.sum(mask))
    base = record_rows(records, m0_kg, mask)
    extra = np.column_stack([np.full(k, SAMPLERS.index(sampler)), np.full(k, batch), np.full(k, seed),
                             [STATUSES.index(s) for s in records["status"][mask]], records["sample"][mask],
                             records["screen_violation"][mask], records["solve_s"][mask],
                             records["iterations"][mask], records["optimal"][mask], np.full(k, run)])
    return np.hstack([base, extra.reshape(k, 10)])
