"""Run configuration (configs/runs/*.yaml), validated on load with file, key, value and allowed range."""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass

from core.config import ConfigError, read_yaml
from core.problem import (FEASIBLE_SOLVERS, SCREEN_DELTA_RANGE, SOLVER_GRADIENTS, SOLVER_TOL_RANGE,
                          problem_of)
from core.records import SAMPLERS
from trainer import GUIDANCE_RANGE, INTERPOLATIONS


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
    dm_steps: int | None = None         # DDIM steps (None: the model config's)
    dm_guidance: float | None = None
    dm_interpolation: str | None = None  # alpha_interpolation between training levels (None: the model config's)
    dm_projection_steps: int | None = None  # Tweedie projections K after sampling (0: none; None: the config's)
    solver_stall_evaluations: int | None = None     # None: the problem's search.solver_stall_evaluations
    solver_gradient: str | None = None              # None: the problem's search.solver_gradient
    feasible_solver: str | None = None              # None: the problem's search.feasible_solver
    solver_tol: float | None = None                 # the solve's integrator tolerance (None: search.solver_tol)
    screen_delta: float | None = None               # upper path: the screening tolerance delta [NU] (None:
                                                    # search.delta)
    level_budgets: tuple[int, ...] | None = None    # per alpha instead of sample_budget_per_level (a campaign's
                                                    # ACT guard: one run over levels seeded unequally); not YAML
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


def upper_path_only(section, key: str, value, path: str) -> None:
    """A setting of the upper path's screening (`screen_delta`) given for a lower-path run: ConfigError."""
    if value is not None and path != "upper":
        raise section.fail(key, value, "applies to the upper path only (the lower path screens at the feasibility "
                           "tolerance)")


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
        dm_steps=top.integer("dm_steps", 1, 100_000) if top.has("dm_steps") else None,
        dm_guidance=top.number("dm_guidance", *GUIDANCE_RANGE) if top.has("dm_guidance") else None,
        dm_interpolation=(top.string("dm_interpolation", INTERPOLATIONS) if top.has("dm_interpolation")
                          else None),
        dm_projection_steps=(top.integer("dm_projection_steps", 0, 1000) if top.has("dm_projection_steps")
                             else None),
        solver_stall_evaluations=(top.integer("solver_stall_evaluations", 0, 1_000_000)
                                  if top.has("solver_stall_evaluations") else None),
        solver_gradient=(top.string("solver_gradient", SOLVER_GRADIENTS) if top.has("solver_gradient")
                         else None),
        feasible_solver=(top.string("feasible_solver", FEASIBLE_SOLVERS) if top.has("feasible_solver")
                         else None),
        solver_tol=top.number("solver_tol", *SOLVER_TOL_RANGE) if top.has("solver_tol") else None,
        screen_delta=top.number("screen_delta", *SCREEN_DELTA_RANGE, lo_open=True) if top.has("screen_delta") else None,
        actor_restarts=top.integer("actor_restarts", 0, 10_000, default=20),
        batch_tries=top.integer("batch_tries", 1, 100, default=3),
        unreachable_s=top.number("unreachable_s", 0, 1e6, default=300.0, lo_open=True),
    )
    upper_path_only(top, "screen_delta", cfg.screen_delta, cfg.path or p.path)
    if cfg.sampler == "dm" and cfg.model is None:
        raise ConfigError(f"{path}: sampler 'dm' needs key 'model' (a checkpoint from `lowthrust train`)")
    unknown = set(top.data) - {f for f in RunConfig.__dataclass_fields__ if f not in ("source", "level_budgets")}
    if unknown:
        raise ConfigError(f"{path}: unknown key(s): {', '.join(sorted(unknown))}")
    return cfg
