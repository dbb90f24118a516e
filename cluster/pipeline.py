"""The data-generation pipeline on Ray: SearchWorker actors run batches per thrust level, one StoreWriter actor
commits them. The driver keeps at most `max_inflight` batches in flight (ray.wait backpressure) and commits each
level's batches in index order, stopping the level at the first batch that brings it to its solution target or
sample budget. Batch seeds are derived from (run seed, alpha, sampler, index), so with in-order commits a
resumed or retried run stores exactly the batches an uninterrupted run would. A batch's solution rows go from its
worker to the writer by object reference; the driver reads only the batch's counts (its `batches` row).

Faults: every actor restarts up to `actor_restarts` times and Ray retries a call on a restarted actor up to
`batch_tries` - 1 times; a worker killed mid-batch has the batch redone, a writer killed mid-commit reopens the
store (cutting uncommitted rows) and the retried commit is dropped if it had landed. A batch that raises is
retried by the driver up to `batch_tries` times, one whose worker dies as often (each time after Ray's own
retries, and once the worker answers again); then it is committed as failed (no solutions, its samples
counted, the cause in the store's `failed_batches`) and the run goes on. A worker's death fails every batch
queued on it, so a batch it killed would take the others down with it: each batch a death failed is rerun
alone on an idle worker, and only deaths in such lone runs count as its tries. An actor that cannot be created or
has used its restarts, a commit the store refuses (read-only, disk full), or a worker that answers no health
check for `unreachable_s` (its node gone and no room for its restart, where Ray would wait forever) stops the
run with a RunError: one line naming the actor, its node and the cause. A batch whose rows were lost before their
commit (their node went) runs again."""
from __future__ import annotations

import re
import sys
import time
from dataclasses import asdict, dataclass, field

import numpy as np
import ray
from ray.exceptions import (ActorDiedError, ActorUnavailableError, GetTimeoutError, ObjectLostError, RayActorError,
                            RayTaskError)

from core.problem import Problem, load_problem
from core.progress import report
from core.records import BAT, BATCH_COLUMNS, PATHS, SAMPLERS, SOLUTION_COLUMNS, batch_key
from store.errors import StoreError
from store.writer import StoreWriter
from store.zarr_store import SolutionStore
from workers.actor import BatchSpec, SearchWorker, batch_seed
from workers.ranges import SamplingRanges, find_ranges, missing_levels, problem_ranges
from workers.samplers import DRAW_SAMPLERS
from workers.scenario import scenario_for
from workers.search import SolveSettings

from .run_config import RunConfig, RunError


@dataclass
class Level:
    alpha: float
    budget: int                 # samples at most
    next_submit: int = 0        # next batch index to launch
    next_commit: int = 0        # next batch index to commit (in order)
    solutions: int = 0
    samples: int = 0            # committed
    in_flight: int = 0          # samples of the batches launched and not yet committed
    batches: int = 0            # committed
    finished: bool = False
    done: dict = field(default_factory=dict)      # index -> (rows, batch row, sampling s, failure) to commit in turn


def cause(exc: BaseException) -> str:
    """One line for a Ray failure: the exception raised inside the task or constructor, else Ray's first line,
    with the node's address when Ray names it."""
    inner = getattr(exc, "cause", None)
    if isinstance(exc, RayTaskError) and inner is not None:
        text = f"{type(inner).__name__}: {inner}".strip().splitlines()[0]
    else:
        lines = [ln for ln in str(exc).splitlines() if ln.strip()]
        text = lines[0] if lines else type(exc).__name__
        last = [ln.strip() for ln in lines if re.match(r"^\s*\w+(\.\w+)*(Error|Exception): ", ln)]
        if last:
            text = f"{text.split(',')[0]}: {last[-1]}"
    ip = re.search(r"ip=([0-9a-fA-F.:]+)", str(exc))
    return f"{text[:300]}{f' (node {ip.group(1)})' if ip else ''}"


