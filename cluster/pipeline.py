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
from workers.progress import report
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


def store_writer(cfg: RunConfig, problem, extra: dict | None = None):
    """The StoreWriter actor of cfg's store (restartable; the only writer)."""
    metadata = {"problem": problem.raw, "run_config": asdict(cfg), "code_version": _code_version(), **(extra or {})}
    return ray.remote(num_cpus=0, max_restarts=-1, max_task_retries=-1)(StoreWriter).remote(
        cfg.store, problem.id, problem.version, metadata, cfg.run_id)


def search_workers(problem_id: str, count: int) -> list:
    return [ray.remote(num_cpus=1, max_restarts=-1, max_task_retries=-1)(SearchWorker).remote(problem_id, i)
            for i in range(count)]


def _actors(cfg: RunConfig, problem):
    writer, workers = store_writer(cfg, problem), search_workers(cfg.problem, cfg.workers)
    if cfg.sampler == "dm":
        return writer, workers, sampler_actor(cfg.model, cfg.dm_steps, cfg.dm_guidance)
    return writer, workers


def sampler_actor(model: str, steps: int | None = None, guidance: float | None = None):
    """A SamplerActor for the checkpoint at `model` (on a GPU when the cluster has one); steps None: the model
    config's."""
    from trainer.actors import SamplerActor, gpu_request
    return ray.remote(num_cpus=0, num_gpus=gpu_request(), max_restarts=-1, max_task_retries=-1)(
        SamplerActor).remote(model, ... if steps is None else steps, guidance)


def model_source(sampler):
    """A costate source (see run_pipeline) drawing from a SamplerActor: the costates go to the worker and the
    sampling seconds to the writer, both as object refs."""
    def source(alpha: float, index: int, size: int, seed: int):
        return sampler.costates_timed.options(num_returns=2).remote(alpha, size, seed)
    return source


def _code_version() -> str:
    try:
        from importlib.metadata import version
        return version("lowthrust")
    except Exception:               # noqa: BLE001 - metadata is informative only
        return "unknown"


def run_pipeline(cfg: RunConfig, progress=sys.stderr, actors=None, source=None) -> dict:
    """Run (or resume) cfg to completion on the connected Ray cluster; returns a summary per level.

    source(alpha, index, size, seed) -> (costates, sampling seconds or None), values or object refs: the
    initial costates of a batch when they do not come from the worker's own sampler (the diffusion model, or
    stored solutions for the evaluation's baselines); sampler dm defaults to its SamplerActor."""
    problem = load_problem(cfg.problem)
    path = cfg.path or problem.path
    solve = None
    if path == "upper":
        solve = SolveSettings(cfg.mode or problem.solver_mode, problem.feasibility_tolerance,
                              problem.solver_time_limit_s, stall=cfg.solver_stall_evaluations)
    delta = problem.delta if path == "upper" else problem.feasibility_tolerance
    writer, workers, *sampler = actors or _actors(cfg, problem)
    if source is None and sampler:
        source = model_source(sampler[0])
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
        size = min(cfg.batch_size, cfg.sample_budget_per_level - lv.next_submit * cfg.batch_size)
        spec = BatchSpec(cfg.problem, lv.alpha, cfg.sampler, lv.next_submit, size,
                         batch_seed(cfg.seed, lv.alpha, cfg.sampler, lv.next_submit), run, path, delta, solve)
        # Costates from a source (e.g. the SamplerActor) reach the worker as a resolved argument.
        lam, sampling_s = source(lv.alpha, lv.next_submit, size, spec.seed) if source else (None, None)
        ref = workers[turn % len(workers)].run_batch.remote(spec, lam)
        pending[ref] = (lv, lv.next_submit, sampling_s)
        lv.next_submit += 1
        turn += 1
        return True

    while True:
        while len(pending) < cfg.max_inflight and launch():
            pass
        if not pending:
            break
        ready, _ = ray.wait(list(pending), num_returns=1)
        lv, index, sampling_s = pending.pop(ready[0])
        lv.done[index] = (*ray.get(ready[0]), sampling_s)
        while lv.next_commit in lv.done:
            rows, batch, sampling_s = lv.done.pop(lv.next_commit)
            if not lv.finished:
                ray.get(writer.commit.remote(rows, batch, sampling_s))
                lv.solutions += len(rows)
                lv.samples += int(batch[_BATCH["samples"]])
                lv.batches += 1
                lv.finished = (lv.solutions >= cfg.solutions_per_level
                               or lv.samples >= cfg.sample_budget_per_level)
                # the run is done when every level has its solutions or spent its budget, whichever first
                share = sum(1.0 if v.finished else max(v.solutions / cfg.solutions_per_level,
                                                       v.samples / cfg.sample_budget_per_level) for v in levels)
                report(progress, f"{cfg.sampler} {cfg.run_id}", round(share, 4), len(levels),
                       f"{cfg.sampler} alpha {lv.alpha:g}: batch {lv.next_commit} committed, {lv.solutions}/"
                       f"{cfg.solutions_per_level} solutions, {lv.samples}/{cfg.sample_budget_per_level} "
                       f"samples{' (done)' if lv.finished else ''}", " levels")
            lv.next_commit += 1
        if all(lv.finished for lv in levels):
            for ref in pending:
                ray.cancel(ref)
            break
    return {"store": cfg.store, "run_id": cfg.run_id, "wall_s": round(time.perf_counter() - t0, 2),
            "levels": [{"alpha": lv.alpha, "solutions": lv.solutions, "samples": lv.samples,
                        "batches": lv.batches} for lv in levels]}
