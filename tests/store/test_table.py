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
