"""The trainer's configuration: `TrainConfig` (model, schedule, optimiser, sampling and runtime settings) read from
configs/trainer/<name>.yaml, a path, or a mapping of overrides on `small`, validated with file, key, value and
range."""
from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

from core.config import ConfigError, Section, read_yaml

from . import GUIDANCE_RANGE, INTERPOLATIONS


CONFIG_DIR = Path(__file__).resolve().parents[1] / "configs" / "trainer"

ARCHS = ("unet", "mlp")

LR_SCHEDULES = ("constant", "cosine")

PRECISIONS = ("float32", "bfloat16", "auto")


@dataclass(frozen=True)
class TrainConfig:
    arch: str                       # unet: the paper's 1-D U-Net; mlp: trainer/mlp.py
    mlp_width: int
    mlp_depth: int
    encoder_input_dim: int
    encoder_dims: tuple
    class_embedding_dims: tuple
    time_embedding_dim: int
    diffusion_steps: int
    batch_size: int
    epochs: int
    min_steps: int
    learning_rate: float
    lr_schedule: str                # constant, or cosine decay to 5 % over all optimiser steps
    weight_decay: float
    ema_decay: float
    p_uncond: float
    noise_level_power: float        # training steps n drawn as ceil(N u^power); 1: uniform (the paper)
    guidance: float
    sample_steps: int | None
    eta: float
    projection_level: int           # n_c of the Tweedie projections after sampling (Diffusion.sample)
    projection_steps: int           # K of them; 0: none
    normalization_percentile: float
    normalization_margin: float
    validation_fraction: float
    checkpoint_every: int
    seed: int
    device: str
    threads: int
    # Last, with a default, so that version-4 checkpoints (saved before it existed) load as float32.
    sample_precision: str = "float32"   # bfloat16: the denoiser under torch.autocast while sampling; auto:
                                        # bfloat16 where native_bfloat16, else float32
    sample_temperature: float = 1.0     # sd of the initial noise z_N (DDIM, eta 0: < 1 draws nearer the modes)
    checkpoint_min_s: float = 0.0       # seconds at least between two resumable checkpoints (but the last)
    alpha_interpolation: str = "none"   # linear: between two training levels, the conditional noise prediction is
                                        # interpolated between theirs (Model.condition_mix)
    balance_feature: str | None = None  # rows drawn with balance_weights over this feature's bins per level ...
    balance_power: float = 0.0          # ... weight count^-power (0: uniform, the paper) ...
    balance_bins: int = 10              # ... in this many equal-width bins of the level's range
    dv_rank_condition: bool = False     # condition on each row's dv rank (dv_ranks) beside alpha ...
    sample_dv_rank: float = 1.0         # ... and sample at ranks uniform in [0, this] (1: the data's own spread)
    thread_probe_every: int = 0         # epochs between ThreadTuner's probes of fewer threads (0: never)
    normalization_fence: float = 0.0    # > 0: the bounds no farther than this many 1-99 % spans beyond the 1st
                                        # and 99th percentiles (Normalizer.fit)