def store_writer(cfg: RunConfig, problem, extra: dict | None = None):
    """The StoreWriter actor of cfg's store (restartable; the only writer)."""
    metadata = {"problem": problem.raw, "run_config": asdict(cfg), "code_version": _code_version(), **(extra or {})}
    return ray.remote(num_cpus=0, max_restarts=cfg.actor_restarts, max_task_retries=cfg.batch_tries - 1)(
        StoreWriter).remote(cfg.store, problem.id, problem.version, metadata, cfg.run_id)


def search_workers(problem_id: str, count: int, restarts: int = RunConfig.actor_restarts,
                   tries: int = RunConfig.batch_tries) -> list:
    """SearchWorkers; their `pid` answers in its own thread (concurrency group `health`), also while a batch
    runs, so the driver can tell a busy worker from an unreachable one."""
    return [ray.remote(num_cpus=1, max_restarts=restarts, max_task_retries=tries - 1,
                       concurrency_groups={"health": 1})(SearchWorker).remote(problem_id, i) for i in range(count)]


class Health:
    """When each worker last answered (a health check or a batch); a worker silent for `unreachable_s` (its
    process and node gone, and no node with room for its restart: Ray would wait for one forever) raises
    RunError."""

    def __init__(self, workers: list, unreachable_s: float):
        self.workers, self.unreachable_s = workers, unreachable_s
        self.seen = {i: time.monotonic() for i in range(len(workers))}

    def ping(self, i: int):
        return self.workers[i].pid.options(concurrency_group="health").remote()

    def answered(self, i: int, ref) -> bool:
        try:
            ray.get(ref, timeout=0)
        except (ActorUnavailableError, GetTimeoutError):
            return False
        except ActorDiedError as exc:
            raise RunError(f"SearchWorker {i} is gone (it could not be created or used its restarts): "
                           f"{cause(exc)}") from None
        self.seen[i] = time.monotonic()
        return True

    def fail_if_silent(self, i: int) -> None:
        silent = time.monotonic() - self.seen[i]
        if silent > self.unreachable_s:
            raise RunError(f"SearchWorker {i} has answered no health check for {silent:.0f} s: its process or node "
                           f"is gone and Ray has no node with room to restart it (add a node, or rerun with fewer "
                           f"workers: committed batches are kept)")

    def check(self, busy: set[int]) -> None:
        refs = {i: self.ping(i) for i in busy}
        ray.wait(list(refs.values()), num_returns=len(refs), timeout=10.0)
        for i, ref in refs.items():
            if not self.answered(i, ref):
                self.fail_if_silent(i)

    def wait_alive(self, i: int) -> None:
        """Until worker i answers again (after it died mid-batch), or RunError once it is silent too long."""
        self.seen[i] = time.monotonic()
        while True:
            ref = self.ping(i)
            ray.wait([ref], timeout=10.0)
            if self.answered(i, ref):
                return
            self.fail_if_silent(i)
            time.sleep(1.0)


def _actors(cfg: RunConfig, problem):
    writer = store_writer(cfg, problem)
    workers = search_workers(cfg.problem, cfg.workers, cfg.actor_restarts, cfg.batch_tries)
    if cfg.sampler == "dm":
        return writer, workers, sampler_actor()
    return writer, workers


def sampler_actor():
    """A SamplerActor (on a GPU when the cluster has one); each of its calls names the model."""
    from trainer.actors import SamplerActor, gpu_request
    return ray.remote(num_cpus=0, num_gpus=gpu_request(), max_restarts=-1, max_task_retries=-1)(
        SamplerActor).remote()


def model_source(sampler, model: str, steps: int | None = None, guidance: float | None = None,
                 interpolation: str | None = None, projection_steps: int | None = None, separation: float = 0.0):
    """A costate source (see run_pipeline) drawing from a SamplerActor the checkpoint at `model` with DDIM
    `steps`, guidance, alpha_interpolation and Tweedie projections (None: its config's), and the separation
    below which the actor drops a sample (SamplerActor; 0: none): the costates go to the worker and the sampling
    seconds to the writer, both as object refs."""
    from trainer.actors import ModelSpec
    spec = ModelSpec(model, ... if steps is None else steps, guidance, interpolation, projection_steps, separation)

    def source(alpha: float, index: int, size: int, seed: int):
        return sampler.costates_timed.options(num_returns=2).remote(spec, alpha, size, seed, index)
    return source


