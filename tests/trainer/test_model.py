"""The denoiser and the fit / sample / save / load API on a tiny configuration."""
import dataclasses

import numpy as np
import pytest
import torch

import trainer
from core.config import ConfigError
from trainer.balance import balance_weights, dv_ranks
from trainer.mlp import MLPDenoiser
from trainer.model import Normalizer
from trainer.unet1d import UNet1D

TINY = {"encoder_input_dim": 8, "encoder_dims": [8, 8, 16], "class_embedding_dims": [8, 8],
        "time_embedding_dim": 8, "diffusion_steps": 50, "epochs": 2, "min_steps": 0, "batch_size": 256,
        "sample_steps": 10}


@pytest.mark.parametrize("length", [6, 7, 5])
def test_unet_keeps_any_length(length):
    net = UNet1D(length, 1, 8, (8, 8, 16), (8, 8), 8)
    z = torch.randn(3, 1, length)
    out = net(z, torch.tensor([1, 20, 50]), torch.rand(3), torch.tensor([True, False, True]))
    assert out.shape == z.shape


@pytest.mark.parametrize("length", [6, 2])
def test_mlp_denoiser_keeps_the_layout_and_uses_the_condition(length):
    torch.manual_seed(0)
    net = MLPDenoiser(length, 32, 2, (8, 8), 8)
    z = torch.randn(3, 1, length)
    n = torch.tensor([1, 20, 50])
    out = net(z, n, torch.rand(3), torch.tensor([True, False, True]))
    assert out.shape == z.shape
    with torch.no_grad():                       # the null embedding replaces alpha where the condition drops
        net.null.fill_(0.3)
        a, b = torch.tensor([0.1, 0.1, 0.1]), torch.tensor([0.9, 0.9, 0.9])
        drop, keep = torch.ones(3, dtype=torch.bool), torch.zeros(3, dtype=torch.bool)
        assert torch.equal(net(z, n, a, drop), net(z, n, b, drop))
        assert not torch.allclose(net(z, n, a, keep), net(z, n, b, keep))


def test_mlp_embeds_a_condition_shared_by_every_row_once_with_the_same_result():
    """Sampling's batches share (n, alpha, drop): embedded once and broadcast, each row's output is the one it
    gets embedded on its own (beside a row of another step)."""
    torch.manual_seed(0)
    net = MLPDenoiser(6, 32, 2, (8, 8), 8).eval()
    z = torch.randn(5, 1, 6)
    n, a, d = torch.full((5,), 17), torch.full((5,), 0.3), torch.zeros(5, dtype=torch.bool)
    with torch.no_grad():
        shared = net(z, n, a, d)
        mixed = net(torch.cat([z, z[:1]]), torch.cat([n, torch.tensor([3])]), torch.cat([a, a[:1]]),
                    torch.cat([d, d[:1]]))[:5]
    torch.testing.assert_close(shared, mixed, rtol=1e-5, atol=1e-6)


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


def test_paper_config_matches_the_table():
    cfg = trainer.load_config("paper")
    assert (cfg.encoder_input_dim, cfg.encoder_dims, cfg.class_embedding_dims, cfg.time_embedding_dim) == (
        64, (256, 256, 512), (128, 256), 256)
    assert (cfg.diffusion_steps, cfg.batch_size, cfg.epochs, cfg.guidance, cfg.p_uncond) == (1000, 1024, 200,
                                                                                          1.0, 0.1)


def test_bad_trainer_config():
    with pytest.raises(ConfigError, match="known configs: paper, small, unet_small"):
        trainer.load_config("huge")
    with pytest.raises(ConfigError, match="key 'epochs' = 0"):
        trainer.load_config({"epochs": 0})
    with pytest.raises(ConfigError, match="unknown key"):
        trainer.load_config({"epoch": 3})


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory):
    rng = np.random.default_rng(0)
    alphas = np.repeat([0.2, 0.6, 1.0], 300)
    feats = np.c_[alphas[:, None] * np.ones((900, 3)) + 0.05 * rng.normal(size=(900, 3)), rng.normal(size=(900, 3))]
    ckpt = tmp_path_factory.mktemp("ckpt") / "tiny.pt"
    model = trainer.fit(feats, alphas, TINY, alpha_range=(0.1, 1.0), problem="europa_dro",
                        feature_names=list("abcdef"), checkpoint=ckpt, progress=None)
    return model, ckpt, feats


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


def test_trace_holds_the_predicted_z0_at_every_step(tiny_model):
    model, _, _ = tiny_model
    trace = {}
    x = model.sample(0.6, 40, steps=None, seed=0, trace=trace)
    assert sorted(trace) == list(range(1, 51))
    assert all(v.shape == x.shape for v in trace.values())
    # at n = 1 the prediction is (to the clip) the final sample; at n = N it is far from it
    assert np.abs(trace[1] - x).max() < np.abs(trace[50] - x).max()
    ddim = {}
    model.sample(0.6, 40, steps=5, seed=0, trace=ddim)
    assert len(ddim) == 5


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


