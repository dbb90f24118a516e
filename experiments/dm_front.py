"""The model's front at a campaign's unseen test levels, per trainer variant, beside every method the campaign's
evaluation ran there. Each variant is trained on the campaign's training store (the rows its last training
used: the loop's samplers, the model's rows thinned at the campaign's thin_fraction), sampled at each test level
as the evaluation's DM rows are (its dm_steps, K and interpolation; w 0), and screened there at the feasibility
tolerance (the lower path: a feasible screening is a solution). Reported per variant and level, for its
solutions and for each stored method's raw rows alike: feasible, distinct, the raw front's points, hypervolume
at the evaluation's reference point, best dv, and coverage of the evaluation's reference front (the union of the
polished fronts, within its coverage_eps).

    .venv/bin/python experiments/dm_front.py --campaign configs/campaigns/europa_laptop.yaml \\
        --variant small --variant w128=small,mlp_width=128 [--samples 8000] [--seeds 3] [--dv-rank R ...]
        [--projection-steps 2] [--save DIR] [--load DIR] [--out results.json]

A variant is NAME[=CONFIG][,key=value...] as in experiments/dm_heldout.py. One JSON line per row, then a markdown
table on stderr.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
import zarr
from dm_heldout import print_results, variant_config  # experiments/ is on sys.path when run as a script

import trainer
from analysis.evaluation import reference_front
from cluster.campaign_config import load_campaign_config
from cluster.local_search import search_costates
from core.metrics import costate_space, distinct_mask, front_coverage, hypervolume, pareto_mask
from core.problem import load_problem
from core.records import SOL
from store.zarr_store import SolutionStore
from trainer.data import costates_from_features, training_data
from trainer.rows import TRAINING_SAMPLERS
from trainer.train import fit


def front_row(label: str, tau: np.ndarray, dv: np.ndarray, lam: np.ndarray, space, reference, eps, hv_ref) -> dict:
    free, ranges = space
    on = pareto_mask(tau, dv)
    return {"method": label, "feasible": len(tau),
            "distinct": int(distinct_mask(lam[:, free], ranges, 1e-3).sum()) if len(lam) else 0,
            "front_points": int(on.sum()), "hypervolume": round(hypervolume(tau, dv, hv_ref), 1),
            "dv_best": round(float(dv.min()), 2) if len(dv) else None,
            "coverage_pct": round(100 * front_coverage(tau, dv, *reference, eps), 1)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--campaign", required=True)
    ap.add_argument("--variant", action="append", default=[])
    ap.add_argument("--samples", type=int, default=None, help="per level (default: the campaign's evaluation_samples)")
    ap.add_argument("--projection-steps", type=int, default=2)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--seeds", type=int, default=3, help="sampling seeds per level (seed, seed + 1, ...): one "
                    "draw's front is noisy (the demo's model at 0.9, 8,000 samples, seeds 0-4: hypervolume "
                    "11,501-12,325, best dv 329.1-337.8)")
    ap.add_argument("--dv-rank", type=float, action="append", default=None,
                    help="a dv-rank-conditioned variant is sampled at ranks uniform in [0, R], once per R given "
                    "(default: its config's sample_dv_rank)")
    ap.add_argument("--save", default=None)
    ap.add_argument("--load", default=None)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()

    camp = load_campaign_config(args.campaign)
    ev = camp.evaluation
    problem = load_problem(camp.problem)
    samples = args.samples or ev.samples
    eval_url = camp.url("evaluation")
    fronts = zarr.open_group(eval_url, mode="r").attrs.get("fronts") or {}
    if not fronts:
        sys.exit(f"{eval_url}: no fronts recorded (run the campaign's evaluation first)")
    features, alphas, dv, _ = training_data(camp.url("training"), TRAINING_SAMPLERS, thin=camp.thin_fraction)
    train_rows = SolutionStore.open(camp.url("training")).solutions()
    space = costate_space(train_rows)
    eps, hv_ref = ev.front.coverage_eps, ev.hypervolume_reference
    results = []
    for alpha in ev.test_alphas:
        ref = reference_front(fronts[f"{alpha:g}"])
        for label in fronts[f"{alpha:g}"]:
            rows = SolutionStore.open(f"{eval_url}/methods/{label}").solutions()
            rows = rows[np.isclose(rows[:, SOL["alpha"]], alpha)]
            lam = rows[:, SOL["lr1"]:SOL["lr1"] + 7]
            results.append({"alpha": alpha, **front_row(label, rows[:, SOL["tau_s"]], rows[:, SOL["dv_mps"]], lam,
                                                           space, ref, eps, hv_ref)})
    for spec in args.variant:
        name, cfg = variant_config(spec)
        cfg["threads"] = args.threads
        t0 = time.perf_counter()
        if args.load:
            model = trainer.load(f"{args.load.rstrip('/')}/{name}.pt", problem=problem.id, device="cpu")
        else:
            model = fit(features, alphas, cfg, alpha_range=problem.alpha_range, problem=problem.id,
                        feature_names=list(problem.features), progress=None, dv=dv)
        train_s = time.perf_counter() - t0
        if args.save:
            model.save(f"{args.save.rstrip('/')}/{name}.pt")
        print(f"{name}: trained {train_s:.0f} s", file=sys.stderr)
        ranks = (args.dv_rank or [None]) if model.config.dv_rank_condition else [None]
        for alpha, seed, rank in [(a, args.seed + k, q) for a in ev.test_alphas for k in range(args.seeds)
                                  for q in ranks]:
            x = model.sample(alpha, samples, steps=ev.dm_steps, guidance=0.0, seed=seed,
                             projection=(model.config.projection_level, args.projection_steps), dv_rank=rank)
            lam = costates_from_features(problem, x)
            s = search_costates(problem.id, lam, alpha, problem.feasibility_tolerance, args.workers,
                                progress=None).screened
            ok = s["feasible"]
            label = f"variant {name}{'' if rank is None else f' rank {rank:g}'} seed {seed}"
            row = front_row(label, s["tau_s"][ok], s["dv_mps"][ok], lam[ok], space,
                            reference_front(fronts[f"{alpha:g}"]), eps, hv_ref)
            results.append({"alpha": alpha, **row, "samples": samples, "seed": seed, "dv_rank": rank,
                            "train_s": round(train_s, 1)})
            print(json.dumps(results[-1]), file=sys.stderr)
    print_results(results, {"alpha": lambda r: f"{r['alpha']:g}", "method": "method", "feasible": "feasible",
                             "distinct": "distinct", "front points": "front_points", "hypervolume": "hypervolume",
                             "best dv": "dv_best", "coverage %": "coverage_pct"})
    if args.out:
        with open(args.out, "w") as fh:
            json.dump({"campaign": args.campaign, "results": results}, fh, indent=1)


if __name__ == "__main__":
    main()
