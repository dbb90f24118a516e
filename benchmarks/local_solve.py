"""Local-solve timing from a fixed set of screened GTO candidates: median and 90th-percentile solve time and
the convergence rate, as one JSON line. Candidates: ACT samples (seed) screened at the problem's delta until
`--candidates` have passed; every solve is single-threaded in this process.

    .venv/bin/python benchmarks/local_solve.py --alpha 0.5 --candidates 20 --mode feasible
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

from workers.local_solve import LocalSolver
from workers.reference import terminal_violation
from workers.samplers import draw
from workers.scenario import scenario_for
from workers.screening import Screener


def candidates(scenario, alpha: float, wanted: int, seed: int) -> dict:
    screener = Screener(scenario)
    rng = np.random.default_rng(seed)
    parts = []
    while sum(int(p["feasible"].sum()) for p in parts) < wanted:
        r = screener.screen(draw("act", scenario, alpha, 500, rng), alpha)
        parts.append({k: v[r["feasible"]] for k, v in r.items()})
    return {k: np.concatenate([p[k] for p in parts])[:wanted] for k in parts[0]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--problem", default="gto_halo")
    ap.add_argument("--alpha", type=float, default=0.5)
    ap.add_argument("--candidates", type=int, default=20)
    ap.add_argument("--mode", default="feasible", choices=("feasible", "optimal"))
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    sc = scenario_for(args.problem)
    cand = candidates(sc, args.alpha, args.candidates, args.seed)
    solver = LocalSolver(sc)
    times, statuses, recheck = [], [], []
    for k in range(len(cand["tau_s"])):
        t0 = time.perf_counter()
        res = solver.solve(cand["lam0"][k], cand["tau_s"][k], cand["tau_f"][k], cand["terminal"][k], args.alpha,
                           mode=args.mode)
        times.append(time.perf_counter() - t0)
        statuses.append(res.status)
        if res.status == "converged":
            recheck.append(terminal_violation(sc, args.alpha, res.lam0, res.tau_s, res.terminal))
    conv = np.array(statuses) == "converged"
    print(json.dumps({"problem": args.problem, "alpha": args.alpha, "mode": args.mode,
                      "candidates": len(times), "converged": int(conv.sum()),
                      "convergence_rate": round(float(conv.mean()), 3),
                      "solve_s_median": round(float(np.median(times)), 3),
                      "solve_s_p90": round(float(np.percentile(times, 90)), 3),
                      "statuses": {s: statuses.count(s) for s in sorted(set(statuses))},
                      "reference_violation_max": max(recheck) if recheck else None,
                      "tolerance": sc.problem.feasibility_tolerance}))


if __name__ == "__main__":
    main()
