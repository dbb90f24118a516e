"""Does the model's crowding into costates feasible at two training levels cost it the levels in between? The
store's training rows (the model's thinned as a campaign trains on them) are screened at the neighbouring training
levels; the model (`small` or --trainer) is trained twice, on all of them and without the model's rows that are
also feasible at a neighbouring level, and each is sampled and screened at the unseen test levels. One JSON line
for the screening, one per training.

    .venv/bin/python experiments/overlap_guard.py --store out/campaigns/europa_laptop.zarr/training \\
        --test-alphas 0.9 0.75 --samples 1500
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

from cluster.local_search import feasible_at
from core.problem import load_problem
from core.records import LAMBDA0, SAMPLERS, SOL
from store.zarr_store import SolutionStore
from trainer.data import costates_from_features
from trainer.rows import neighbour_screenings, thin_model_rows
from trainer.train import fit


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--store", required=True)
    ap.add_argument("--test-alphas", type=float, nargs="+", required=True)
    ap.add_argument("--trainer", default="small")
    ap.add_argument("--thin", type=float, default=1e-2, help="the campaign's round.thin_fraction")
    ap.add_argument("--samples", type=int, default=1500)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()

    store = SolutionStore.open(args.store)
    problem = load_problem(store.problem_id)
    rows = store.solutions()
    rows = rows[thin_model_rows(rows, args.thin)]
    alphas = np.round(rows[:, SOL["alpha"]], 9)
    levels = np.unique(alphas)
    model_rows = rows[:, SOL["sampler"]] == SAMPLERS.index("dm")
    model = np.flatnonzero(model_rows)
    shared = np.zeros(len(rows), dtype=bool)
    t0 = time.perf_counter()
    for idx, neighbour in neighbour_screenings(alphas[model], levels):
        idx = model[idx]
        shared[idx[feasible_at(problem, rows[idx][:, LAMBDA0], neighbour, args.workers)]] = True
    per_level = {f"{level:g}": {"model_rows": int(at.sum()), "feasible_at_a_neighbour": int(shared[at].sum())}
                 for level in levels for at in [(alphas == level) & model_rows]}
    print(json.dumps({"rows": len(rows), "shared": int(shared.sum()), "levels": per_level,
                      "screening_s": round(time.perf_counter() - t0, 1)}), flush=True)
    features = rows[:, [SOL[f] for f in problem.features]]
    for name, keep in (("all", np.ones(len(rows), dtype=bool)), ("without_shared", ~shared)):
        t0 = time.perf_counter()
        model = fit(features[keep], rows[keep, SOL["alpha"]], args.trainer, alpha_range=problem.alpha_range,
                    problem=problem.id, feature_names=list(problem.features), progress=None)
        train_s = time.perf_counter() - t0
        held = {f"{a:g}": round(100 * float(feasible_at(
            problem, costates_from_features(problem, model.sample(a, args.samples, seed=args.seed)), a,
            args.workers).mean()), 2) for a in args.test_alphas}
        print(json.dumps({"training": name, "rows": int(keep.sum()), "train_s": round(train_s),
                          "val_loss": round(model.history["val_loss"][-1], 4), "heldout_feasible_pct": held}),
              flush=True)


if __name__ == "__main__":
    main()
