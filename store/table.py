"""A table as a Zarr group of 1-D column arrays (store schema 2), the layout xarray opens as a dataset:
`xarray.open_zarr(STORE, group="solutions")` gives one variable per column along dimension `solution`.

Every column has the dimension name of its table, chunks of CHUNK_ROWS rows and a crc32c checksum after the
Zstd compression of every chunk (a corrupt chunk fails its read instead of decoding to wrong numbers). Integer
columns (codes, indices, counts) are int64 with fill value -1 (they are never negative), the others float64
with fill NaN; code columns carry their labels as CF `flag_values` / `flag_meanings` attributes. `read`
returns float64 rows with fills as NaN, the form every reader of the store uses."""
from __future__ import annotations

import asyncio

import numpy as np
import zarr
from zarr.codecs import Crc32cCodec, ZstdCodec
from zarr.core.sync import sync

CHUNK_ROWS = 4096
INT_FILL = -1
# Every chunk of committed rows is written, even one holding only fills (a column that is NaN by design): a
# missing chunk is then always damage, which `lowthrust check` can report. (Zarr's default skips them.)
zarr.config.set({"array.write_empty_chunks": True})
INTEGER_COLUMNS = {"sampler", "batch", "seed", "status", "sample", "iterations", "optimal", "run", "path",
                   "samples", "passed", "attempts", "converged", "feasible", "worker"}


def _stored(v: np.ndarray, column: str) -> np.ndarray:
    """float64 row values as the column stores them (integer columns: NaN -> INT_FILL)."""
    return np.where(np.isfinite(v), v, INT_FILL).astype(np.int64) if column in INTEGER_COLUMNS else v


def _fills(column: str, k: int) -> np.ndarray:
    """k fill values of a column, in its stored dtype."""
    return np.full(k, INT_FILL, dtype=np.int64) if column in INTEGER_COLUMNS else np.full(k, np.nan)


