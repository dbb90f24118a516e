"""A trained model: the denoiser with its normaliser, alpha range and history (`Model`: sample, save), the network
a config builds, and `load` from a checkpoint."""
from __future__ import annotations

from dataclasses import MISSING, asdict, dataclass, fields
from pathlib import Path

import numpy as np
import torch

from core.config import ConfigError
from core.metrics import distinct_mask, novel_mask
from core.problem import COSTATE_FEATURES
from core.progress import report

from . import INTERPOLATIONS
from .checkpoint import CHECKPOINT_VERSION, read_checkpoint, write_checkpoint
from .config import TrainConfig
from .diffusion import Diffusion
from .hardware import native_bfloat16, pick_device
from .mlp import MLPDenoiser
from .schedule import CosineSchedule
from .unet1d import UNet1D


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
        raise ConfigError(f"{path}: checkpoint is for problem {meta.get('problem')!r}, not {problem!r} (a run "
                          f"config's `transfer: true` carries its costates to another problem)")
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
