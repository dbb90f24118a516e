"""What `lowthrust front` runs on: its settings per problem (configs/fronts/<problem>.yaml) and the checked inputs
of one call (store, model, alpha, budget, output folder), refused with one line before any work."""
from __future__ import annotations

import datetime as dt
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core.config import ConfigError, read_yaml
from core.problem import Problem, load_problem
from core.records import HDR
from store.errors import StoreError
from store.zarr_store import open_root
from workers.polish import PolishSettings, load_polish
from workers.warm_starts import WalkSettings, load_walk

from .overrides import read_value

SOURCES = ("store", "dm", "walk")         # where a candidate came from (the CSV's source column)
CONFIGS = Path(__file__).resolve().parent.parent / "configs" / "fronts"


@dataclass(frozen=True)
class FrontConfig:
    source: str
    problem: str
    budget_core_min: float
    chunk_samples: int
    dm_steps: int | None
    dm_guidance: float | None
    polish_mode: str                      # auto | off
    polish: PolishSettings
    walk: WalkSettings                    # share 0: no front walk
    coverage_eps: tuple[float, float]     # (tau_s [TU], dv [m/s])
    hypervolume_reference: tuple[float, float]
    oem_epoch: dt.datetime
    oem_step_tu: float
    oem_center: str                       # primary | secondary
    workers: int
    seed: int


def load_front_config(path: str | Path) -> FrontConfig:
    top = read_yaml(path)
    known = {"problem", "budget_core_min", "chunk_samples", "dm_steps", "dm_guidance", "polish", "walk",
             "coverage_eps", "hypervolume_reference", "oem", "workers", "seed"}
    extra = sorted(set(top.data) - known)
    if extra:
        raise ConfigError(f"{path}: unknown key '{extra[0]}' (known: {', '.join(sorted(known))})")
    polish, oem = top.section("polish"), top.section("oem")
    epoch_text = oem.string("epoch")
    try:
        epoch = dt.datetime.fromisoformat(epoch_text)
    except ValueError:
        raise oem.fail("epoch", epoch_text, "must be an ISO date and time, e.g. 2035-01-01T00:00:00") from None
    eps = top.vector("coverage_eps", 2)
    if min(eps) < 0:
        raise top.fail("coverage_eps", list(eps), "must be two numbers >= 0 ([tau_s TU, dv m/s])")
    hv = top.vector("hypervolume_reference", 2)
    return FrontConfig(
        source=str(path), problem=top.string("problem"),
        budget_core_min=top.number("budget_core_min", 0.0, 1e6, lo_open=True),
        chunk_samples=top.integer("chunk_samples", 1, 10**7),
        dm_steps=read_value(top, "dm_steps"), dm_guidance=read_value(top, "dm_guidance"),
        polish_mode=polish.string("mode", ("auto", "off")), polish=load_polish(polish),
        walk=load_walk(top.section("walk")),
        coverage_eps=(eps[0], eps[1]), hypervolume_reference=(hv[0], hv[1]), oem_epoch=epoch,
        oem_step_tu=oem.number("step_tu", 0.0, 100.0, lo_open=True),
        oem_center=oem.string("center", ("primary", "secondary")),
        workers=top.integer("workers", 1, 1024), seed=top.integer("seed", 0, 2**32 - 1))


@dataclass(frozen=True)
class FrontInputs:
    problem: Problem
    solutions: str | None               # the solution store read for candidates (None: an empty campaign)
    model: str
    alpha: float
    budget_s: float                     # core-seconds of sampling and search
    config: FrontConfig
    out: Path


def _latest_model(url: str) -> str | None:
    """The last round's checkpoint models/round_R.pt of a campaign store (local paths only)."""
    rounds = [(int(m.group(1)), p) for p in Path(url, "models").glob("round_*.pt")
              if (m := re.fullmatch(r"round_(\d+)\.pt", p.name))]
    return str(max(rounds)[1]) if rounds else None


def resolve_inputs(store: str, model: str | None, alpha: float, budget_core_min: float | None,
                   config: str | None = None, out: str | None = None) -> FrontInputs:
    """Every input checked before any work (ConfigError / StoreError / ValueError, one line each): the store is a
    solution, campaign or evaluation store; the model is --model or the store's own (a campaign's last round, an
    evaluation's); it was trained for the store's problem; alpha lies in the problem's range; budget > 0."""
    root = open_root(store, "r")
    if root is None:
        raise StoreError(f"store {store}: not found")
    attrs = dict(root.attrs)
    kind = attrs.get("kind") or ("solutions" if "committed" in attrs else None)
    if kind is None or "problem_id" not in attrs:
        raise StoreError(f"store {store}: not a lowthrust solution, campaign or evaluation store")
    url = store.rstrip("/")
    own_model, solutions = None, url
    if kind == "campaign":
        own_model, solutions = _latest_model(url), f"{url}/training"
    elif kind == "evaluation":
        own_model, solutions = attrs.get("model"), attrs.get("training_store")
    problem = load_problem(attrs["problem_id"])
    cfg = load_front_config(config or CONFIGS / f"{problem.id}.yaml")
    if cfg.problem != problem.id:
        raise ConfigError(f"{cfg.source}: key 'problem' = {cfg.problem!r}: the store {store} is for {problem.id!r}")
    if cfg.walk.share > 0 and problem.path != "lower":
        raise ConfigError(f"{cfg.source}: key 'walk.share' = {cfg.walk.share:g}: the front walk steps from screened "
                          f"solutions, {problem.id} takes the upper path (set it to 0)")
    alpha = problem.check_alpha(alpha)
    if budget_core_min is not None and not budget_core_min > 0:
        raise ValueError(f"--budget = {budget_core_min:g}: must be > 0 core-minutes")
    path = model or own_model
    if path is None:
        raise ValueError(f"store {store} holds no model ({kind} store): give one with --model")
    import trainer
    meta = trainer.load(path).meta
    if meta.get("problem") != problem.id:
        raise ValueError(f"--model {path}: trained for problem {meta.get('problem')!r}, the store {store} is for "
                         f"{problem.id!r}")
    if solutions is not None and open_root(solutions, "r") is None:
        solutions = None                                # a campaign stopped before its first commit
    folder = Path(out) if out else Path("out", "fronts", f"{problem.id}_alpha{alpha:g}")
    return FrontInputs(problem, solutions, path, alpha, 60.0 * (budget_core_min or cfg.budget_core_min), cfg,
                       folder)


def tof_reference(problem: Problem, cfg: FrontConfig) -> tuple[float, float]:
    """The hypervolume reference against tau_s + tau_f: the tau_s one plus the longest final coast."""
    return cfg.hypervolume_reference[0] + problem.target_settings["tau_f_range"][1], cfg.hypervolume_reference[1]


class FrontError(RuntimeError):
    """No front could be formed (nothing found or nothing re-checks): exit 1, the store untouched."""


def flight_time(problem: Problem, rows: np.ndarray) -> np.ndarray | None:
    """tau_s + tau_f where the final coast along the stable manifold is part of the flight; None where the
    transfer ends at insertion on the target orbit (tau_f then only places the insertion point)."""
    return rows[:, HDR["tau_s"]] + rows[:, HDR["tau_f"]] if problem.target_kind == "stable_manifold" else None