def model_problem(model: str) -> str:
    """The problem a checkpoint was trained on: that of the costates it gives (a transfer run's workers carry them
    to the run's problem, workers.transfer)."""
    from trainer.checkpoint import read_checkpoint
    return read_checkpoint(model)["meta"]["problem"]


def _code_version() -> str:
    try:
        from importlib.metadata import version
        return version("lowthrust")
    except Exception:               # noqa: BLE001 - metadata is informative only
        return "unknown"


@dataclass
class Try:
    """A batch in flight: its level, spec, costates (or their ref), sampling seconds, worker and failed tries;
    alone: it runs with nothing else queued on its worker (after a death failed it among others); rows: the ref
    of its solution rows once submitted."""
    level: Level
    spec: BatchSpec
    lam: object
    sampling_s: object
    worker: int
    tries: int = 0
    alone: bool = False
    rows: object = None


def _failed_batch(t: Try) -> tuple[np.ndarray, np.ndarray]:
    """The rows of a batch recorded as failed: no solutions; its samples count as drawn."""
    s = t.spec
    values = {"alpha": s.alpha, "sampler": SAMPLERS.index(s.sampler), "batch": s.index, "path": PATHS.index(s.path),
              "seed": s.seed, "samples": s.size, "worker": t.worker}
    return (np.zeros((0, len(SOLUTION_COLUMNS))),
            np.array([values.get(c, 0.0) for c in BATCH_COLUMNS], dtype=float))


def _call(make_ref, actor: str, patience_s: float):
    """ray.get(make_ref()), calling again while the actor restarts (ActorUnavailableError; the writer's calls are
    idempotent) for up to patience_s; a RunError naming the actor when its call raised, or it could not be
    created or has used its restarts, or it stayed unavailable."""
    t0 = time.monotonic()
    while True:
        try:
            return ray.get(make_ref())
        except RayTaskError as exc:
            raise RunError(f"{actor}: {cause(exc)}") from None
        except ActorUnavailableError as exc:
            if time.monotonic() - t0 > patience_s:
                raise RunError(f"{actor} has been unavailable for {patience_s:.0f} s: {cause(exc)}") from None
            time.sleep(1.0)
        except RayActorError as exc:
            raise RunError(f"{actor} is gone (it could not be created or used its restarts): {cause(exc)}") from None


def search_settings(cfg: RunConfig, problem: Problem) -> tuple[float, SolveSettings | None]:
    """(screening tolerance delta, solver settings) of a run: the upper path screens at the run's screen_delta
    (or the problem's search.delta) and solves what passes; the lower path screens at the feasibility tolerance
    and solves nothing."""
    if (cfg.path or problem.path) != "upper":
        return problem.feasibility_tolerance, None
    o = cfg.solver
    solve = SolveSettings(cfg.mode or problem.solver_mode, problem.feasibility_tolerance, problem.solver_time_limit_s,
                          stall=o.solver_stall_evaluations, gradient=o.solver_gradient, integrator_tol=o.solver_tol,
                          feasible_solver=o.feasible_solver)
    return (problem.delta if o.screen_delta is None else o.screen_delta), solve


def sampling_ranges(cfg: RunConfig, problem: Problem, state: dict, writer, workers: list,
                    progress=sys.stderr) -> SamplingRanges | None:
    """The ranges an ACT or US run draws from where the problem leaves them to be found (act: auto or uniform:
    auto): the store's, else those of cfg.ranges_store (a campaign's training store), with the pilot run now
    (one level per worker) at each of the run's levels none of them searched; recorded in the store. None: the
    problem's own, which every worker reads itself."""
    if cfg.sampler not in DRAW_SAMPLERS or (problem.act_box is not None and problem.uniform_box is not None):
        return None
    own = state.get("sampling_ranges")
    known = own
    if known is None and cfg.ranges_store:
        try:
            known = SolutionStore.open(cfg.ranges_store).sampling_ranges
        except StoreError:                    # not made yet (the training store of a campaign's seed stage)
            pass
    known = SamplingRanges.from_dict(known) if known else None
    scenario = scenario_for(cfg.problem)
    if problem.act_box is not None:
        ranges = known or problem_ranges(scenario)
    elif missing := missing_levels(known, cfg.alphas):
        def run_levels(tasks):
            refs = [workers[i % len(workers)].pilot_level.remote(*task) for i, task in enumerate(tasks)]
            pending, done = set(refs), 0
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                pending.discard(ready[0])
                lv, done = ray.get(ready[0]), done + 1
                report(progress, f"pilot {cfg.run_id}", done, len(tasks), f"pilot alpha {lv.alpha:g}: "
                       f"{lv.feasible} feasible of {lv.samples} samples, {lv.cpu_s:.0f} s CPU", " levels")
            return ray.get(refs)

        ranges = find_ranges(scenario, run_levels, missing, known)
    else:
        ranges = known
    if own != ranges.to_dict():
        _call(lambda: writer.record_sampling_ranges.remote(ranges.to_dict()), f"StoreWriter of store {cfg.store}",
              cfg.unreachable_s)
    return ranges


