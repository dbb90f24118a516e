"""Collapse guards of the closed loop, measured on a campaign's real training store: the same model config trained
on differently chosen rows of it, sampled at unseen levels and screened there (one process). One JSON line per
variant: rows used, ACT rows among them, training seconds, feasible % per level.

    .venv/bin/python experiments/campaign_guard.py --store out/old/campaign_noguard.zarr/training \\
        --variant all --variant act --variant act_weighted --variant thinned=0.01 --alphas 0.9 0.75

Variants: all (every row), act (the seed's ACT rows only), act_weighted (ACT rows repeated to the model rows'
count per level), thinned=F (the model's rows thinned at F of the costate ranges, trainer.data.thin_model_rows).
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

from core.problem import load_problem
from core.records import SAMPLERS, SOL
from store.zarr_store import SolutionStore
from trainer.data import costates_from_features
from trainer.rows import thin_model_rows
from trainer.train import fit
from workers.scenario import scenario_for
from workers.screening import Screener


def select(rows: np.ndarray, variant: str) -> np.ndarray:
    act = rows[:, SOL["sampler"]] == SAMPLERS.index("act")
    name, _, arg = variant.partition("=")
    if name == "all":
        return rows
    if name == "act":
        return rows[act]
    if name == "thinned":
        return rows[thin_model_rows(rows, float(arg))]
    if name == "act_weighted":
        parts = [rows[~act]]
        for a in np.unique(np.round(rows[:, SOL["alpha"]], 9)):
            level = np.isclose(rows[:, SOL["alpha"]], a)
            k = max(1, round((level & ~act).sum() / max(1, (level & act).sum())))
            parts += [rows[level & act]] * k
        return np.concatenate(parts)
    raise SystemExit(f"unknown variant {variant!r}: all, act, act_weighted, thinned=F")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--store", required=True, help="a campaign's training store")
    ap.add_argument("--variant", action="append", required=True)
    ap.add_argument("--alphas", type=float, nargs="+", required=True, help="unseen levels to sample at")
    ap.add_argument("--samples", type=int, default=2000)
    ap.add_argument("--config", default="small")
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args()
    store = SolutionStore.open(args.store)
    rows = store.solutions()
    p = load_problem(store.problem_id)
    cols = [SOL[f] for f in p.features]
    screener = Screener(scenario_for(p.id))
    for variant in args.variant:
        chosen = select(rows, variant)
        t0 = time.perf_counter()
        model = fit(chosen[:, cols], chosen[:, SOL["alpha"]], args.config, alpha_range=p.alpha_range, problem=p.id,
                    feature_names=list(p.features), progress=None)
        out = {"variant": variant, "rows": len(chosen),
               "act_rows": int(np.sum(chosen[:, SOL["sampler"]] == SAMPLERS.index("act"))),
               "train_s": round(time.perf_counter() - t0, 1)}
        for a in args.alphas:
            x = model.sample(a, args.samples, seed=args.seed)
            out[f"feasible_pct_{a:g}"] = round(100 * float(screener.screen(costates_from_features(p, x), a)
                                                           ["feasible"].mean()), 2)
        print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
