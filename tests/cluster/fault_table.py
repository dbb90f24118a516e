"""The fault table (README) measured by the fault tests themselves: with LOWTHRUST_FAULT_TABLE=FILE set, each
fault test appends one JSON line — the fault, what the user saw, the committed batches and solution rows when the
fault struck, when the run stopped and after recovery, duplicated batch ids, and the seconds recovery took;
without it, nothing is written.

    LOWTHRUST_FAULT_TABLE=out/faults.jsonl .venv/bin/python -m pytest tests/cluster/test_pipeline.py"""
import json
import os
import time

from core.records import BATCH_COLUMNS
from store.zarr_store import SolutionStore

KEY = [BATCH_COLUMNS.index(c) for c in ("alpha", "sampler", "batch")]


def committed(url: str) -> dict:
    """Committed batches and solution rows of the store at url (zeros before its first commit)."""
    try:
        c = SolutionStore.open(url).committed()
        return {"batches": c.batches, "solutions": c.solutions}
    except Exception:                                                    # noqa: BLE001 - not created yet
        return {"batches": 0, "solutions": 0}


def duplicates(url: str) -> int:
    keys = [tuple(r) for r in SolutionStore.open(url).batches()[:, KEY].tolist()]
    return len(keys) - len(set(keys))


class Fault:
    """One row: `struck()` when the fault is injected, `stopped(seen)` once the run has stopped (or the user has
    seen its effect), `recovering()` when recovery starts (a rerun, or the fault itself for a run that goes on),
    `recovered()` when it has (default: at `done()`), `done()` at the end of the test."""

    def __init__(self, fault: str, url: str):
        self.row = {"fault": fault, "seen": None, "at_fault": None, "at_stop": None, "after": None,
                    "duplicates": None, "recover_s": None}
        self.url, self._t = url, None

    def struck(self) -> None:
        self.row["at_fault"] = committed(self.url)

    def stopped(self, seen: str) -> None:
        self.row["seen"], self.row["at_stop"] = seen.strip(), committed(self.url)

    def recovering(self) -> None:
        self._t = time.perf_counter()

    def recovered(self) -> None:
        if self._t is not None and self.row["recover_s"] is None:
            self.row["recover_s"] = round(time.perf_counter() - self._t, 1)

    def done(self, store_left: bool = True) -> None:
        """Write the row (store_left: the store is still there to count, unlike a stopped in-memory server's)."""
        self.recovered()
        if store_left:
            self.row["after"], self.row["duplicates"] = committed(self.url), duplicates(self.url)
        path = os.environ.get("LOWTHRUST_FAULT_TABLE")
        if path:
            with open(path, "a") as f:
                f.write(json.dumps(self.row) + "\n")
