"""Training and the stable API: fit(features, alphas, config) -> Model; Model.sample / save; load(path).

Features are an (n, L) array in original units, normalised to [-1, 1] by robust per-feature bounds stored with
the model; alpha is normalised by alpha_range (else the training alphas' min/max). AdamW, optional EMA weights,
a seeded 9:1 train/validation split, the validation loss per epoch (with its 50-epoch moving average) kept in
the checkpoint, resumable checkpoints."""
from __future__ import annotations

import copy
import functools
import math
import os
import sys
import time
from dataclasses import MISSING, asdict, dataclass, fields
from pathlib import Path

import numpy as np
import torch

from core.config import ConfigError, Section, read_yaml
from core.metrics import distinct_mask, novel_mask
from core.problem import COSTATE_FEATURES
from core.progress import report

from . import GUIDANCE_RANGE, INTERPOLATIONS
from .diffusion import Diffusion
from .history import write_history
from .mlp import MLPDenoiser
from .schedule import CosineSchedule
from .unet1d import UNet1D

CONFIG_DIR = Path(__file__).resolve().parents[1] / "configs" / "trainer"
CHECKPOINT_VERSION = 4              # 4: noise_level_power and the sampling projection in the config
ARCHS = ("unet", "mlp")
LR_SCHEDULES = ("constant", "cosine")
PRECISIONS = ("float32", "bfloat16", "auto")
HISTORY_EVERY_S = 1.0               # the live history (progress, dashboard) is rewritten at most this often: with
                                    # 240 rows an epoch is one step, and its JSON grows with every epoch


def native_bfloat16(device: torch.device) -> bool:
    """Whether bfloat16 matrix products run in hardware here: a CUDA device that supports them, or a CPU with
    AMX or AVX-512 BF16 units (Linux flags). Elsewhere autocast emulates them: 2.4x slower than float32 on an
    AVX-512 Xeon without them, against 2.8x faster with AMX."""
    if device.type == "cuda":
        return torch.cuda.is_bf16_supported()
    return _cpu_has_bf16_units()


@functools.cache
def _cpu_has_bf16_units() -> bool:
    try:
        with open("/proc/cpuinfo") as fh:
            flags = next((line for line in fh if line.startswith("flags")), "").split()
    except OSError:
        return False
    return "amx_bf16" in flags or "avx512_bf16" in flags


def _is_url(location) -> bool:
    return "://" in str(location) and not str(location).startswith("file://")


def write_checkpoint(state: dict, location: str | Path) -> str:
    """torch.save state to a local path (through a temporary file, so a crash never leaves half a checkpoint)
    or to any fsspec URL (s3://, gs://, memory://: one whole-object write); its history beside it as JSON."""
    if _is_url(location):
        import fsspec
        with fsspec.open(str(location), "wb") as f:
            torch.save(state, f)
    else:
        path = Path(str(location).removeprefix("file://"))
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(path.suffix + ".tmp")
        torch.save(state, tmp)
        tmp.replace(path)
        location = str(path)
    done = len(state["history"]["val_loss"])
    write_history(location, state["history"], state["meta"], state["config"], done,
                  state.get("train", {}).get("epochs", done))
    return str(location)


def read_checkpoint(location: str | Path):
    """The saved object at a local path or fsspec URL, or None if there is none."""
    import io

    import fsspec
    fs, path = fsspec.core.url_to_fs(str(location))
    if not fs.isfile(path):
        return None
    with fs.open(path, "rb") as f:
        return torch.load(io.BytesIO(f.read()), map_location="cpu", weights_only=False)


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
        normalization_fence=sec.number("normalization_fence", 0, 100, default=0.0))
    if cfg.projection_level > cfg.diffusion_steps:
        raise sec.fail("projection_level", cfg.projection_level,
                       f"must be at most diffusion_steps = {cfg.diffusion_steps}")
    return cfg


def _optional_name(sec: Section, key: str) -> str | None:
    v = sec.raw(key, None)
    if v is not None and not (isinstance(v, str) and v):
        raise sec.fail(key, v, "must be a feature name or null")
    return v


