"""StoreWriter: one commit per batch id, so a retried commit after a crash is dropped; a reopened writer knows
what was committed, and the end of a run leaves the columns exactly as long as the commits."""
import numpy as np
import zarr

from core.records import SAMPLERS
from store.writer import StoreWriter
from store.zarr_store import SolutionStore
from tests.store.batches import batch_rows


def test_a_retried_commit_is_dropped_and_a_reopened_writer_resumes(tmp_path):
    url = str(tmp_path / "w.zarr")
    writer = StoreWriter(url, "europa_dro", 1, {"run": "a"}, "run-a")
    assert writer.commit(*batch_rows(1.0, "act", 0, 3))
    assert not writer.commit(*batch_rows(1.0, "act", 0, 3))        # Ray retried the call: nothing doubles
    again = StoreWriter(url, "europa_dro", 1, {"run": "a"}, "run-a")      # a restarted writer
    assert not again.commit(*batch_rows(1.0, "act", 0, 3))
    assert again.commit(*batch_rows(1.0, "act", 1, 1))
    state = again.state()
    assert state["run"] == 0
    assert state["levels"][(1.0, SAMPLERS.index("act"))] == {"batches": [0, 1], "solutions": 4, "samples": 200}
    assert SolutionStore.open(url).committed().solutions == 4


def test_the_end_of_a_run_cuts_the_columns_to_the_commits(tmp_path):
    url = str(tmp_path / "w.zarr")
    writer = StoreWriter(url, "europa_dro", 1, {}, "run-a")
    writer.commit(*batch_rows(0.9, "dm", 0, 5), sampling_s=0.2)
    group = zarr.open_group(url, mode="r")
    assert group["solutions"]["alpha"].shape[0] >= 5            # appends reserve rows a chunk ahead
    writer.finish()
    assert group["solutions"]["alpha"].shape[0] == 5 and group["batches"]["alpha"].shape[0] == 1
    assert np.all(SolutionStore.open(url).solutions()[:, 0] == 0.9)
