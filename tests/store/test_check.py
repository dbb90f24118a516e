"""`lowthrust check` and `--repair` on real Zarr directories: clean, damaged (truncated, missing and fill-value
chunks, a batch committed twice, rows of no batch, negative counts) and unusable stores; readers name the damage in one line;
a repaired store takes the dropped batches again and ends equal to the undamaged one."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from core.records import BAT, BATCH_COLUMNS, SOL, SOLUTION_COLUMNS
from store import table
from store.check import check_store, repair_store
from store.errors import StoreError
from store.zarr_store import SolutionStore
from tests.cli import lowthrust

ROWS_PER_BATCH = (3, 0, 5, 4, 6, 2, 7, 3)            # 30 solution rows; chunks of 8 rows: c/0 ... c/3


def _batch(index: int):
    rng = np.random.default_rng(index)
    k = ROWS_PER_BATCH[index]
    rows = np.zeros((k, len(SOLUTION_COLUMNS)))
    rows[:, SOL["alpha"]], rows[:, SOL["batch"]], rows[:, SOL["sample"]] = 1.0, index, np.arange(k)
    rows[:, SOL["lr1"]] = rng.normal(size=k)
    rows[:, SOL["screen_violation"]] = np.nan                   # NaN by design outside the key columns
    batch = np.zeros(len(BATCH_COLUMNS))
    batch[[BAT["alpha"], BAT["batch"], BAT["samples"], BAT["feasible"]]] = (1.0, index, 100, k)
    return rows, batch


def _make(path: Path, batches=range(len(ROWS_PER_BATCH)), monkeypatch=None) -> str:
    monkeypatch.setattr(table, "CHUNK_ROWS", 8)
    store = SolutionStore.create_or_open(str(path), "europa_dro", 1, {"test": True})
    for i in batches:
        store.append_batch(*_batch(i))
    return str(path)




@pytest.fixture
def store(tmp_path, monkeypatch):
    return _make(tmp_path / "s.zarr", monkeypatch=monkeypatch)


def _resume(url: str) -> None:
    """What a rerun of the run does: reopen for writing, append every batch not committed."""
    store = SolutionStore.create_or_open(url, "europa_dro", 1, {"test": True})
    done = {int(r[BAT["batch"]]) for r in store.batches()}
    for i in range(len(ROWS_PER_BATCH)):
        if i not in done:
            store.append_batch(*_batch(i))


def test_clean_store_exit_0_with_one_line(store):
    res = subprocess.run([sys.executable, "-m", "cluster.cli", "check", store], capture_output=True, text=True,
                         timeout=120, check=False)
    assert res.returncode == 0, res.stderr
    assert res.stderr.strip() == f"store {store}: clean (1 table group(s), 30 solution rows, 8 batches)"
    assert json.loads(res.stdout)["status"] == "clean"


def _chunk(url, table, column, chunk) -> Path:
    return Path(url) / table / column / "c" / str(chunk)


def _truncate(url, table, column, chunk):
    f = _chunk(url, table, column, chunk)
    f.write_bytes(f.read_bytes()[:9])


@pytest.mark.parametrize("damage,words,intact", [
    # solution rows 8-15 belong to batches 2 (rows 3-7), 3 (8-11) and 4 (12-17): batches 0-2 stay
    ("truncate", "solutions/lr1: chunk c/1 (rows 8-15) unreadable", (8, 3)),
    ("delete", "solutions/tau_s: chunk c/1 (rows 8-15) missing", (8, 3)),
    ("nan", "solutions/batch: fill values in 1 committed row(s) from row 13", (12, 4)),
    ("bitflip", "solutions/lr1: chunk c/1 (rows 8-15) unreadable", (8, 3)),
    ("duplicate", "committed twice (rows 2 and 8)", (30, 8)),
    ("orphan", "row(s) of batches not in the batches table, from row 30", (30, 8)),
    ("negative", "batches: batch row 8: -150 samples, 0 solutions (negative counts)", (30, 8)),
])
def test_damage_is_named_repaired_and_the_rerun_restores_the_store(tmp_path, monkeypatch, damage, words, intact):
    url = _make(tmp_path / "d.zarr", monkeypatch=monkeypatch)
    expected = SolutionStore.open(url).solutions()
    if damage == "truncate":
        _truncate(url, "solutions", "lr1", 1)
    elif damage == "bitflip":               # one flipped bit: the crc32c checksum catches it
        f = _chunk(url, "solutions", "lr1", 1)
        data = bytearray(f.read_bytes())
        data[len(data) // 2] ^= 0x10
        f.write_bytes(bytes(data))
    elif damage == "delete":
        _chunk(url, "solutions", "tau_s", 1).unlink()
    elif damage == "nan":
        import zarr
        arr = zarr.open_array(f"{url}/solutions/batch", mode="r+")
        arr[13] = -1                        # the integer columns' fill value
    elif damage == "duplicate":
        SolutionStore.create_or_open(url, "europa_dro", 1, {}).append_batch(*_batch(2))
    elif damage == "negative":               # a batch recorded with a negative sample count (a sizing bug did)
        batch = _batch(5)[1]
        batch[[BAT["batch"], BAT["samples"], BAT["feasible"]]] = (8, -150, 0)
        SolutionStore.create_or_open(url, "europa_dro", 1, {}).append_batch(np.zeros((0, len(SOLUTION_COLUMNS))),
                                                                           batch)
    else:                                    # a commit whose rows name batch 99, its batches row batch 8
        rows, batch = _batch(5)
        rows[:, SOL["batch"]], batch[BAT["batch"]] = 99, 8
        SolutionStore.create_or_open(url, "europa_dro", 1, {}).append_batch(rows, batch)
    result = check_store(url)
    assert result.exit_code == 1
    line = result.summary()
    assert line.startswith(f"store {url}: damaged: ./") and words in line, line
    assert result.groups[0].intact == intact
    # every reader turns it into that one line: the API, `lowthrust export`, `lowthrust check`
    if damage not in ("duplicate", "orphan", "negative"):
        with pytest.raises(StoreError, match="damaged: solutions/"):
            SolutionStore.open(url).solutions()
        res = lowthrust("export", url, "--csv", str(tmp_path / "x.csv"))
        assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr
        assert "damaged" in res.stderr and "Traceback" not in res.stderr
    res = lowthrust("check", url)
    assert res.returncode == 1 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    # repair keeps the intact prefix, nothing before it changes; the rerun appends the rest
    res = lowthrust("check", url, "--repair")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["status"] == "damaged" and out["status_after_repair"] == "clean"
    store = SolutionStore.open(url)
    assert (store.committed().solutions, store.committed().batches) == intact
    np.testing.assert_array_equal(store.solutions(), expected[:intact[0]])
    _resume(url)
    after = SolutionStore.open(url)
    if damage in ("duplicate", "orphan", "negative"):
        assert after.committed().batches == 8
    else:
        np.testing.assert_array_equal(np.sort(after.solutions(), axis=0), np.sort(expected, axis=0))
    assert check_store(url).exit_code == 0


def test_damaged_batches_table_keeps_only_its_intact_prefix(tmp_path, monkeypatch):
    url = _make(tmp_path / "b.zarr", monkeypatch=monkeypatch)
    _chunk(url, "batches", "feasible", 0).unlink()                  # batches 0-7 all in chunk 0
    result = check_store(url)
    assert result.exit_code == 1 and "batches/feasible: chunk c/0 (rows 0-7) missing" in result.summary()
    assert result.groups[0].intact == (0, 0)
    repair_store(url, result)
    _resume(url)
    assert check_store(url).exit_code == 0 and SolutionStore.open(url).committed().solutions == 30


@pytest.mark.parametrize("what", ["missing", "not a store", "metadata"])
def test_unusable_store_exit_2(tmp_path, monkeypatch, what):
    url = str(tmp_path / "u.zarr")
    if what == "not a store":
        Path(url).mkdir()
        (Path(url) / "notes.txt").write_text("hello")
    elif what == "metadata":
        _make(Path(url), monkeypatch=monkeypatch)
        (Path(url) / "zarr.json").write_text("{ not json")
    res = lowthrust("check", url)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert res.stderr.startswith(f"store {url}: unusable: ") and "Traceback" not in res.stderr


def test_nested_groups_are_all_checked(tmp_path, monkeypatch):
    """An evaluation or campaign store holds one solution store per method: a damaged one is named by path."""
    root = tmp_path / "e.zarr"
    import zarr
    top = zarr.open_group(str(root), mode="w")
    top.attrs["kind"] = "evaluation"
    top.create_group("methods")
    for name in ("methods/act", "methods/dm_w1"):
        _make(root / name, monkeypatch=monkeypatch)
    assert check_store(str(root)).exit_code == 0
    _truncate(str(root / "methods" / "dm_w1"), "solutions", "dv_mps", 2)
    result = check_store(str(root))
    assert result.exit_code == 1 and "damaged: methods/dm_w1/solutions/dv_mps: chunk c/2" in result.summary()
    assert [bool(g.damage) for g in result.groups] == [False, True]