def level_bins(values: np.ndarray, alphas: np.ndarray, bins: int):
    """Per level: (its row indices, each row's bin among `bins` equal-width bins of the level's range of values)."""
    for level in np.unique(alphas):
        on = np.flatnonzero(alphas == level)
        v = values[on]
        lo, hi = v.min(), v.max()
        yield on, (np.minimum(((v - lo) / (hi - lo) * bins).astype(int), bins - 1) if hi > lo
                   else np.zeros(len(v), int))


def balance_weights(values: np.ndarray, alphas: np.ndarray, bins: int, power: float) -> np.ndarray:
    """Per-row draw weights that flatten each level's distribution of one feature: within a level, rows fall in
    `bins` equal-width bins of that level's range and weigh count^-power (0: all 1), scaled so that every level
    keeps its number of rows as its total weight. Why: one family can dominate a level (Europa's direct
    transfers, tau_s ~ 40 / alpha, are 75-80 % of the loop's rows), and a model trained on that spends most of its
    samples there, where at an unseen level they rarely convert."""
    w = np.ones(len(values))
    if power == 0:
        return w
    for on, b in level_bins(values, alphas, bins):
        counts = np.bincount(b, minlength=bins)
        wl = counts[b].astype(float) ** -power
        w[on] = wl * len(on) / wl.sum()
    return w


def dv_ranks(tau_s: np.ndarray, dv: np.ndarray, alphas: np.ndarray, bins: int) -> np.ndarray:
    """Each row's rank of dv among the rows of its level in its bin of tau_s (`bins` equal-width bins of the
    level's range), as (rank + 1/2) / count in (0, 1): 0 the bin's cheapest. Why a condition on it: the front a
    designer flies is each flight time's cheapest transfers, a few rows per bin that a model of the whole
    distribution rarely draws at an unseen level; conditioned on the rank, sampling at low ranks asks for them,
    and ranks uniform in [0, 1] give back the data's own distribution (the rank is uniform in every bin)."""
    q = np.zeros(len(dv))
    for on, b in level_bins(tau_s, alphas, bins):
        for k in np.unique(b):
            members = on[b == k]
            order = np.argsort(dv[members], kind="stable")
            q[members[order]] = (np.arange(len(members)) + 0.5) / len(members)
    return q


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


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError("device 'cuda' requested but no CUDA device is available")
    return torch.device(name)


@dataclass
class Normalizer:
    lower: np.ndarray
    upper: np.ndarray

    @classmethod
    def fit(cls, x: np.ndarray, percentile: float, margin: float, fence: float = 0.0) -> Normalizer:
        """Per-feature bounds at the percentile and 100 - percentile, widened by margin of their span; fence > 0:
        first cut to no farther than fence times the 1-99 % span S beyond the 1st and 99th percentiles. Why the
        fence: with a few hundred rows the 0.1 percentile is the minimum, and one row far out sets the box
        (Europa's round 0 with six carried solutions: spans 7-42x wider, the seed rows in a tenth of the box). The
        demo's training rows lie within 0.18 S of those percentiles, the far carries 6-26 S. Not interquartile
        ranges: a family holding three quarters of a feature (a balanced test's rows, Europa's direct transfers)
        makes the IQR that family's own width and fences the others out."""
        lo, hi = np.percentile(x, percentile, axis=0), np.percentile(x, 100 - percentile, axis=0)
        if fence > 0:
            p1, p99 = np.percentile(x, [1, 99], axis=0)
            lo, hi = np.maximum(lo, p1 - fence * (p99 - p1)), np.minimum(hi, p99 + fence * (p99 - p1))
        span = np.where(hi > lo, hi - lo, 1.0)
        return cls(lo - margin * span, hi + margin * span)

    def inside(self, x: np.ndarray) -> np.ndarray:
        return np.all((x >= self.lower) & (x <= self.upper), axis=1)

    def to_unit(self, x: np.ndarray) -> np.ndarray:
        return 2 * (x - self.lower) / (self.upper - self.lower) - 1

    def from_unit(self, z: np.ndarray) -> np.ndarray:
        return self.lower + (z + 1) / 2 * (self.upper - self.lower)


