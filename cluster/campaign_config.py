"""Campaign configuration (configs/campaigns/*.yaml): the closed loop seed -> train -> rounds of model-generated
data -> evaluate, validated on load with file, key, value and allowed range. Nothing is written here."""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from core.config import ConfigError, Section, read_yaml
from core.problem import problem_of

from .evaluation_config import EvaluationConfig, load_evaluation_config
from .overrides import DM_KEYS, SOLVER_KEYS, DMSampling, SolverOverrides
from .run_config import RunConfig


@dataclass(frozen=True)
class CampaignConfig:
    source: str
    problem: str
    store: str                            # the campaign's root: training/, heldout/, reference/, models/, evaluation/
    report: str                           # directory of report.md (the evaluation's report goes to report/evaluation)
    seed_sampler: str                     # act, us, or dm: seed_model's costates
    seed_alphas: tuple[float, ...]
    seed_solutions: int                   # per level
    seed_budget: int                      # samples per level at most
    trainer: str
    rounds: int
    new_alphas: tuple[float, ...]         # levels the model adds between the seed levels from round 1 on
    round_samples: int                    # model samples per level and round
    act_share: float                      # ACT samples beside the model's, as a share of them
    carry_from: str                       # random | front: which of a level's solutions the carries start from
    carry_starts: int                     # solutions carried to each adjacent training level by continuation in
                                          # thrust, per ordered pair of levels, after the seed and each round (0: off)
    thin_fraction: float                  # collapse guard: the model's rows enter training thinned at this
                                          # fraction of the costate ranges (0: all of them)
    overlap_guard: bool                   # the model's rows that also screen feasible at a neighbouring training
                                          # level stay out of training (the model crowds into that overlap and
                                          # loses the levels in between: docs/notes.md "The closed loop: runs
                                          # and findings")
    front_gap_mps: float | None           # front guard: the model's rows enter training only within this dv of
                                          # their level's Pareto front (dv against tau_s; None: off)
    dm: DMSampling                        # the model's sampling in the rounds and checks (guidance: 0 unless set)
    retrain_steps: int | None             # retrains from round 1 on start from the last model's weights and take
                                          # this many optimiser steps (None: each from scratch, min_steps)
    solver: SolverOverrides               # upper path: the solves of the model's samples and of the carries (its
                                          # screen_delta: the model's samples only)
    target: int                           # solutions per level (all samplers): a level that has them is left out
    min_novel_share: float                # stop after a round whose new solutions are less novel than this
    min_yield_ratio: float                # stop after a round whose model yield fell below this x the last one
    heldout_samples: int                  # the model's samples at each test level after every training
    diversity_alpha: float                # level of the energy distance to a held-out ACT sample
    reference_solutions: int              # size of that ACT sample
    distinct_fraction: float
    hypervolume_reference: tuple[float, float]
    evaluation: EvaluationConfig          # test levels, methods, budgets (its store, model and data: the campaign's;
                                          # its samples per method: evaluation_samples where the campaign sets it)
    path: str | None
    mode: str | None
    workers: int
    batch_size: int
    max_inflight: int
    seed: int
    seed_model: str | None = None         # seed sampler dm: a checkpoint, usually of another problem (its costates
                                          # carried to this one through the ACT controls, workers.transfer)
    seed_screen_delta: float | None = None  # another problem's model: its carried samples' screening delta; they
                                          # are solved in feasible mode (upper path), as the carries are

    @property
    def levels(self) -> tuple[float, ...]:
        """Every training level: the seed's and the model's new ones, ascending."""
        return tuple(sorted(set(self.seed_alphas) | set(self.new_alphas)))

    def url(self, *parts: str) -> str:
        return "/".join([self.store.rstrip("/"), *parts])


_KEYS = {"problem", "store", "report", "seed", "trainer", "rounds", "round", "stop", "heldout", "diversity",
         "evaluation", "evaluation_samples", "path", "mode", "workers", "batch_size", "max_inflight", "rng_seed"}


