"""Which rows a model trains on (the front guard of the closed loop) and which a carry in thrust starts from."""
import numpy as np
import pytest

from core.metrics import pareto_layers
from core.records import SAMPLERS, SOL, SOLUTION_COLUMNS
from trainer.rows import CARRY_LAYERS, carry_rows, off_front_model_rows


def _rows(alpha, sampler, tau, dv):
    r = np.zeros((len(tau), len(SOLUTION_COLUMNS)))
    r[:, SOL["alpha"]], r[:, SOL["sampler"]] = alpha, SAMPLERS.index(sampler)
    r[:, SOL["tau_s"]], r[:, SOL["dv_mps"]] = tau, dv
    return r


def test_the_front_guard_drops_only_model_rows_far_above_their_own_levels_front():
    rows = np.concatenate([
        _rows(0.8, "act", [50.0, 60.0, 70.0], [360.0, 340.0, 330.0]),      # the level's front
        _rows(0.8, "dm", [55.0, 65.0, 72.0], [361.0, 345.0, 331.0]),       # gaps 1, 5, 1
        _rows(0.8, "act", [65.0], [380.0]),                                # ACT far above: kept
        _rows(1.0, "dm", [55.0, 56.0], [400.0, 350.0]),                    # level 1.0's own front: 350 at 56
    ])
    off = off_front_model_rows(rows, 2.0)
    assert off.tolist() == [False, False, False, False, True, False, False, False, False]
    assert off_front_model_rows(rows, 10.0).tolist() == [False] * 9
    # a model row on the level's front is never dropped, however small the gap allowed
    assert not off_front_model_rows(rows, 0.0)[[7, 8]].any()


def test_a_front_carry_starts_from_the_first_pareto_layers_and_a_random_one_from_any_row():
    rng = np.random.default_rng(0)
    rows = np.zeros((60, len(SOLUTION_COLUMNS)))
    tau = rng.uniform(40, 80, 60)
    rows[:, SOL["tau_s"]], rows[:, SOL["dv_mps"]] = tau, 500 - 2 * tau + rng.uniform(0, 30, 60)
    layer = pareto_layers(tau, rows[:, SOL["dv_mps"]], CARRY_LAYERS)
    front = carry_rows(rows, "front", 8, rng)
    assert len(front) == 8 and all(any(np.array_equal(f, r) for r in rows[layer >= 0]) for f in front)
    assert np.array_equal(carry_rows(rows, "front", 1000, rng), rows[layer >= 0][np.lexsort(
        (rows[layer >= 0, SOL["dv_mps"]], layer[layer >= 0]))])
    drawn = carry_rows(rows, "random", 20, np.random.default_rng(1))
    assert len(drawn) == 20 and len({tuple(r) for r in drawn}) == 20
    with pytest.raises(ValueError, match="carry_from 'best'"):
        carry_rows(rows, "best", 3, rng)
