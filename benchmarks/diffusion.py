"""Diffusion-model costs on this machine, one JSON line: training step time (batch 1024) for `small` and
`paper`; time to sample 50,000 vectors with 50 DDIM steps and with 1000 DDPM steps (one denoiser evaluation timed
at batch 5,000, scaled to 50,000 and multiplied by the step count; `--full` also times the small config's DDIM
sampling of 50,000 end to end with 10, 20 and 50 steps); and sample quality on the synthetic conditional
distribution (trainer/synthetic.py) at an unseen alpha (energy distance to the true distribution, beside that of
an independent true sample) for DDIM with 10, 20 and 50 steps and DDPM with all 1000.

    .venv/bin/python benchmarks/diffusion.py [--threads 2] [--quality-epochs 60] [--full]
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

import trainer
from trainer import synthetic
from trainer.config import load_config
from trainer.diffusion import Diffusion
from trainer.model import _net
from trainer.schedule import CosineSchedule

DDIM_STEPS = (10, 20, 50)          # how much quality fewer DDIM steps cost, beside their time


def step_time(cfg, batch: int = 1024, reps: int = 3) -> float:
    net = _net(cfg, 6)
    diff = Diffusion(net, CosineSchedule(cfg.diffusion_steps), cfg.p_uncond)
    opt = torch.optim.AdamW(net.parameters(), lr=1e-3)
    z, a = torch.rand(batch, 6) * 2 - 1, torch.rand(batch)
    diff.loss(z, a).backward()
    t0 = time.perf_counter()
    for _ in range(reps):
        loss = diff.loss(z, a)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return (time.perf_counter() - t0) / reps


def eval_time(cfg, batch: int = 5_000, guidance: float = 0.0) -> float:
    """Seconds per sampling step for 50,000 vectors, timed at `batch` and scaled (time is linear in the batch
    here); two denoiser passes when guided."""
    net = _net(cfg, 6).eval()
    b = batch * (2 if guidance else 1)
    z, n, a, d = torch.randn(b, 1, 6), torch.full((b,), 10), torch.rand(b), torch.zeros(b, dtype=torch.bool)
    with torch.inference_mode():
        net(z[:8], n[:8], a[:8], d[:8])
        t0 = time.perf_counter()
        net(z, n, a, d)
    return (time.perf_counter() - t0) * 50_000 / batch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--quality-epochs", type=int, default=60)
    ap.add_argument("--full", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    out = {"threads": args.threads}
    for name in ("small", "paper"):
        cfg = load_config(name)
        out[f"{name}_train_step_s"] = round(step_time(cfg), 3)
        per = eval_time(cfg, guidance=cfg.guidance)
        out[f"{name}_sample_step_50k_s"] = round(per, 3)
        out[f"{name}_sample_50k_ddim50_s_est"] = round(50 * per, 1)
        out[f"{name}_sample_50k_ddpm1000_s_est"] = round(1000 * per, 1)
    rng = np.random.default_rng(0)
    levels = [0.0, 0.25, 0.5, 0.75, 1.0]
    x = np.concatenate([synthetic.sample(a, 3000, rng) for a in levels])
    t0 = time.perf_counter()
    model = trainer.fit(x, np.repeat(levels, 3000), {"epochs": args.quality_epochs, "threads": args.threads},
                        progress=None)
    out["small_fit_15k_s"] = round(time.perf_counter() - t0, 1)
    if args.full:
        for steps in DDIM_STEPS:
            t0 = time.perf_counter()
            model.sample(0.6, 50_000, steps=steps, seed=0)
            out[f"small_sample_50k_ddim{steps}_s"] = round(time.perf_counter() - t0, 1)
    truth = synthetic.sample(0.6, 4000, rng)
    out["energy_distance_true_vs_true"] = round(synthetic.energy_distance(synthetic.sample(0.6, 4000, rng), truth,
                                                                          rng), 4)
    for label, steps in [(f"ddim{k}", k) for k in DDIM_STEPS] + [("ddpm1000", None)]:
        s = model.sample(0.6, 4000, steps=steps, seed=1)
        out[f"energy_distance_{label}"] = round(synthetic.energy_distance(s, truth, rng), 4)
        w, _, _ = synthetic.cluster_stats(s, 0.6)
        out[f"weights_{label}"] = np.round(w, 3).tolist()
    out["weights_true"] = np.round(synthetic.weights(0.6), 3).tolist()
    print(json.dumps(out))


if __name__ == "__main__":
    main()