def _only(section: Section, keys: set[str], where: str) -> None:
    unknown = set(section.data) - keys
    if unknown:
        raise ConfigError(f"{section.source}: unknown key(s) in {where}: {', '.join(sorted(unknown))}")


def load_campaign_config(path: str | Path, store: str | None = None) -> CampaignConfig:
    top = read_yaml(path)
    _only(top, _KEYS, "the campaign")
    p = problem_of(top)
    problem_id = top.string("problem")
    lo, hi = p.alpha_range
    seed, rnd, stop = top.section("seed"), top.section("round"), top.section("stop")
    held, div = top.section("heldout"), top.section("diversity")
    _only(seed, {"sampler", "alphas", "solutions_per_level", "sample_budget_per_level", "model", "screen_delta"},
          "seed")
    _only(rnd, {"new_alphas", "samples_per_level", "act_share", "carry_starts", "carry_from", "thin_fraction",
                "overlap_guard", "front_gap_mps", "retrain_steps", *DM_KEYS, *SOLVER_KEYS}, "round")
    _only(stop, {"solutions_per_level", "min_novel_share", "min_yield_ratio"}, "stop")
    _only(held, {"samples"}, "heldout")
    _only(div, {"alpha", "reference_solutions", "distinct_fraction", "hypervolume_reference"}, "diversity")
    seed_alphas = seed.number_list("alphas", lo, hi, "thrust levels", f" for {problem_id}")
    new_alphas = rnd.number_list("new_alphas", lo, hi, "thrust levels") if rnd.raw("new_alphas", []) else ()
    store = store or top.string("store")
    ev_path = top.string("evaluation")
    evaluation = load_evaluation_config(ev_path, store=f"{store.rstrip('/')}/evaluation")
    if evaluation.problem != problem_id:
        raise top.fail("evaluation", ev_path, f"evaluates {evaluation.problem}, not {problem_id}")
    if top.has("evaluation_samples"):           # the campaign's own budget per method and test level
        evaluation = replace(evaluation, samples=top.integer("evaluation_samples", 1, 10**9))
    cfg = CampaignConfig(
        source=str(path), problem=problem_id, store=store, report=top.string("report"),
        seed_sampler=seed.string("sampler", ("act", "us", "dm"), default="act"), seed_alphas=seed_alphas,
        seed_model=seed.string("model") if seed.has("model") else None,
        seed_screen_delta=seed.number("screen_delta", 0.0, 1.0, lo_open=True) if seed.has("screen_delta") else None,
        seed_solutions=seed.integer("solutions_per_level", 1), seed_budget=seed.integer("sample_budget_per_level", 1),
        trainer=top.string("trainer"), rounds=top.integer("rounds", 0, 1000),
        new_alphas=new_alphas, round_samples=rnd.integer("samples_per_level", 1),
        act_share=rnd.number("act_share", 0.0, 10.0, default=0.0),
        carry_starts=rnd.integer("carry_starts", 0, 10**6, default=0),
        carry_from=rnd.string("carry_from", ("random", "front"), default="random"),
        thin_fraction=rnd.number("thin_fraction", 0.0, 0.5, default=0.0),
        overlap_guard=rnd.boolean("overlap_guard", default=False),
        front_gap_mps=(rnd.number("front_gap_mps", 0.0, 1e4) if rnd.raw("front_gap_mps", None) is not None
                       else None),
        dm=_round_sampling(rnd),
        retrain_steps=(rnd.integer("retrain_steps", 1, 10**7) if rnd.raw("retrain_steps", None) is not None
                       else None),
        solver=SolverOverrides.read(rnd, top.raw("path", None) or p.path),
        target=stop.integer("solutions_per_level", 1),
        min_novel_share=stop.number("min_novel_share", 0.0, 1.0, default=0.0),
        min_yield_ratio=stop.number("min_yield_ratio", 0.0, 1.0, default=0.0),
        heldout_samples=held.integer("samples", 1),
        diversity_alpha=div.number("alpha", lo, hi), reference_solutions=div.integer("reference_solutions", 2),
        distinct_fraction=div.number("distinct_fraction", 0.0, 0.5, lo_open=True),
        hypervolume_reference=div.vector("hypervolume_reference", 2),
        evaluation=evaluation,
        path=top.string("path", ("lower", "upper")) if top.has("path") else None,
        mode=top.string("mode", ("feasible", "optimal")) if top.has("mode") else None,
        workers=top.integer("workers", 1, 10_000), batch_size=top.integer("batch_size", 1, 1_000_000),
        max_inflight=top.integer("max_inflight", 1, 100_000), seed=top.integer("rng_seed", 0, 2**63 - 1))
    if (cfg.seed_sampler == "dm") != (cfg.seed_model is not None):
        raise ConfigError(f"{path}: key 'seed.model': needed by seed sampler 'dm' and by it alone (sampler "
                          f"{cfg.seed_sampler!r}, model {cfg.seed_model!r})")
    if cfg.seed_screen_delta is not None and cfg.seed_model is None:
        raise seed.fail("screen_delta", cfg.seed_screen_delta, "applies to a seed from a model (seed.model) only")
    overlap = [a for a in evaluation.test_alphas if any(abs(a - b) < 1e-9 for b in cfg.levels)]
    if overlap:
        raise ConfigError(f"{ev_path}: key 'test_alphas' = {list(evaluation.test_alphas)}: {overlap} is a training "
                          f"level of the campaign {path} ({list(cfg.levels)}); test levels must be unseen")
    if not any(abs(cfg.diversity_alpha - a) < 1e-9 for a in cfg.levels):
        raise top.fail("diversity.alpha", cfg.diversity_alpha, f"one of the training levels {list(cfg.levels)}")
    if not any(abs(evaluation.jitter_holdout - a) < 1e-9 for a in cfg.seed_alphas):
        raise ConfigError(f"{ev_path}: key 'jitter_holdout' = {evaluation.jitter_holdout}: must be a seed level "
                          f"of the campaign ({list(cfg.seed_alphas)})")
    return cfg


