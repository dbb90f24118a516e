"""`lowthrust migrate`: convert every schema-1 table group of a store (one 2-D float64 array per table) to
schema 2 (a group of 1-D column arrays per table, store/table.py), in place and without loss.

Per solution store, resumable at every step (the step is recorded in the group's `migration` attribute):
  1. copying  the committed rows are written to `_v2/solutions` and `_v2/batches` and read back equal;
  2. copied   the 2-D arrays are deleted and the column groups moved into their place, then the schema version
              becomes 2. A rerun after a crash in step 1 copies again; in step 2 it finishes the moves.
Rows past the committed counts (what a crash mid-append left) are not copied: no reader ever saw them.
"""
from __future__ import annotations

import warnings

import fsspec
import numpy as np
import zarr

from core.records import BATCH_COLUMNS, COLUMNS, PATHS, SAMPLERS, SOLUTION_COLUMNS, STATUSES

from .check import solution_groups
from .table import Table
from .zarr_store import DIMENSIONS, SCHEMA_VERSION

OLD_NAMES = {"solutions": "solution_columns", "batches": "batch_columns"}     # schema 1's column attributes


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and bool(np.all((a == b) | (np.isnan(a) & np.isnan(b))))


def _copy(group: zarr.Group) -> None:
    c = group.attrs["committed"]
    if "_v2" in group:
        del group["_v2"]
    stage = group.create_group("_v2")
    codes = {"sampler": SAMPLERS, "status": STATUSES, "path": PATHS}
    for name, n in (("solutions", int(c["solutions"])), ("batches", int(c["batches"]))):
        old = group[name]
        names = tuple(group.attrs.get(OLD_NAMES[name]) or COLUMNS[name])
        if names != COLUMNS[name][:len(names)]:
            raise ValueError(f"{group.path or '.'}/{name}: columns {names} are not this code's {COLUMNS[name]}")
        rows = np.full((n, len(COLUMNS[name])), np.nan)
        rows[:, :len(names)] = old[:n]
        table = Table.create(stage, name, COLUMNS[name], DIMENSIONS[name], codes)
        table.append(rows)
        if not _same(table.read(n), rows):
            raise ValueError(f"{group.path or '.'}/{name}: the copy does not read back equal")


def _move(url: str, group: zarr.Group) -> None:
    fs, root = fsspec.core.url_to_fs(url)
    base = f"{root.rstrip('/')}/{group.path}" if group.path else root.rstrip("/")
    for name in ("solutions", "batches"):
        if name in group and isinstance(group[name], zarr.Array):
            del group[name]
        if fs.exists(f"{base}/_v2/{name}"):
            fs.mv(f"{base}/_v2/{name}", f"{base}/{name}", recursive=True)
    if fs.exists(f"{base}/_v2"):
        fs.rm(f"{base}/_v2", recursive=True)


def migrate_store(url: str) -> list[str]:
    """Convert every schema-1 solution store inside url; one line per group converted. The caller holds the
    store's lease."""
    lines = []
    root = zarr.open_group(url, mode="r+")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        groups = list(solution_groups(root))
    for path, group in groups:
        if group.attrs.get("schema_version") == SCHEMA_VERSION and "migration" not in group.attrs:
            continue
        if group.attrs.get("schema_version") not in (1, SCHEMA_VERSION):
            raise ValueError(f"{path or '.'}: schema version {group.attrs.get('schema_version')!r} cannot be "
                             f"migrated")
        if group.attrs.get("migration") != "copied":
            group.attrs["migration"] = "copying"
            _copy(group)
            group.attrs["migration"] = "copied"
        _move(url, group)
        group = zarr.open_group(url, mode="r+", path=path or None)
        attrs = dict(group.attrs)
        attrs.pop("migration", None)
        attrs.update(schema_version=SCHEMA_VERSION, solution_columns=list(SOLUTION_COLUMNS),
                     batch_columns=list(BATCH_COLUMNS), statuses=list(STATUSES))
        group.attrs.put(attrs)
        c = attrs["committed"]
        lines.append(f"{path or '.'}: schema 1 -> {SCHEMA_VERSION}, {c['solutions']} solution rows, "
                     f"{c['batches']} batches")
    return lines
