"""Local-solve timing from a fixed set of screened GTO candidates, for each SLSQP gradient in the same run
(variational equations with saltation beside central finite differences, the reference): the Jacobian's time
and its agreement, median and 90th-percentile solve time and the convergence rate, as one JSON line.
Candidates: ACT samples (seed) screened at the problem's delta until `--candidates` have passed; every solve is
single-threaded in this process.

    .venv/bin/python benchmarks/local_solve.py --alpha 0.5 --candidates 20 --mode feasible
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np

from workers.local_solve import LocalSolver
from workers.reference import terminal_violations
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
    solvers = {g: LocalSolver(dataclasses.replace(sc, problem=dataclasses.replace(sc.problem, solver_gradient=g)))
               for g in ("finite_differences", "variational")}
    out = {"problem": args.problem, "alpha": args.alpha, "mode": args.mode, "candidates": len(cand["tau_s"]),
           "tolerance": sc.problem.feasibility_tolerance}
    jac = {}
    for g, solver in solvers.items():
        jac[g], t0 = [], time.perf_counter()
        for k in range(len(cand["tau_s"])):
            x = np.r_[cand["tau_s"][k], cand["tau_f"][k], cand["lam0"][k][solver.lam_idx]]
            jac[g].append(solver.residuals(x, cand["lam0"][k], cand["terminal"][k], sc.problem.tmax(args.alpha),
                                           False)[2])
        out[f"jacobian_ms_{g}"] = round(1e3 * (time.perf_counter() - t0) / len(cand["tau_s"]), 2)
    out["jacobian_speedup"] = round(out["jacobian_ms_finite_differences"] / out["jacobian_ms_variational"], 2)
    out["jacobian_rel_diff_max"] = float(max(np.abs(a - b).max() / np.abs(a).max()
                                             for a, b in zip(jac["finite_differences"], jac["variational"])))
    for g, solver in solvers.items():
        times, statuses, converged = [], [], []
        for k in range(len(cand["tau_s"])):
            t0 = time.perf_counter()
            res = solver.solve(cand["lam0"][k], cand["tau_s"][k], cand["tau_f"][k], cand["terminal"][k],
                               args.alpha, mode=args.mode)
            times.append(time.perf_counter() - t0)
            statuses.append(res.status)
            if res.status == "converged":
                converged.append(res)
        # one lockstep re-check of every converged solution (the reference is slow one trajectory at a time)
        recheck = terminal_violations(sc, args.alpha, [r.lam0 for r in converged], [r.tau_s for r in converged],
                                      [r.terminal for r in converged]) if converged else []
        conv = np.array(statuses) == "converged"
        out[g] = {"converged": int(conv.sum()), "convergence_rate": round(float(conv.mean()), 3),
                  "solve_s_median": round(float(np.median(times)), 3),
                  "solve_s_p90": round(float(np.percentile(times, 90)), 3),
                  "statuses": {s: statuses.count(s) for s in sorted(set(statuses))},
                  "reference_violation_max": float(max(recheck)) if len(recheck) else None}
    out["solve_median_speedup"] = round(out["finite_differences"]["solve_s_median"]
                                        / out["variational"]["solve_s_median"], 2)
    print(json.dumps(out))

if __name__ == "__main__":
    main()