def _round_sampling(rnd: Section) -> DMSampling:
    """round.dm_*: the model's sampling in the rounds; its guidance w 0 unless set (the runs' ids hold it)."""
    dm = DMSampling.read(rnd)
    return dm if dm.dm_guidance is not None else replace(dm, dm_guidance=0.0)


def stage_run_config(c: CampaignConfig, problem, sampler: str, alphas, solutions: int, budget: int, store: str,
                     model=None, seed_offset: int = 0, level_budgets: tuple[int, ...] | None = None) -> RunConfig:
    """The run config of one of a campaign's pipeline stages (seed, reference, round, carry)."""
    # the round's solver settings serve the model's samples and the carried solutions; a carry always solves
    # (feasible mode on the lower path), as the evaluation's continuation does
    solving = sampler in ("dm", "continuation")
    carry = sampler == "continuation"
    return RunConfig(source=c.source, problem=c.problem, alphas=tuple(alphas), sampler=sampler,
                     workers=c.workers, solutions_per_level=solutions, sample_budget_per_level=budget,
                     batch_size=c.batch_size, max_inflight=c.max_inflight, store=store,
                     seed=c.seed + seed_offset, path="upper" if carry else c.path,
                     mode=c.mode or ("feasible" if carry and (c.path or problem.path) == "lower" else None),
                     model=model,
                     dm=c.dm if sampler == "dm" else DMSampling(),
                     solver=(SolverOverrides() if not solving
                             else c.solver if sampler == "dm" else replace(c.solver, screen_delta=None)),
                     level_budgets=level_budgets, ranges_store=c.url("training"))
