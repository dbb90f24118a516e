"""Local-solve timing from a fixed set of screened candidates, for each solver setting (SLSQP gradient, the
solve's integrator tolerance, the feasible phase's algorithm) in the same run: the Jacobian's time and its
agreement with the reference setting (the first: central finite differences at 1e-13 by default), a propagation
without it, the solve time distribution, evaluations, the convergence rate and converged solutions per core-minute
of solving, as one JSON line; then the same starts through `solve_many` (the feasible phases in lockstep, their
propagations on the solver's SIMD lanes, as a search batch solves them): its total CPU time beside the one-at-a-time
solves' and how many statuses agree. A setting is GRADIENT[:TOL[:FEASIBLE_SOLVER[:SECANT_RETRIES]]] (slsqp or
levenberg_marquardt; the rejected Levenberg-Marquardt steps from an updated Jacobian before the exact one, 0: the
exact one at once; defaults: the problem's, LM_SECANT_RETRIES).

Candidates: ACT samples (seed) screened at the problem's delta until `--candidates` have passed, or (`--model`)
the diffusion model's samples at alpha, screened the same way (the evaluation's DM starts). Every solve is
single-threaded in this process; times are this process's CPU time. Settings are GRADIENT:TOL, GRADIENT one of
finite_differences, variational (the first variational setting at a tolerance compiles ~1-3 min once per
machine, then heyoka's disk cache).

    .venv/bin/python benchmarks/local_solve.py --alpha 0.5 --candidates 20 --mode feasible
    .venv/bin/python benchmarks/local_solve.py --alpha 0.5 --candidates 100 --model M.pt --guidance 1 \\
        --stall 20 --settings finite_differences:1e-13 variational:1e-9
    .venv/bin/python benchmarks/local_solve.py --alpha 0.5 --candidates 40 --stall 30 \\
        --settings variational:1e-10:slsqp variational:1e-10:levenberg_marquardt
    .venv/bin/python benchmarks/local_solve.py --alpha 0.8 --candidates 100 --model M.pt --guidance 1 \\
        --interpolation none --stall 30 --settings variational:1e-10:levenberg_marquardt:0 \\
        variational:1e-10:levenberg_marquardt:2
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

from core.problem import FEASIBLE_SOLVERS, SOLVER_GRADIENTS
from trainer import INTERPOLATIONS
from trainer.data import costates_from_features
from trainer.model import load
from workers.local_solve import LocalSolver
from workers.reference import terminal_violations
from workers.samplers import draw
from workers.scenario import scenario_for
from workers.screening import Screener


def candidates(scenario, alpha: float, wanted: int, seed: int, model=None, guidance: float = 0.0,
               interpolation: str | None = None) -> dict:
    screener = Screener(scenario)
    rng = np.random.default_rng(seed)
    parts = []
    while sum(int(p["feasible"].sum()) for p in parts) < wanted:
        if model is None:
            lam = draw("act", scenario, alpha, 500, rng)
        else:
            lam = costates_from_features(scenario.problem, model.sample(alpha, 500, guidance=guidance,
                                                                        seed=int(rng.integers(2**31)),
                                                                        interpolation=interpolation))
        r = screener.screen(lam, alpha)
        parts.append({k: v[r["feasible"]] for k, v in r.items()})
    return {k: np.concatenate([p[k] for p in parts])[:wanted] for k in parts[0]}


def setting(text: str) -> tuple[str, float | None, str | None, int | None]:
    gradient, _, rest = text.partition(":")
    tol, _, rest = rest.partition(":")
    feasible, _, retries = rest.partition(":")
    if gradient not in SOLVER_GRADIENTS:
        raise argparse.ArgumentTypeError(f"{text!r}: the gradient must be one of {', '.join(SOLVER_GRADIENTS)}")
    if feasible and feasible not in FEASIBLE_SOLVERS:
        raise argparse.ArgumentTypeError(f"{text!r}: the feasible solver must be one of {', '.join(FEASIBLE_SOLVERS)}")
    if retries and not retries.isdigit():
        raise argparse.ArgumentTypeError(f"{text!r}: the secant retries must be an integer >= 0")
    return gradient, float(tol) if tol else None, feasible or None, int(retries) if retries else None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--problem", default="gto_halo")
    ap.add_argument("--alpha", type=float, default=0.5)
    ap.add_argument("--candidates", type=int, default=20)
    ap.add_argument("--mode", default="feasible", choices=("feasible", "optimal"))
    ap.add_argument("--model", help="a checkpoint: its screened samples at alpha are the starts (default: ACT)")
    ap.add_argument("--guidance", type=float, default=0.0)
    ap.add_argument("--interpolation", choices=INTERPOLATIONS, help="the model's alpha_interpolation instead of "
                    "its config's")
    ap.add_argument("--stall", type=int, help="SLSQP stall budget [evaluations] (default: the problem's)")
    ap.add_argument("--settings", type=setting, nargs="+",
                    default=[("finite_differences", None, None, None), ("variational", None, None, None)],
                    help="GRADIENT[:TOL[:FEASIBLE_SOLVER[:SECANT_RETRIES]]] (defaults: the problem's "
                    "search.solver_tol and search.feasible_solver, LM_SECANT_RETRIES)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    sc = scenario_for(args.problem)
    model = load(args.model, problem=sc.problem.id) if args.model else None
    cand = candidates(sc, args.alpha, args.candidates, args.seed, model, args.guidance, args.interpolation)
    n = len(cand["tau_s"])
    solvers = {f"{g}:{tol or sc.problem.solver_tol:g}:{fs or sc.problem.feasible_solver}"
               + ("" if k is None else f":{k}"):
               LocalSolver(sc, tol=tol, gradient=g, feasible_solver=fs, secant_retries=k)
               for g, tol, fs, k in args.settings}
    out = {"problem": args.problem, "alpha": args.alpha, "mode": args.mode, "starts": "dm" if model else "act",
           "candidates": n, "tolerance": sc.problem.feasibility_tolerance}
    tmax = sc.problem.tmax(args.alpha)
    jac = {}
    for name, solver in solvers.items():
        xs = [np.r_[cand["tau_s"][k], cand["tau_f"][k], cand["lam0"][k][solver.map.lam_idx]] for k in range(n)]
        jac[name], t0 = [], time.process_time()
        for k, x in enumerate(xs):
            jac[name].append(solver.map.residuals(x, cand["lam0"][k], cand["terminal"][k], tmax, False)[2])
        out[name] = {"evaluation_ms": round(1e3 * (time.process_time() - t0) / n, 2)}
        t0 = time.process_time()            # a Levenberg-Marquardt trial point: the propagation alone
        for k, x in enumerate(xs):
            solver.map.values(x, cand["lam0"][k], cand["terminal"][k], tmax, False)
        out[name]["state_only_ms"] = round(1e3 * (time.process_time() - t0) / n, 2)
    first = next(iter(solvers))
    for name, solver in solvers.items():
        res = out[name]
        res["jacobian_rel_diff_max"] = float(max(np.abs(a - b).max() / np.abs(a).max()
                                                 for a, b in zip(jac[first], jac[name])))
        times, statuses, evaluations, converged = [], [], [], []
        for k in range(n):
            t0 = time.process_time()
            r = solver.solve(cand["lam0"][k], cand["tau_s"][k], cand["tau_f"][k], cand["terminal"][k],
                             args.alpha, mode=args.mode, stall=args.stall)
            times.append(time.process_time() - t0)
            statuses.append(r.status)
            evaluations.append(r.evaluations)
            if r.status == "converged":
                converged.append(r)
        # one lockstep re-check of every converged solution (the reference is slow one trajectory at a time)
        recheck = terminal_violations(sc, args.alpha, [r.lam0 for r in converged], [r.tau_s for r in converged],
                                      [r.terminal for r in converged]) if converged else []
        verified = int(np.sum(np.asarray(recheck) <= sc.problem.feasibility_tolerance))
        res.update({"converged": len(converged), "convergence_rate": round(len(converged) / n, 3),
                    "reference_verified": verified,
                    "solve_s_median": round(float(np.median(times)), 4),
                    "solve_s_p90": round(float(np.percentile(times, 90)), 4),
                    "evaluations_median": float(np.median(evaluations)),
                    "verified_per_core_minute": round(60 * verified / sum(times), 1),
                    "statuses": {s: statuses.count(s) for s in sorted(set(statuses))},
                    # optimal mode: how many ended at NLopt's KKT verdict, and the final mass they reached
                    "optimal": sum(r.optimal for r in converged),
                    "m_f_mean": round(float(np.mean([r.m_f for r in converged])), 6) if converged else None,
                    "reference_violation_max": float(max(recheck)) if len(recheck) else None})
        # the same starts through solve_many: the feasible phases in lockstep on the solver's SIMD lanes (what a
        # search batch runs), beside the one-at-a-time solves above
        starts = [(cand["lam0"][k], cand["tau_s"][k], cand["tau_f"][k], cand["terminal"][k]) for k in range(n)]
        solver.solve_many(starts[:2], args.alpha, mode=args.mode, stall=args.stall)   # compiles the lanes' integrators
        t0 = time.process_time()
        many = solver.solve_many(starts, args.alpha, mode=args.mode, stall=args.stall)
        seconds = time.process_time() - t0
        good = [r for r in many if r.status == "converged"]
        recheck = terminal_violations(sc, args.alpha, [r.lam0 for r in good], [r.tau_s for r in good],
                                      [r.terminal for r in good]) if good else []
        lock_verified = int(np.sum(np.asarray(recheck) <= sc.problem.feasibility_tolerance))
        res["lockstep"] = {"lanes": solver.lanes, "converged": len(good), "reference_verified": lock_verified,
                           "solve_s_total": round(seconds, 3),
                           "verified_per_core_minute": round(60 * lock_verified / seconds, 1),
                           "speedup_over_one_at_a_time": round(sum(times) / seconds, 2),
                           "same_statuses": sum(a == b.status for a, b in zip(statuses, many))}
        res["evaluation_speedup"] = round(out[first]["evaluation_ms"] / res["evaluation_ms"], 2)
        res["solve_median_speedup"] = round(out[first]["solve_s_median"] / res["solve_s_median"], 2)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
