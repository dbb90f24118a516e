"""The settings a run, a campaign's rounds, an evaluation's methods and a front search may set over their problem
and model, named and validated alike in every config: the upper path's solver overrides (None: the problem's
`search` section) and the diffusion model's sampling settings (None: the model config's)."""
from __future__ import annotations

from dataclasses import dataclass, fields

from core.config import Section
from core.problem import FEASIBLE_SOLVERS, SCREEN_DELTA_RANGE, SOLVER_GRADIENTS, SOLVER_TOL_RANGE
from trainer import GUIDANCE_RANGE, INTERPOLATIONS

# key -> the validator of one value
READERS = {
    "solver_stall_evaluations": lambda sec, key: sec.integer(key, 0, 1_000_000),
    "solver_gradient": lambda sec, key: sec.string(key, SOLVER_GRADIENTS),
    "feasible_solver": lambda sec, key: sec.string(key, FEASIBLE_SOLVERS),
    "solver_tol": lambda sec, key: sec.number(key, *SOLVER_TOL_RANGE),
    "screen_delta": lambda sec, key: sec.number(key, *SCREEN_DELTA_RANGE, lo_open=True),
    "dm_steps": lambda sec, key: sec.integer(key, 1, 100_000),
    "dm_guidance": lambda sec, key: sec.number(key, *GUIDANCE_RANGE),
    "dm_interpolation": lambda sec, key: sec.string(key, INTERPOLATIONS),
    "dm_projection_steps": lambda sec, key: sec.integer(key, 0, 1000),
}


def read_value(sec: Section, key: str):
    """One setting of READERS, validated; absent or null: None."""
    return None if sec.raw(key, None) is None else READERS[key](sec, key)


def read_list(sec: Section, key: str) -> tuple:
    """A setting swept over a non-empty list (one evaluation row per value), each value validated as one, the
    duplicates dropped in config order."""
    values = sec.raw(key)
    if not isinstance(values, list) or not values:
        raise sec.fail(key, values, "must be a non-empty list")
    out = [READERS[key](Section({f"{key}[{i}]": v}, sec.source, sec.prefix), f"{key}[{i}]")
           for i, v in enumerate(values)]
    return tuple(dict.fromkeys(out))


def _read(cls, sec: Section):
    return cls(**{f.name: read_value(sec, f.name) for f in fields(cls)})


@dataclass(frozen=True)
class SolverOverrides:
    """The upper path's solve over the problem's `search` section: the feasible phase's stall budget in
    evaluations, the SLSQP gradient, the feasible phase's algorithm, the integrator tolerance, and the screening
    tolerance delta [NU] that decides what is solved."""
    solver_stall_evaluations: int | None = None
    solver_gradient: str | None = None
    feasible_solver: str | None = None
    solver_tol: float | None = None
    screen_delta: float | None = None

    @classmethod
    def read(cls, sec: Section, path: str) -> SolverOverrides:
        """From a config section of a run on `path` (lower or upper): the lower path screens at the feasibility
        tolerance, so a screen_delta there is refused."""
        out = _read(cls, sec)
        upper_path_only(sec, "screen_delta", out.screen_delta, path)
        return out


@dataclass(frozen=True)
class DMSampling:
    """The diffusion model's sampling over its config: DDIM steps, classifier-free guidance w, alpha_interpolation
    between training levels, and the Tweedie projections K after the DDIM steps (0: none)."""
    dm_steps: int | None = None
    dm_guidance: float | None = None
    dm_interpolation: str | None = None
    dm_projection_steps: int | None = None

    @classmethod
    def read(cls, sec: Section) -> DMSampling:
        return _read(cls, sec)


SOLVER_KEYS = tuple(f.name for f in fields(SolverOverrides))
DM_KEYS = tuple(f.name for f in fields(DMSampling))


def upper_path_only(section: Section, key: str, value, path: str) -> None:
    """A setting of the upper path's screening (`screen_delta`) given for a lower-path run: ConfigError."""
    if value is not None and path != "upper":
        raise section.fail(key, value, "applies to the upper path only (the lower path screens at the feasibility "
                           "tolerance)")
