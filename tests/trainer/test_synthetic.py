"""The model learns a conditional distribution and interpolates it: three clusters in 6-D whose positions and
weights move with alpha, trained at five levels, sampled at the unseen alpha = 0.6 (trainer/synthetic.py)."""
import numpy as np
import pytest

import trainer
from trainer import synthetic

LEVELS = [0.0, 0.25, 0.5, 0.75, 1.0]


@pytest.fixture(scope="module")
def model():
    rng = np.random.default_rng(0)
    x = np.concatenate([synthetic.sample(a, 3000, rng) for a in LEVELS])
    # `small` at a quarter of its width and a higher learning rate (6,000 steps, ~65 s alone against ~140 s at
    # half width): its learned spreads are within 1.6x of the truth (the check's bound 1.8x), the weights within
    # 0.04 (0.05), the energy distance 0.0064 (0.01). One torch thread: as fast as two at this width alone, and
    # beside two busy processes 114 s against 374 s (OpenMP's threads spin waiting for each other)
    return trainer.fit(x, np.repeat(LEVELS, 3000), {"threads": 1, "mlp_width": 64, "learning_rate": 1e-3},
                       progress=None)


@pytest.mark.slow
def test_unseen_alpha_matches_the_true_distribution(model):
    rng = np.random.default_rng(1)
    x = model.sample(0.6, 4000, steps=50, guidance=0.0, seed=3, projection=(0, 0))   # the sampler alone
    w, mu, spread = synthetic.cluster_stats(x, 0.6)
    np.testing.assert_allclose(w, synthetic.weights(0.6), atol=0.05)
    assert np.nanmax(np.abs(mu - synthetic.means(0.6))) < 0.08
    assert np.all((spread > 0.6 * synthetic.SPREAD) & (spread < 1.8 * synthetic.SPREAD))
    truth = synthetic.sample(0.6, 4000, rng)
    baseline = synthetic.energy_distance(synthetic.sample(0.6, 4000, rng), truth, rng)
    assert synthetic.energy_distance(x, truth, rng) < max(5 * baseline, 0.01)
    # the neighbouring training levels' distributions are measurably further from the truth at 0.6
    assert synthetic.energy_distance(synthetic.sample(0.5, 4000, rng), truth, rng) > \
        synthetic.energy_distance(x, truth, rng)


@pytest.mark.slow
def test_projection_contracts_each_cluster_toward_its_mode(model):
    """The small config's Tweedie projections trade spread for precision: same clusters and weights, tighter."""
    w0, mu0, s0 = synthetic.cluster_stats(model.sample(0.6, 3000, steps=20, seed=6, projection=(0, 0)), 0.6)
    w1, mu1, s1 = synthetic.cluster_stats(model.sample(0.6, 3000, steps=20, seed=6), 0.6)
    assert model.config.projection_steps > 0
    np.testing.assert_allclose(w1, synthetic.weights(0.6), atol=0.05)
    assert np.nanmax(np.abs(mu1 - synthetic.means(0.6))) < 0.08
    assert np.all(s1 < s0)


@pytest.mark.slow
def test_unconditional_sampling_covers_every_cluster(model):
    x = model.sample(0.5, 3000, steps=50, seed=4, unconditional=True)
    w, _, _ = synthetic.cluster_stats(x, 0.5)
    assert np.all(w > 0.08)


@pytest.mark.slow
def test_guidance_trades_spread_for_fidelity(model):
    w0, _, s0 = synthetic.cluster_stats(model.sample(0.6, 3000, steps=50, guidance=0.0, seed=5, projection=(0, 0)),
                                        0.6)
    w1, _, s1 = synthetic.cluster_stats(model.sample(0.6, 3000, steps=50, guidance=1.0, seed=5, projection=(0, 0)),
                                        0.6)
    assert np.nanmean(s1) < np.nanmean(s0)                 # tighter clusters ...
    assert w1.max() >= w0.max() - 0.01                     # ... and the dominant cluster favoured
