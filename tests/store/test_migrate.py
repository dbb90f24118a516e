"""Schema 2 (one 1-D column array per table column) and `lowthrust migrate` from schema 1, on a schema-1 store
written by the code before schema 2 (tests/data/schema1_smoke.zarr: `lowthrust generate` of
configs/runs/smoke.yaml, 6 solutions, 13 batches)."""
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import zarr

from core.records import BATCH_COLUMNS, SAMPLERS, SOLUTION_COLUMNS, STATUSES
from store import migrate
from store.check import check_store
from store.errors import StoreError
from store.zarr_store import SolutionStore
from tests.cli import lowthrust

xr = pytest.importorskip("xarray")
FIXTURE = Path(__file__).parent.parent / "data" / "schema1_smoke.zarr"


@pytest.fixture
def old_store(tmp_path):
    url = str(tmp_path / "old.zarr")
    shutil.copytree(FIXTURE, url)
    g = zarr.open_group(url, mode="r")
    c = g.attrs["committed"]
    assert g.attrs["schema_version"] == 1
    return url, g["solutions"][:c["solutions"]], g["batches"][:c["batches"]]




def _equal(a, b):
    return a.shape == b.shape and bool(np.all((a == b) | (np.isnan(a) & np.isnan(b))))


def test_a_schema_1_store_is_refused_with_the_command_that_converts_it(old_store):
    url, _, _ = old_store
    with pytest.raises(StoreError, match=f"schema version 1 .*lowthrust migrate {url}"):
        SolutionStore.open(url)
    res = lowthrust("export", url, "--csv", url + ".csv")
    assert res.returncode == 2 and "lowthrust migrate" in res.stderr and "Traceback" not in res.stderr
    assert check_store(url).exit_code == 2


def test_migrate_keeps_every_value_and_xarray_opens_both_tables(old_store):
    url, solutions, batches = old_store
    res = lowthrust("migrate", url)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["migrated"] == [".: schema 1 -> 2, 6 solution rows, 13 batches"]
    store = SolutionStore.open(url)
    assert _equal(store.solutions(), solutions) and _equal(store.batches(), batches)
    assert check_store(url).exit_code == 0
    assert not (Path(url) / "_v2").exists() and "migration" not in store.group.attrs
    ds = xr.open_zarr(url, group="solutions", consolidated=False)
    assert dict(ds.sizes) == {"solution": 6} and set(ds.data_vars) == set(SOLUTION_COLUMNS)
    for i, col in enumerate(SOLUTION_COLUMNS):
        np.testing.assert_array_equal(ds[col].values.astype(float), solutions[:, i])
    assert ds["sampler"].attrs["flag_meanings"].split() == list(SAMPLERS)
    assert ds["status"].attrs["flag_meanings"].split() == list(STATUSES)
    bt = xr.open_zarr(url, group="batches", consolidated=False)
    assert dict(bt.sizes) == {"commit": 13} and set(bt.data_vars) == set(BATCH_COLUMNS)
    np.testing.assert_array_equal(bt["feasible"].values, batches[:, BATCH_COLUMNS.index("feasible")])
    assert lowthrust("migrate", url).returncode == 0                    # nothing left to do: a no-op


def test_a_migration_stopped_after_the_copy_finishes_on_rerun(old_store, monkeypatch):
    url, solutions, batches = old_store
    real = migrate._move

    def crash(u, group):                          # the 2-D arrays deleted, the column groups not moved yet
        del group["solutions"]
        raise OSError("power cut")
    monkeypatch.setattr(migrate, "_move", crash)
    with pytest.raises(OSError):
        migrate.migrate_store(url)
    assert zarr.open_group(url, mode="r").attrs["migration"] == "copied"
    monkeypatch.setattr(migrate, "_move", real)
    assert migrate.migrate_store(url) == [".: schema 1 -> 2, 6 solution rows, 13 batches"]
    store = SolutionStore.open(url)
    assert _equal(store.solutions(), solutions) and _equal(store.batches(), batches)


def test_a_column_read_touches_only_its_chunks(old_store):
    url, solutions, _ = old_store
    migrate.migrate_store(url)
    (Path(url) / "solutions" / "lr1" / "c" / "0").unlink()
    store = SolutionStore.open(url)
    dv = store.columns("solutions", ("alpha", "dv_mps"))
    np.testing.assert_array_equal(dv[:, 1], solutions[:, SOLUTION_COLUMNS.index("dv_mps")])
    with pytest.raises(StoreError, match="solutions/lr1: chunk c/0 .* missing"):
        store.columns("solutions", ("lr1",))
