"""StoreWriter: the only process that writes the store. A thin actor shell around SolutionStore; restartable
(reopening cuts any uncommitted rows) and idempotent per batch id, so Ray may retry a commit after a crash."""
from __future__ import annotations

import numpy as np

from core.records import BAT, batch_key

from .zarr_store import SolutionStore


class StoreWriter:
    def __init__(self, url: str, problem_id: str, problem_version: int, metadata: dict, run_id: str):
        self.store = SolutionStore.create_or_open(url, problem_id, problem_version, metadata)
        self.run = self.store.register_run(run_id, metadata)
        self.done = self.store.committed_batches()

    def state(self) -> dict:
        """Committed batch ids, per-(alpha, sampler) totals and the sampling ranges: what a resumed run needs."""
        levels: dict = {}
        b = self.store.batches()
        for row in b:
            key = batch_key(row[BAT["alpha"]], row[BAT["sampler"]], 0)[:2]
            lvl = levels.setdefault(key, {"batches": [], "solutions": 0, "samples": 0})
            lvl["batches"].append(int(row[BAT["batch"]]))
            lvl["solutions"] += int(row[BAT["feasible"]])
            lvl["samples"] += int(row[BAT["samples"]])
        return {"run": self.run, "levels": levels, "sampling_ranges": self.store.sampling_ranges}

    def record_sampling_ranges(self, ranges: dict) -> None:
        """The sampling ranges the pilot found for this store's runs (kept: a resumed run draws from them)."""
        self.store.record_sampling_ranges(ranges)

    def commit(self, solutions: np.ndarray, batch: np.ndarray, sampling_s: float | None = None,
               failure: str | None = None) -> bool:
        """Commit one batch (failure: why it has no solutions); a batch id already committed is acknowledged and
        dropped (returns False)."""
        key = batch_key(batch[BAT["alpha"]], batch[BAT["sampler"]], batch[BAT["batch"]])
        if key in self.done:
            return False
        self.store.append_batch(solutions, batch, sampling_s, failure)
        self.done.add(key)
        return True

    def finish(self) -> None:
        """The end of a run: the columns cut to the committed rows (commits reserve rows a chunk ahead)."""
        self.store.cut_to_committed()

    def pid(self) -> int:
        import os
        return os.getpid()