def run_pipeline(cfg: RunConfig, progress=sys.stderr, actors=None, source=None) -> dict:
    """Run (or resume) cfg to completion on the connected Ray cluster; returns a summary per level.

    source(alpha, index, size, seed) -> (costates, sampling seconds or None), values or object refs: the
    initial costates of a batch when they do not come from the worker's own sampler (the diffusion model, or
    stored solutions for the evaluation's baselines); sampler dm defaults to its SamplerActor."""
    problem = load_problem(cfg.problem)
    path = cfg.path or problem.path
    delta, solve = search_settings(cfg, problem)
    writer, workers, *sampler = actors or _actors(cfg, problem)
    if source is None and sampler:
        source = model_source(sampler[0], cfg.model, cfg.dm.dm_steps, cfg.dm.dm_guidance, cfg.dm.dm_interpolation,
                              cfg.dm.dm_projection_steps)
    state = _call(writer.state.remote, f"StoreWriter of store {cfg.store}", cfg.unreachable_s)
    run = state["run"]
    # costates from a source (the model, stored solutions, the evaluation's US box) need no sampling ranges
    ranges = None if source is not None else sampling_ranges(cfg, problem, state, writer, workers, progress)
    carry_from = model_problem(cfg.model) if cfg.transfer else None
    levels = []
    for alpha in cfg.alphas:
        lvl = Level(alpha, cfg.budget(alpha))
        prev = state["levels"].get(batch_key(alpha, SAMPLERS.index(cfg.sampler), 0)[:2])
        if prev:
            lvl.next_submit = lvl.next_commit = max(prev["batches"]) + 1
            lvl.solutions, lvl.samples, lvl.batches = prev["solutions"], prev["samples"], len(prev["batches"])
        lvl.finished = lvl.solutions >= cfg.solutions_per_level or lvl.samples >= lvl.budget
        levels.append(lvl)
    t0 = time.perf_counter()
    pending: dict = {}
    alone: list[Try] = []        # batches a worker's death failed, waiting for an idle worker to run alone
    turn = 0
    health = Health(workers, cfg.unreachable_s)

    def launch() -> bool:
        nonlocal turn
        # from what was drawn, not from batch indices: a store resumed with a larger budget (a campaign's next
        # round) holds a short last batch, and its index times batch_size overstates what was drawn
        open_levels = [lv for lv in levels
                       if not lv.finished and lv.samples + lv.in_flight < lv.budget]
        if not open_levels:
            return False
        lv = open_levels[turn % len(open_levels)]
        size = min(cfg.batch_size, lv.budget - lv.samples - lv.in_flight)
        spec = BatchSpec(cfg.problem, lv.alpha, cfg.sampler, lv.next_submit, size,
                         batch_seed(cfg.seed, lv.alpha, cfg.sampler, lv.next_submit), run, path, delta, solve,
                         ranges, carry_from)
        # Costates from a source (e.g. the SamplerActor) reach the worker as a resolved argument.
        lam, sampling_s = source(lv.alpha, lv.next_submit, size, spec.seed) if source else (None, None)
        submit(Try(lv, spec, lam, sampling_s, shared[turn % len(shared)]))
        lv.next_submit += 1
        lv.in_flight += size
        turn += 1
        return True

    def submit(t: Try) -> None:
        t.rows, counts = workers[t.worker].run_batch.options(num_returns=2).remote(t.spec, t.lam)
        pending[counts] = t

    def submit_alone() -> None:
        """The batches a death failed, each on a worker with nothing queued, which takes no other until done."""
        busy = {p.worker for p in pending.values()}
        for w in range(len(workers)):
            if alone and w not in busy:
                t = alone.pop(0)
                t.worker, t.alone = w, True
                submit(t)

    while True:
        submit_alone()
        shared = [w for w in range(len(workers)) if not any(p.alone and p.worker == w for p in pending.values())]
        # no new batch while one waits to run alone: the workers must drain for it
        while not alone and shared and len(pending) < cfg.max_inflight and launch():
            pass
        if not pending:
            break
        ready, _ = ray.wait(list(pending), num_returns=1, timeout=min(30.0, cfg.unreachable_s / 3))
        if not ready:
            health.check({t.worker for t in pending.values()})
            continue
        t = pending.pop(ready[0])
        health.seen[t.worker] = time.monotonic()
        lv = t.level
        try:
            rows, batch, failure = t.rows, ray.get(ready[0]), None
        except RayTaskError as exc:                  # run_batch raised: the driver retries it
            t.tries += 1
            if t.tries < cfg.batch_tries:
                submit(t)
                continue
            rows, batch, failure = *_failed_batch(t), f"raised {cfg.batch_tries} times: {cause(exc)}"
        except RayActorError as exc:                 # its worker died (Ray's own retries too): try it again
            health.wait_alive(t.worker)              # RunError if it is gone for good or stays unreachable
            if t.alone:                              # it alone was on the worker: the death is its own
                t.tries += 1
            if t.tries < cfg.batch_tries:
                alone.append(t)
                continue
            rows, batch, failure = *_failed_batch(t), f"killed its worker in {t.tries} tries: {cause(exc)}"
        if failure and progress is not None:
            print(f"{cfg.sampler} alpha {lv.alpha:g}: batch {t.spec.index} {failure}; recorded as failed, the run "
                  f"goes on", file=progress, flush=True)
        lv.done[t.spec.index] = (rows, batch, failure, t)
        while lv.next_commit in lv.done:
            rows, batch, failure, done = lv.done.pop(lv.next_commit)
            if not lv.finished:
                try:
                    _call(lambda: writer.commit.remote(rows, batch, done.sampling_s, failure),
                          f"StoreWriter of store {cfg.store} (committing alpha {lv.alpha:g} batch {lv.next_commit}; "
                          f"every earlier batch is committed)", cfg.unreachable_s)
                except ObjectLostError:              # its rows went with their node: the batch runs again
                    submit(done)
                    break
                lv.solutions += int(batch[BAT["feasible"]])
                lv.samples += int(batch[BAT["samples"]])
                lv.batches += 1
                lv.finished = (lv.solutions >= cfg.solutions_per_level
                               or lv.samples >= lv.budget)
                # the run is done when every level has its solutions or spent its budget, whichever first
                share = sum(1.0 if v.finished else max(v.solutions / cfg.solutions_per_level,
                                                       v.samples / v.budget) for v in levels)
                report(progress, f"{cfg.sampler} {cfg.run_id}", round(share, 4), len(levels),
                       f"{cfg.sampler} alpha {lv.alpha:g}: batch {lv.next_commit} committed, {lv.solutions}/"
                       f"{cfg.solutions_per_level} solutions, {lv.samples}/{lv.budget} "
                       f"samples{' (done)' if lv.finished else ''}", " levels")
            lv.in_flight -= int(batch[BAT["samples"]])
            lv.next_commit += 1
        if all(lv.finished for lv in levels):
            for ref in pending:
                ray.cancel(ref)
            break
    _call(writer.finish.remote, f"StoreWriter of store {cfg.store}", cfg.unreachable_s)
    return {"store": cfg.store, "run_id": cfg.run_id, "wall_s": round(time.perf_counter() - t0, 2),
            "levels": [{"alpha": lv.alpha, "solutions": lv.solutions, "samples": lv.samples,
                        "batches": lv.batches} for lv in levels]}
