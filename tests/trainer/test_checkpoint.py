"""Checkpoints: save and load bit for bit, to paths and URLs, every k epochs, refused for another problem, layout or
older code, resumed."""

import numpy as np
import pytest
import torch

import trainer
from core.config import ConfigError
from tests.trainer.tiny import TINY
from trainer.mlp import MLPDenoiser


def test_save_load_sample_is_bit_identical(tiny_model, tmp_path):
    model, _, _ = tiny_model
    path = model.save(tmp_path / "m.pt")
    again = trainer.load(path, problem="europa_dro", features=list("abcdef"))
    a = model.sample(0.5, 300, seed=7)
    b = again.sample(0.5, 300, seed=7)
    assert a.shape == (300, 6) and np.array_equal(a, b)
    assert not np.array_equal(a, model.sample(0.5, 300, seed=8))
    lo, hi = model.normalizer.lower, model.normalizer.upper
    assert np.all((a >= lo - 1e-9) & (a <= hi + 1e-9))                  # clipped to the feature bounds
    ddpm = model.sample(0.5, 50, steps=None, seed=1)                   # all N ancestral steps
    assert ddpm.shape == (50, 6) and np.all(np.isfinite(ddpm))


def test_checkpoint_for_another_problem_or_layout_is_refused(tiny_model, tmp_path):
    model, _, _ = tiny_model
    path = model.save(tmp_path / "m.pt")
    with pytest.raises(ConfigError, match="for problem 'europa_dro', not 'gto_halo'"):
        trainer.load(path, problem="gto_halo")
    with pytest.raises(ConfigError, match="features"):
        trainer.load(path, features=["lr1", "lr2"])
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ConfigError, match="not a lowthrust checkpoint"):
        trainer.load(tmp_path / "junk.pt")


def test_training_resumes_from_its_checkpoint(tiny_model):
    model, ckpt, feats = tiny_model
    alphas = np.repeat([0.2, 0.6, 1.0], 300)
    more = trainer.fit(feats, alphas, {**TINY, "epochs": 3}, alpha_range=(0.1, 1.0), problem="europa_dro",
                       feature_names=list("abcdef"), checkpoint=ckpt, resume=True, progress=None)
    assert len(more.history["val_loss"]) == 3
    assert more.history["val_loss"][:2] == model.history["val_loss"]


def test_checkpoints_go_to_urls_too(tiny_model):
    """fsspec URLs (here the in-process memory:// filesystem; s3:// and gs:// go the same way) for the model and
    for fit's per-epoch, resumable checkpoint."""
    model, _, feats = tiny_model
    url = model.save("memory://lowthrust-test/m.pt")
    assert url == "memory://lowthrust-test/m.pt"
    assert np.array_equal(trainer.load(url).sample(0.5, 100, seed=2), model.sample(0.5, 100, seed=2))
    with pytest.raises(ConfigError, match="no such checkpoint"):
        trainer.load("memory://lowthrust-test/missing.pt")
    alphas = np.repeat([0.2, 0.6, 1.0], 300)
    first = trainer.fit(feats, alphas, TINY, checkpoint="memory://lowthrust-test/run.pt", progress=None)
    more = trainer.fit(feats, alphas, {**TINY, "epochs": 3}, checkpoint="memory://lowthrust-test/run.pt",
                       resume=True, progress=None)
    assert more.history["val_loss"][:2] == first.history["val_loss"] and len(more.history["val_loss"]) == 3


def test_checkpoints_every_k_epochs_and_at_the_end(monkeypatch):
    from trainer import train
    written, real = [], train.write_checkpoint

    def counting(state, location):
        written.append(state["train"]["epoch"])
        return real(state, location)

    monkeypatch.setattr(train, "write_checkpoint", counting)
    rng = np.random.default_rng(0)
    trainer.fit(rng.normal(size=(300, 6)), np.repeat([0.2, 1.0], 150), {**TINY, "epochs": 5, "checkpoint_every": 2,
                                                                      "checkpoint_min_s": 0},
                checkpoint="memory://lowthrust-test/every.pt", progress=None)
    assert written == [2, 4, 5]
    written.clear()            # checkpoint_min_s spaces them in time (tiny epochs): here only the last one
    trainer.fit(rng.normal(size=(300, 6)), np.repeat([0.2, 1.0], 150),
                {**TINY, "epochs": 5, "checkpoint_every": 1, "checkpoint_min_s": 3600},
                checkpoint="memory://lowthrust-test/spaced.pt", progress=None)
    assert written == [5]


def test_checkpoint_from_older_code_is_refused_clearly(tiny_model, tmp_path):
    model, _, _ = tiny_model
    state = model.state()
    del state["config"]["checkpoint_every"]
    torch.save(state, tmp_path / "old.pt")
    with pytest.raises(ConfigError, match="lacks checkpoint_every"):
        trainer.load(tmp_path / "old.pt")


def test_checkpoint_saved_before_sample_precision_loads_as_float32(tiny_model, tmp_path):
    model, _, _ = tiny_model
    state = model.state()
    for key in ("sample_precision", "sample_temperature", "alpha_interpolation"):
        del state["config"][key]
    path = tmp_path / "v4.pt"
    torch.save(state, path)
    loaded = trainer.load(path).config
    assert (loaded.sample_precision, loaded.sample_temperature, loaded.alpha_interpolation) == ("float32", 1.0, "none")


def test_mlp_fit_with_cosine_schedule_resumes_and_reloads(tmp_path):
    rng = np.random.default_rng(1)
    alphas = np.repeat([0.3, 0.9], 200)
    feats = np.c_[alphas[:, None] + 0.05 * rng.normal(size=(400, 2)), rng.normal(size=(400, 2))]
    cfg = {**TINY, "arch": "mlp", "mlp_width": 16, "mlp_depth": 2, "lr_schedule": "cosine", "epochs": 4}
    ckpt = tmp_path / "mlp.pt"
    full = trainer.fit(feats, alphas, cfg, alpha_range=(0.1, 1.0), checkpoint=ckpt, progress=None)
    state = trainer.checkpoint.read_checkpoint(ckpt)
    assert state["config"]["arch"] == "mlp" and state["train"]["sched"]["last_epoch"] == 8   # 2 steps x 4
    part = trainer.fit(feats, alphas, cfg, alpha_range=(0.1, 1.0), checkpoint=tmp_path / "p.pt", progress=None,
                       epochs=2)
    resumed = trainer.fit(feats, alphas, cfg, alpha_range=(0.1, 1.0), checkpoint=tmp_path / "p.pt",
                          resume=True, progress=None, epochs=4)
    assert len(part.history["val_loss"]) == 2 and len(resumed.history["val_loss"]) == 4
    loaded = trainer.load(ckpt)
    assert isinstance(loaded.net, MLPDenoiser)
    assert np.array_equal(loaded.sample(0.6, 50, seed=3), full.sample(0.6, 50, seed=3))
