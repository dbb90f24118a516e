"""The solution store: a Zarr 3 group (a local directory by default, or any fsspec URL) with two tables and
the run metadata. One process writes (the StoreWriter actor); any number read.

Tables (schema 2: a group of 1-D column arrays each, store/table.py; strings as integer codes labelled in the
columns' attributes; xarray opens each table as a dataset):
  solutions  every column of the solution CSV plus sampler, batch index, seed, solver status, sample, ...
  batches    per batch: alpha, sampler, path, samples drawn, passed screening, solver attempts, converged,
             feasible, wall and CPU seconds, worker id, seed
Schema 1 (one 2-D float64 array per table) is converted by `lowthrust migrate` (store/migrate.py).
Consistency: rows are appended first, then the group attribute `committed` = {solutions: n, batches: m} is
written; readers read only committed rows. The writer's columns run up to a chunk ahead of the committed rows
(store/table.py); a writer that reopens the store, and one ending a run, cuts them to the committed counts (and
so what a crash mid-append left). A batch id (alpha, sampler, index) is committed at most once.
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass

import numpy as np
import zarr

from core.records import (BAT, BATCH_COLUMNS, COLUMNS, KEY_COLUMNS, PATHS, SAMPLERS, SOLUTION_COLUMNS,
                          STATUSES, batch_key)

from .damage import table_damage
from .errors import StoreError
from .lease import NAME
from .table import Table

SCHEMA_VERSION = 2
DIMENSIONS = {"solutions": "solution", "batches": "commit"}     # a batches row is one commit


@dataclass
class Committed:
    solutions: int
    batches: int


class SolutionStore:
    def __init__(self, group: zarr.Group, url: str):
        self.group, self.url = group, url
        self._appenders: dict[str, Table] | None = None

    # -- opening ----------------------------------------------------------------------------------------------
    @classmethod
    def open(cls, url: str, mode: str = "r") -> SolutionStore:
        group = open_root(url, mode)
        if group is None:
            raise StoreError(f"store {url}: not found")
        return cls.open_group(group, url)

    @classmethod
    def open_group(cls, group: zarr.Group, url: str) -> SolutionStore:
        """A reader of an opened group; StoreError unless it is a committed store of this schema."""
        store = cls(group, url)
        _check_schema(group, url)
        if "committed" not in group.attrs:
            raise StoreError(f"store {url}: being created (no commit yet)")
        return store

    @staticmethod
    def check(url: str, problem_id: str, problem_version: int) -> None:
        """Before any work: an existing store must be for this problem and schema; a new one must be creatable.
        Reads only; raises StoreError."""
        group = open_root(url, "r")
        if group is None:
            _check_creatable(url)
            return
        _check_identity(group, url, problem_id, problem_version)

    @classmethod
    def create_or_open(cls, url: str, problem_id: str, problem_version: int, metadata: dict) -> SolutionStore:
        """Open the store for writing, creating it with `metadata` if it does not exist; refuse a store made
        for another problem, problem version or schema. Rows past the committed counts are cut."""
        group = open_root(url, "a")
        if "schema_version" not in group.attrs:
            codes = {"sampler": SAMPLERS, "status": STATUSES, "path": PATHS}
            Table.create(group, "solutions", SOLUTION_COLUMNS, DIMENSIONS["solutions"], codes)
            Table.create(group, "batches", BATCH_COLUMNS, DIMENSIONS["batches"], codes)
            group.attrs.update({"schema_version": SCHEMA_VERSION, "problem_id": problem_id,
                                "problem_version": problem_version, "solution_columns": list(SOLUTION_COLUMNS),
                                "batch_columns": list(BATCH_COLUMNS), "samplers": list(SAMPLERS),
                                "statuses": list(STATUSES), "paths": list(PATHS),
                                "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                                "metadata": json.loads(json.dumps(metadata, default=str)),
                                "committed": {"solutions": 0, "batches": 0}})
        store = cls(group, url)
        _check_identity(group, url, problem_id, problem_version)
        store.cut_to_committed()
        return store

    def table(self, name: str) -> Table:
        return Table(self.group[name])

    def cut_to_committed(self) -> None:
        """Every column exactly as long as the committed rows: what a crash mid-append left is cut, and so are
        the rows the writer's appends reserve ahead (the writer calls it at the end of a run, so xarray then
        sees the committed rows alone)."""
        c = self.committed()
        for name, n in (("solutions", c.solutions), ("batches", c.batches)):
            self._tables()[name].resize(n)

    def _tables(self) -> dict[str, Table]:
        if self._appenders is None:           # the writer's tables, kept open across its commits
            self._appenders = {name: self.table(name) for name in ("solutions", "batches")}
        return self._appenders

    # -- reading ----------------------------------------------------------------------------------------------
    @property
    def problem_id(self) -> str:
        return self.group.attrs["problem_id"]

    @property
    def metadata(self) -> dict:
        return self.group.attrs["metadata"]

    def committed(self) -> Committed:
        """Committed row counts as of opening (a reader reopens to see newer commits)."""
        c = self.group.attrs["committed"]
        return Committed(int(c["solutions"]), int(c["batches"]))

    def solutions(self) -> np.ndarray:
        """Committed solution rows (n, len(SOLUTION_COLUMNS))."""
        return self._rows("solutions", self.committed().solutions)

    def batches(self) -> np.ndarray:
        return self._rows("batches", self.committed().batches)

    def _rows(self, table: str, n: int, columns: tuple[str, ...] | None = None, start: int = 0) -> np.ndarray:
        """Rows start..n-1 of a table (all columns, or `columns`); a missing or corrupt chunk or fill values
        raise StoreError naming the damage (store/check.py) instead of a codec traceback or NaN ids downstream."""
        try:
            t = self.table(table)
            rows = t.read(n, columns, start)
            key = [(columns or COLUMNS[table]).index(COLUMNS[table][k]) for k in KEY_COLUMNS[table]
                   if COLUMNS[table][k] in (columns or COLUMNS[table])]
            if (rows.shape[0] == n - start and np.all(np.isfinite(rows[:, key]))
                    and t.chunks_present(n, columns, start)):
                return rows
        except Exception:                   # noqa: BLE001 - any read failure is reported as the damage found
            pass
        damage = table_damage(self.group[table], n, table)[0]
        raise StoreError(f"store {self.url}: damaged: {damage[0] if damage else table + ': unreadable'}; "
                         f"`lowthrust check {self.url}` lists it, `--repair` drops the damaged batches for a rerun")

    def columns(self, table: str, names: tuple[str, ...], start: int = 0) -> np.ndarray:
        """Committed rows start.. of some columns of a table (reads only their chunks)."""
        c = self.committed()
        return self._rows(table, c.solutions if table == "solutions" else c.batches, names, start)

    def committed_batches(self) -> set[tuple[float, int, int]]:
        b = self.batches()
        return {batch_key(r[BAT["alpha"]], r[BAT["sampler"]], r[BAT["batch"]]) for r in b}

    # -- writing (one writer) ---------------------------------------------------------------------------------
    @property
    def sampling_ranges(self) -> dict | None:
        """The sampling ranges the store's runs drew from (workers.ranges.SamplingRanges.to_dict), if recorded."""
        return self.group.attrs.get("sampling_ranges")

    def record_sampling_ranges(self, ranges: dict) -> None:
        self.group.attrs["sampling_ranges"] = json.loads(json.dumps(ranges))

    def register_run(self, run_id: str, config: dict) -> int:
        """Index of run_id in the store's run list (added with its config on first use)."""
        runs = dict(self.group.attrs.get("runs", {}))
        if run_id not in runs:
            runs[run_id] = {"index": len(runs), "config": json.loads(json.dumps(config, default=str)),
                            "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
            self.group.attrs["runs"] = runs
        return int(runs[run_id]["index"])

    def sampling_seconds(self) -> dict[tuple[float, int, int], float]:
        """Seconds spent generating the costates of committed batches that came from a model, by batch id."""
        return {batch_key(*map(float, k.split(":"))): float(v)
                for k, v in self.group.attrs.get("sampling_s", {}).items()}

    def append_batch(self, solutions: np.ndarray, batch: np.ndarray, sampling_s: float | None = None,
                     failure: str | None = None) -> Committed:
        """Append one batch's solution rows and its batches row, then commit both counts (and, for costates
        from a model, the seconds spent sampling them; for a batch that failed, why) in one attribute write."""
        c = self.committed()
        tables = self._tables()
        tables["solutions"].append(solutions, start=c.solutions)
        tables["batches"].append(np.asarray(batch, dtype=float)[None, :], start=c.batches)
        new = Committed(c.solutions + len(solutions), c.batches + 1)
        update = {"committed": {"solutions": new.solutions, "batches": new.batches}}
        key = batch_key(batch[BAT["alpha"]], batch[BAT["sampler"]], batch[BAT["batch"]])
        name = f"{key[0]!r}:{key[1]}:{key[2]}"
        if sampling_s is not None:
            update["sampling_s"] = {**self.group.attrs.get("sampling_s", {}), name: float(sampling_s)}
        if failure is not None:
            update["failed_batches"] = {**self.group.attrs.get("failed_batches", {}), name: failure}
        self.group.attrs.update(update)
        return new


def _check_schema(group: zarr.Group, url: str) -> None:
    version = group.attrs.get("schema_version")
    if version == 1:
        raise StoreError(f"store {url}: schema version 1 (2-D tables); convert it with `lowthrust migrate {url}`")
    if version != SCHEMA_VERSION:
        raise StoreError(f"store {url}: schema version {version!r}, this code reads {SCHEMA_VERSION}")


def _check_identity(group: zarr.Group, url: str, problem_id: str, problem_version: int) -> None:
    """A store is usable for a run only if it has this schema and was made for this problem and version."""
    attrs = group.attrs
    _check_schema(group, url)
    if (attrs.get("problem_id"), attrs.get("problem_version")) != (problem_id, problem_version):
        raise StoreError(f"store {url}: made for problem {attrs.get('problem_id')} version "
                         f"{attrs.get('problem_version')}, not {problem_id} version {problem_version}")


def open_root(url: str, mode: str) -> zarr.Group | None:
    """The root group at url, None if there is none; StoreError naming the backend's error otherwise (no
    credentials, no such endpoint, no permission, a missing filesystem package)."""
    try:
        return zarr.open_group(url, mode=mode)
    except (FileNotFoundError, zarr.errors.GroupNotFoundError):
        return None
    except Exception as exc:                        # noqa: BLE001 - each backend raises its own types
        raise StoreError(f"store {url}: unreachable ({type(exc).__name__}: {exc})") from None


def _check_creatable(url: str) -> None:
    import os

    import fsspec
    try:
        fs, path = fsspec.core.url_to_fs(url)
    except (ImportError, ValueError) as exc:
        raise StoreError(f"store {url}: unreachable ({type(exc).__name__}: {exc})") from None
    if fs.protocol in ("file", ("file", "local")) or "file" in fs.protocol:
        if os.path.exists(path) and (not os.path.isdir(path) or set(os.listdir(path)) - {NAME}):
            raise StoreError(f"store {url}: exists and is not a lowthrust store")
        parent = os.path.dirname(os.path.abspath(path)) or "."
        while not os.path.exists(parent):
            parent = os.path.dirname(parent)
        if not os.access(parent, os.W_OK):
            raise StoreError(f"store {url}: cannot create it ({parent} is not writable)")
        return
    # an object store has no directories: the store is creatable where its bucket (or a parent) exists
    parents = []
    parent = path.rstrip("/")
    while os.path.dirname(parent) not in ("", parent):
        parent = os.path.dirname(parent)
        parents.append(parent)
    try:
        if any(fs.exists(p) for p in parents if p != "/" or path.startswith("/")):
            return
    except Exception as exc:                        # noqa: BLE001 - any backend error means unreachable
        raise StoreError(f"store {url}: unreachable ({type(exc).__name__}: {exc})") from None
    raise StoreError(f"store {url}: cannot create it (bucket {path.lstrip('/').split('/')[0]!r} does not exist)")
