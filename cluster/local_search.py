"""The search over all local cores with a process pool (no Ray): the `lowthrust screen` and `lowthrust search`
jobs. Costates are drawn in the parent from one seeded generator and screened in fixed chunks, so the result
does not depend on the number of workers; each worker process builds its scenario, compiled flows and solver
once (cluster.pool)."""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import numpy as np

from cluster.pool import process_map
from core.progress import report
from workers.pilot import LevelRange, level_range
from workers.ranges import SamplingRanges, find_ranges
from workers.samplers import draw
from workers.scenario import scenario_for
from workers.search import Searcher, SolveSettings, concat_records

CHUNK = 100


def search_chunk(searcher: Searcher, args):
    """(screening, records, CPU seconds) of one chunk (offset, lam, alpha, delta, solve) of samples."""
    offset, lam, alpha, delta, solve = args
    t0 = time.process_time()
    screened, records = searcher.run(lam, alpha, delta, solve)
    records["sample"] = records["sample"] + offset
    return screened, records, time.process_time() - t0


@dataclass
class SearchRun:
    screened: dict          # the screening result of every sample (see Screener.screen)
    records: dict           # every sample that passed: as screened, or its solver attempt
    wall_s: float
    cpu_s: float
    workers: int


def run_search(problem: str, alpha: float, sampler: str, samples: int, seed: int, delta: float | None,
               workers: int, solve: SolveSettings | None = None, progress=sys.stderr,
               ranges: SamplingRanges | None = None) -> SearchRun:
    """The search of `samples` costates drawn from a sampler (ranges: its sampling ranges, default the
    problem's own)."""
    scenario = scenario_for(problem)
    lam = draw(sampler, scenario, alpha, samples, np.random.default_rng(seed), ranges)
    return search_costates(problem, lam, alpha, delta, workers, solve, progress)


def _pilot_level(searcher: Searcher, task: tuple) -> LevelRange:
    alpha, seed, start = task
    return level_range(searcher.screener, alpha, searcher.scenario.problem.pilot, seed, start)


def find_ranges_locally(problem: str, workers: int, progress=sys.stderr, alphas=None,
                        known: SamplingRanges | None = None) -> tuple[SamplingRanges, float]:
    """The pilot search (workers.ranges.find_ranges) at the given levels (default: the pilot's levels), one level
    per local process: (the ranges found, wall seconds)."""
    t0 = time.perf_counter()

    def run_levels(tasks):
        out = []
        for lv in process_map(problem, _pilot_level, tasks, min(workers, len(tasks))):
            out.append(lv)
            report(progress, "pilot", len(out), len(tasks), f"alpha {lv.alpha:g}: {lv.feasible} feasible of "
                   f"{lv.samples} samples, {lv.generations} generations, {lv.cpu_s:.0f} s CPU", " levels")
        return out

    return find_ranges(scenario_for(problem), run_levels, alphas, known), time.perf_counter() - t0


def search_costates(problem: str, lam: np.ndarray, alpha: float, delta: float | None, workers: int,
                    solve: SolveSettings | None = None, progress=sys.stderr) -> SearchRun:
    """The search of given initial costates lam (n, 7) over `workers` local processes."""
    delta = scenario_for(problem).problem.delta if delta is None else delta
    samples = len(lam)
    chunks = [(i, lam[i:i + CHUNK], alpha, delta, solve) for i in range(0, samples, CHUNK)]
    t0 = time.perf_counter()
    screened, records, cpu, done, passed, good, last = [], [], 0.0, 0, 0, 0, 0.0
    for s, r, cpu_s in process_map(problem, search_chunk, chunks, workers):
        screened.append(s)
        records.append(r)
        cpu += cpu_s
        done += len(s["feasible"])
        passed += len(r["status"])
        good += int(np.sum(r["status"] == ("converged" if solve else "screened")))
        now = time.perf_counter() - t0
        if now - last > 2.0 or done == samples:
            last = now
            solved = f", converged {good}" if solve else ""
            report(progress, "search" if solve else "screen", done, samples,
                   f"samples {done}/{samples}, passed screening {passed}{solved}", " samples")
    all_screened = {k: np.concatenate([s[k] for s in screened]) for k in screened[0]}
    return SearchRun(all_screened, concat_records(records), time.perf_counter() - t0, cpu, workers)


def feasible_at(problem, lam: np.ndarray, alpha: float, workers: int) -> np.ndarray:
    """Mask of the initial costates lam (n, 7) that screen feasible at alpha at the problem's feasibility tolerance
    (the lower path's test of a solution), over `workers` local processes; problem: a loaded Problem."""
    return search_costates(problem.id, lam, alpha, problem.feasibility_tolerance, workers,
                           progress=None).screened["feasible"]
