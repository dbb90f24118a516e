"""Sampler speed and the quality beside it, one JSON object: seconds to draw 50,000 costates from a trained model
with its config's sampler (DDIM steps, Tweedie projections, precision) in batches of 4,096 (the default), beside
the reference measured in the same run — the same sampler over one batch of 50,000 in float32 (the former
path); and for each, the feasible share of the first --screen samples, screened at alpha (the problem's
tolerance, a local process pool) with its 95 % interval. Use an alpha the model never saw.

    .venv/bin/python benchmarks/sampler.py --model out/models/europa_laptop.pt --alpha 0.9 [--screen 5000]
        [--steps 10 --projection-steps 5 --interpolation none]

--steps, --projection-steps and --interpolation replace the checkpoint's sample_steps, projection_steps and
alpha_interpolation on both paths (a model trained before a change of the defaults, timed with the new ones).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import time

import torch

import trainer
from cluster.local_search import feasible_at
from core.metrics import binomial_interval
from core.problem import load_problem
from trainer import INTERPOLATIONS
from trainer.data import costates_from_features
from trainer.hardware import native_bfloat16
from trainer.model import Model

N = 50_000


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", required=True)
    ap.add_argument("--alpha", type=float, required=True)
    ap.add_argument("--screen", type=int, default=5000, help="samples of each path screened (0: none)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=None, help="DDIM steps instead of the checkpoint's")
    ap.add_argument("--projection-steps", type=int, default=None, help="Tweedie projections instead of its")
    ap.add_argument("--interpolation", choices=INTERPOLATIONS, default=None)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    model = trainer.load(args.model, device="cpu")
    override = {k: v for k, v in (("sample_steps", args.steps), ("projection_steps", args.projection_steps),
                                  ("alpha_interpolation", args.interpolation)) if v is not None}
    model = Model(model.net, dataclasses.replace(model.config, **override), model.normalizer, model.alpha_range,
                  model.meta, model.history)
    problem = load_problem(model.meta["problem"])
    reference = Model(model.net, dataclasses.replace(model.config, sample_precision="float32"), model.normalizer,
                      model.alpha_range, model.meta, model.history)
    paths = {"default": (model, {}), "reference_one_batch_float32": (reference, {"batch": N})}
    model.sample(args.alpha, 1000, seed=args.seed)                    # warm-up (allocator, kernels)
    out = {"model": args.model, "alpha": args.alpha, "samples": N, "threads": args.threads,
           "sample_steps": model.config.sample_steps,
           "projection": [model.config.projection_level, model.config.projection_steps],
           "interpolation": model.config.alpha_interpolation, "mix": model.condition_mix(args.alpha),
           "precision": model.config.sample_precision, "native_bfloat16": native_bfloat16(torch.device("cpu"))}
    for name, (m, kw) in paths.items():
        t0 = time.perf_counter()
        x = m.sample(args.alpha, N, seed=args.seed, **kw)
        seconds = time.perf_counter() - t0
        row = {"seconds": round(seconds, 2), "samples_per_s": round(N / seconds)}
        if args.screen:
            k = int(feasible_at(problem, costates_from_features(problem, x[:args.screen]), args.alpha,
                                args.workers).sum())
            lo, hi = binomial_interval(k, args.screen)
            row.update({"screened": args.screen, "feasible": k, "feasible_pct": round(100 * k / args.screen, 2),
                        "feasible_pct_95": [round(100 * lo, 2), round(100 * hi, 2)]})
        out[name] = row
    out["speedup"] = round(out["reference_one_batch_float32"]["seconds"] / out["default"]["seconds"], 2)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
