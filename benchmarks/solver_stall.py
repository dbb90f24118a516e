"""Converged solutions per core-minute under SLSQP stall budgets, for the warm starts of one method at one level:
every screened candidate is solved once without a budget while the violation after each evaluation is traced;
a budget W is then replayed on the traces (exact: a solve stopped by the rule is a prefix of the full solve).
Costs: this process's CPU time for the screening of all samples, plus each solve's time up to its stop. One JSON
line per method.

    .venv/bin/python benchmarks/solver_stall.py --store out/runs/gto_laptop.zarr --model out/models/gto_laptop.pt \\
        --alpha 0.8 --methods dm us jitter --samples 1500
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

from store.zarr_store import SolutionStore
from trainer.data import costates_from_features
from trainer.train import load
from workers.local_solve import STALL_FACTOR, LocalSolver
from workers.samplers import uniform_costates
from workers.scenario import scenario_for
from workers.screening import Screener
from workers.warm_starts import jitter_costates, neighbour_pool, us_box


def starts(method: str, args, scenario, rng) -> np.ndarray:
    if method == "dm":
        model = load(args.model, problem=scenario.problem.id)
        return costates_from_features(scenario.problem, model.sample(args.alpha, args.samples,
                                                                     guidance=args.guidance, seed=args.seed))
    pool = neighbour_pool(SolutionStore.open(args.store).solutions(), args.alpha)
    if method == "us":
        return uniform_costates(us_box(pool), args.samples, rng)
    return jitter_costates(pool, args.bandwidth, args.samples, rng)


def traced_solves(scenario, lam: np.ndarray, alpha: float) -> tuple[float, list[dict]]:
    """(screening CPU seconds, one {converged, seconds, trace} per screened candidate)."""
    t0 = time.process_time()
    r = Screener(scenario).screen(lam, alpha)
    screen_s = time.process_time() - t0
    solver = LocalSolver(scenario)
    residuals = solver.residuals
    out = []
    for k in np.flatnonzero(r["feasible"]):
        trace: list[float] = []

        def traced(x, *a, **kw):
            value = residuals(x, *a, **kw)
            trace.append(float(np.max(np.abs(value[0]))))
            return value
        solver.residuals = traced
        t0 = time.process_time()
        res = solver.solve(r["lam0"][k], r["tau_s"][k], r["tau_f"][k], r["terminal"][k], alpha, mode="feasible",
                           stall=0)
        out.append({"converged": res.status == "converged", "seconds": time.process_time() - t0, "trace": trace})
    return screen_s, out


def replay(solves: list[dict], budget: int, tolerance: float) -> tuple[int, float]:
    """(solutions, solve seconds) had the stall budget been in force."""
    solutions, seconds = 0, 0.0
    for s in solves:
        least = np.minimum.accumulate(np.array(s["trace"]))
        stop = next((i for i in range(budget, len(least))
                     if least[i] > tolerance * 0.5 and least[i] > STALL_FACTOR * least[i - budget]), None) \
            if budget else None
        if stop is None:
            solutions += s["converged"]
            seconds += s["seconds"]
        else:
            seconds += s["seconds"] * (stop + 1) / len(least)
    return solutions, seconds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--problem", default="gto_halo")
    ap.add_argument("--store", required=True, help="training store (the neighbours of alpha for US and JITTER)")
    ap.add_argument("--model", help="checkpoint for method dm")
    ap.add_argument("--alpha", type=float, default=0.8)
    ap.add_argument("--methods", nargs="+", default=["dm", "us", "jitter"], choices=("dm", "us", "jitter"))
    ap.add_argument("--samples", type=int, default=1500)
    ap.add_argument("--guidance", type=float, default=1.0)
    ap.add_argument("--bandwidth", type=float, default=3e-3)
    ap.add_argument("--budgets", type=int, nargs="+", default=[0, 60, 40, 30, 20, 15])
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    scenario = scenario_for(args.problem)
    tol = scenario.problem.feasibility_tolerance
    for method in args.methods:
        lam = starts(method, args, scenario, np.random.default_rng(args.seed))
        screen_s, solves = traced_solves(scenario, lam, args.alpha)
        evals = [len(s["trace"]) for s in solves if s["converged"]]
        out = {"method": method, "alpha": args.alpha, "samples": args.samples, "candidates": len(solves),
               "screen_core_s": round(screen_s, 1), "converged_evaluations_median": float(np.median(evals))
               if evals else None, "budgets": {}}
        for w in args.budgets:
            n, solve_s = replay(solves, w, tol)
            out["budgets"][str(w) if w else "off"] = {
                "solutions": n, "solve_core_s": round(solve_s, 1),
                "per_core_minute": round(60 * n / (screen_s + solve_s), 1)}
        print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
