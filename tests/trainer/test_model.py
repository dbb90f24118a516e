"""Model: sampling (DDIM, the trace, Tweedie projections, precision, temperature), the condition mix between
training levels, and the separation of samples."""
import dataclasses

import numpy as np
import pytest
import torch

import trainer
from core.config import ConfigError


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
