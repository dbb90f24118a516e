"""`lowthrust front`: the answer a mission designer reads at one thrust level alpha, the Pareto front of dv
against flight time, and its transfers.

    1. candidates  the store's solutions at alpha, and the model's samples there screened (upper path: solved in
                   feasible mode) on local processes until --budget core-minutes of sampling and search are spent;
                   on the lower path the front walk takes its share of the budget: steps from the first Pareto
                   layers of the candidates so far (workers.warm_starts.walk_costates), screened alike
    2. polish      where the problem's solver_mode is optimal: the candidates of the first Pareto layers solved
                   in optimal mode at their own shooting time tau_s (the fixed-time problem, tau_f free along the
                   target), so each front point is the locally most massive transfer at its flight time
    3. verify      every front candidate re-propagated with the independent DOP853 reference; a point that misses
                   the feasibility tolerance leaves the front
    4. write       front.csv (the front's rows with their costates, against tau_s and, where the final coast on
                   the manifold is part of the flight, against tau_s + tau_f), front.png (the front and the
                   trajectories of its cheapest point, its knee and its fastest point with the initial and target
                   orbits), oem/*.oem (CCSDS OEM ephemerides of every front point), summary.json

The store is only read. Bad input (alpha outside the problem's range, no model, a model of another problem,
budget <= 0) fails before any work with one line naming it."""
from __future__ import annotations

import json
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from core.metrics import front_candidates, hypervolume, pareto_mask
from core.problem import Problem
from core.progress import report
from core.records import HDR, HEADER, SOLUTION_COLUMNS, record_rows
from store.zarr_store import SolutionStore
from workers.polish import polish_rows
from workers.search import SolveSettings
from workers.warm_starts import walk_costates

from .front_config import SOURCES, FrontError, FrontInputs, flight_time, tof_reference
from .front_outputs import FrontResult, write_outputs
from .local_search import search_chunk
from .pool import pool_map, searcher_pool

POLISH_CHUNK = 4                          # rows per polishing task: the pool's workers share a front evenly


# -- inputs --------------------------------------------------------------------------------------------------


# -- the stages ----------------------------------------------------------------------------------------------
def store_candidates(inputs: FrontInputs) -> np.ndarray:
    """The stored solutions at alpha (HEADER columns)."""
    if inputs.solutions is None:
        return np.zeros((0, len(HEADER)))
    rows = SolutionStore.open(inputs.solutions).solutions()
    return rows[np.isclose(rows[:, SOLUTION_COLUMNS.index("alpha")], inputs.alpha), :len(HEADER)]


def _search_settings(problem: Problem) -> tuple[float, SolveSettings | None]:
    """(screening delta, solver settings) of the problem's path: the lower path takes screened samples at the
    feasibility tolerance as they are, the upper one solves them in feasible mode (polishing comes later)."""
    if problem.path == "lower":
        return problem.feasibility_tolerance, None
    return problem.delta, SolveSettings("feasible", problem.feasibility_tolerance, problem.solver_time_limit_s)


def _search(inputs: FrontInputs, pool, lam: np.ndarray) -> tuple[np.ndarray, float]:
    """The solution rows among initial costates lam at alpha, searched on the pool; the workers' CPU seconds."""
    problem = inputs.problem
    delta, solve = _search_settings(problem)
    good = "converged" if solve else "screened"
    parts = [(i, lam[i:i + 100], inputs.alpha, delta, solve) for i in range(0, len(lam), 100)]
    rows, cpu = [], 0.0
    for _, rec, cpu_s in pool_map(pool, search_chunk, parts):
        cpu += cpu_s
        rows.append(record_rows(rec, problem.m0_kg, rec["status"] == good))
    return (np.concatenate(rows) if rows else np.zeros((0, len(HEADER)))), cpu