def test_projection_is_tweedies_denoiser():
    """With the exact eps of data concentrated on a point c, one projection at any small step maps every sample
    onto c; K = 0 leaves the sampler's output unchanged."""
    from trainer.diffusion import Diffusion
    from trainer.schedule import CosineSchedule

    sched = CosineSchedule(100)
    c = torch.tensor([0.3, -0.2, 0.5])

    class PointMass(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.w = torch.nn.Parameter(torch.zeros(1))

        def forward(self, z, n, alpha, drop):
            ab = sched.alpha_bars[n - 1].float()[:, None, None]
            return (z - ab.sqrt() * c) / (1 - ab).sqrt() + 0 * self.w

    diff = Diffusion(PointMass(), sched)
    a = torch.rand(64)
    plain = diff.sample(a, 3, steps=5, generator=torch.Generator().manual_seed(1))
    same = diff.sample(a, 3, steps=5, generator=torch.Generator().manual_seed(1), projection=(10, 0))
    assert torch.equal(plain, same)
    # perturb the sampler's output by hand: the projection pulls it back to c
    z = c + 0.05 * torch.randn(64, 3, generator=torch.Generator().manual_seed(2))
    nn_ = torch.full((64,), 10, dtype=torch.long)
    out = sched.predict_z0(z, nn_, diff._eps(z, 10, [(a, 1.0)], 0.0))
    assert torch.allclose(out, c.expand(64, 3), atol=1e-5)
    projected = diff.sample(a, 3, steps=5, generator=torch.Generator().manual_seed(1), projection=(10, 2))
    assert torch.allclose(projected, c.expand(64, 3), atol=1e-5)


def test_projection_level_beyond_the_schedule_is_refused():
    with pytest.raises(ConfigError, match="projection_level.*at most diffusion_steps"):
        trainer.load_config({"projection_level": 2000})


def test_bfloat16_sampling_runs_the_denoiser_in_bf16_and_returns_float(tiny_model):
    model, _, _ = tiny_model
    fp32 = trainer.Model(model.net, dataclasses.replace(model.config, sample_precision="float32"),
                         model.normalizer, model.alpha_range, model.meta, model.history)
    bf16 = trainer.Model(model.net, dataclasses.replace(model.config, sample_precision="bfloat16"),
                         model.normalizer, model.alpha_range, model.meta, model.history)
    a, b = fp32.sample(0.5, 400, seed=3), bf16.sample(0.5, 400, seed=3)
    span = model.normalizer.upper - model.normalizer.lower
    assert b.dtype == np.float64 and np.all(np.isfinite(b))
    assert not np.array_equal(a, b)                                   # the autocast is on ...
    assert np.abs(a.mean(axis=0) - b.mean(axis=0)).max() < 0.05 * span.max()   # ... and changes little
    with pytest.raises(ConfigError, match="sample_precision.*float16.*float32, bfloat16"):
        trainer.load_config({"sample_precision": "float16"})


@pytest.mark.parametrize("native", [False, True])
def test_auto_precision_is_bfloat16_only_where_the_hardware_has_it(tiny_model, monkeypatch, native):
    model, _, _ = tiny_model
    def at(prec):
        return trainer.Model(model.net, dataclasses.replace(model.config, sample_precision=prec),
                             model.normalizer, model.alpha_range, model.meta, model.history).sample(0.5, 50, seed=3)
    monkeypatch.setattr("trainer.model.native_bfloat16", lambda device: native)
    np.testing.assert_array_equal(at("auto"), at("bfloat16" if native else "float32"))


def test_checkpoint_saved_before_sample_precision_loads_as_float32(tiny_model, tmp_path):
    model, _, _ = tiny_model
    state = model.state()
    for key in ("sample_precision", "sample_temperature", "alpha_interpolation"):
        del state["config"][key]
    path = tmp_path / "v4.pt"
    torch.save(state, path)
    loaded = trainer.load(path).config
    assert (loaded.sample_precision, loaded.sample_temperature, loaded.alpha_interpolation) == ("float32", 1.0, "none")


def test_sample_temperature_scales_the_initial_noise(tiny_model):
    """DDIM with eta = 0 maps z_N to a sample deterministically: a cold start (z_N near 0) gives nearly one
    point for every draw, the full temperature the learned spread."""
    model, _, _ = tiny_model
    def spread(t):
        m = trainer.Model(model.net, dataclasses.replace(model.config, sample_temperature=t, eta=0.0),
                          model.normalizer, model.alpha_range, model.meta, model.history)
        return m.sample(0.5, 300, seed=4, projection=(0, 0)).std(axis=0).max()
    assert spread(0.01) < 0.1 * spread(1.0)
    with pytest.raises(ConfigError, match="sample_temperature"):
        trainer.load_config({"sample_temperature": 0})


def test_condition_mix_interpolates_between_the_bracketing_training_levels(tiny_model):
    model, _, _ = tiny_model                        # trained at 0.2, 0.6, 1.0; alpha_range (0.1, 1.0)
    def mix(alpha, how="linear"):
        return trainer.Model(model.net, dataclasses.replace(model.config, alpha_interpolation=how),
                             model.normalizer, model.alpha_range, model.meta, model.history).condition_mix(alpha)
    unit = model.alpha_unit
    np.testing.assert_allclose(mix(0.5), [(unit(0.2), 0.25), (unit(0.6), 0.75)])
    np.testing.assert_allclose(mix(0.8), [(unit(0.6), 0.5), (unit(1.0), 0.5)])
    for alpha in (0.6, 0.1, 0.15):                  # a training level, outside the levels: alpha itself
        np.testing.assert_allclose(mix(alpha), [(unit(alpha), 1.0)])
    np.testing.assert_allclose(mix(0.5, "none"), [(unit(0.5), 1.0)])
    with pytest.raises(ValueError, match="alpha_interpolation 'cubic'"):
        mix(0.5, "cubic")
    with pytest.raises(ConfigError, match="alpha_interpolation"):
        trainer.load_config({"alpha_interpolation": "cubic"})


@pytest.mark.parametrize("guidance", [0.0, 1.0, -0.5, -1.0])
def test_sampling_with_a_condition_mix_uses_the_mixed_noise_prediction(guidance):
    """Data on a point c(alpha) = alpha v (the exact eps; dropped condition: the point 0): DDIM with the mix
    [(0.2, 1/2), (0.6, 1/2)] lands on c(0.4) whatever alpha it is given, and guidance w scales the mixed
    conditional prediction against the unconditional one ((w + 1) c(0.4) - w 0); w = -1 is the unconditional
    model alone, which never asks for the conditional prediction."""
    from trainer.diffusion import Diffusion
    from trainer.schedule import CosineSchedule

    sched = CosineSchedule(100)
    v = torch.tensor([0.5, -0.25, 1.0])

    class Line(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.w = torch.nn.Parameter(torch.zeros(1))
            self.conditional_calls = 0

        def forward(self, z, n, alpha, drop):
            self.conditional_calls += int((~drop).any())
            ab = sched.alpha_bars[n - 1].float()[:, None, None]
            c = torch.where(drop[:, None], 0.0, alpha[:, None]) * v
            return (z - ab.sqrt() * c[:, None, :]) / (1 - ab).sqrt() + 0 * self.w

    diff = Diffusion(Line(), sched)
    out = diff.sample(torch.full((32,), 0.9), 3, steps=10, guidance=guidance, clip=False, clip_denoised=False,
                      generator=torch.Generator().manual_seed(0), mix=[(0.2, 0.5), (0.6, 0.5)])
    assert torch.allclose(out, (guidance + 1) * 0.4 * v.expand(32, 3), atol=1e-4)
    assert (diff.net.conditional_calls == 0) == (guidance == -1)
    plain = diff.sample(torch.full((32,), 0.9), 3, steps=10, clip=False, clip_denoised=False,
                        generator=torch.Generator().manual_seed(0))
    assert torch.allclose(plain, 0.9 * v.expand(32, 3), atol=1e-4)


def test_apart_keeps_samples_no_closer_than_the_separation_to_earlier_ones(tiny_model):
    """A cold start crowds DDIM's samples (see the temperature test): Model.apart keeps the first of each crowd,
    in order, none of the kept closer than the separation to another (in the normaliser's unit box, inf-norm) or
    to a row of `earlier`; with costate names it measures over the costates alone, where solutions count as
    duplicates."""
    model, _, _ = tiny_model
    cold = trainer.Model(model.net, dataclasses.replace(model.config, sample_temperature=0.05, eta=0.0),
                         model.normalizer, model.alpha_range, model.meta, model.history)
    span = model.normalizer.upper - model.normalizer.lower

    def closest(x, cols=slice(None)):
        z = (x / span)[:, cols]
        return min(np.max(np.abs(z[i] - z[j])) for i in range(len(z)) for j in range(i))
    crowded = cold.sample(0.5, 200, seed=3, projection=(0, 0))
    keep = cold.apart(crowded, 5e-3)
    assert closest(crowded) < 5e-3 <= closest(crowded[keep]) and keep[0] and 1 < keep.sum() < 200
    # every dropped sample lies within the separation of a kept one before it
    z = crowded / span
    for i in np.flatnonzero(~keep):
        assert np.min(np.max(np.abs(z[:i][keep[:i]] - z[i]), axis=1)) <= 5e-3
    later = cold.sample(0.5, 100, seed=4, projection=(0, 0))
    apart_later = later[cold.apart(later, 5e-3, earlier=crowded[keep])]
    assert closest(np.concatenate([crowded[keep], apart_later])) >= 5e-3
    assert len(apart_later) < cold.apart(later, 5e-3).sum()
    named = trainer.Model(cold.net, cold.config, cold.normalizer, cold.alpha_range,
                          {**model.meta, "features": ["tau_s", "tau_f", "lr1", "lr2", "lv1", "lv2"]}, model.history)
    on_costates = named.apart(crowded, 5e-3)
    assert closest(crowded[on_costates], slice(2, None)) >= 5e-3 and on_costates.sum() <= keep.sum()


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
