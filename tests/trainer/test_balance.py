"""Per-level balance of the training rows over tau_s, and the dv-rank condition."""

import numpy as np
import pytest

import trainer
from core.config import ConfigError
from tests.trainer.tiny import TINY
from trainer.balance import balance_weights, dv_ranks


def test_balance_weights_flatten_each_level_and_keep_its_total():
    values = np.r_[np.zeros(90), np.ones(10), np.full(50, 3.0)]
    alphas = np.r_[np.full(100, 0.5), np.full(50, 0.9)]
    w = balance_weights(values, alphas, 10, 1.0)
    assert np.isclose(w[:90].sum(), 50) and np.isclose(w[90:100].sum(), 50)   # each bin half of its level
    assert np.allclose(w[100:], 1.0)                                          # one value: nothing to flatten
    half = balance_weights(values, alphas, 10, 0.5)
    assert np.isclose(half[:100].sum(), 100) and 1 < half[95] / half[0] < w[95] / w[0]
    assert np.array_equal(balance_weights(values, alphas, 10, 0.0), np.ones(150))


def test_balanced_training_samples_a_rare_family_as_often_as_the_common_one():
    """Nine in ten rows of a level near -1 in the first feature, one in ten near +1: trained on the rows as they
    are the model draws the rare family about as rarely, balanced on that feature about half the time."""
    rng = np.random.default_rng(0)
    n = 2000
    first = np.where(rng.random(n) < 0.1, 1.0, -1.0) + 0.02 * rng.normal(size=n)
    feats, alphas = np.c_[first, 0.1 * rng.normal(size=(n, 2))], np.full(n, 0.5)
    # one torch thread: as fast alone (24 s), and beside two busy processes 41 s against two threads' 160 s (they
    # spin waiting for each other; 143 s in the suite)
    cfg = {**TINY, "mlp_width": 64, "mlp_depth": 2, "min_steps": 1500, "projection_steps": 0, "threads": 1}
    shares = {}
    for power in (0.0, 1.0):
        model = trainer.fit(feats, alphas, {**cfg, "balance_feature": "t", "balance_power": power},
                            feature_names=["t", "u", "v"], progress=None)
        assert model.meta["balanced_on"] == ("t" if power else None)
        shares[power] = float(np.mean(model.sample(0.5, 2000, seed=0)[:, 0] > 0))
    assert shares[0.0] < 0.2 and 0.35 < shares[1.0] < 0.65, shares
    with pytest.raises(ConfigError, match="balance_power"):
        trainer.load_config({"balance_power": -1})
    with pytest.raises(ConfigError, match="balance_feature"):
        trainer.load_config({"balance_feature": 3})


def test_dv_ranks_order_each_level_and_tau_bin_from_its_cheapest():
    tau = np.r_[0.0, 0.1, 0.2, 9.0, 9.5, 0.0, 5.0]
    dv = np.r_[3.0, 1.0, 2.0, 7.0, 5.0, 4.0, 4.0]
    alphas = np.r_[np.full(5, 0.5), 0.9, 0.9]
    q = dv_ranks(tau, dv, alphas, 2)
    np.testing.assert_allclose(q, [5 / 6, 1 / 6, 3 / 6, 3 / 4, 1 / 4, 1 / 2, 1 / 2])


def test_a_dv_rank_conditioned_model_samples_the_cheap_rows_at_low_rank():
    """One level, dv rising with the second feature in every tau_s bin: conditioned on the dv rank, samples at
    ranks in [0, 0.1] sit at the low end of that feature, ranks in [0, 1] spread like the data. A model without
    the condition refuses a rank, and a rank outside [0, 1] is refused."""
    rng = np.random.default_rng(0)
    n = 2000
    tau, u = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
    dv = u + 0.05 * rng.normal(size=n)
    cfg = {**TINY, "mlp_width": 64, "mlp_depth": 2, "min_steps": 1500, "projection_steps": 0, "threads": 1,
           "dv_rank_condition": True}
    model = trainer.fit(np.c_[tau, u], np.full(n, 0.5), cfg, feature_names=["tau_s", "u"], progress=None, dv=dv)
    low, full = (model.sample(0.5, 2000, seed=0, dv_rank=r)[:, 1] for r in (0.1, 1.0))
    assert np.mean(low < -0.6) > 0.6 and abs(np.mean(full < -0.6) - 0.2) < 0.08, (np.mean(low < -0.6),
                                                                                  np.mean(full < -0.6))
    assert np.ptp(model.sample(0.5, 500, seed=1, dv_rank=0.1)[:, 0]) > 1.5     # every tau_s at a low rank too
    with pytest.raises(ValueError, match="dv_rank_condition needs dv"):
        trainer.fit(np.c_[tau, u], np.full(n, 0.5), cfg, feature_names=["tau_s", "u"], progress=None)
    with pytest.raises(ValueError, match="allowed range"):
        model.sample(0.5, 10, dv_rank=1.5)
    plain = trainer.fit(np.c_[tau, u][:100], np.full(100, 0.5), {**TINY, "epochs": 1}, progress=None)
    with pytest.raises(ValueError, match="not conditioned on the dv rank"):
        plain.sample(0.5, 10, dv_rank=0.1)