def model_candidates(inputs: FrontInputs, pool, stored: np.ndarray, progress=sys.stderr) -> tuple[np.ndarray,
                                                                                                  np.ndarray, dict]:
    """The model's samples at alpha, searched chunk by chunk until (1 - walk share) of the budget of core-seconds
    (sampling CPU in this process, search CPU in the workers) is spent, then the front walk's steps from the
    first Pareto layers of the stored and found solutions until the rest is: (solution rows, their source index
    into SOURCES, counts)."""
    import trainer
    from trainer.data import costates_from_features

    cfg, problem = inputs.config, inputs.problem
    model = trainer.load(inputs.model)
    spent, samples, rows, chunk = 0.0, 0, [], 0
    model_budget = inputs.budget_s * (1 - cfg.walk.share)
    while spent < model_budget:
        t0 = time.process_time()          # the pool is idle meanwhile: torch's threads have the cores
        x = model.sample(inputs.alpha, cfg.chunk_samples, steps=... if cfg.dm_steps is None else cfg.dm_steps,
                         guidance=cfg.dm_guidance, seed=cfg.seed + chunk)
        spent += time.process_time() - t0
        found, cpu_s = _search(inputs, pool, costates_from_features(problem, x))
        spent += cpu_s
        rows.append(found)
        samples += len(x)
        chunk += 1
        report(progress, "front: model", min(spent, inputs.budget_s), inputs.budget_s,
               f"front: {samples} model samples, {sum(len(r) for r in rows)} solutions, {spent / 60:.2f} of "
               f"{inputs.budget_s / 60:g} core-min", " core-s")
    n_model = sum(len(r) for r in rows)
    walked = 0
    if cfg.walk.share > 0:
        span = _costate_span(inputs, np.concatenate([stored, *rows]))
        rng = np.random.default_rng(cfg.seed)
        step = (inputs.budget_s - spent) / cfg.walk.iterations
        for it in range(1, cfg.walk.iterations + 1):
            start = np.concatenate([stored, *rows])
            while len(start) and spent < model_budget + it * step:
                lam = walk_costates(start, span, cfg.walk.bandwidth, cfg.walk.layers, cfg.chunk_samples // 4, rng)
                found, cpu_s = _search(inputs, pool, lam)
                spent += cpu_s
                rows.append(found)
                walked += len(lam)
                report(progress, "front: walk", min(spent, inputs.budget_s), inputs.budget_s,
                       f"front: {walked} walk steps, {sum(len(r) for r in rows) - n_model} solutions, "
                       f"{spent / 60:.2f} of {inputs.budget_s / 60:g} core-min", " core-s")
    out = np.concatenate(rows) if rows else np.zeros((0, len(HEADER)))
    source = np.r_[np.full(n_model, SOURCES.index("dm")), np.full(len(out) - n_model, SOURCES.index("walk"))]
    return out, source, {"samples": samples, "solutions": n_model, "walk_steps": walked,
                         "walk_solutions": len(out) - n_model, "core_min": spent / 60}


def _costate_span(inputs: FrontInputs, found: np.ndarray) -> np.ndarray:
    """Each costate's 1-99 % span (7,) over the store's solutions at every level (the found ones where it holds
    none): the walk's step scale, as the evaluation's."""
    from core.metrics import costate_span
    rows = SolutionStore.open(inputs.solutions).solutions() if inputs.solutions is not None else found
    return costate_span(rows if len(rows) > 1 else found)


def _polish_chunk(searcher, args):
    t0 = time.process_time()
    rows, optimal = polish_rows(searcher, *args)
    return rows, optimal, time.process_time() - t0


def _verify_chunk(searcher, rows):
    from workers.actor import reference_violations
    t0 = time.process_time()
    return reference_violations(searcher.scenario, rows), time.process_time() - t0


def polish(inputs: FrontInputs, rows: np.ndarray, pool, progress=sys.stderr) -> tuple[np.ndarray, np.ndarray,
                                                                                    float]:
    """workers.polish on the pool, a few rows per task: (rows, the mask of those polished to a local optimum,
    the workers' CPU seconds)."""
    parts = [rows[i:i + POLISH_CHUNK] for i in range(0, len(rows), POLISH_CHUNK)]
    out, optimal, done, cpu = [], [], 0, 0.0
    tasks = [(part, inputs.alpha, inputs.config.polish.time_limit_s) for part in parts]
    for polished, ok, cpu_s in pool_map(pool, _polish_chunk, tasks):
        out.append(polished)
        optimal.append(ok)
        done += len(ok)
        cpu += cpu_s
        report(progress, "front: polish", done, len(rows), f"front: polished {done}/{len(rows)} in optimal mode, "
               f"{int(sum(o.sum() for o in optimal))} optimal")
    return np.concatenate(out), np.concatenate(optimal), cpu


def verify(rows: np.ndarray, pool) -> tuple[np.ndarray, float]:
    """(each row's terminal violation re-propagated with the DOP853 reference, in blocks on the pool; the
    workers' CPU seconds)."""
    if not len(rows):
        return np.zeros(0), 0.0
    blocks = np.array_split(rows, max(1, min(len(rows) // 8, 16)))
    parts = list(pool_map(pool, _verify_chunk, blocks))
    return np.concatenate([v for v, _ in parts]), sum(c for _, c in parts)


def front(inputs: FrontInputs, progress=sys.stderr) -> dict:
    """Run the stages and write the outputs; a summary of the front."""
    cfg, problem = inputs.config, inputs.problem
    t0 = time.perf_counter()
    stored = store_candidates(inputs)
    with searcher_pool(problem.id, cfg.workers) as pool:
        found, found_source, counts = model_candidates(inputs, pool, stored, progress)
        rows = np.concatenate([stored, found])
        source = np.r_[np.zeros(len(stored), int), found_source]
        if not len(rows):
            raise FrontError(f"no solution at alpha {inputs.alpha:g}: the store holds none there and the model's "
                             f"{counts['samples']} samples gave none in {counts['core_min']:.2f} core-min")
        polishing = cfg.polish_mode == "auto" and problem.solver_mode == "optimal"
        pick = front_candidates(rows[:, HDR["tau_s"]], rows[:, HDR["dv_mps"]],
                                cfg.polish.layers if polishing else 1,
                                cfg.polish.max_candidates if polishing else len(rows))
        cand, cand_source = rows[pick], source[pick]
        optimal, polish_s = np.zeros(len(cand), dtype=bool), 0.0
        if polishing:
            cand, optimal, polish_s = polish(inputs, cand, pool, progress)
        # the points of the front as found that the thinning left out: a polished front is never worse
        rest = np.setdiff1d(np.flatnonzero(pareto_mask(rows[:, HDR["tau_s"]], rows[:, HDR["dv_mps"]])), pick)
        cand, cand_source = np.concatenate([cand, rows[rest]]), np.r_[cand_source, source[rest]]
        optimal = np.r_[optimal, np.zeros(len(rest), dtype=bool)]
        violation, verify_s = verify(cand, pool)
    ok = violation <= problem.feasibility_tolerance
    if not ok.any():
        raise FrontError(f"none of the {len(cand)} front candidates at alpha {inputs.alpha:g} re-checks with the "
                         f"DOP853 reference at {problem.feasibility_tolerance:g}")
    cand, cand_source, optimal, violation = cand[ok], cand_source[ok], optimal[ok], violation[ok]
    tau, dv = cand[:, HDR["tau_s"]], cand[:, HDR["dv_mps"]]
    on_tau = pareto_mask(tau, dv)
    tof = flight_time(problem, cand)
    on_tof = pareto_mask(tof, dv) if tof is not None else np.zeros(len(cand), dtype=bool)
    keep = on_tau | on_tof
    order = np.flatnonzero(keep)[np.argsort(tau[keep])]
    result = FrontResult(problem, inputs.alpha, cand[order], cand_source[order], optimal[order], violation[order],
                         on_tau[order], on_tof[order])
    files = write_outputs(inputs, result, rows, progress)
    best = result.rows[np.argmin(result.rows[:, HDR["dv_mps"]])]
    summary = {"problem": problem.id, "alpha": inputs.alpha, "model": inputs.model, "store": inputs.solutions,
               "stored_solutions": len(stored), "model_samples": counts["samples"],
               "model_solutions": counts["solutions"], "walk_steps": counts["walk_steps"],
               "walk_solutions": counts["walk_solutions"], "model_core_min": round(counts["core_min"], 3),
               "candidates_polished": len(pick) if polishing else 0,
               "polish_core_min": round(polish_s / 60, 3), "verify_core_min": round(verify_s / 60, 3),
               "front_points": int(on_tau.sum()), "front_points_tof": int(on_tof.sum()) if tof is not None else None,
               "optimal_points": int(result.optimal[result.on_tau].sum()),
               "dropped_by_reference": int((~ok).sum()),
               "hypervolume": hypervolume(tau, dv, cfg.hypervolume_reference),
               "best": {"dv_mps": float(best[HDR["dv_mps"]]), "tau_s": float(best[HDR["tau_s"]]),
                        "tau_f": float(best[HDR["tau_f"]]), "m_f_kg": float(best[HDR["m_f"]])},
               "wall_s": round(time.perf_counter() - t0, 1), **files}
    if tof is not None:
        summary["hypervolume_tof"] = hypervolume(tof, dv, tof_reference(problem, cfg))
    settings = asdict(cfg) | {"oem_epoch": cfg.oem_epoch.isoformat()}
    Path(files["summary"]).write_text(json.dumps(summary | {"config": settings}, indent=2))
    return summary


