"""fit: its history, optimiser steps, warm starts, the noise-level power and the normaliser's fence."""

import numpy as np
import pytest
import torch

import trainer
from core.config import ConfigError
from tests.trainer.tiny import TINY
from trainer.model import Normalizer


def test_fit_records_history_and_normalisation(tiny_model):
    model, ckpt, feats = tiny_model
    assert len(model.history["val_loss"]) == 2 and len(model.history["val_loss_ma50"]) == 2
    assert model.alpha_range == (0.1, 1.0) and model.meta["problem"] == "europa_dro"
    assert np.all(model.normalizer.lower <= np.percentile(feats, 0.1, axis=0))
    assert ckpt.is_file()


def test_a_small_data_set_gets_min_steps_optimiser_steps():
    rng = np.random.default_rng(0)
    feats, alphas = rng.normal(size=(300, 6)), np.repeat([0.2, 1.0], 150)
    # 270 training rows in batches of 256: 2 steps an epoch, so 7 steps take 4 epochs (more than the 2 asked)
    model = trainer.fit(feats, alphas, {**TINY, "min_steps": 7}, progress=None)
    assert len(model.history["val_loss"]) == 4
    assert len(trainer.fit(feats, alphas, {**TINY, "min_steps": 7}, progress=None, epochs=1).history["val_loss"]) == 1


def test_warm_start_begins_at_the_checkpoints_weights_and_takes_its_steps(tiny_model, tmp_path):
    """A retrain from a checkpoint starts at its weights (at a learning rate of ~0 it ends there, where a fresh
    net ends elsewhere), takes the steps asked (4 at 4 per epoch: one epoch, not the config's two) and records
    where it started; a missing checkpoint or one of another architecture is refused by name."""
    model, _, feats = tiny_model
    ckpt = model.save(tmp_path / "m.pt")                   # (the fixture's own checkpoint is resumed elsewhere)
    alphas = np.repeat([0.2, 0.6, 1.0], 300)
    cfg = {**TINY, "learning_rate": 1e-9, "batch_size": 200}
    fresh = trainer.fit(feats, alphas, {**cfg, "seed": 5}, alpha_range=(0.1, 1.0), progress=None)
    warm = trainer.fit(feats, alphas, {**cfg, "seed": 5}, alpha_range=(0.1, 1.0), progress=None,
                       warm_start=(ckpt, 4))
    assert len(warm.history["val_loss"]) == 1 and warm.meta["warm_start"] == {"from": str(ckpt), "steps": 4}
    old = model.net.state_dict()
    assert all(torch.allclose(v, old[k], atol=1e-6) for k, v in warm.net.state_dict().items())
    assert not all(torch.allclose(v, old[k], atol=1e-6) for k, v in fresh.net.state_dict().items())
    with pytest.raises(ConfigError, match="another architecture"):
        trainer.fit(feats, alphas, {**TINY, "arch": "mlp", "mlp_width": 16}, progress=None, warm_start=(ckpt, 4))
    with pytest.raises(ConfigError, match="no such checkpoint"):
        trainer.fit(feats, alphas, TINY, progress=None, warm_start=(tmp_path / "none.pt", 4))


@pytest.mark.parametrize("power", [1.0, 3.0])
def test_noise_level_power_shifts_the_training_steps(power):
    """n = ceil(N u^power): every n in 1..N is reachable and power 3 puts about N/4 on average, uniform N/2."""
    from trainer.diffusion import Diffusion
    from trainer.schedule import CosineSchedule

    seen = []

    class Recorder(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.w = torch.nn.Parameter(torch.zeros(1))

        def forward(self, z, n, alpha, drop):
            seen.append(n.clone())
            return z * self.w

    diff = Diffusion(Recorder(), CosineSchedule(100))
    diff.loss(torch.zeros(20000, 6), torch.rand(20000), torch.Generator().manual_seed(0), power=power)
    n = torch.cat(seen).float()
    assert n.min() >= 1 and n.max() <= 100
    assert n.mean().item() == pytest.approx(100 / (power + 1) + 0.5, rel=0.03)


def test_the_normalisation_fence_keeps_a_few_far_out_rows_from_setting_the_box():
    """300 rows in [0, 1] and two at 40: the 0.1 percentile bounds reach past 39 and squeeze the rows into a
    fortieth of the unit box; fenced at one 1-99 % span the box is the rows' own, and the far ones fall outside
    it (fit drops them and counts them). A rare family (a tenth of the rows) stays inside."""
    rng = np.random.default_rng(0)
    x = np.r_[rng.uniform(0, 1, (300, 2)), np.full((2, 2), 40.0)]
    plain, fenced = Normalizer.fit(x, 0.1, 0.05), Normalizer.fit(x, 0.1, 0.05, fence=1.0)
    assert np.all(plain.upper > 30) and np.all(fenced.upper < 2.2)
    assert fenced.inside(x).sum() == 300 and plain.inside(x).sum() == 302
    rare = np.where(rng.random(300) < 0.1, 1.0, -1.0) + 0.02 * rng.normal(size=300)
    assert Normalizer.fit(rare[:, None], 0.1, 0.05, fence=1.0).inside(rare[:, None]).all()
    model = trainer.fit(x, np.full(len(x), 0.5), {**TINY, "epochs": 1, "normalization_fence": 1.0}, progress=None)
    assert model.meta["dropped_outliers"] == 2
    with pytest.raises(ConfigError, match="normalization_fence"):
        trainer.load_config({"normalization_fence": -1})
