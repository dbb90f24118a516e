"""Export committed store rows as the solution CSV (header of `lowthrust screen`, then sampler and batch_id)."""
from __future__ import annotations

import numpy as np

from core.records import HEADER, SAMPLERS, SOL, STATUSES

from .solution_csv import write_csv
from .zarr_store import SolutionStore


def export_csv(url: str, path: str, alpha: float | None = None, sampler: str | None = None) -> dict:
    rows = SolutionStore.open(url).solutions()
    mask = np.ones(len(rows), dtype=bool)
    if alpha is not None:
        mask &= np.isclose(rows[:, SOL["alpha"]], alpha, atol=1e-9)
    if sampler is not None:
        mask &= rows[:, SOL["sampler"]] == SAMPLERS.index(sampler)
    sel = rows[mask]
    samplers = [SAMPLERS[int(s)] for s in sel[:, SOL["sampler"]]]
    batch_ids = [f"{a:.9g}/{s}/{int(b)}" for a, s, b in zip(sel[:, SOL["alpha"]], samplers,
                                                             sel[:, SOL["batch"]])]
    write_csv(path, sel[:, :len(HEADER)], {
        "sampler": samplers, "batch_id": batch_ids, "seed": [int(v) for v in sel[:, SOL["seed"]]],
        "status": [STATUSES[int(v)] for v in sel[:, SOL["status"]]], "sample": [int(v) for v in
                                                                                 sel[:, SOL["sample"]]]})
    return {"store": url, "csv": path, "rows": int(mask.sum())}
