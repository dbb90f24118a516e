"""Levenberg-Marquardt's damping settings against every warm-start method's candidates at GTO levels: each
method's starts (the model's, US, ACT, JITTER, CONTINUATION) screened once at its evaluation delta, then solved
under each setting START:SHRINK (workers/levenberg_marquardt.py: the first damping START |c(x0)|^2, the least factor an
accepted step multiplies it by SHRINK) with the evaluation's stall budgets, in lockstep batches of 250 as the
workers solve them. One JSON line per level, method and setting: converged and distinct solutions, propagations
without and with the Jacobian (the solve's cost, free of this VM's CPU noise) and the solve's CPU seconds.

    .venv/bin/python experiments/lm_damping.py --store S/training --model S/models/round_1.pt \\
        --settings 1e-3:0.1 1e-3:0.3333 1e-2:0.1
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

import workers.levenberg_marquardt as levenberg_marquardt
from core.metrics import costate_space, distinct_mask
from core.records import LAM
from store.zarr_store import SolutionStore
from trainer.data import costates_from_features
from trainer.model import load
from workers.samplers import draw, uniform_costates
from workers.scenario import scenario_for
from workers.search import Searcher, SolveSettings, records_from_screen
from workers.warm_starts import continuation_starts, jitter_costates, neighbour_pool, us_box

METHODS = ("dm", "us", "act", "jitter", "continuation")
# configs/evaluations/gto_laptop.yaml: screening delta and stall budget W per method (CONTINUATION is not screened)
DELTA = {"dm": 0.05, "us": 0.1, "act": 0.075, "jitter": 0.075}
STALL = {"dm": 10, "us": 30, "act": 45, "jitter": 30, "continuation": 30}


def candidates(method: str, args, searcher: Searcher, model, pool: np.ndarray, alpha: float) -> list[dict]:
    """Batches of screened candidates' records, or for CONTINUATION one batch of neighbouring solutions (n, 15)."""
    sc, rng = searcher.scenario, np.random.default_rng(args.seed)
    if method == "continuation":
        return [continuation_starts(pool)[rng.permutation(len(pool))[:args.continuation_starts]]]
    if method == "dm":
        k = args.projection_steps if alpha >= args.projection_from else 0
        lam = costates_from_features(sc.problem, model.sample(alpha, args.samples, steps=10, guidance=0.0,
                                                              seed=args.seed, interpolation="none",
                                                              projection=model.projection(k)))
    elif method == "us":
        lam = uniform_costates(us_box(pool), args.samples, rng)
    elif method == "act":
        lam = draw("act", sc, alpha, args.samples, rng)
    else:
        lam = jitter_costates(pool, args.bandwidth, args.samples, rng)
    out = []
    for lo in range(0, len(lam), 250):
        r = searcher.screener.screen(lam[lo:lo + 250], alpha, DELTA[method], first_match=True)
        out.append(records_from_screen(r, alpha, np.flatnonzero(r["feasible"])))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--store", required=True, help="training store (the neighbours of each level)")
    ap.add_argument("--model", required=True, help="checkpoint of the model's samples")
    ap.add_argument("--alphas", type=float, nargs="+", default=[0.8, 0.5])
    ap.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    ap.add_argument("--settings", nargs="+", default=["1e-3:0.1"], help="START:SHRINK pairs")
    ap.add_argument("--samples", type=int, default=1500)
    ap.add_argument("--continuation-starts", type=int, default=300)
    ap.add_argument("--bandwidth", type=float, default=1e-2, help="JITTER's, as the evaluation chose it")
    ap.add_argument("--projection-steps", type=int, default=10)
    ap.add_argument("--projection-from", type=float, default=0.7, help="the model's Tweedie projections at levels "
                    "from this one up (the evaluation's best rows: K 10 at 0.8, K 0 at 0.5)")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    sc = scenario_for("gto_halo")
    training = SolutionStore.open(args.store).solutions()
    free, ranges = costate_space(training)
    columns = [LAM.index(c) for c in free]
    model = load(args.model, problem=sc.problem.id)
    searcher = Searcher(sc)
    solver = searcher.solver("variational", 1e-7, "levenberg_marquardt")
    calls = {"values": 0, "residuals": 0}
    for name in calls:                      # count the rows each propagation call takes
        def counted(xs, *a, _call=getattr(solver, f"_{name}_many"), _name=name, **kw):
            calls[_name] += len(xs)
            return _call(xs, *a, **kw)
        setattr(solver, f"_{name}_many", counted)
    settings = [tuple(float(v) for v in s.split(":")) for s in args.settings]
    for alpha in args.alphas:
        pool = neighbour_pool(training, alpha)
        for method in args.methods:
            batches = candidates(method, args, searcher, model, pool, alpha)
            solve = SolveSettings(mode="feasible", tolerance=sc.problem.feasibility_tolerance,
                                  time_limit=sc.problem.solver_time_limit_s, stall=STALL[method],
                                  gradient="variational", feasible_solver="levenberg_marquardt", integrator_tol=1e-7)
            for start, shrink in settings:
                levenberg_marquardt.LM_DAMPING_START, levenberg_marquardt.LM_DAMPING_SHRINK = start, shrink
                calls.update(values=0, residuals=0)
                t0, found = time.process_time(), []
                for b in batches:
                    rec = (searcher.continue_from(b, alpha, solve) if method == "continuation"
                           else searcher.solve_records({k: v.copy() for k, v in b.items()}, alpha, solve))
                    found.append(rec["lam0"][rec["status"] == "converged"])
                seconds = time.process_time() - t0
                lam = np.vstack(found)
                distinct = int(distinct_mask(lam[:, columns], ranges, 1e-3).sum()) if len(lam) else 0
                print(json.dumps({"alpha": alpha, "method": method, "start": start, "shrink": shrink,
                                  "candidates": int(sum(len(b) if method == "continuation" else len(b["status"])
                                                        for b in batches)),
                                  "converged": len(lam), "distinct": distinct, "propagations": calls["values"],
                                  "jacobians": calls["residuals"], "solve_cpu_s": round(seconds, 2)}), flush=True)


if __name__ == "__main__":
    main()