def _net(cfg: TrainConfig, length: int) -> torch.nn.Module:
    conditions = 2 if cfg.dv_rank_condition else 1
    if cfg.arch == "mlp":
        return MLPDenoiser(length, cfg.mlp_width, cfg.mlp_depth, cfg.class_embedding_dims, cfg.time_embedding_dim,
                           conditions)
    return UNet1D(length, 1, cfg.encoder_input_dim, cfg.encoder_dims, cfg.class_embedding_dims,
                  cfg.time_embedding_dim, conditions)


class Model:
    """A trained conditional diffusion model with its normalisation, alpha range and identity."""

    def __init__(self, net: torch.nn.Module, cfg: TrainConfig, normalizer: Normalizer, alpha_range: tuple[float, float],
                 meta: dict, history: dict):
        self.net, self.config, self.normalizer = net, cfg, normalizer
        self.alpha_range, self.meta, self.history = alpha_range, meta, history
        self.diffusion = Diffusion(net, CosineSchedule(cfg.diffusion_steps), cfg.p_uncond)

    @property
    def length(self) -> int:
        return len(self.normalizer.lower)

    def alpha_unit(self, alpha) -> np.ndarray:
        lo, hi = self.alpha_range
        return (np.asarray(alpha, dtype=float) - lo) / (hi - lo if hi > lo else 1.0)

    def condition_mix(self, alpha: float, interpolation: str | None = None) -> list[tuple[float, float]]:
        """The conditions [(alpha_i, c_i)] (normalised) whose noise predictions, weighted by c_i, make the model's at
        alpha. With alpha_interpolation linear and alpha strictly between two training levels, those two levels
        by linear interpolation: a feasible set about 1e-3 of the ranges thick moves with alpha, and the denoiser
        near it is close to a projection onto it, which interpolates between neighbouring levels where the
        network's own dependence on an unseen alpha does not (Europa, the level 0.8 held out of training: 10.7 ->
        16.2 % feasible at w 0; the unseen 0.9 at w 1: 13.9 -> 21.3 %; docs/notes.md "Between training levels:
        measured", where GTO's wide 0.6-1.0 gap goes the other way). Else alpha itself. interpolation: none or linear instead of
        the config's."""
        how = interpolation or self.config.alpha_interpolation
        if how not in INTERPOLATIONS:
            raise ValueError(f"alpha_interpolation {how!r}: allowed values: {', '.join(INTERPOLATIONS)}")
        levels = np.asarray(self.meta.get("levels") or [], dtype=float)
        below, above = levels[levels < alpha - 1e-9], levels[levels > alpha + 1e-9]
        on_level = np.isclose(levels, alpha, rtol=0, atol=1e-9).any()
        if how == "none" or on_level or not len(below) or not len(above):
            return [(float(self.alpha_unit(alpha)), 1.0)]
        lo, hi = below.max(), above.min()
        c = (alpha - lo) / (hi - lo)
        return [(float(self.alpha_unit(lo)), float(1 - c)), (float(self.alpha_unit(hi)), float(c))]

    def projection(self, steps: int | None = None) -> tuple[int, int]:
        """The Tweedie projections (n_c, K) of sample(): `steps` K (None: the config's) at the config's level."""
        return self.config.projection_level, self.config.projection_steps if steps is None else steps

    def sample(self, alpha: float, n: int, steps: int | None = ..., guidance: float | None = None,
               seed: int | None = None, eta: float | None = None, unconditional: bool = False,
               batch: int = 4096, trace: dict | None = None, projection: tuple[int, int] | None = None,
               progress=None, interpolation: str | None = None, dv_rank: float | None = None) -> np.ndarray:
        """n samples (n, L) in original units for thrust level alpha; steps: DDIM steps (None: DDPM, all N;
        default: the config's), guidance w (default: the config's); trace: a dict that receives the predicted
        z0 at every diffusion step n, in original units (n <= batch); projection (n_c, K): Tweedie projections
        after the last step (default: the config's projection_level, projection_steps; (0, 0): none);
        progress: a stream for one progress update per batch; interpolation: alpha_interpolation instead of the
        config's (condition_mix); dv_rank: a model conditioned on the dv rank draws each sample's rank uniform
        in [0, dv_rank] (default: the config's sample_dv_rank). The n samples are drawn in batches of `batch`,
        whose activations stay in the CPU's cache (4096: 1.6x faster than 50,000 at once on this machine)."""
        steps = self.config.sample_steps if steps is ... else steps
        if projection is None:
            projection = self.projection()
        guidance = self.config.guidance if guidance is None else guidance
        eta = self.config.eta if eta is None else eta
        if dv_rank is not None and not self.config.dv_rank_condition:
            raise ValueError("dv_rank: this model is not conditioned on the dv rank (dv_rank_condition false)")
        if dv_rank is not None and not 0 <= dv_rank <= 1:
            raise ValueError(f"dv_rank {dv_rank}: allowed range [0, 1]")
        top = self.config.sample_dv_rank if dv_rank is None else dv_rank
        gen = torch.Generator().manual_seed(int(seed if seed is not None else torch.seed() % 2**63))
        self.net.eval()
        device = next(self.net.parameters()).device
        bf16 = self.config.sample_precision == "bfloat16" or (self.config.sample_precision == "auto"
                                                              and native_bfloat16(device))

        def one_batch(b: int, traced: dict | None) -> np.ndarray:
            """b samples in the normaliser's unit box; traced: receives the predicted z0 per step."""
            a = torch.full((b,), float(self.alpha_unit(alpha)), dtype=torch.float32)
            ranks = top * torch.rand((b, 1), generator=gen) if self.config.dv_rank_condition else None
            steps_z0: dict | None = {} if traced is not None else None
            with torch.autocast(device.type, dtype=torch.bfloat16, enabled=bf16):
                z = self.diffusion.sample(a, self.length, steps, guidance, eta, gen, unconditional, trace=steps_z0,
                                          projection=projection, temperature=self.config.sample_temperature,
                                          mix=self.condition_mix(alpha, interpolation), extra=ranks).float()
            if traced is not None:
                traced.update({k: self.normalizer.from_unit(v.double().numpy()) for k, v in steps_z0.items()})
            return z.cpu().double().numpy()

        def draw(k: int, traced: dict | None) -> np.ndarray:
            out = []
            for start in range(0, k, batch):
                out.append(one_batch(min(batch, k - start), traced if start == 0 else None))
                report(progress, "sample", start + len(out[-1]), k, f"samples {start + len(out[-1])}/{k}",
                       " samples")
            return np.concatenate(out) if out else np.zeros((0, self.length))

        return self.normalizer.from_unit(draw(n, trace))

    def apart(self, x: np.ndarray, separation: float, earlier: np.ndarray | None = None) -> np.ndarray:
        """Mask of the samples x (n, L; original units) to keep so that none lies within `separation` of the
        normaliser's span (inf-norm over the costate features, the space where solutions count as duplicates;
        all features where the model's names are unknown) of a kept one before it or of a row of `earlier`
        (samples drawn before). Why: the model's samples crowd (Europa's balanced model at 0.75: 4,441 of 8,000
        feasible, 2,006 distinct; GTO at 0.8: 544 of 1,500 apart at 1e-3), and starts that close end on one
        solution, so a crowded sample costs a screening (and a solve) for a duplicate."""
        names = self.meta.get("features") or []
        cols = [j for j, f in enumerate(names) if f in COSTATE_FEATURES] or list(range(x.shape[1]))
        radius = 2 * separation                                    # the unit box spans 2
        z = self.normalizer.to_unit(np.asarray(x, dtype=float))[:, cols]
        ones = np.ones(len(cols))
        clear = np.ones(len(z), dtype=bool) if earlier is None else novel_mask(
            z, self.normalizer.to_unit(np.asarray(earlier, dtype=float))[:, cols], ones, radius)
        keep = np.zeros(len(z), dtype=bool)
        keep[clear] = distinct_mask(z[clear], ones, radius)
        return keep

    def state(self) -> dict:
        return {"version": CHECKPOINT_VERSION, "weights": self.net.state_dict(), "config": asdict(self.config),
                "normalizer": {"lower": self.normalizer.lower.tolist(), "upper": self.normalizer.upper.tolist()},
                "alpha_range": list(self.alpha_range), "meta": self.meta, "history": self.history}

    def save(self, location: str | Path) -> str:
        """Write the checkpoint to a local path or fsspec URL; returns where it went."""
        return write_checkpoint(self.state(), location)


