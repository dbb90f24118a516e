"""`lowthrust front`: the answer a mission designer reads at one thrust level alpha, the Pareto front of dv
against flight time, and its transfers.

    1. candidates  the store's solutions at alpha, and the model's samples there screened (upper path: solved in
                   feasible mode) on local processes until --budget core-minutes of sampling and search are spent;
                   on the lower path the front walk takes its share of the budget: steps from the first Pareto
                   layers of the candidates so far (workers.warm_starts.walk_costates), screened alike
    2. polish      where the problem's solver_mode is optimal: the candidates of the first Pareto layers solved
                   in optimal mode at their own shooting time tau_s (the fixed-time problem, tau_f free along the
                   target), so each front point is the locally most massive transfer at its flight time
    3. verify      every front candidate re-propagated with the independent DOP853 reference; a point that misses
                   the feasibility tolerance leaves the front
    4. write       front.csv (the front's rows with their costates, against tau_s and, where the final coast on
                   the manifold is part of the flight, against tau_s + tau_f), front.png (the front and the
                   trajectories of its cheapest point, its knee and its fastest point with the initial and target
                   orbits), oem/*.oem (CCSDS OEM ephemerides of every front point), summary.json

The store is only read. Bad input (alpha outside the problem's range, no model, a model of another problem,
budget <= 0) fails before any work with one line naming it."""
from __future__ import annotations

import datetime as dt
import json
import re
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from core.config import ConfigError, read_yaml
from core.metrics import front_candidates, hypervolume, knee_index, pareto_mask
from core.problem import Problem, load_problem
from core.progress import report
from core.records import HDR, HEADER, SOLUTION_COLUMNS, record_rows
from store.errors import StoreError
from store.solution_csv import write_csv
from store.zarr_store import SolutionStore, open_root
from workers.polish import PolishSettings, load_polish, polish_rows
from workers.search import SolveSettings
from workers.warm_starts import WalkSettings, load_walk, walk_costates

from .local_search import search_chunk
from .pool import pool_map, searcher_pool

POLISH_CHUNK = 4                          # rows per polishing task: the pool's workers share a front evenly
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
    from trainer import GUIDANCE_RANGE
    top = read_yaml(path)
    known = {"problem", "budget_core_min", "chunk_samples", "dm_steps", "dm_guidance", "polish", "walk",
             "coverage_eps", "hypervolume_reference", "oem", "workers", "seed"}
    extra = sorted(set(top.data) - known)
    if extra:
        raise ConfigError(f"{path}: unknown key '{extra[0]}' (known: {', '.join(sorted(known))})")
    polish, oem = top.section("polish"), top.section("oem")
    steps = top.raw("dm_steps", None)
    guidance = top.raw("dm_guidance", None)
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
        dm_steps=None if steps is None else top.integer("dm_steps", 1, 10**5),
        dm_guidance=None if guidance is None else top.number("dm_guidance", *GUIDANCE_RANGE),
        polish_mode=polish.string("mode", ("auto", "off")), polish=load_polish(polish),
        walk=load_walk(top.section("walk")),
        coverage_eps=(eps[0], eps[1]), hypervolume_reference=(hv[0], hv[1]), oem_epoch=epoch,
        oem_step_tu=oem.number("step_tu", 0.0, 100.0, lo_open=True),
        oem_center=oem.string("center", ("primary", "secondary")),
        workers=top.integer("workers", 1, 1024), seed=top.integer("seed", 0, 2**32 - 1))


# -- inputs --------------------------------------------------------------------------------------------------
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


# -- the stages ----------------------------------------------------------------------------------------------
def store_candidates(inputs: FrontInputs) -> np.ndarray:
    """The stored solutions at alpha (HEADER columns)."""
    if inputs.solutions is None:
        return np.zeros((0, len(HEADER)))
    rows = SolutionStore.open(inputs.solutions).solutions()
    return rows[np.isclose(rows[:, SOLUTION_COLUMNS.index("alpha")], inputs.alpha), :len(HEADER)]


