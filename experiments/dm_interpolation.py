"""Sampling between training levels, with and without alpha_interpolation: a trained model's samples at an alpha
it never saw, for each guidance w and each setting (none: the network at alpha; linear: the two bracketing
training levels' noise predictions mixed, Model.condition_mix), screened at alpha on a local process pool. One
JSON line per row (feasible share with its 95 % interval, sampling seconds), then a markdown table on stderr.

    .venv/bin/python experiments/dm_interpolation.py --model out/campaigns/europa_laptop.zarr/models/round_2.pt \\
        --alpha 0.75 0.9 --guidance 0 1 [--samples 3000] [--delta problem|feasibility]

--delta feasibility (default): the problem's feasibility tolerance (the lower path's test of a solution);
problem: the screening delta of the problem's search (the upper path's candidates, e.g. GTO's).
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import torch

import trainer
from cluster.local_search import search_costates
from core.metrics import binomial_interval
from core.problem import load_problem
from trainer import INTERPOLATIONS
from trainer.data import costates_from_features


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", required=True)
    ap.add_argument("--alpha", type=float, nargs="+", required=True)
    ap.add_argument("--guidance", type=float, nargs="+", default=[0.0])
    ap.add_argument("--samples", type=int, default=3000)
    ap.add_argument("--delta", choices=("feasibility", "problem"), default="feasibility")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    model = trainer.load(args.model, device="cpu")
    problem = load_problem(model.meta["problem"])
    delta = problem.feasibility_tolerance if args.delta == "feasibility" else None
    rows = []
    for alpha in args.alpha:
        for w in args.guidance:
            for ip in INTERPOLATIONS:
                t0 = time.perf_counter()
                x = model.sample(alpha, args.samples, guidance=w, seed=args.seed, interpolation=ip)
                sampling_s = time.perf_counter() - t0
                lam = costates_from_features(problem, x)
                ok = search_costates(problem.id, lam, alpha, delta, args.workers, progress=None).screened["feasible"]
                k = int(ok.sum())
                lo, hi = binomial_interval(k, len(ok))
                row = {"model": args.model, "levels": model.meta.get("levels"), "alpha": alpha, "guidance": w,
                       "interpolation": ip, "mix": model.condition_mix(alpha, ip), "samples": len(ok),
                       "feasible": k, "feasible_pct": round(100 * k / len(ok), 2),
                       "feasible_pct_95": [round(100 * lo, 2), round(100 * hi, 2)], "delta": args.delta,
                       "sampling_s": round(sampling_s, 2)}
                rows.append(row)
                print(json.dumps(row), flush=True)
    print("| alpha | w | interpolation | feasible [%] | 95 % interval | sampling s |\n|---|---|---|---|---|---|",
          file=sys.stderr)
    for r in rows:
        print(f"| {r['alpha']:g} | {r['guidance']:g} | {r['interpolation']} | {r['feasible_pct']} | "
              f"{r['feasible_pct_95'][0]}-{r['feasible_pct_95'][1]} | {r['sampling_s']} |", file=sys.stderr)


if __name__ == "__main__":
    main()
