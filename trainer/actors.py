"""Thin Ray actor shells: TrainerActor fits the model on a store and writes the checkpoint; SamplerActor loads a
checkpoint and generates initial costates for the SearchWorkers (sampler `dm`). Both use the GPU when the node
has one (device auto)."""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .data import costates_from_features, fit_store
from .model import load


def gpu_request() -> int:
    """1 when the connected Ray cluster has a GPU (an actor then lands on a GPU node), else 0."""
    import ray
    return 1 if ray.cluster_resources().get("GPU", 0) >= 1 else 0


def trainer_cpus(wait_s: float = 10.0) -> int:
    """CPUs the TrainerActor asks for: 1 beside a GPU, else every CPU of the largest node, or as many as are
    free after waiting up to wait_s for them (a killed actor's CPUs come back within a second or so; at least 1,
    so a busy cluster queues the trainer as before). Ray sets an actor's OMP_NUM_THREADS, and so torch's thread
    count, to its CPU request: with 1 a CPU training ran on one thread while the rest of a laptop idled."""
    import ray
    if gpu_request():
        return 1
    most = max([1] + [int(n["Resources"].get("CPU", 0)) for n in ray.nodes() if n.get("Alive")])
    deadline = time.monotonic() + wait_s
    while True:
        free = int(ray.available_resources().get("CPU", 0))
        if free >= most or time.monotonic() > deadline:
            return max(1, min(most, free))
        time.sleep(0.2)


class _LossReport:
    """Collects the per-epoch lines of fit(); the driver polls them in batches, not per step."""

    def __init__(self):
        self.lines: list[str] = []

    def write(self, text: str) -> None:
        if text.strip():
            self.lines.append(text.strip())

    def flush(self) -> None:
        pass


class TrainerActor:
    """Create with max_concurrency=2, so that progress() answers while train() runs."""

    def __init__(self, store_url: str, config="small", out: str = "model.pt"):
        self.store_url, self.config, self.out = store_url, config, out
        self.report = _LossReport()

    def train(self, samplers=("act",), epochs: int | None = None, resume: bool = True, thin: float = 0.0,
              warm_start: tuple[str, int] | None = None, exclude: np.ndarray | None = None) -> dict:
        """Fit and write the checkpoint; a restarted actor resumes from the last epoch's checkpoint."""
        model, summary = fit_store(self.store_url, self.config, self.out, tuple(samplers), resume, epochs,
                                   progress=self.report, thin=thin, warm_start=warm_start, exclude=exclude)
        return {**summary, "history": model.history}

    def progress(self, since: int = 0) -> list[str]:
        return self.report.lines[since:]


def fit_in_actor(store_url: str, config, out: str, samplers=("act",), epochs: int | None = None,
                 resume: bool = False, progress=None, prefix: str = "", thin: float = 0.0,
                 warm_start: tuple[str, int] | None = None, exclude: np.ndarray | None = None) -> dict:
    """Fit in a TrainerActor on the connected Ray cluster (on a GPU node when there is one), relaying its
    per-epoch lines to `progress`; the checkpoint path or URL must be reachable from that node. The fit's
    summary with its history."""
    import ray
    actor = ray.remote(num_cpus=trainer_cpus(), num_gpus=gpu_request(), max_concurrency=2)(TrainerActor).remote(
        store_url, config, out)
    try:
        ref = actor.train.remote(tuple(samplers), epochs, resume, thin, warm_start, exclude)
        seen, done = 0, []
        while not done:
            done, _ = ray.wait([ref], timeout=2.0)
            for line in ray.get(actor.progress.remote(seen)):
                if progress is not None:
                    print(f"{prefix}{line}", file=progress, flush=True)
                seen += 1
        return ray.get(ref)
    finally:
        ray.kill(actor)


@dataclass(frozen=True)
class ModelSpec:
    """Which model a SamplerActor samples: a checkpoint (path or URL), DDIM steps (... the checkpoint config's,
    None DDPM), guidance w, alpha_interpolation, Tweedie projection count K (None: the config's) and the
    separation below which a sample is dropped (Model.apart; 0: none)."""
    path: str
    steps: object = ...             # int, None or ...
    guidance: float | None = None
    interpolation: str | None = None
    projection_steps: int | None = None
    separation: float = 0.0


class SamplerActor:
    """Generates initial costates for the SearchWorkers (sampler `dm`). Each call names its model, so that one
    actor serves every model of a campaign or evaluation in turn (a new actor costs seconds of torch import and
    checkpoint load), and a restarted actor never samples a stale one; the last model loaded is kept. With a
    spec's separation > 0, a batch's samples within it of an earlier one are dropped before they are screened
    (Model.apart): of the batch, or of the batches of lower index it drew for the same spec and level (most of a
    level's duplicates lie in different batches). A batch then returns fewer costates than it drew, and depends
    on which of those batches this actor drew before it: all of them in a run from the start, those since a
    restart or a resumed run's start."""

    def __init__(self):
        self._path, self._model, self._problem = None, None, None
        self._kept: dict[tuple, dict[int, np.ndarray]] = {}       # (spec, alpha) -> {batch index: kept samples}

    def _load(self, path: str):
        if path != self._path:
            from core.problem import load_problem
            self._model = load(path)
            self._problem, self._path = load_problem(self._model.meta["problem"]), path
        return self._model

    def costates(self, spec: ModelSpec, alpha: float, n: int, seed: int, index: int = 0) -> np.ndarray:
        """Costates of n samples at alpha from seed, those too close to earlier ones dropped where the spec
        separates them; index: the batch's index within the level (see the class)."""
        model = self._load(spec.path)
        x = model.sample(alpha, n, steps=spec.steps, guidance=spec.guidance, seed=seed,
                         interpolation=spec.interpolation, projection=model.projection(spec.projection_steps))
        if spec.separation > 0:
            kept = self._kept.setdefault((spec, float(alpha)), {})
            earlier = [v for i, v in sorted(kept.items()) if i < index]
            x = kept[index] = x[model.apart(x, spec.separation, np.concatenate(earlier) if earlier else None)]
        return costates_from_features(self._problem, x)

    def costates_timed(self, spec: ModelSpec, alpha: float, n: int, seed: int,
                       index: int = 0) -> tuple[np.ndarray, float]:
        """(costates, cost of sampling them): call with num_returns=2. The cost is CPU seconds of this process
        (core-seconds over all torch threads, as the workers' cpu_s) on a CPU, wall seconds on a GPU; loading
        the checkpoint is not counted."""
        model = self._load(spec.path)
        clock = time.process_time if next(model.net.parameters()).device.type == "cpu" else time.perf_counter
        t0 = clock()
        lam = self.costates(spec, alpha, n, seed, index)
        return lam, clock() - t0
