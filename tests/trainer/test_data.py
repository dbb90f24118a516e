"""The campaign's collapse guard on real solution rows: every non-model row stays, the model's rows are thinned
per level against what was kept before them."""
import numpy as np

from core.records import SAMPLERS, SOL, SOLUTION_COLUMNS
from trainer.rows import thin_model_rows, training_rows


def _rows(rng, alpha, sampler, lam):
    r = np.zeros((len(lam), len(SOLUTION_COLUMNS)))
    r[:, SOL["alpha"]], r[:, SOL["sampler"]], r[:, SOL["lm"]] = alpha, SAMPLERS.index(sampler), -1.0
    r[:, [SOL["lr1"], SOL["lr2"], SOL["lv1"], SOL["lv2"]]] = lam
    return r


def test_thinning_keeps_other_samplers_and_spreads_the_model_rows(rng):
    act = _rows(rng, 0.7, "act", rng.uniform(0, 1, (200, 4)))
    near_copies = act[:50, [SOL["lr1"], SOL["lr2"], SOL["lv1"], SOL["lv2"]]] + 1e-5          # model rows on top of ACT
    spread = rng.uniform(2, 3, (40, 4))                                                  # far from everything
    dup = np.repeat(spread[:5], 20, axis=0) + rng.normal(0, 1e-6, (100, 4))             # a tight model cluster
    rows = np.vstack([act, _rows(rng, 0.7, "dm", near_copies), _rows(rng, 0.7, "dm", spread),
                      _rows(rng, 0.7, "dm", dup), _rows(rng, 0.8, "dm", dup)])
    keep = thin_model_rows(rows, 1e-2)
    assert keep[:200].all()                                      # every ACT row
    assert not keep[200:250].any()                               # model rows within 1 % of an ACT row
    assert keep[250:290].sum() >= 35                             # spread model rows mostly kept
    assert not keep[290:390].any()                               # the cluster's copies of kept spread rows
    assert 1 <= keep[390:].sum() <= 5                            # another level: thinned on its own


def test_training_rows_do_not_depend_on_the_stores_row_order(rng):
    """The store's order is the workers' commit order: the same rows in another order train the same model."""
    lam = rng.uniform(0, 1, (300, 4))
    rows = np.vstack([_rows(rng, 0.7, "act", lam[:100]), _rows(rng, 0.7, "dm", lam[100:200] * 1e-3 + lam[:100]),
                      _rows(rng, 0.8, "dm", lam[200:])])
    rows[:, SOL["batch"]] = rng.integers(0, 5, len(rows))
    rows[:, SOL["sample"]] = np.arange(len(rows))
    shuffled = rows[rng.permutation(len(rows))]
    first = training_rows(rows, ("act", "dm"), thin=1e-2)
    assert 100 < len(first) < len(rows)                                  # the thinning dropped some model rows
    np.testing.assert_array_equal(first, training_rows(shuffled, ("act", "dm"), thin=1e-2))
