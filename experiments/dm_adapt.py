"""Adapting the model at an unseen level with its own first solutions there, against sampling it as it is: the
campaign's last model draws `--first` samples at alpha (screened on the lower path over local processes); a warm
start from it trains `--steps` optimiser steps on the campaign's training rows plus those solutions at alpha; then
the adapted model and the unchanged one each draw `--then` samples more. One JSON line per stage with the
feasible count, the novel distinct solutions of both stages together (against the training set, at the
campaign's distinct fraction) and the CPU seconds of sampling, screening and training, so novel distinct per
CPU-minute compares the two ways at this sample budget.

    .venv/bin/python experiments/dm_adapt.py --campaign configs/campaigns/europa_laptop.yaml --alpha 0.75 \\
        --first 2000 --then 4000 --steps 300 1000
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

from analysis.evaluation import novel_distinct_count
from cluster.campaign_config import load_campaign_config
from cluster.local_search import search_costates
from core.metrics import costate_space
from store.zarr_store import SolutionStore
from trainer.data import costates_from_features, training_data
from trainer.model import load
from trainer.train import fit


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--campaign", required=True)
    ap.add_argument("--alpha", type=float, required=True, help="an unseen level (lower-path problems)")
    ap.add_argument("--first", type=int, default=2000, help="samples of the unchanged model before adapting")
    ap.add_argument("--then", type=int, default=4000, help="samples after it, of each model")
    ap.add_argument("--steps", type=int, nargs="+", default=[1000], help="warm-start optimiser steps")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    cfg = load_campaign_config(args.campaign)
    url, ckpt = cfg.url("training"), cfg.url("models", f"round_{cfg.rounds}.pt")
    features, alphas, _, problem = training_data(url, ("act", "us", "dm"), thin=cfg.thin_fraction)
    training = SolutionStore.open(url).solutions()
    space = costate_space(training)
    fraction = cfg.distinct_fraction

    def draw(model, n: int, seed: int):
        """(costates of the feasible samples, their feature rows, sampling + screening CPU s)."""
        c0 = time.process_time()
        lam = costates_from_features(problem, model.sample(args.alpha, n, steps=cfg.dm.dm_steps,
                                                           guidance=cfg.dm.dm_guidance, seed=seed))
        sampling = time.process_time() - c0
        run = search_costates(problem.id, lam, args.alpha, problem.feasibility_tolerance, args.workers,
                              progress=None)
        r = run.screened
        ok = r["feasible"]
        rows = np.column_stack([r["tau_s"][ok], r["tau_f"][ok], lam[ok][:, [0, 1, 3, 4]]])
        return lam[ok], rows, sampling + run.cpu_s

    def report(stage: str, found: list[np.ndarray], samples: int, cpu_s: float, **extra) -> None:
        novel = novel_distinct_count(np.vstack(found), training, space, fraction)
        print(json.dumps({"stage": stage, "alpha": args.alpha, "samples": samples, "feasible": len(found[-1]),
                          "feasible_pct": round(100 * len(found[-1]) / samples, 2), "novel_distinct_both": novel,
                          "cpu_s_both": round(cpu_s, 1), "novel_per_cpu_minute": round(60 * novel / cpu_s, 1),
                          **extra}), flush=True)

    base = load(ckpt)
    s1, rows1, cpu1 = draw(base, args.first, args.seed)
    report("first", [s1], args.first, cpu1)
    s2, _, cpu2 = draw(base, args.then, args.seed + 1)
    report("unchanged", [s1, s2], args.then, cpu1 + cpu2)
    for steps in args.steps:
        c0 = time.process_time()
        model = fit(np.vstack([features, rows1]), np.r_[alphas, np.full(len(rows1), args.alpha)], cfg.trainer,
                    alpha_range=problem.alpha_range, problem=problem.id, feature_names=list(problem.features),
                    warm_start=(ckpt, steps), progress=None)
        train = time.process_time() - c0
        s3, _, cpu3 = draw(model, args.then, args.seed + 1)
        report(f"adapted_{steps}", [s1, s3], args.then, cpu1 + train + cpu3, train_cpu_s=round(train, 1))


if __name__ == "__main__":
    main()