def _parse(sec: Section) -> TrainConfig:
    def dims(key, n):
        v = sec.raw(key)
        if not isinstance(v, list) or len(v) != n or not all(isinstance(x, int) and x > 0 for x in v):
            raise sec.fail(key, v, f"must be a list of {n} positive integers")
        return tuple(v)

    steps = sec.raw("sample_steps")
    if steps is not None:
        steps = sec.integer("sample_steps", 1, 100_000)
    unknown = set(sec.data) - {f.name for f in fields(TrainConfig)}
    if unknown:
        raise ConfigError(f"{sec.source}: unknown key(s): {', '.join(sorted(unknown))}")
    cfg = TrainConfig(
        arch=sec.string("arch", ARCHS), mlp_width=sec.integer("mlp_width", 1, 65_536),
        mlp_depth=sec.integer("mlp_depth", 1, 256),
        encoder_input_dim=sec.integer("encoder_input_dim", 1, 4096), encoder_dims=dims("encoder_dims", 3),
        class_embedding_dims=dims("class_embedding_dims", 2), time_embedding_dim=sec.integer("time_embedding_dim", 2),
        diffusion_steps=sec.integer("diffusion_steps", 2, 100_000), batch_size=sec.integer("batch_size", 1),
        epochs=sec.integer("epochs", 1), min_steps=sec.integer("min_steps", 0),
        learning_rate=sec.number("learning_rate", 0, 1, lo_open=True),
        lr_schedule=sec.string("lr_schedule", LR_SCHEDULES),
        weight_decay=sec.number("weight_decay", 0, 1), ema_decay=sec.number("ema_decay", 0, 0.99999),
        p_uncond=sec.number("p_uncond", 0, 1), noise_level_power=sec.number("noise_level_power", 0.1, 10),
        guidance=sec.number("guidance", *GUIDANCE_RANGE), sample_steps=steps,
        eta=sec.number("eta", 0, 1), projection_level=sec.integer("projection_level", 1, 100_000),
        projection_steps=sec.integer("projection_steps", 0, 1000),
        normalization_percentile=sec.number("normalization_percentile", 0, 10),
        normalization_margin=sec.number("normalization_margin", 0, 1),
        validation_fraction=sec.number("validation_fraction", 0, 0.5),
        checkpoint_every=sec.integer("checkpoint_every", 1), seed=sec.integer("seed", 0),
        device=sec.string("device", ("auto", "cpu", "cuda")), threads=sec.integer("threads", 0, 1024),
        sample_precision=sec.string("sample_precision", PRECISIONS),
        sample_temperature=sec.number("sample_temperature", 0, 2, lo_open=True),
        checkpoint_min_s=sec.number("checkpoint_min_s", 0, 86_400),
        alpha_interpolation=sec.string("alpha_interpolation", INTERPOLATIONS),
        balance_feature=_optional_name(sec, "balance_feature"),
        balance_power=sec.number("balance_power", 0, 4, default=0.0),
        balance_bins=sec.integer("balance_bins", 1, 10_000, default=10),
        dv_rank_condition=sec.boolean("dv_rank_condition", default=False),
        sample_dv_rank=sec.number("sample_dv_rank", 0, 1, default=1.0),
        normalization_fence=sec.number("normalization_fence", 0, 100, default=0.0),
        thread_probe_every=_probe_every(sec))
    if cfg.projection_level > cfg.diffusion_steps:
        raise sec.fail("projection_level", cfg.projection_level,
                       f"must be at most diffusion_steps = {cfg.diffusion_steps}")
    return cfg


def _probe_every(sec: Section) -> int:
    v = sec.integer("thread_probe_every", 0, 10**9, default=0)
    if 0 < v < 10:                      # a probe window is 3 epochs per candidate: up to 9 on a many-core node
        raise sec.fail("thread_probe_every", v, "must be 0 (never probe) or at least 10 epochs")
    return v


def _optional_name(sec: Section, key: str) -> str | None:
    v = sec.raw(key, None)
    if v is not None and not (isinstance(v, str) and v):
        raise sec.fail(key, v, "must be a feature name or null")
    return v


def load_config(config: str | dict | TrainConfig) -> TrainConfig:
    """A config name (configs/trainer/<name>.yaml), a path, a TrainConfig, or a mapping of overrides on small."""
    if isinstance(config, TrainConfig):
        return config
    if isinstance(config, dict):
        base = read_yaml(CONFIG_DIR / "small.yaml")
        return _parse(Section({**base.data, **config}, "config overrides on small"))
    path = Path(config) if str(config).endswith((".yaml", ".yml")) else CONFIG_DIR / f"{config}.yaml"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in CONFIG_DIR.glob("*.yaml")))
        raise ConfigError(f"unknown trainer config '{config}'; known configs: {known}")
    return _parse(read_yaml(path))
