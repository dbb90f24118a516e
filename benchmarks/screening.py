"""Screening throughput: one JSON line with problem, alpha, samples, workers, wall_s, cpu_s,
ms_per_sample_per_core, passed; optionally the share of time in propagation and a comparison of the feasible
set with a slow exact run (fine grid, dense target set, tight tolerance, every candidate refined).

    .venv/bin/python benchmarks/screening.py --problem europa_dro --alpha 1.0 --samples 10000 --exact-check
"""
from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from cluster.local_search import run_search
from workers.problem import load_problem
from workers.scenario import build_scenario, scenario_for
from workers.screening import Screener


def breakdown(problem: str, alpha: float, lam: np.ndarray) -> dict:
    """Single-core split of the per-sample time: propagation on the grid vs the rest (matching)."""
    sc = scenario_for(problem)
    scr = Screener(sc)
    p = sc.problem
    t0 = time.process_time()
    scr.screen(lam, alpha)
    total = time.process_time() - t0
    tau = p.tau_s_max(alpha)
    times = np.append(np.arange(0.0, tau, scr.grid_dt), tau)
    t0 = time.process_time()
    for l in lam:
        scr.flow.grid(sc.initial_full_state(l), times, p.tmax(alpha))
    prop = time.process_time() - t0
    return {"ms_total": round(total / len(lam) * 1e3, 3), "ms_propagation": round(prop / len(lam) * 1e3, 3),
            "propagation_share": round(prop / total, 3)}


def exact_feasible(problem: str, alpha: float, lam: np.ndarray, delta: float) -> np.ndarray:
    p = load_problem(problem)
    sc = build_scenario(p, samples=200_000)
    scr = Screener(sc, tol=1e-12, grid_dt=p.grid_dt / 10, exact=True)
    return scr.screen(lam, alpha, delta)["feasible"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--problem", default="europa_dro")
    ap.add_argument("--alpha", type=float, default=1.0)
    ap.add_argument("--sampler", default="act")
    ap.add_argument("--samples", type=int, default=10000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--delta", type=float, default=None)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--breakdown", type=int, default=300, help="samples for the single-core time split (0: off)")
    ap.add_argument("--exact-check", action="store_true", help="compare the feasible set with a slow exact run")
    args = ap.parse_args()
    run = run_search(args.problem, args.alpha, args.sampler, args.samples, args.seed, args.delta, args.workers,
                     progress=None)
    r = run.screened
    out = {"problem": args.problem, "alpha": args.alpha, "samples": args.samples, "workers": args.workers,
           "wall_s": round(run.wall_s, 3), "cpu_s": round(run.cpu_s, 3),
           "ms_per_sample_per_core": round(run.cpu_s / args.samples * 1e3, 3),
           "ms_per_sample_per_core_wall": round(run.wall_s * args.workers / args.samples * 1e3, 3),
           "passed": int(r["feasible"].sum()), "impacts": int(r["impact"].sum())}
    if args.breakdown:
        out.update(breakdown(args.problem, args.alpha, r["lam0"][:args.breakdown]))
    if args.exact_check:
        delta = load_problem(args.problem).delta if args.delta is None else args.delta
        t0 = time.perf_counter()
        exact = exact_feasible(args.problem, args.alpha, r["lam0"], delta)
        out.update({"exact_passed": int(exact.sum()), "exact_wall_s": round(time.perf_counter() - t0, 1),
                    "same_feasible_set": bool(np.array_equal(exact, r["feasible"]))})
    print(json.dumps(out))


if __name__ == "__main__":
    main()
