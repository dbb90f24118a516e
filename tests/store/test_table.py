"""A table a crash left half made (a process killed inside Table.create: the group and some columns written, not
its `columns` attribute) is made anew by the next opener, for a campaign's own tables and for a store's."""
import numpy as np
import zarr

from store.table import Table
from store.zarr_store import SolutionStore

COLUMNS = ("alpha", "sampler", "batch", "shared")


def _half_made(parent: zarr.Group, name: str) -> None:
    group = parent.create_group(name, attributes={"dimension": "row"})
    group.create_array(COLUMNS[0], shape=(0,), dtype="float64")           # killed before the other columns


def test_open_or_create_opens_a_complete_table_and_remakes_a_half_made_one(tmp_path):
    root = zarr.open_group(str(tmp_path / "t.zarr"), mode="a")
    _half_made(root, "guard")
    table = Table.open_or_create(root, "guard", COLUMNS, "row", {})
    assert table.length() == 0 and set(root["guard"].array_keys()) == set(COLUMNS)
    table.append(np.arange(8.0).reshape(2, 4))
    again = Table.open_or_create(root, "guard", COLUMNS, "row", {})      # complete: opened, rows kept
    np.testing.assert_array_equal(again.read(again.length()), np.arange(8.0).reshape(2, 4))


def test_a_store_whose_creation_was_killed_is_created_on_the_next_open(tmp_path):
    url = str(tmp_path / "s.zarr")
    _half_made(zarr.open_group(url, mode="a"), "solutions")             # no schema_version: never completed
    store = SolutionStore.create_or_open(url, "europa_dro", 1, {"test": True})
    assert store.committed().solutions == 0 and len(store.solutions()) == 0


def test_commits_reserve_rows_a_chunk_ahead_and_cutting_them_loses_no_commit(tmp_path, monkeypatch):
    """The writer's columns grow a chunk at a time ahead of the committed rows (a commit then rewrites no
    column metadata); readers see the committed rows only, and a cut (a reopen, or StoreWriter.finish at the end
    of a run) leaves exactly them, after which commits go on where they were."""
    from core.records import BATCH_COLUMNS, SOLUTION_COLUMNS, batch_key
    from store import table
    from store.check import check_store
    from store.writer import StoreWriter

    monkeypatch.setattr(table, "CHUNK_ROWS", 8)
    url = str(tmp_path / "s.zarr")
    writer = StoreWriter(url, "europa_dro", 1, {"test": True}, "run")
    rng = np.random.default_rng(0)
    sent = []

    def commit(index: int, k: int) -> None:
        rows = rng.integers(0, 3, size=(k, len(SOLUTION_COLUMNS))).astype(float)   # valid in int columns too
        rows[:, [SOLUTION_COLUMNS.index(c) for c in ("alpha", "sampler", "batch")]] = (1.0, 0, index)
        batch = np.zeros(len(BATCH_COLUMNS))
        batch[[BATCH_COLUMNS.index(c) for c in ("alpha", "batch", "samples", "feasible")]] = (1.0, index, 10, k)
        assert writer.commit(rows, batch)
        sent.append(rows)

    def lengths(group: str) -> set[int]:
        g = zarr.open_group(url, mode="r")[group]
        return {g[c].shape[0] for c in g.attrs["columns"]}

    for i, k in enumerate((3, 5, 4)):
        commit(i, k)
    assert lengths("solutions") == {16} and lengths("batches") == {8}          # reserved ahead
    np.testing.assert_array_equal(SolutionStore.open(url).solutions(), np.vstack(sent))
    writer.finish()                                                            # the end of a run
    assert lengths("solutions") == {12} and lengths("batches") == {3}
    commit(3, 6)                                       # the same writer goes on after its cut ...
    writer = StoreWriter(url, "europa_dro", 1, {"test": True}, "run")          # ... and a reopened one
    assert lengths("solutions") == {18} and lengths("batches") == {4}
    commit(4, 7)
    store = SolutionStore.open(url)
    np.testing.assert_array_equal(store.solutions(), np.vstack(sent))
    assert store.committed_batches() == {batch_key(1.0, 0, i) for i in range(5)}
    assert check_store(url).exit_code == 0


def test_whole_chunk_commits_keep_every_committed_row_across_a_failed_commit_and_a_reopen(tmp_path, monkeypatch):
    """A commit writes whole chunks from the rows it keeps in memory: rows a failed commit wrote (its count never
    committed) are overwritten by the next commit at the same start, and a reopened table reads its last chunk's
    committed rows back from the store before writing it whole."""
    from store import table

    monkeypatch.setattr(table, "CHUNK_ROWS", 8)
    root = zarr.open_group(str(tmp_path / "t.zarr"), mode="a")
    t = Table.create(root, "rows", COLUMNS, "row", {})
    rng = np.random.default_rng(1)

    def rows(k):
        r = rng.integers(0, 5, size=(k, len(COLUMNS))).astype(float)
        r[0, 1] = np.nan                                   # an integer column's fill survives the round trip
        return r

    a, lost, b, c = rows(3), rows(10), rows(10), rows(2)
    t.append(a, start=0)
    t.append(lost, start=3)                                # written into chunk 1 too, its count never committed
    t.append(b, start=3)                                   # spans chunks 0-1
    np.testing.assert_array_equal(t.read(13), np.vstack([a, b]))
    again = Table.open_or_create(root, "rows", COLUMNS, "row", {})
    again.append(c, start=13)                              # chunk 1 read back, then written whole
    np.testing.assert_array_equal(again.read(15), np.vstack([a, b, c]))
    assert {root["rows"][col].shape[0] for col in COLUMNS} == {16}
