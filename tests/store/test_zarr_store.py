"""SolutionStore: rows and batches appended and committed together, read back only as far as committed, in id
order by `by_id`, with the model's sampling seconds and a failed batch's cause; a store of another problem, version
or schema refused with one line naming it."""
import numpy as np
import pytest
import zarr

from core.records import SAMPLERS, SOL, SOLUTION_COLUMNS, by_id
from store.errors import StoreError
from store.zarr_store import SolutionStore
from tests.store.batches import batch_rows


def test_appended_batches_read_back_committed_and_in_id_order(tmp_path):
    url = str(tmp_path / "s.zarr")
    store = SolutionStore.create_or_open(url, "europa_dro", 1, {"why": "test"})
    store.append_batch(*batch_rows(0.9, "dm", 1, 3), sampling_s=1.5)
    store.append_batch(*batch_rows(0.9, "dm", 0, 2))
    store.append_batch(np.zeros((0, len(SOLUTION_COLUMNS))), batch_rows(1.0, "act", 0, 0)[1], failure="raised twice")
    again = SolutionStore.open(url)
    assert again.committed().solutions == 5 and again.committed().batches == 3
    rows = by_id(again.solutions())
    assert rows[:, SOL["batch"]].tolist() == [0, 0, 1, 1, 1]
    assert rows[:, SOL["sample"]].tolist() == [0, 1, 0, 1, 2]
    assert again.committed_batches() == {(0.9, SAMPLERS.index("dm"), 0), (0.9, SAMPLERS.index("dm"), 1),
                                         (1.0, SAMPLERS.index("act"), 0)}
    assert again.sampling_seconds() == {(0.9, SAMPLERS.index("dm"), 1): 1.5}
    assert list(zarr.open_group(url, mode="r").attrs["failed_batches"].values()) == ["raised twice"]
    assert again.metadata["why"] == "test"


def test_rows_past_the_commit_are_not_read_and_a_writer_cuts_them(tmp_path):
    url = str(tmp_path / "s.zarr")
    store = SolutionStore.create_or_open(url, "europa_dro", 1, {})
    store.append_batch(*batch_rows(0.9, "act", 0, 2))
    group = zarr.open_group(url, mode="a")                      # a crash after the rows, before the commit
    store.table("solutions").append(batch_rows(0.9, "act", 1, 4)[0], start=2)
    assert SolutionStore.open(url).solutions().shape == (2, len(SOLUTION_COLUMNS))
    SolutionStore.create_or_open(url, "europa_dro", 1, {})
    assert all(group["solutions"][c].shape[0] == 2 for c in ("alpha", "dv_mps"))


@pytest.mark.parametrize("problem, version, why", [("gto_halo", 1, "made for problem europa_dro version 1"),
                                                   ("europa_dro", 2, "made for problem europa_dro version 1")])
def test_a_store_of_another_problem_or_version_is_refused(tmp_path, problem, version, why):
    url = str(tmp_path / "s.zarr")
    SolutionStore.create_or_open(url, "europa_dro", 1, {})
    with pytest.raises(StoreError, match=why):
        SolutionStore.create_or_open(url, problem, version, {})


def test_a_missing_store_and_another_schema_are_named(tmp_path):
    with pytest.raises(StoreError, match="not found"):
        SolutionStore.open(str(tmp_path / "none.zarr"))
    url = str(tmp_path / "s.zarr")
    SolutionStore.create_or_open(url, "europa_dro", 1, {})
    zarr.open_group(url, mode="a").attrs["schema_version"] = 1
    with pytest.raises(StoreError, match="lowthrust migrate"):
        SolutionStore.open(url)
