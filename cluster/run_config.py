"""Run configuration (configs/runs/*.yaml), validated on load with file, key, value and allowed range."""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass

from core.config import ConfigError, read_yaml
from core.problem import problem_of
from core.records import SAMPLERS

from .overrides import DM_KEYS, SOLVER_KEYS, DMSampling, SolverOverrides


class RunError(RuntimeError):
    """A run that cannot go on; the message is one line naming the actor, its node and the cause."""


@dataclass(frozen=True)
class RunConfig:
    source: str
    problem: str
    alphas: tuple[float, ...]
    sampler: str
    workers: int
    solutions_per_level: int
    sample_budget_per_level: int
    batch_size: int
    max_inflight: int
    store: str
    seed: int
    path: str | None = None
    mode: str | None = None
    model: str | None = None            # checkpoint for sampler dm
    dm: DMSampling = DMSampling()       # sampler dm: the model's sampling over its config (YAML: its keys at top)
    transfer: bool = False              # sampler dm with a model of another problem: its costates carried to this
                                        # one through the ACT controls (workers.transfer)
    solver: SolverOverrides = SolverOverrides()     # upper path: over the problem's search (YAML: keys at top)
    level_budgets: tuple[int, ...] | None = None    # per alpha instead of sample_budget_per_level (a campaign's
                                                    # ACT guard: one run over levels seeded unequally); not YAML
    ranges_store: str | None = None     # act: auto / uniform: auto: the store whose sampling ranges this run
                                        # takes when its own has none (a campaign's training store); not YAML
    actor_restarts: int = 20        # restarts of each actor (a killed process) before the run fails
    batch_tries: int = 3            # tries of a batch that raises or kills its worker before it is recorded failed
    unreachable_s: float = 300.0    # a worker that answers no health check this long (its node gone, no room
                                    # for its restart) stops the run

    @property
    def run_id(self) -> str:
        """Same config (store aside) => same run id: rerunning it resumes."""
        d = asdict(self)
        d.pop("source")
        d.pop("store")
        d.pop("workers")
        d.pop("max_inflight")
        d.pop("actor_restarts")                     # fault policy: how, not what, the run computes
        d.pop("batch_tries")
        d.pop("unreachable_s")
        d.update(d.pop("dm"))                       # flat, as the keys are in YAML (and were in this record)
        d.update(d.pop("solver"))
        d.pop("ranges_store")                       # where the ranges come from: the store records them
        if not d["transfer"]:                       # added later: out of the id when off
            d.pop("transfer")
        for key in ("solver_stall_evaluations", "level_budgets", "dm_interpolation", "solver_gradient",
                    "solver_tol", "screen_delta", "dm_projection_steps", "feasible_solver"):
            if d[key] is None:                      # keys added later stay out of the id when unset
                d.pop(key)
        return hashlib.sha1(json.dumps(d, sort_keys=True).encode()).hexdigest()[:12]

    def budget(self, alpha: float) -> int:
        """The sample budget of level alpha."""
        if self.level_budgets is None:
            return self.sample_budget_per_level
        return self.level_budgets[self.alphas.index(alpha)]


def load_run_config(path: str, store: str | None = None) -> RunConfig:
    top = read_yaml(path)
    p = problem_of(top)
    problem = top.string("problem")
    lo, hi = p.alpha_range
    alphas = top.number_list("alphas", lo, hi, "thrust levels", f" for {problem}")
    cfg = RunConfig(
        source=str(path), problem=problem, alphas=alphas,
        sampler=top.string("sampler", SAMPLERS, default="act"),
        workers=top.integer("workers", 1, 10_000),
        solutions_per_level=top.integer("solutions_per_level", 1),
        sample_budget_per_level=top.integer("sample_budget_per_level", 1),
        batch_size=top.integer("batch_size", 1, 1_000_000),
        max_inflight=top.integer("max_inflight", 1, 100_000),
        store=store or top.string("store"),
        seed=top.integer("seed", 0, 2**63 - 1),
        path=top.string("path", ("lower", "upper"), default=None) if top.has("path") else None,
        mode=top.string("mode", ("feasible", "optimal"), default=None) if top.has("mode") else None,
        model=top.string("model") if top.has("model") else None,
        transfer=top.boolean("transfer", default=False),
        dm=DMSampling.read(top), solver=SolverOverrides.read(top, top.raw("path", None) or p.path),
        actor_restarts=top.integer("actor_restarts", 0, 10_000, default=20),
        batch_tries=top.integer("batch_tries", 1, 100, default=3),
        unreachable_s=top.number("unreachable_s", 0, 1e6, default=300.0, lo_open=True),
    )
    if cfg.sampler == "dm" and cfg.model is None:
        raise ConfigError(f"{path}: sampler 'dm' needs key 'model' (a checkpoint from `lowthrust train`)")
    if cfg.transfer and cfg.sampler != "dm":
        raise ConfigError(f"{path}: key 'transfer' = true: applies to sampler 'dm' only, not {cfg.sampler!r}")
    known = set(RunConfig.__dataclass_fields__) - {"source", "level_budgets", "dm", "solver", "ranges_store"} | {*DM_KEYS, *SOLVER_KEYS}
    unknown = set(top.data) - known
    if unknown:
        raise ConfigError(f"{path}: unknown key(s): {', '.join(sorted(unknown))}")
    return cfg
