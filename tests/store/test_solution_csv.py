import numpy as np
import pytest

from core.records import HEADER
from store.solution_csv import read_csv, write_csv


def test_round_trip(tmp_path):
    rows = np.random.default_rng(0).normal(size=(4, len(HEADER)))
    path = tmp_path / "s.csv"
    write_csv(path, rows, {"sampler": ["act"] * 4})
    back, extra = read_csv(path)
    np.testing.assert_array_equal(back, rows)          # repr() keeps every bit
    assert extra == {"sampler": ["act"] * 4}


def test_missing_columns_are_named(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("alpha,lr1\n1.0,0.5\n")
    with pytest.raises(ValueError, match="missing columns: lr2, lr3"):
        read_csv(path)
