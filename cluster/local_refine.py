"""Tolerance refinement (the paper's table): re-solve given solutions at each tighter feasibility tolerance,
each warm started from the given solution, on all local cores."""
from __future__ import annotations

import sys
import time

import numpy as np

from cluster.pool import process_map
from core.progress import report
from core.records import HDR
from workers.search import Searcher


def _solve_row(searcher: Searcher, args):
    row, tolerances, mode, time_limit = args
    out = []
    for tol in tolerances:
        res = searcher.solver().solve(row[HDR["lr1"]:HDR["lm"] + 1], row[HDR["tau_s"]], row[HDR["tau_f"]],
                                      row[HDR["rf1"]:HDR["vf3"] + 1], row[HDR["alpha"]], mode=mode,
                                      tolerance=tol, time_limit=time_limit)
        out.append((res.status, res.violation, res.time_s))
    return out


def refine(problem, rows: np.ndarray, tolerances: list[float], mode: str, time_limit: float, workers: int,
           progress=sys.stderr) -> dict:
    """Convergence rate per tolerance, with the implied maximum position [m] and velocity [m/s] errors."""
    t0 = time.perf_counter()
    results = []
    items = [(row, tolerances, mode, time_limit) for row in rows]
    for i, r in enumerate(process_map(problem.id, _solve_row, items, workers)):
        results.append(r)
        ok = [sum(res[k][0] == "converged" for res in results) for k in range(len(tolerances))]
        report(progress, "refine", i + 1, len(rows), f"solutions {i + 1}/{len(rows)}, converged per tolerance {ok}",
               " solutions")
    status = np.array([[res[0] for res in r] for r in results]).reshape(len(rows), len(tolerances))
    solve_s = np.array([[res[2] for res in r] for r in results]).reshape(len(rows), len(tolerances))
    rate = (status == "converged").mean(axis=0) if len(rows) else np.zeros(len(tolerances))
    return {"solutions": len(rows), "mode": mode, "time_limit_s": time_limit, "tolerances": list(tolerances),
            "convergence_rate": [round(float(r), 4) for r in rate],
            "max_position_error_m": [t * problem.du_km * 1e3 for t in tolerances],
            "max_velocity_error_mps": [t * problem.vu_mps for t in tolerances],
            "solve_s_median": [float(np.median(solve_s[:, k])) if len(rows) else None
                               for k in range(len(tolerances))],
            "wall_s": round(time.perf_counter() - t0, 2)}