def _search_settings(problem: Problem) -> tuple[float, SolveSettings | None]:
    """(screening delta, solver settings) of the problem's path: the lower path takes screened samples at the
    feasibility tolerance as they are, the upper one solves them in feasible mode (polishing comes later)."""
    if problem.path == "lower":
        return problem.feasibility_tolerance, None
    return problem.delta, SolveSettings("feasible", problem.feasibility_tolerance, problem.solver_time_limit_s)


def _search(inputs: FrontInputs, pool, lam: np.ndarray) -> tuple[np.ndarray, float]:
    """The solution rows among initial costates lam at alpha, searched on the pool; the workers' CPU seconds."""
    problem = inputs.problem
    delta, solve = _search_settings(problem)
    good = "converged" if solve else "screened"
    parts = [(i, lam[i:i + 100], inputs.alpha, delta, solve) for i in range(0, len(lam), 100)]
    rows, cpu = [], 0.0
    for _, rec, cpu_s in pool_map(pool, search_chunk, parts):
        cpu += cpu_s
        rows.append(record_rows(rec, problem.m0_kg, rec["status"] == good))
    return (np.concatenate(rows) if rows else np.zeros((0, len(HEADER)))), cpu


def model_candidates(inputs: FrontInputs, pool, stored: np.ndarray, progress=sys.stderr) -> tuple[np.ndarray,
                                                                                                  np.ndarray, dict]:
    """The model's samples at alpha, searched chunk by chunk until (1 - walk share) of the budget of core-seconds
    (sampling CPU in this process, search CPU in the workers) is spent, then the front walk's steps from the
    first Pareto layers of the stored and found solutions until the rest is: (solution rows, their source index
    into SOURCES, counts)."""
    import trainer
    from trainer.data import costates_from_features

    cfg, problem = inputs.config, inputs.problem
    model = trainer.load(inputs.model)
    spent, samples, rows, chunk = 0.0, 0, [], 0
    model_budget = inputs.budget_s * (1 - cfg.walk.share)
    while spent < model_budget:
        t0 = time.process_time()          # the pool is idle meanwhile: torch's threads have the cores
        x = model.sample(inputs.alpha, cfg.chunk_samples, steps=... if cfg.dm_steps is None else cfg.dm_steps,
                         guidance=cfg.dm_guidance, seed=cfg.seed + chunk)
        spent += time.process_time() - t0
        found, cpu_s = _search(inputs, pool, costates_from_features(problem, x))
        spent += cpu_s
        rows.append(found)
        samples += len(x)
        chunk += 1
        report(progress, "front: model", min(spent, inputs.budget_s), inputs.budget_s,
               f"front: {samples} model samples, {sum(len(r) for r in rows)} solutions, {spent / 60:.2f} of "
               f"{inputs.budget_s / 60:g} core-min", " core-s")
    n_model = sum(len(r) for r in rows)
    walked = 0
    if cfg.walk.share > 0:
        span = _costate_span(inputs, np.concatenate([stored, *rows]))
        rng = np.random.default_rng(cfg.seed)
        step = (inputs.budget_s - spent) / cfg.walk.iterations
        for it in range(1, cfg.walk.iterations + 1):
            start = np.concatenate([stored, *rows])
            while len(start) and spent < model_budget + it * step:
                lam = walk_costates(start, span, cfg.walk.bandwidth, cfg.walk.layers, cfg.chunk_samples // 4, rng)
                found, cpu_s = _search(inputs, pool, lam)
                spent += cpu_s
                rows.append(found)
                walked += len(lam)
                report(progress, "front: walk", min(spent, inputs.budget_s), inputs.budget_s,
                       f"front: {walked} walk steps, {sum(len(r) for r in rows) - n_model} solutions, "
                       f"{spent / 60:.2f} of {inputs.budget_s / 60:g} core-min", " core-s")
    out = np.concatenate(rows) if rows else np.zeros((0, len(HEADER)))
    source = np.r_[np.full(n_model, SOURCES.index("dm")), np.full(len(out) - n_model, SOURCES.index("walk"))]
    return out, source, {"samples": samples, "solutions": n_model, "walk_steps": walked,
                         "walk_solutions": len(out) - n_model, "core_min": spent / 60}


def _costate_span(inputs: FrontInputs, found: np.ndarray) -> np.ndarray:
    """Each costate's 1-99 % span (7,) over the store's solutions at every level (the found ones where it holds
    none): the walk's step scale, as the evaluation's."""
    from core.metrics import costate_span
    rows = SolutionStore.open(inputs.solutions).solutions() if inputs.solutions is not None else found
    return costate_span(rows if len(rows) > 1 else found)


def flight_time(problem: Problem, rows: np.ndarray) -> np.ndarray | None:
    """tau_s + tau_f where the final coast along the stable manifold is part of the flight; None where the
    transfer ends at insertion on the target orbit (tau_f then only places the insertion point)."""
    return rows[:, HDR["tau_s"]] + rows[:, HDR["tau_f"]] if problem.target_kind == "stable_manifold" else None


def _polish_chunk(searcher, args):
    t0 = time.process_time()
    rows, optimal = polish_rows(searcher, *args)
    return rows, optimal, time.process_time() - t0


def _verify_chunk(searcher, rows):
    from workers.actor import reference_violations
    t0 = time.process_time()
    return reference_violations(searcher.scenario, rows), time.process_time() - t0


def polish(inputs: FrontInputs, rows: np.ndarray, pool, progress=sys.stderr) -> tuple[np.ndarray, np.ndarray,
                                                                                    float]:
    """workers.polish on the pool, a few rows per task: (rows, the mask of those polished to a local optimum,
    the workers' CPU seconds)."""
    parts = [rows[i:i + POLISH_CHUNK] for i in range(0, len(rows), POLISH_CHUNK)]
    out, optimal, done, cpu = [], [], 0, 0.0
    tasks = [(part, inputs.alpha, inputs.config.polish.time_limit_s) for part in parts]
    for polished, ok, cpu_s in pool_map(pool, _polish_chunk, tasks):
        out.append(polished)
        optimal.append(ok)
        done += len(ok)
        cpu += cpu_s
        report(progress, "front: polish", done, len(rows), f"front: polished {done}/{len(rows)} in optimal mode, "
               f"{int(sum(o.sum() for o in optimal))} optimal")
    return np.concatenate(out), np.concatenate(optimal), cpu


def verify(rows: np.ndarray, pool) -> tuple[np.ndarray, float]:
    """(each row's terminal violation re-propagated with the DOP853 reference, in blocks on the pool; the
    workers' CPU seconds)."""
    if not len(rows):
        return np.zeros(0), 0.0
    blocks = np.array_split(rows, max(1, min(len(rows) // 8, 16)))
    parts = list(pool_map(pool, _verify_chunk, blocks))
    return np.concatenate([v for v, _ in parts]), sum(c for _, c in parts)


def front(inputs: FrontInputs, progress=sys.stderr) -> dict:
    """Run the stages and write the outputs; a summary of the front."""
    cfg, problem = inputs.config, inputs.problem
    t0 = time.perf_counter()
    stored = store_candidates(inputs)
    with searcher_pool(problem.id, cfg.workers) as pool:
        found, found_source, counts = model_candidates(inputs, pool, stored, progress)
        rows = np.concatenate([stored, found])
        source = np.r_[np.zeros(len(stored), int), found_source]
        if not len(rows):
            raise FrontError(f"no solution at alpha {inputs.alpha:g}: the store holds none there and the model's "
                             f"{counts['samples']} samples gave none in {counts['core_min']:.2f} core-min")
        polishing = cfg.polish_mode == "auto" and problem.solver_mode == "optimal"
        pick = front_candidates(rows[:, HDR["tau_s"]], rows[:, HDR["dv_mps"]],
                                cfg.polish.layers if polishing else 1,
                                cfg.polish.max_candidates if polishing else len(rows))
        cand, cand_source = rows[pick], source[pick]
        optimal, polish_s = np.zeros(len(cand), dtype=bool), 0.0
        if polishing:
            cand, optimal, polish_s = polish(inputs, cand, pool, progress)
        # the points of the front as found that the thinning left out: a polished front is never worse
        rest = np.setdiff1d(np.flatnonzero(pareto_mask(rows[:, HDR["tau_s"]], rows[:, HDR["dv_mps"]])), pick)
        cand, cand_source = np.concatenate([cand, rows[rest]]), np.r_[cand_source, source[rest]]
        optimal = np.r_[optimal, np.zeros(len(rest), dtype=bool)]
        violation, verify_s = verify(cand, pool)
    ok = violation <= problem.feasibility_tolerance
    if not ok.any():
        raise FrontError(f"none of the {len(cand)} front candidates at alpha {inputs.alpha:g} re-checks with the "
                         f"DOP853 reference at {problem.feasibility_tolerance:g}")
    cand, cand_source, optimal, violation = cand[ok], cand_source[ok], optimal[ok], violation[ok]
    tau, dv = cand[:, HDR["tau_s"]], cand[:, HDR["dv_mps"]]
    on_tau = pareto_mask(tau, dv)
    tof = flight_time(problem, cand)
    on_tof = pareto_mask(tof, dv) if tof is not None else np.zeros(len(cand), dtype=bool)
    keep = on_tau | on_tof
    order = np.flatnonzero(keep)[np.argsort(tau[keep])]
    result = FrontResult(problem, inputs.alpha, cand[order], cand_source[order], optimal[order], violation[order],
                         on_tau[order], on_tof[order])
    files = write_outputs(inputs, result, rows, progress)
    best = result.rows[np.argmin(result.rows[:, HDR["dv_mps"]])]
    summary = {"problem": problem.id, "alpha": inputs.alpha, "model": inputs.model, "store": inputs.solutions,
               "stored_solutions": len(stored), "model_samples": counts["samples"],
               "model_solutions": counts["solutions"], "walk_steps": counts["walk_steps"],
               "walk_solutions": counts["walk_solutions"], "model_core_min": round(counts["core_min"], 3),
               "candidates_polished": len(pick) if polishing else 0,
               "polish_core_min": round(polish_s / 60, 3), "verify_core_min": round(verify_s / 60, 3),
               "front_points": int(on_tau.sum()), "front_points_tof": int(on_tof.sum()) if tof is not None else None,
               "optimal_points": int(result.optimal[result.on_tau].sum()),
               "dropped_by_reference": int((~ok).sum()),
               "hypervolume": hypervolume(tau, dv, cfg.hypervolume_reference),
               "best": {"dv_mps": float(best[HDR["dv_mps"]]), "tau_s": float(best[HDR["tau_s"]]),
                        "tau_f": float(best[HDR["tau_f"]]), "m_f_kg": float(best[HDR["m_f"]])},
               "wall_s": round(time.perf_counter() - t0, 1), **files}
    if tof is not None:
        summary["hypervolume_tof"] = hypervolume(tof, dv, tof_reference(problem, cfg))
    settings = asdict(cfg) | {"oem_epoch": cfg.oem_epoch.isoformat()}
    Path(files["summary"]).write_text(json.dumps(summary | {"config": settings}, indent=2))
    return summary


def tof_reference(problem: Problem, cfg: FrontConfig) -> tuple[float, float]:
    """The hypervolume reference against tau_s + tau_f: the tau_s one plus the longest final coast."""
    return cfg.hypervolume_reference[0] + problem.target_settings["tau_f_range"][1], cfg.hypervolume_reference[1]


class FrontError(RuntimeError):
    """No front could be formed (nothing found or nothing re-checks): exit 1, the store untouched."""


@dataclass
class FrontResult:
    problem: Problem
    alpha: float
    rows: np.ndarray            # front rows (HEADER columns), by tau_s
    source: np.ndarray          # index into SOURCES
    optimal: np.ndarray         # polished to a local mass optimum at its tau_s
    violation: np.ndarray       # DOP853 reference's terminal violation
    on_tau: np.ndarray          # on the front against tau_s
    on_tof: np.ndarray          # on the front against tau_s + tau_f (manifold targets)

    def marked(self) -> dict[str, int]:
        """Row indices of the cheapest, the knee and the fastest point of the tau_s front."""
        idx = np.flatnonzero(self.on_tau)
        tau, dv = self.rows[idx, HDR["tau_s"]], self.rows[idx, HDR["dv_mps"]]
        return {"cheapest": int(idx[np.argmin(dv)]), "knee": int(idx[knee_index(tau, dv)]),
                "fastest": int(idx[np.argmin(tau)])}


def write_outputs(inputs: FrontInputs, result: FrontResult, candidates: np.ndarray, progress=sys.stderr) -> dict:
    from analysis.plots import plot_front
    from workers.scenario import scenario_for

    out = inputs.out
    out.mkdir(parents=True, exist_ok=True)
    marks = result.marked()
    role = np.full(len(result.rows), "", dtype=object)
    for name, i in marks.items():
        role[i] = "+".join(filter(None, [role[i], name]))
    n = len(result.rows)
    extra = {"source": [SOURCES[s] for s in result.source], "optimal": result.optimal.astype(int).tolist(),
             "reference_violation": [repr(float(v)) for v in result.violation],
             "front_tau_s": result.on_tau.astype(int).tolist(), "front_tof": result.on_tof.astype(int).tolist(),
             "mark": list(role), "oem": [f"oem/front_{i:03d}.oem" for i in range(n)]}
    write_csv(out / "front.csv", result.rows, extra)
    scenario = scenario_for(result.problem.id)
    png = plot_front(scenario, result.alpha, candidates, result.rows, result.on_tau, result.optimal, marks,
                     flight_time(result.problem, result.rows), result.on_tof, out / "front.png")
    cfg = inputs.config
    for i in range(n):
        write_front_oem(scenario, result.alpha, result.rows[i], out / "oem" / f"front_{i:03d}.oem",
                        cfg.oem_epoch, cfg.oem_step_tu, cfg.oem_center, f"front point {i} of {n}"
                        + (f" ({role[i]})" if role[i] else ""))
    if progress is not None:
        print(f"front: wrote {out / 'front.csv'}, {png} and {n} OEM files under {out / 'oem'}", file=progress)
    return {"csv": str(out / "front.csv"), "png": str(png), "oem": str(out / "oem"),
            "summary": str(out / "summary.json")}


def write_front_oem(scenario, alpha: float, row: np.ndarray, path: Path, epoch: dt.datetime, step: float,
                    center: str, note: str) -> Path:
    """One solution row as a CCSDS OEM: its arcs (workers.ephemeris) in the inertial frame centred on the
    primary or secondary body, km and km/s, one segment per arc."""
    from store.oem import Segment, write_oem
    from workers.cr3bp import rotating_to_inertial
    from workers.ephemeris import solution_arcs

    p = scenario.problem
    body = 0 if center == "primary" else 1
    arcs = solution_arcs(scenario, alpha, row[HDR["lr1"]:HDR["lm"] + 1], row[HDR["tau_s"]], row[HDR["tau_f"]],
                         row[HDR["rf1"]:HDR["vf3"] + 1], step)
    scale = np.r_[np.full(3, p.du_km), np.full(3, p.du_km / p.tu_s)]
    segments = [Segment(a.t * p.tu_s, rotating_to_inertial(a.t, a.states, p.mu, body) * scale,
                        (f"{a.kind} arc, mass {a.mass[0] * p.m0_kg:.3f} -> {a.mass[-1] * p.m0_kg:.3f} kg",))
                for a in arcs]
    system = p.raw["system"]
    name = system["primary"] if body == 0 else system["secondary"]
    header = (f"lowthrust {p.id} alpha {alpha:g} (thrust {p.thrust_n(alpha):.4f} N): {note}",
              (f"dv {row[HDR['dv_mps']]:.3f} m/s, tau_s {row[HDR['tau_s']]:.6f} TU, "
               f"tau_f {row[HDR['tau_f']]:.6f} TU, final mass {row[HDR['m_f']]:.3f} kg"),
              (f"CR3BP {system['name']} (mu {p.mu:.12g}, DU {p.du_km:g} km, TU {p.tu_s:g} s): inertial frame "
               f"centred on {name}, axes those of the rotating frame at the epoch (x from {system['primary']} "
               f"to {system['secondary']}, z along their orbit normal); ICRF names its orientation by convention "
               "only"),
              "states from the DOP853 reference propagation of the initial costates "
              + " ".join(f"{v:.15g}" for v in row[HDR["lr1"]:HDR["lm"] + 1]))
    return write_oem(path, f"LOWTHRUST-{p.id.upper()}", name.upper(), "ICRF", epoch, segments, header)
