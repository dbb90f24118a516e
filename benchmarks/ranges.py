"""Sampling ranges found by the pilot search (act: auto) against the ranges a problem YAML writes, in one run:
the pilot at each level (its samples and CPU counted), then at each level the problem's path (`lowthrust search`:
Europa's lower path screens at the feasibility tolerance, GTO's upper path screens and solves) on the same
number of ACT samples from each set of ranges. Per level and set: solutions, the feasibility ratio, the ratio
with the level's pilot samples charged to it (the pilot's own feasible samples not counted), CPU seconds,
solutions per CPU-second with the level's pilot CPU charged, distinct solutions (tau_s, dv merged at 1 % of their joint span) and the dv and tau_s spans.
One JSON line per level, then a summary line; the ranges found are printed beside the written ones on stderr.

    .venv/bin/python benchmarks/ranges.py --problem europa_dro --alphas 0.15 0.55 0.95 --samples 4000
    .venv/bin/python benchmarks/ranges.py --problem gto_halo --alphas 0.05 0.45 0.95 --samples 2000
"""
from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

from cluster.local_search import find_ranges_locally, run_search
from core.metrics import distinct_mask
from workers.ranges import problem_ranges
from workers.scenario import scenario_for
from workers.search import SolveSettings


def solutions(run, solve) -> dict:
    rec = run.records
    good = rec["status"] == ("converged" if solve else "screened")
    return {"tau_s": rec["tau_s"][good], "dv": rec["dv_mps"][good], "cpu_s": run.cpu_s}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--problem", required=True)
    ap.add_argument("--alphas", type=float, nargs="+", required=True)
    ap.add_argument("--samples", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = ap.parse_args()
    scenario = scenario_for(args.problem)
    p = scenario.problem
    hand = problem_ranges(scenario)
    auto, pilot_wall = find_ranges_locally(args.problem, args.workers, alphas=args.alphas)
    print("found by the pilot:\n" + auto.table() + "\nwritten in the problem:\n" + hand.table(), file=sys.stderr)
    solve = None
    if p.path == "upper":
        solve = SolveSettings(p.solver_mode, p.feasibility_tolerance, p.solver_time_limit_s)
    delta = p.delta if solve else p.feasibility_tolerance
    spent = {lv["alpha"]: lv for lv in auto.pilot}
    rows = []
    for alpha in args.alphas:
        got = {name: solutions(run_search(args.problem, alpha, "act", args.samples, args.seed, delta, args.workers,
                                          solve, progress=None, ranges=r), solve)
               for name, r in (("written", hand), ("found", auto))}
        span = np.ptp(np.concatenate([np.stack([g["tau_s"], g["dv"]], 1) for g in got.values()]), axis=0) \
            if sum(len(g["dv"]) for g in got.values()) > 1 else np.ones(2)
        row = {"problem": p.id, "alpha": alpha, "samples": args.samples, "pilot": spent[alpha]}
        for name, g in got.items():
            n = len(g["dv"])
            charged = (spent[alpha]["samples"], spent[alpha]["cpu_s"]) if name == "found" else (0.0, 0.0)
            row[name] = {"solutions": n, "ratio": n / args.samples,
                         "ratio_with_pilot": n / (args.samples + charged[0]),
                         "cpu_s": round(g["cpu_s"], 1), "per_cpu_s_with_pilot": n / (g["cpu_s"] + charged[1]),
                         "distinct": int(distinct_mask(np.stack([g["tau_s"], g["dv"]], 1), span, 0.01).sum()),
                         "dv_mps": [round(float(g["dv"].min()), 1), round(float(g["dv"].max()), 1)] if n else None,
                         "tau_s": [round(float(g["tau_s"].min()), 2), round(float(g["tau_s"].max()), 2)] if n else None}
        w, a = row["written"], row["found"]
        row["ratio_found_over_written"] = a["ratio_with_pilot"] / w["ratio"] if w["ratio"] else None
        rows.append(row)
        print(json.dumps(row), flush=True)
    print(json.dumps({"problem": p.id, "pilot_samples": auto.pilot_samples, "pilot_cpu_s": round(auto.pilot_cpu_s, 1),
                      "pilot_wall_s": round(pilot_wall, 1), "pilot_levels": list(auto.pilot),
                      "ratio_found_over_written": [r["ratio_found_over_written"] for r in rows]}))


if __name__ == "__main__":
    main()
