"""The data-generation pipeline on Ray: SearchWorker actors run batches per thrust level, one StoreWriter actor
commits them. The driver keeps at most `max_inflight` batches in flight (ray.wait backpressure) and commits each
level's batches in index order, stopping the level at the first batch that brings it to its solution target or
sample budget. Batch seeds are derived from (run seed, alpha, sampler, index), so with in-order commits a
resumed or retried run stores exactly the batches an uninterrupted run would.

Faults: both actor kinds restart without limit and Ray retries their calls (max_task_retries = -1); a worker
killed mid-batch has the batch redone, a writer killed mid-commit reopens the store (cutting uncommitted rows)
and the retried commit is dropped if it had landed."""
from __future__ import annotations

import sys
import time
from dataclasses import asdict, dataclass, field

import ray

from store.writer import StoreWriter
from store.zarr_store import BATCH_COLUMNS, SAMPLERS, batch_key
from workers.actor import BatchSpec, SearchWorker, batch_seed
from workers.problem import load_problem
from workers.search import SolveSettings

from .run_config import RunConfig

_BATCH = {n: i for i, n in enumerate(BATCH_COLUMNS)}


@dataclass
class Level:
    alpha: float
    next_submit: int = 0        # next batch index to launch
    next_commit: int = 0        # next batch index to commit (in order)
    solutions: int = 0
    samples: int = 0
    batches: int = 0            # committed
    finished: bool = False
    done: dict = field(default_factory=dict)      # index -> (rows, batch row) waiting for its turn


def _actors(cfg: RunConfig, problem, run_id: str):
    metadata = {"problem": problem.raw, "run_config": asdict(cfg), "code_version": _code_version()}
    writer = ray.remote(num_cpus=0, max_restarts=-1, max_task_retries=-1)(StoreWriter).remote(
        cfg.store, problem.id, problem.version, metadata, run_id)
    workers = [ray.remote(num_cpus=1, max_restarts=-1, max_task_retries=-1)(SearchWorker).remote(cfg.problem, i)
               for i in range(cfg.workers)]
    if cfg.sampler == "dm":
        from trainer.actors import SamplerActor, gpu_request
        steps = ... if cfg.dm_steps is None else cfg.dm_steps         # ...: the model config's
        sampler = ray.remote(num_cpus=0, num_gpus=gpu_request(), max_restarts=-1, max_task_retries=-1)(
            SamplerActor).remote(cfg.model, steps, cfg.dm_guidance)
        return writer, workers, sampler
    return writer, workers


def _code_version() -> str:
    try:
        from importlib.metadata import version
        return version("lowthrust")
    except Exception:               # noqa: BLE001 - metadata is informative only
        return "unknown"


def run_pipeline(cfg: RunConfig, progress=sys.stderr, actors=None) -> dict:
    """Run (or resume) cfg to completion on the connected Ray cluster; returns a summary per level."""
    problem = load_problem(cfg.problem)
    path = cfg.path or problem.path
    solve = None
    if path == "upper":
        solve = SolveSettings(cfg.mode or problem.solver_mode, problem.feasibility_tolerance,
                              problem.solver_time_limit_s)
    delta = problem.delta if path == "upper" else problem.feasibility_tolerance
    writer, workers, *sampler = actors or _actors(cfg, problem, cfg.run_id)
    state = ray.get(writer.state.remote())
    run = state["run"]
    levels = []
    for alpha in cfg.alphas:
        lvl = Level(alpha)
        prev = state["levels"].get(batch_key(alpha, SAMPLERS.index(cfg.sampler), 0)[:2])
        if prev:
            lvl.next_submit = lvl.next_commit = max(prev["batches"]) + 1
            lvl.solutions, lvl.samples, lvl.batches = prev["solutions"], prev["samples"], len(prev["batches"])
        lvl.finished = lvl.solutions >= cfg.solutions_per_level or lvl.samples >= cfg.sample_budget_per_level
        levels.append(lvl)
    t0 = time.perf_counter()
    pending: dict = {}
    turn = 0

    def launch() -> bool:
        nonlocal turn
        open_levels = [lv for lv in levels if not lv.finished and lv.samples + (lv.next_submit - lv.next_commit)
                       * cfg.batch_size < cfg.sample_budget_per_level]
        if not open_levels:
            return False
        lv = open_levels[turn % len(open_levels)]
        spec = BatchSpec(cfg.problem, lv.alpha, cfg.sampler, lv.next_submit, cfg.batch_size,
                         batch_seed(cfg.seed, lv.alpha, cfg.sampler, lv.next_submit), run, path, delta, solve)
        # DM batches: the SamplerActor generates the costates, the worker gets them as a resolved argument.
        lam = sampler[0].costates.remote(lv.alpha, cfg.batch_size, spec.seed) if sampler else None
        ref = workers[turn % len(workers)].run_batch.remote(spec, lam)
        pending[ref] = (lv, lv.next_submit)
        lv.next_submit += 1
        turn += 1
        return True

    while True:
        while len(pending) < cfg.max_inflight and launch():
            pass
        if not pending:
            break
        ready, _ = ray.wait(list(pending), num_returns=1)
        lv, index = pending.pop(ready[0])
        lv.done[index] = ray.get(ready[0])
        while lv.next_commit in lv.done:
            rows, batch = lv.done.pop(lv.next_commit)
            if not lv.finished:
                ray.get(writer.commit.remote(rows, batch))
                lv.solutions += len(rows)
                lv.samples += int(batch[_BATCH["samples"]])
                lv.batches += 1
                lv.finished = (lv.solutions >= cfg.solutions_per_level
                               or lv.samples >= cfg.sample_budget_per_level)
                if progress is not None:
                    print(f"alpha {lv.alpha:g}: batch {lv.next_commit} committed, {lv.solutions}/"
                          f"{cfg.solutions_per_level} solutions, {lv.samples} samples"
                          f"{' (done)' if lv.finished else ''}  [{time.perf_counter() - t0:.0f} s]",
                          file=progress, flush=True)
            lv.next_commit += 1
        if all(lv.finished for lv in levels):
            for ref in pending:
                ray.cancel(ref)
            break
    return {"store": cfg.store, "run_id": cfg.run_id, "wall_s": round(time.perf_counter() - t0, 2),
            "levels": [{"alpha": lv.alpha, "solutions": lv.solutions, "samples": lv.samples,
                        "batches": lv.batches} for lv in levels]}