def load(path: str | Path, problem: str | None = None, features: list[str] | None = None,
         device: str = "auto") -> Model:
    """Load a checkpoint (local path or fsspec URL); with problem/features given, refuse one made for another
    problem or feature layout."""
    try:
        state = read_checkpoint(path)
    except Exception as exc:                        # noqa: BLE001 - any unreadable file is not a checkpoint
        raise ConfigError(f"{path}: not a lowthrust checkpoint ({type(exc).__name__}: {exc})") from None
    if state is None:
        raise ConfigError(f"{path}: no such checkpoint")
    if not isinstance(state, dict) or state.get("version") != CHECKPOINT_VERSION:
        raise ConfigError(f"{path}: not a lowthrust checkpoint of version {CHECKPOINT_VERSION}")
    meta = state["meta"]
    if problem is not None and meta.get("problem") != problem:
        raise ConfigError(f"{path}: checkpoint is for problem {meta.get('problem')!r}, not {problem!r}")
    if features is not None and list(meta.get("features") or []) != list(features):
        raise ConfigError(f"{path}: checkpoint features {meta.get('features')} do not match {list(features)}")
    missing = {f.name for f in fields(TrainConfig) if f.default is MISSING} - set(state["config"])
    if missing:
        raise ConfigError(f"{path}: checkpoint config lacks {', '.join(sorted(missing))} (written by older code; "
                          f"retrain it)")
    cfg = TrainConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in state["config"].items()})
    norm = Normalizer(np.array(state["normalizer"]["lower"]), np.array(state["normalizer"]["upper"]))
    net = _net(cfg, len(norm.lower))
    net.load_state_dict(state["weights"])
    net.to(pick_device(device))
    return Model(net, cfg, norm, tuple(state["alpha_range"]), meta, state["history"])


