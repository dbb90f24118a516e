"""Hand-made store rows for the store's tests."""
import numpy as np

from core.records import BAT, BATCH_COLUMNS, SAMPLERS, SOL, SOLUTION_COLUMNS, STATUSES


def batch_rows(alpha: float, sampler: str, index: int, rows: int) -> tuple[np.ndarray, np.ndarray]:
    """One batch's solution rows (`rows` of them, samples in reverse id order) and its batches row."""
    sol = np.zeros((rows, len(SOLUTION_COLUMNS)))
    sol[:, SOL["alpha"]], sol[:, SOL["sampler"]], sol[:, SOL["batch"]] = alpha, SAMPLERS.index(sampler), index
    sol[:, SOL["sample"]] = np.arange(rows)[::-1]                # in another order than their ids
    sol[:, SOL["status"]] = STATUSES.index("converged")
    sol[:, SOL["dv_mps"]] = 300 + np.arange(rows)
    bat = np.zeros(len(BATCH_COLUMNS))
    bat[[BAT["alpha"], BAT["sampler"], BAT["batch"], BAT["samples"], BAT["feasible"]]] = (
        alpha, SAMPLERS.index(sampler), index, 100, rows)
    return sol, bat
