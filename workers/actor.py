"""SearchWorker: a thin Ray actor shell holding one Searcher (compiled flows, target tree, solver); it runs a
batch spec and returns the store rows of its solutions and its batches-table row."""
from __future__ import annotations

import os
import time
from dataclasses import dataclass

import numpy as np

from store.zarr_store import BATCH_COLUMNS, PATHS, SAMPLERS, solution_rows

from .samplers import draw
from .scenario import scenario_for
from .search import Searcher, SolveSettings


@dataclass(frozen=True)
class BatchSpec:
    problem: str
    alpha: float
    sampler: str
    index: int
    size: int
    seed: int               # derived from (run seed, alpha, sampler, index): a redone batch is the same batch
    run: int
    path: str
    delta: float
    solve: SolveSettings | None


def batch_seed(run_seed: int, alpha: float, sampler: str, index: int) -> int:
    return int(np.random.SeedSequence([run_seed, round(alpha * 1e9), SAMPLERS.index(sampler),
                                       index]).generate_state(1)[0])


def run_batch(searcher: Searcher, spec: BatchSpec, worker: int = 0,
              lam0: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(solution rows, batches row) of one batch; pure apart from timing. lam0: costates from the diffusion
    model (sampler dm), else drawn from the spec's sampler and seed."""
    t0, c0 = time.perf_counter(), time.process_time()
    scenario = searcher.scenario
    if lam0 is None:
        lam = draw(spec.sampler, scenario, spec.alpha, spec.size, np.random.default_rng(spec.seed))
    else:
        lam = np.asarray(lam0, dtype=float)
    screened, records = searcher.run(lam, spec.alpha, spec.delta, spec.solve)
    good = records["status"] == ("converged" if spec.solve else "screened")
    rows = solution_rows(records, scenario.problem.m0_kg, spec.sampler, spec.index, spec.seed, spec.run, good)
    values = {"alpha": spec.alpha, "sampler": SAMPLERS.index(spec.sampler), "batch": spec.index,
              "path": PATHS.index(spec.path), "seed": spec.seed, "samples": spec.size,
              "passed": int(screened["feasible"].sum()), "attempts": len(records["status"]) if spec.solve else 0,
              "converged": int(good.sum()) if spec.solve else 0, "feasible": int(good.sum()),
              "wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - c0, "worker": worker}
    return rows, np.array([values[c] for c in BATCH_COLUMNS], dtype=float)


class SearchWorker:
    def __init__(self, problem: str, worker: int = 0):
        self.searcher = Searcher(scenario_for(problem))
        self.worker = worker

    def run_batch(self, spec: BatchSpec, lam0: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        return run_batch(self.searcher, spec, self.worker, lam0)

    def pid(self) -> int:
        return os.getpid()
