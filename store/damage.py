"""Damage in a table's committed rows: chunks missing or unreadable, fill values in a key column (what a
crash mid-append or a lost object leaves). Read by the store on a failed read and by `lowthrust check`."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import zarr

from core.records import COLUMNS, KEY_COLUMNS

from .table import INT_FILL, Table


@dataclass
class Damage:
    table: str          # "solutions" or "batches"
    row: int            # first committed row it affects
    what: str

    def __str__(self) -> str:
        return f"{self.table}: {self.what}"


def column_damage(arr: zarr.Array, present, n: int, name: str, required: bool) -> tuple[list[Damage],
                                                                                      np.ndarray | None]:
    """Damage in the first n rows of one column (chunks missing or unreadable; fills in a key column) and, when
    every chunk read, those values. present: a callable listing its chunk keys; required: a key column (no
    committed row leaves it empty)."""
    step = arr.chunks[0]
    if arr.shape[0] < n:
        return [Damage(name, arr.shape[0], f"holds {arr.shape[0]} rows, {n} committed")], None
    try:
        present = present()
    except Exception as exc:                        # noqa: BLE001 - the backend's own failure is the finding
        return [Damage(name, 0, f"chunks cannot be listed ({type(exc).__name__}: {exc})")], None
    damage = []
    for lo in range(0, n, step):
        key = arr.metadata.encode_chunk_key((lo // step,))
        if key not in present:
            damage.append(Damage(name, lo, f"chunk {key} (rows {lo}-{min(n, lo + step) - 1}) missing"))
    try:
        values = arr[:n]
    except Exception:                               # noqa: BLE001 - a codec error: find the corrupt chunks
        values = None
        for lo in range(0, n, step):
            key = arr.metadata.encode_chunk_key((lo // step,))
            try:
                arr[lo:min(n, lo + step)]
            except Exception as exc:                # noqa: BLE001 - any codec error means a corrupt chunk
                damage.append(Damage(name, lo, f"chunk {key} (rows {lo}-{min(n, lo + step) - 1}) unreadable "
                                               f"({type(exc).__name__}: {str(exc)[:80]})"))
    if values is not None and required and not damage:
        bad = np.flatnonzero(~np.isfinite(values) if values.dtype.kind == "f" else values == INT_FILL)
        if len(bad):
            damage.append(Damage(name, int(bad[0]), f"fill values in {len(bad)} committed row(s) from row "
                                                    f"{int(bad[0])}"))
    return sorted(damage, key=lambda d: d.row), (values if not damage else None)


def table_damage(group: zarr.Group, n: int, table: str) -> tuple[list[Damage], np.ndarray | None]:
    """Damage in the first n rows of a table (every column) and, when there is none, those rows."""
    t = Table(group)
    keys = {COLUMNS[table][k] for k in KEY_COLUMNS[table]}
    damage, out = [], np.empty((n, len(t.columns)))
    for j, col in enumerate(t.columns):
        d, values = column_damage(t.column(col), lambda: t.chunk_keys(col), n, f"{table}/{col}", col in keys)
        damage += d
        if values is not None:
            out[:, j] = np.where(values == INT_FILL, np.nan, values) if values.dtype.kind == "i" else values
    return sorted(damage, key=lambda d: d.row), (out if not damage else None)
