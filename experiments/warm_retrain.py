"""A campaign's retrain from the last model's weights against its retrain from scratch: on a campaign store's
final training set (the rows train_R fits: every sampler, the campaign's thinning), warm starts from
models/round_{R-1}.pt of several step counts beside models/round_R.pt (trained from scratch, min_steps), each
sampled at the campaign's unseen test levels and screened there (local process pool, lower path). Reports
training seconds and held-out feasibility / novel distinct solutions per model, one JSON line each.

    .venv/bin/python experiments/warm_retrain.py --campaign configs/campaigns/europa_laptop.yaml \\
        --steps 1500 3000 --samples 3000
"""
from __future__ import annotations

import argparse
import json
import sys
import time

from analysis.evaluation import novel_distinct_count
from cluster.campaign_config import load_campaign_config
from cluster.local_search import feasible_at
from core.metrics import costate_space
from core.problem import load_problem
from store.zarr_store import SolutionStore
from trainer.data import costates_from_features, fit_store
from trainer.model import load


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--campaign", required=True)
    ap.add_argument("--round", type=int, default=None, help="the retrain compared (default: the last round)")
    ap.add_argument("--steps", type=int, nargs="+", default=[1500, 3000])
    ap.add_argument("--samples", type=int, default=3000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="/tmp")
    args = ap.parse_args()
    cfg = load_campaign_config(args.campaign)
    problem = load_problem(cfg.problem)
    r = args.round if args.round is not None else cfg.rounds
    training = SolutionStore.open(cfg.url("training")).solutions()
    space = costate_space(training)
    models = {"scratch": (load(cfg.url("models", f"round_{r}.pt")), None)}
    for steps in args.steps:
        t0 = time.perf_counter()
        model, summary = fit_store(cfg.url("training"), cfg.trainer, f"{args.out}/warm_{steps}.pt",
                                   ("act", "us", "dm"), thin=cfg.thin_fraction, progress=None,
                                   warm_start=(cfg.url("models", f"round_{r - 1}.pt"), steps))
        models[f"warm_{steps}"] = (model, time.perf_counter() - t0)
    for label, (model, wall) in models.items():
        h = model.history
        for alpha in cfg.evaluation.test_alphas:
            x = model.sample(alpha, args.samples, steps=cfg.dm.dm_steps, guidance=cfg.dm.dm_guidance, seed=args.seed)
            lam = costates_from_features(problem, x)
            ok = feasible_at(problem, lam, alpha, args.workers)
            novel = novel_distinct_count(lam[ok], training, space, cfg.distinct_fraction)
            print(json.dumps({"model": label, "round": r, "alpha": alpha, "samples": args.samples,
                              "feasible_pct": round(100 * ok.mean(), 2), "novel_distinct": novel,
                              "epochs": len(h["val_loss"]), "train_wall_s": None if wall is None else round(wall),
                              "train_s": round(sum(h["epoch_s"])), "val_loss": round(h["val_loss"][-1], 4),
                              "val_loss_ma50": round(h["val_loss_ma50"][-1], 4)}), flush=True)


if __name__ == "__main__":
    sys.exit(main())
