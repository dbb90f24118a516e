"""Export committed store rows as the solution CSV (header of `lowthrust screen`, then sampler and batch_id)."""
from __future__ import annotations

import numpy as np

from .solution_csv import HEADER, write_csv
from .zarr_store import SAMPLERS, SOLUTION_COLUMNS, STATUSES, SolutionStore

_COL = {n: i for i, n in enumerate(SOLUTION_COLUMNS)}


def export_csv(url: str, path: str, alpha: float | None = None, sampler: str | None = None) -> dict:
    rows = SolutionStore.open(url).solutions()
    mask = np.ones(len(rows), dtype=bool)
    if alpha is not None:
        mask &= np.isclose(rows[:, _COL["alpha"]], alpha, atol=1e-9)
    if sampler is not None:
        mask &= rows[:, _COL["sampler"]] == SAMPLERS.index(sampler)
    sel = rows[mask]
    samplers = [SAMPLERS[int(s)] for s in sel[:, _COL["sampler"]]]
    batch_ids = [f"{a:.9g}/{s}/{int(b)}" for a, s, b in zip(sel[:, _COL["alpha"]], samplers,
                                                             sel[:, _COL["batch"]])]
    write_csv(path, sel[:, :len(HEADER)], {
        "sampler": samplers, "batch_id": batch_ids, "seed": [int(v) for v in sel[:, _COL["seed"]]],
        "status": [STATUSES[int(v)] for v in sel[:, _COL["status"]]], "sample": [int(v) for v in
                                                                                 sel[:, _COL["sample"]]]})
    return {"store": url, "csv": path, "rows": int(mask.sum())}
