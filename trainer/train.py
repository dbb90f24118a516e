"""Training: fit(features, alphas, config) -> Model (trainer/model.py: Model.sample / save, load(path)).

Features are an (n, L) array in original units, normalised to [-1, 1] by robust per-feature bounds stored with
the model; alpha is normalised by alpha_range (else the training alphas' min/max). AdamW, optional EMA weights,
a seeded 9:1 train/validation split, the validation loss per epoch (with its 50-epoch moving average) kept in
the checkpoint, resumable checkpoints."""
from __future__ import annotations

import copy
import math
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch

from core.progress import report

from .balance import balance_weights, dv_ranks
from .checkpoint import read_checkpoint, write_checkpoint
from .config import load_config
from .diffusion import Diffusion
from .hardware import ThreadTuner, cpu_threads, pick_device
from .history import write_history
from .model import Model, Normalizer, _net, _warm_weights
from .schedule import CosineSchedule

HISTORY_EVERY_S = 1.0               # the live history (progress, dashboard) is rewritten at most this often: with
                                    # 240 rows an epoch is one step, and its JSON grows with every epoch


def _probe_step(diffusion: Diffusion, z: torch.Tensor, a: torch.Tensor, cfg):
    """One optimiser step's compute (loss and backward at the run's batch size) on a scratch copy of the
    denoiser, for ThreadTuner to time: nothing the run computes changes."""
    scratch = Diffusion(copy.deepcopy(diffusion.net), diffusion.schedule, diffusion.p_uncond)
    z, a = z[:cfg.batch_size], a[:cfg.batch_size]
    generator = torch.Generator().manual_seed(0)

    def step():
        scratch.loss(z, a, generator, power=cfg.noise_level_power).backward()
        scratch.net.zero_grad(set_to_none=True)
    return step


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
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    device = pick_device(cfg.device)
    # a fixed `threads`, or a GPU doing the work: no probing
    tuner = ThreadTuner(cpu_threads(cfg.threads),
                        cfg.thread_probe_every if cfg.threads == 0 and device.type == "cpu" else 0)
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
    history = {"train_loss": [], "val_loss": [], "val_loss_ma50": [], "epoch_s": [], "threads": []}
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
    torch.set_num_threads(tuner.chosen)
    for epoch in range(start, total):
        if tuner.due(epoch):
            with torch.random.fork_rng(devices=[]):
                tuner.retune(_probe_step(diffusion, zt, at, cfg))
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
        history.setdefault("threads", []).append(tuner.chosen)       # (a checkpoint from before lacks it)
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
    meta["threads"] = tuner.chosen
    return Model(final, cfg, norm, alpha_range, meta, history)
