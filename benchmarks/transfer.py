"""Transfer between systems: CPU seconds to the first N DOP853-verified solutions of a problem at each level, from
a model trained on another problem (its costates carried through the ACT controls, workers.transfer), against ACT
from the ranges the pilot search finds (act: auto), the pilot's CPU charged to ACT.

Both draw chunks of initial costates and search them over the local cores (`lowthrust screen`/`search`'s process
pool) until N of their solutions meet the problem's feasibility tolerance in the DOP853 reference; the CPU of
the chunk that passes N is charged pro rata up to the sample that gave the N-th. The model's CPU is its sampling
(torch, all threads) and the carry; its training on the other problem is not charged (it exists before the new
problem does). The verification itself is not charged to either. One JSON line per level, then a summary.

    .venv/bin/python benchmarks/transfer.py --model out/campaigns/europa_laptop.zarr/models/round_2.pt \\
        --problem titan_dro --alphas 0.6 0.8 1.0
"""
from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

import trainer
from cluster.local_search import find_ranges_locally, search_costates
from core.metrics import distinct_mask
from trainer.data import costates_from_features
from workers.reference import terminal_violations
from workers.samplers import draw
from workers.scenario import scenario_for
from workers.search import SolveSettings
from workers.transfer import carry_costates, check_carry


def first_solutions(problem: str, alpha: float, costates, target: int, chunk: int, max_samples: int,
                    workers: int) -> dict:
    """Search chunks of costates(k, i) -> (lam (k, 7), CPU s of drawing them) at alpha until `target` solutions
    are DOP853-verified or max_samples are spent."""
    scenario = scenario_for(problem)
    p = scenario.problem
    solve = SolveSettings(p.solver_mode, p.feasibility_tolerance, p.solver_time_limit_s) if p.path == "upper" \
        else None
    delta = p.delta if solve else p.feasibility_tolerance
    cpu = draw_cpu = 0.0
    samples, found, i = 0, [], 0
    while samples < max_samples and len(found) < target:
        lam, draw_s = costates(chunk, i)
        run = search_costates(problem, lam, alpha, delta, workers, solve, progress=None)
        rec = run.records
        good = np.flatnonzero(rec["status"] == ("converged" if solve else "screened"))
        ok = good[terminal_violations(scenario, alpha, rec["lam0"][good], rec["tau_s"][good],
                                      rec["terminal"][good]) <= p.feasibility_tolerance]
        ok = ok[np.argsort(rec["sample"][ok])]
        need = target - len(found)
        share = 1.0 if len(ok) < need else (rec["sample"][ok[need - 1]] + 1) / len(lam)
        cpu += share * (run.cpu_s + draw_s)
        draw_cpu += share * draw_s
        samples += int(round(share * len(lam)))
        found += [(rec["tau_s"][j], rec["dv_mps"][j]) for j in ok[:need]]
        i += 1
    tau, dv = np.array(found).reshape(-1, 2).T
    span = np.ptp(np.stack([tau, dv], 1), axis=0) if len(found) > 1 else np.ones(2)
    distinct = int(np.sum(distinct_mask(np.stack([tau, dv], 1), np.maximum(span, 1e-12), 0.01))) if found else 0
    return {"solutions": len(found), "reached": len(found) >= target, "samples": samples,
            "cpu_s": round(cpu, 1), "draw_cpu_s": round(draw_cpu, 1),
            "dv_min": float(dv.min()) if found else None, "dv_median": float(np.median(dv)) if found else None,
            "tau_s": [float(tau.min()), float(tau.max())] if found else None, "distinct": distinct}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", required=True, help="checkpoint trained on the source problem")
    ap.add_argument("--problem", required=True, help="the problem the costates are carried to")
    ap.add_argument("--alphas", type=float, nargs="+", required=True)
    ap.add_argument("--target", type=int, default=100, help="verified solutions to reach per level and method")
    ap.add_argument("--act-chunk", type=int, default=2000)
    ap.add_argument("--model-chunk", type=int, default=500)
    ap.add_argument("--max-samples", type=int, default=200_000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = ap.parse_args()
    model = trainer.load(args.model, device="cpu")
    source, target = scenario_for(model.meta["problem"]), scenario_for(args.problem)
    check_carry(source, target)
    rows = []
    for alpha in args.alphas:
        ranges, _ = find_ranges_locally(args.problem, args.workers, progress=None, alphas=[alpha])
        pilot = next(lv for lv in ranges.pilot if lv["alpha"] == alpha)

        def act(k, i, alpha=alpha, ranges=ranges):
            t0 = time.process_time()
            lam = draw("act", target, alpha, k, np.random.default_rng([args.seed, i]), ranges)
            return lam, time.process_time() - t0

        def carried(k, i, alpha=alpha):
            t0 = time.process_time()
            x = model.sample(alpha, k, seed=args.seed * 1_000_003 + i)
            lam = carry_costates(costates_from_features(source.problem, x), source, target, alpha)
            return lam, time.process_time() - t0

        a = first_solutions(args.problem, alpha, act, args.target, args.act_chunk, args.max_samples, args.workers)
        a["pilot_cpu_s"] = round(pilot["cpu_s"], 1)
        a["cpu_s_with_pilot"] = round(a["cpu_s"] + pilot["cpu_s"], 1)
        m = first_solutions(args.problem, alpha, carried, args.target, args.model_chunk, args.max_samples,
                            args.workers)
        row = {"problem": args.problem, "source": source.problem.id, "alpha": alpha, "target": args.target,
               "act_auto": a, "transfer": m,
               "cpu_ratio": round(a["cpu_s_with_pilot"] / m["cpu_s"], 2) if a["reached"] and m["reached"] else None}
        rows.append(row)
        print(json.dumps(row), flush=True)
    ratios = [r["cpu_ratio"] for r in rows if r["cpu_ratio"]]
    print(json.dumps({"summary": {"problem": args.problem, "source": source.problem.id, "model": args.model,
                                  "cpu_ratio": ratios, "cpu_ratio_min": min(ratios) if ratios else None}}))


if __name__ == "__main__":
    main()