def _warm_weights(location: str | Path, net: torch.nn.Module, ema: torch.nn.Module | None) -> None:
    """Load a checkpoint's (EMA) weights into net and ema; ConfigError if it is missing or another architecture."""
    state = read_checkpoint(location)
    if state is None:
        raise ConfigError(f"{location}: no such checkpoint to warm-start from")
    for target in (net, ema):
        if target is None:
            continue
        try:
            target.load_state_dict(state["weights"])
        except RuntimeError as exc:
            raise ConfigError(f"{location}: cannot warm-start from it, another architecture "
                              f"({str(exc).splitlines()[0]})") from None


def cpu_threads(requested: int = 0) -> int:
    """torch's intra-op threads: `requested`, or with 0 the CPUs this process was given: in a Ray actor its num_cpus
    (Ray exports it as OMP_NUM_THREADS), else the process's CPU affinity."""
    if requested:
        return requested
    given = os.environ.get("OMP_NUM_THREADS", "")
    return int(given) if given.isdigit() and int(given) > 0 else len(os.sched_getaffinity(0))


def fit(features: np.ndarray, alphas: np.ndarray, config="small", alpha_range=None, problem: str | None = None,
        feature_names: list[str] | None = None, checkpoint: str | Path | None = None, resume: bool = False,
        progress=sys.stderr, epochs: int | None = None, warm_start: tuple[str | Path, int] | None = None,
        dv: np.ndarray | None = None) -> Model:
    """Train on features (n, L) in original units at conditions alphas (n,); dv (n,): the rows' cost, needed by
    a config with dv_rank_condition (ranked within tau_s bins: feature_names must hold tau_s). warm_start
    (checkpoint, steps): start from that checkpoint's weights (same architecture) and train `steps` optimiser
    steps at least instead of min_steps (a retrain on a grown set); the normaliser is refitted to the new features
    either way."""
    cfg = load_config(config)
    features = np.asarray(features, dtype=float)
    alphas = np.asarray(alphas, dtype=float)
    if features.ndim != 2 or len(features) != len(alphas) or len(features) < 10:
        raise ValueError(f"features must be (n, L) with n = len(alphas) >= 10, got {features.shape}, "
                         f"{alphas.shape}")
    if not np.all(np.isfinite(features)) or not np.all(np.isfinite(alphas)):
        raise ValueError("features and alphas must be finite")
    if cfg.dv_rank_condition and (dv is None or len(dv) != len(features) or "tau_s" not in (feature_names or [])):
        raise ValueError("dv_rank_condition needs dv (n,) beside the features and a tau_s feature to rank within")
    torch.set_num_threads(cpu_threads(cfg.threads))
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    device = pick_device(cfg.device)
    norm = Normalizer.fit(features, cfg.normalization_percentile, cfg.normalization_margin, cfg.normalization_fence)
    keep = norm.inside(features)
    alpha_range = tuple(alpha_range) if alpha_range is not None else (float(alphas.min()), float(alphas.max()))
    meta = {"problem": problem, "features": feature_names, "dropped_outliers": int((~keep).sum()),
            "samples": len(features), "levels": sorted(set(np.round(alphas, 9).tolist()))}
    balanced = cfg.balance_power > 0 and cfg.balance_feature in (feature_names or [])
    meta["balanced_on"] = cfg.balance_feature if balanced else None
    z = torch.tensor(norm.to_unit(features[keep]), dtype=torch.float32)
    a = torch.tensor((alphas[keep] - alpha_range[0]) / (alpha_range[1] - alpha_range[0]
                     if alpha_range[1] > alpha_range[0] else 1.0), dtype=torch.float32)
    if cfg.dv_rank_condition:
        tau = features[keep][:, feature_names.index("tau_s")]
        q = dv_ranks(tau, np.asarray(dv, dtype=float)[keep], alphas[keep], cfg.balance_bins)
        a = torch.stack([a, torch.tensor(q, dtype=torch.float32)], dim=1)
    perm = rng.permutation(len(z))
    n_val = max(1, round(cfg.validation_fraction * len(z)))
    val, tr = perm[:n_val], perm[n_val:]
    net = _net(cfg, features.shape[1]).to(device)
    ema = copy.deepcopy(net) if cfg.ema_decay > 0 else None
    # fused: one kernel for all parameters instead of ~a dozen small ops per tensor (a 2-thread CPU step of
    # `small`: 52 -> 31 ms; the per-tensor loop was a third of it)
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.learning_rate, weight_decay=cfg.weight_decay, fused=True)
    history = {"train_loss": [], "val_loss": [], "val_loss_ma50": [], "epoch_s": []}
    start = 0
    state = read_checkpoint(checkpoint) if resume and checkpoint else None
    min_steps = cfg.min_steps
    if warm_start is not None:
        min_steps = warm_start[1]
        meta["warm_start"] = {"from": str(warm_start[0]), "steps": int(min_steps)}
        if state is None:                        # a resumed warm start has its weights in its own checkpoint
            _warm_weights(warm_start[0], net, ema)
    if state is not None:
        net.load_state_dict(state["train"]["net"])
        opt.load_state_dict(state["train"]["opt"])
        if ema is not None:
            ema.load_state_dict(state["weights"])
        history, start = state["history"], state["train"]["epoch"]
        torch.set_rng_state(state["train"]["torch_rng"])
    diffusion = Diffusion(net, CosineSchedule(cfg.diffusion_steps), cfg.p_uncond)
    zt, at = z[tr].to(device), a[tr].to(device)
    draw_weights = None
    if balanced:            # on the training rows (the validation rows keep the data's own distribution)
        col = feature_names.index(cfg.balance_feature)
        draw_weights = torch.tensor(balance_weights(features[keep][tr, col], alphas[keep][tr], cfg.balance_bins,
                                                    cfg.balance_power))
    zv, av = z[val].to(device), a[val].to(device)
    net_params = list(net.parameters())
    ema_params = list(ema.parameters()) if ema is not None else []
    # a small training set gets more epochs, so that it still sees min_steps optimiser steps
    per_epoch = math.ceil(len(zt) / cfg.batch_size)
    total = epochs or max(1 if warm_start else cfg.epochs, math.ceil(min_steps / per_epoch))
    steps_total = total * per_epoch
    if cfg.lr_schedule == "cosine":
        sched = torch.optim.lr_scheduler.LambdaLR(
            opt, lambda k: 0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * min(k, steps_total) / steps_total)))
    else:
        sched = None
    if state is not None and sched is not None:
        sched.load_state_dict(state["train"]["sched"])
    saved_at = shown_at = time.perf_counter()
    for epoch in range(start, total):
        t0 = time.perf_counter()
        net.train()
        order = (torch.randperm(len(zt), device="cpu") if draw_weights is None
                 else torch.multinomial(draw_weights, len(zt), replacement=True)).to(device)
        losses = []
        for i in range(0, len(zt), cfg.batch_size):
            idx = order[i:i + cfg.batch_size]
            loss = diffusion.loss(zt[idx], at[idx], power=cfg.noise_level_power)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            if sched is not None:
                sched.step()
            losses.append(loss.item())
            if ema is not None:
                with torch.no_grad():
                    torch._foreach_lerp_(ema_params, net_params, 1 - cfg.ema_decay)
        eval_net = ema if ema is not None else net
        eval_net.eval()
        with torch.no_grad():                    # fixed noise: comparable from epoch to epoch
            vl = Diffusion(eval_net, diffusion.schedule, cfg.p_uncond).loss(
                zv, av, torch.Generator().manual_seed(cfg.seed + 1)).item()
        history["train_loss"].append(float(np.mean(losses)))
        history["val_loss"].append(vl)
        history["val_loss_ma50"].append(float(np.mean(history["val_loss"][-50:])))
        history["epoch_s"].append(time.perf_counter() - t0)
        report(progress, "train", epoch + 1, total, f"epoch {epoch + 1}/{total}: train "
               f"{history['train_loss'][-1]:.4f} val {vl:.4f} (ma50 {history['val_loss_ma50'][-1]:.4f}), "
               f"{history['epoch_s'][-1]:.1f} s", " epochs")
        last = epoch + 1 == total
        due = (epoch + 1) % cfg.checkpoint_every == 0 and time.perf_counter() - saved_at >= cfg.checkpoint_min_s
        if checkpoint and (last or due):
            model = Model(ema if ema is not None else net, cfg, norm, alpha_range, meta, history)
            state = model.state()
            state["train"] = {"net": net.state_dict(), "opt": opt.state_dict(), "epoch": epoch + 1,
                              "epochs": total, "torch_rng": torch.get_rng_state(),
                              "sched": sched.state_dict() if sched is not None else None}
            write_checkpoint(state, checkpoint)
            saved_at = shown_at = time.perf_counter()
        elif checkpoint and time.perf_counter() - shown_at >= HISTORY_EVERY_S:
            write_history(checkpoint, history, meta, asdict(cfg), epoch + 1, total)   # live progress
            shown_at = time.perf_counter()
    final = ema if ema is not None else net
    if math.isnan(history["val_loss"][-1] if history["val_loss"] else 0.0):
        raise RuntimeError("training diverged (NaN validation loss)")
    return Model(final, cfg, norm, alpha_range, meta, history)
