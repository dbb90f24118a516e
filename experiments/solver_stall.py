"""Converged solutions (and distinct ones, merged as in the evaluation) per core-minute under the upper path's
settings, replayed for the warm starts of one method at one level: stall budgets W of the feasible phase and
screening tolerances delta, for each feasible-phase algorithm (SLSQP, Levenberg-Marquardt). Every start is screened
once at the largest delta (delta_c,min is exact below it) and every candidate below it solved once without a budget
while the violation and the CPU time after each evaluation are traced; a pair (delta, W) is then replayed: the
candidates below delta, each solve cut where the rule W would have stopped it (exact: a solve stopped by the rule is
a prefix of the full solve, so its solution is the full solve's). Costs: this process's CPU time for the screening
of all samples at that delta (each delta screened on its own), plus each solve's time up to its stop; the model's
sampling is not counted. One JSON line per method and feasible solver.

    .venv/bin/python experiments/solver_stall.py --store out/runs/gto_laptop.zarr --model out/models/gto_laptop.pt \\
        --alpha 0.8 --methods dm us jitter --samples 1500
    .venv/bin/python experiments/solver_stall.py --store S/training --model S/models/round_2.pt --alpha 0.8 \\
        --methods dm us jitter reuse act --deltas 0.05 0.075 0.1 --budgets 0 20 --interpolation none \\
        --gradient variational --solver-tol 1e-10 --feasible-solvers slsqp levenberg_marquardt
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

from core.metrics import costate_space, distinct_mask
from core.problem import FEASIBLE_SOLVERS, SOLVER_GRADIENTS
from core.records import LAM
from store.zarr_store import SolutionStore
from trainer import INTERPOLATIONS
from trainer.data import costates_from_features
from trainer.model import load
from workers.local_solve import LocalSolver
from workers.samplers import draw, uniform_costates
from workers.scenario import scenario_for
from workers.screening import Screener
from workers.solve_run import STALL_FACTOR
from workers.warm_starts import jitter_costates, neighbour_pool, reuse_costates, us_box

METHODS = ("dm", "us", "jitter", "reuse", "act")


def starts(method: str, args, scenario, rng, training: np.ndarray) -> np.ndarray:
    if method == "dm":
        model = load(args.model, problem=scenario.problem.id)
        x = model.sample(args.alpha, args.samples, guidance=args.guidance, seed=args.seed, eta=args.eta,
                         interpolation=args.interpolation, projection=model.projection(args.projection_steps))
        return costates_from_features(scenario.problem, x[model.apart(x, args.separation)] if args.separation else x)
    if method == "act":
        return draw("act", scenario, args.alpha, args.samples, rng)
    pool = neighbour_pool(training, args.alpha)
    if method == "us":
        return uniform_costates(us_box(pool), args.samples, rng)
    if method == "reuse":
        return reuse_costates(pool)
    return jitter_costates(pool, args.bandwidth, args.samples, rng)


def screened(scenario, lam: np.ndarray, alpha: float, deltas: list[float]) -> tuple[dict[float, float], dict]:
    """({delta: screening CPU seconds}, the screening at the largest delta, which holds every candidate)."""
    screener = Screener(scenario)
    screen_s = {}
    for delta in sorted(deltas):
        t0 = time.process_time()
        r = screener.screen(lam, alpha, delta)
        screen_s[delta] = time.process_time() - t0
    return screen_s, r


def traced_solves(r: dict, alpha: float, solver: LocalSolver) -> list[dict]:
    """One {delta_min, converged, seconds, trace, elapsed, lam0} per candidate of the screening r; trace and
    elapsed: the violation and the solve's CPU seconds after each evaluation the stall rule counts, with the
    Jacobian or without."""
    calls = {"residuals": solver.map.residuals, "values": solver.map.values}
    out = []
    try:
        for k in np.flatnonzero(r["feasible"]):
            trace: list[float] = []
            elapsed: list[float] = []
            t0 = time.process_time()

            def traced(call):
                def wrapped(x, *a, **kw):
                    value = call(x, *a, **kw)
                    if np.all(np.isfinite(value[0])):           # what the solver's stall rule sees
                        trace.append(float(np.max(np.abs(value[0]))))
                        elapsed.append(time.process_time() - t0)
                    return value
                return wrapped
            for name, call in calls.items():
                setattr(solver.map, name, traced(call))
            res = solver.solve(r["lam0"][k], r["tau_s"][k], r["tau_f"][k], r["terminal"][k], alpha, mode="feasible",
                               stall=0)
            out.append({"delta_min": float(r["delta_min"][k]), "converged": res.status == "converged",
                        "seconds": time.process_time() - t0, "trace": trace, "elapsed": elapsed, "lam0": res.lam0[:6]})
    finally:                                            # the solver's own methods back, even on an error
        for name, call in calls.items():
            setattr(solver.map, name, call)
    return out


def replay(solves: list[dict], budget: int, tolerance: float, delta: float = np.inf) -> tuple[list[dict], float]:
    """(the solves that converge, solve seconds) had the stall budget been in force and the screening at delta."""
    solutions, seconds = [], 0.0
    for s in solves:
        if s.get("delta_min", 0.0) >= delta:
            continue
        least = np.minimum.accumulate(np.array(s["trace"]))
        stop = next((i for i in range(budget, len(least))
                     if least[i] > tolerance * 0.5 and least[i] > STALL_FACTOR * least[i - budget]), None) \
            if budget else None
        if stop is None:
            solutions += [s] if s["converged"] else []
            seconds += s["seconds"]
        else:
            seconds += s["elapsed"][stop]
    return solutions, seconds


def replay_table(solves: list[dict], screen_s: dict, deltas: list[float], budgets: list[int], tol: float,
                 columns: list[int], ranges: np.ndarray, fraction: float) -> dict:
    """{delta: candidates, screening seconds, median evaluations and, per budget W, (distinct) solutions and their
    rate per core-minute}."""
    per_delta = {}
    for delta in deltas:
        below = [s for s in solves if s["delta_min"] < delta]
        evals = [len(s["trace"]) for s in below if s["converged"]]
        row = {"candidates": len(below), "screen_core_s": round(screen_s[delta], 1),
               "converged_evaluations_median": float(np.median(evals)) if evals else None, "budgets": {}}
        for w in budgets:
            converged, solve_s = replay(solves, w, tol, delta)
            n = len(converged)
            distinct = int(distinct_mask(np.array([s["lam0"][columns] for s in converged]).reshape(n, -1),
                                         ranges, fraction).sum())
            row["budgets"][str(w) if w else "off"] = {
                "solutions": n, "distinct": distinct, "solve_core_s": round(solve_s, 1),
                "per_core_minute": round(60 * n / (screen_s[delta] + solve_s), 1),
                "distinct_per_core_minute": round(60 * distinct / (screen_s[delta] + solve_s), 1)}
        per_delta[f"{delta:g}"] = row
    return per_delta


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--problem", default="gto_halo")
    ap.add_argument("--store", required=True, help="training store (the neighbours of alpha for US, JITTER, REUSE)")
    ap.add_argument("--model", help="checkpoint for method dm")
    ap.add_argument("--alpha", type=float, default=0.8)
    ap.add_argument("--methods", nargs="+", default=["dm", "us", "jitter"], choices=METHODS)
    ap.add_argument("--samples", type=int, default=1500, help="starts per method (REUSE: its pool, once)")
    ap.add_argument("--guidance", type=float, default=1.0)
    ap.add_argument("--eta", type=float, help="the model's DDIM stochasticity (default: its config's)")
    ap.add_argument("--separation", type=float, default=0.0, help="drop the model's samples within this fraction "
                    "of its normaliser's span of an earlier one (Model.apart)")
    ap.add_argument("--projection-steps", type=int, help="the model's Tweedie projections K after sampling "
                    "(0: none; default: its config's)")
    ap.add_argument("--interpolation", choices=INTERPOLATIONS, help="the model's alpha_interpolation (default: its "
                    "config's)")
    ap.add_argument("--bandwidth", type=float, default=3e-3)
    ap.add_argument("--budgets", type=int, nargs="+", default=[0, 60, 40, 30, 20, 15])
    ap.add_argument("--deltas", type=float, nargs="+", help="screening tolerances (default: the problem's delta)")
    ap.add_argument("--gradient", choices=SOLVER_GRADIENTS, help="SLSQP gradient (default: the problem's)")
    ap.add_argument("--solver-tol", type=float, help="the solve's integrator tolerance (default: the problem's)")
    ap.add_argument("--feasible-solvers", nargs="+", choices=FEASIBLE_SOLVERS, help="the feasible phase's algorithms, "
                    "each replayed on the same starts (default: the problem's)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--distinct-fraction", type=float, default=1e-3, help="solutions closer than this fraction of "
                    "the training costates' ranges (inf-norm) count once, as in the evaluation")
    args = ap.parse_args()
    training = SolutionStore.open(args.store).solutions()
    free, ranges = costate_space(training)
    columns = [LAM.index(c) for c in free]
    scenario = scenario_for(args.problem)
    tol = scenario.problem.feasibility_tolerance
    deltas = args.deltas or [scenario.problem.delta]
    solvers = {name: LocalSolver(scenario, tol=args.solver_tol, gradient=args.gradient, feasible_solver=name)
               for name in args.feasible_solvers or [scenario.problem.feasible_solver]}
    for method in args.methods:
        lam = starts(method, args, scenario, np.random.default_rng(args.seed), training)
        screen_s, r = screened(scenario, lam, args.alpha, deltas)
        for feasible, solver in solvers.items():            # the same starts and screening for each
            solves = traced_solves(r, args.alpha, solver)
            per_delta = replay_table(solves, screen_s, deltas, args.budgets, tol, columns, ranges,
                                     args.distinct_fraction)
            out = {"method": method, "feasible_solver": feasible, "alpha": args.alpha, "samples": len(lam)}
            row = {**out, **per_delta[f"{deltas[0]:g}"]} if len(deltas) == 1 else {**out, "deltas": per_delta}
            print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