class Table:
    def __init__(self, group: zarr.Group):
        self.group = group
        self.columns: tuple[str, ...] = tuple(group.attrs["columns"])
        self._arrays: list | None = None      # append's open columns (resize updates them in place)
        self._tail: tuple[int, list[np.ndarray]] | None = None   # (committed rows, each column's last chunk)

    @classmethod
    def create(cls, parent: zarr.Group, name: str, columns: tuple[str, ...], dimension: str,
               codes: dict[str, tuple[str, ...]]) -> Table:
        """A new empty table `name` of parent, replacing whatever is there (callers create a table only where none
        is complete). Its `columns` attribute is written last: a table without it is one a crash left half made."""
        group = parent.create_group(name, overwrite=True, attributes={"dimension": dimension})
        for col in columns:
            integer = col in INTEGER_COLUMNS
            attrs = ({"flag_values": list(range(len(codes[col]))), "flag_meanings": " ".join(codes[col])}
                     if col in codes else {})
            group.create_array(col, shape=(0,), chunks=(CHUNK_ROWS,), dtype="int64" if integer else "float64",
                               fill_value=INT_FILL if integer else np.nan, dimension_names=[dimension],
                               compressors=[ZstdCodec(level=0), Crc32cCodec()], attributes=attrs)
        group.attrs["columns"] = list(columns)
        return cls(group)

    @classmethod
    def open_or_create(cls, parent: zarr.Group, name: str, columns: tuple[str, ...], dimension: str,
                       codes: dict[str, tuple[str, ...]]) -> Table:
        """The table `name` of parent; created when absent or half made (a driver killed in Table.create)."""
        if name in parent and "columns" in parent[name].attrs:
            return cls(parent[name])
        return cls.create(parent, name, columns, dimension, codes)

    def column(self, name: str) -> zarr.Array:
        return self.group[name]

    def length(self) -> int:
        """Rows every column holds (the shortest column: a crash mid-append leaves them uneven)."""
        return min(self.group[c].shape[0] for c in self.columns)

    def read(self, n: int, columns: tuple[str, ...] | None = None, start: int = 0) -> np.ndarray:
        """Rows start..n-1 of `columns` (default all) as float64 (n - start, k), fills as NaN."""
        cols = self.columns if columns is None else columns
        out = np.empty((max(0, n - start), len(cols)))
        for j, c in enumerate(cols):
            values = self.group[c][start:n]
            out[:, j] = np.where(values == INT_FILL, np.nan, values) if c in INTEGER_COLUMNS else values
        return out

    def chunk_keys(self, name: str) -> set[str]:
        """The chunk keys a column holds in the store (one listing)."""
        arr = self.group[name]
        prefix = f"{arr.path}/"

        async def listing():
            return [k async for k in arr.store.list_prefix(prefix)]
        return {k[len(prefix):] for k in sync(listing())}

    def chunks_present(self, n: int, columns: tuple[str, ...] | None = None, start: int = 0) -> bool:
        """Whether every chunk holding rows start..n-1 of `columns` (default all) exists (a missing one would
        read as fill values)."""
        for c in self.columns if columns is None else columns:
            arr, keys = self.group[c], self.chunk_keys(c)
            step = arr.chunks[0]
            if any(arr.metadata.encode_chunk_key((i,)) not in keys for i in range(start // step, -(-n // step))):
                return False
        return True

    def append(self, rows: np.ndarray, start: int | None = None) -> None:
        """Append rows (k, columns) to every column, the columns concurrently (one commit rewrites every
        column's last chunk: concurrent I/O makes it 2.3x faster than one column after another).
        start: where the rows go, the count of rows the table's owner has committed (SolutionStore's `committed`
        attribute); the columns then grow a chunk at a time, ahead of the rows, so their metadata is rewritten
        once per CHUNK_ROWS rows instead of at every commit (the writer's CPU per commit 1.4-1.6x less), and every
        chunk a commit touches is written whole from the rows kept in memory (see _last_chunks). Without it the
        rows go after the shortest column, and every column ends exactly there."""
        rows = np.asarray(rows, dtype=float).reshape(-1, len(self.columns))
        if not len(rows):
            return
        # Opened once and kept: each opening reads the column's metadata, ~40 reads a commit otherwise. Only
        # the store's one writer appends, so nothing else changes them meanwhile.
        if self._arrays is None:
            self._arrays = [self.group[c]._async_array for c in self.columns]
        arrays = self._arrays
        n0 = min(a.shape[0] for a in arrays) if start is None else start
        n = n0 + len(rows)
        size = n if start is None else -(-n // CHUNK_ROWS) * CHUNK_ROWS
        values = [_stored(rows[:, j], c) for j, c in enumerate(self.columns)]
        if start is None:
            writes = [(a, slice(n0, n), v) for a, v in zip(arrays, values)]
        else:
            c0 = n0 // CHUNK_ROWS * CHUNK_ROWS
            whole = [np.concatenate([head[:n0 - c0], v, _fills(c, size - n)])
                     for head, v, c in zip(self._last_chunks(n0), values, self.columns)]
            writes = [(a, slice(c0, size), w) for a, w in zip(arrays, whole)]

        async def write():
            await asyncio.gather(*[a.resize((size,)) for a in arrays if a.shape[0] < size or start is None])
            await asyncio.gather(*[a.setitem(where, v) for a, where, v in writes])
        sync(write())
        if start is not None:            # kept only once written: a failed commit reloads what is stored
            self._tail = (n, [w[-CHUNK_ROWS:] if n % CHUNK_ROWS else _fills(c, CHUNK_ROWS)
                              for w, c in zip(whole, self.columns)])

    def _last_chunks(self, n0: int) -> list[np.ndarray]:
        """Each column's chunk holding row n0: its committed rows before n0, then fill values. A commit that
        writes whole chunks is one Zarr encodes without reading the stored chunk back and decoding it (42
        columns' writes 86 -> 59 ms CPU; a whole commit 62 -> 55 ms with a solution row, 23 -> 18 without);
        these are kept from the last commit, and read back from the store once a writer opens or a commit failed."""
        if self._tail is not None and self._tail[0] == n0:
            return self._tail[1]
        c0 = n0 // CHUNK_ROWS * CHUNK_ROWS
        chunks = [_fills(c, CHUNK_ROWS) for c in self.columns]
        if n0 > c0:
            async def read():
                return await asyncio.gather(*[a.getitem(slice(c0, n0)) for a in self._arrays])
            for chunk, head in zip(chunks, sync(read())):
                chunk[:n0 - c0] = head
        return chunks

    def resize(self, n: int) -> None:
        for c in self.columns:
            if self.group[c].shape[0] != n:
                self.group[c].resize((n,))
        self._arrays = self._tail = None      # append reopens them at their new shape
