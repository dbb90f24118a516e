"""The `lowthrust` command line."""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

from cluster.front import FrontError
from cluster.run_config import RunError
from core.config import ConfigError
from core.problem import load_problem
from core.records import SAMPLERS as STORED_SAMPLERS
from store.errors import StoreError
from workers.samplers import SAMPLERS


class CliError(Exception):
    """Bad input: printed as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise CliError(f"{self.prog}: {message}")


def _positive_int(name):
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {text!r}") from None
        if value <= 0:
            raise argparse.ArgumentTypeError(f"{name} must be > 0, got {value}")
        return value
    return parse


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="lowthrust", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    s = sub.add_parser("screen", help="draw initial costates and run the preliminary screening")
    _search_args(s)
    s.add_argument("--plots", default=None, help="folder for PNGs: best transfer, dv vs tau_s")
    g = sub.add_parser("search", help="screen, then refine every candidate with NLopt SLSQP (upper path)")
    _search_args(g)
    g.add_argument("--path", choices=("lower", "upper"), default=None, help="default: the problem's")
    g.add_argument("--mode", choices=("feasible", "optimal"), default=None, help="default: the problem's")
    g.add_argument("--tolerance", type=float, default=None, help="feasibility tolerance [NU]")
    g.add_argument("--time-limit", type=float, default=None, help="seconds per solve (default: problem's)")
    g.add_argument("--free-tau-f", action="store_true", help="let tau_f move along the target set")
    r = sub.add_parser("refine", help="re-solve solutions at tighter feasibility tolerances")
    r.add_argument("--problem", required=True)
    r.add_argument("--csv", required=True, help="solution CSV (lowthrust search/screen/export)")
    r.add_argument("--tolerances", type=float, nargs="+", required=True)
    r.add_argument("--time-limit", type=float, default=None, help="seconds per solve (default: problem's)")
    r.add_argument("--mode", choices=("feasible", "optimal"), default=None, help="default: the problem's")
    r.add_argument("--workers", type=_positive_int("--workers"), default=os.cpu_count() or 1)
    j = sub.add_parser("generate", help="run (or resume) a data-generation config on Ray")
    j.add_argument("--config", required=True, help="configs/runs/*.yaml")
    j.add_argument("--store", default=None, help="override the config's store URL")
    j.add_argument("--address", default=None, help="Ray address; default: start a local Ray")
    e = sub.add_parser("export", help="write a store's solutions as a solution CSV")
    e.add_argument("store")
    e.add_argument("--alpha", type=float, default=None)
    e.add_argument("--sampler", choices=STORED_SAMPLERS, default=None)
    e.add_argument("--csv", required=True)
    k = sub.add_parser("check", help="read every committed row of a store and report damage (exit 0 clean, 1 "
                                     "damaged, 2 unusable)")
    k.add_argument("store")
    k.add_argument("--repair", action="store_true",
                   help="move the committed counts back to the last intact batch so that a rerun redoes the rest")
    mg = sub.add_parser("migrate", help="convert a schema-1 store (2-D tables) to schema 2 (column arrays) in place")
    mg.add_argument("store")
    t = sub.add_parser("train", help="train the conditional diffusion model on a store's solutions")
    t.add_argument("--store", required=True)
    t.add_argument("--config", default="small", help="configs/trainer/<name>.yaml or a path")
    t.add_argument("--out", required=True, help="checkpoint path")
    t.add_argument("--samplers", nargs="+", default=["act"], choices=STORED_SAMPLERS)
    t.add_argument("--epochs", type=_positive_int("--epochs"), default=None, help="override the config's")
    t.add_argument("--resume", action="store_true", help="continue from --out if it exists")
    t.add_argument("--loss-plot", default=None, help="PNG of the validation loss")
    t.add_argument("--address", default=None,
                   help="train in a TrainerActor on this Ray cluster ('auto' inside `ray job submit`)")
    m = sub.add_parser("sample", help="draw initial costates from a trained model")
    m.add_argument("--model", required=True)
    m.add_argument("--alpha", type=float, required=True)
    m.add_argument("-n", type=_positive_int("-n"), required=True)
    m.add_argument("--steps", type=int, default=None, help="DDIM steps (default: the model config's; 0: DDPM)")
    m.add_argument("--guidance", type=float, default=None)
    m.add_argument("--seed", type=int, default=0)
    m.add_argument("--out", required=True, help=".npz with features, lam0 and alpha")
    ev = sub.add_parser("evaluate", help="compare every method at unseen thrust levels (configs/evaluations/)")
    ev.add_argument("--config", required=True, help="configs/evaluations/*.yaml")
    ev.add_argument("--store", default=None, help="override the config's evaluation store URL")
    ev.add_argument("--address", default=None, help="Ray address; default: start a local Ray")
    ev.add_argument("--no-report", action="store_true", help="skip report.md and the figures")
    ca = sub.add_parser("campaign", help="the closed loop: seed data, train, model-generated rounds, evaluate "
                                         "(configs/campaigns/)")
    ca.add_argument("--config", required=True, help="configs/campaigns/*.yaml")
    ca.add_argument("--store", default=None, help="override the config's campaign store URL")
    ca.add_argument("--address", default=None, help="Ray address; default: start a local Ray")
    rp = sub.add_parser("report", help="report.md, CSVs and figures of an evaluation store")
    rp.add_argument("--store", required=True, help="an evaluation store (lowthrust evaluate)")
    rp.add_argument("--out", required=True, help="folder for report.md, CSVs and PNGs")
    d = sub.add_parser("dashboard", help="serve the progress dashboard of a store (read-only web page + JSON API)")
    d.add_argument("store", help="a run, evaluation or campaign store (path or fsspec URL)")
    _dashboard_args(d, "--port", 8000)
    d.add_argument("--model", action="append", default=[], help="also show this checkpoint's training history")
    for p in (j, t, ev, ca):
        _dashboard_args(p, "--dashboard", None)
    from cluster.job import lease_option
    for p in (j, ev, ca, k, mg):
        lease_option(p)
    fr = sub.add_parser("front", help="the Pareto front of dv against flight time at one thrust level: CSV, PNG, "
                                      "CCSDS OEM ephemerides (from the store's solutions and the model's samples)")
    fr.add_argument("--store", required=True, help="a campaign, evaluation or solution store (read only)")
    fr.add_argument("--model", default=None, help="checkpoint (default: the store's own: a campaign's last round)")
    fr.add_argument("--alpha", type=float, required=True, help="normalised thrust level")
    fr.add_argument("--budget", type=float, default=None, metavar="CORE_MIN",
                    help="core-minutes of model sampling and search (default: the config's budget_core_min)")
    fr.add_argument("--config", default=None, help="default: configs/fronts/<problem>.yaml")
    fr.add_argument("--out", default=None, help="output folder (default: out/fronts/<problem>_alpha<A>)")
    v = sub.add_parser("verify", help="re-propagate solutions with the independent DOP853 reference")
    v.add_argument("--problem", required=True)
    v.add_argument("--csv", required=True)
    v.add_argument("--tolerance", type=float, default=None, help="default: the problem's feasibility tolerance")
    return parser


def _port(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"port must be an integer, got {text!r}") from None
    if not 1 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"port must be in 1..65535, got {value}")
    return value


def _dashboard_args(p, flag: str, default) -> None:
    beside = flag == "--dashboard"
    p.add_argument(flag, type=_port, default=default, metavar="PORT",
                   help="serve the progress dashboard on this port beside the run" if beside else "default 8000")
    p.add_argument("--dashboard-host" if beside else "--host", default="127.0.0.1",
                   help="interface to listen on (default 127.0.0.1; anything else is reachable from outside)")


def _dashboard_beside(args, store: str, models: tuple[str, ...] = ()) -> None:
    if args.dashboard:
        from cluster.dashboard import serve_in_thread
        serve_in_thread(store, args.dashboard_host, args.dashboard, models)


def _search_args(s) -> None:
    s.add_argument("--problem", required=True, help="problem id (configs/problems/<id>.yaml) or a YAML path")
    s.add_argument("--alpha", type=float, required=True, help="normalised thrust level")
    s.add_argument("--sampler", choices=SAMPLERS, default="act")
    s.add_argument("--samples", type=_positive_int("--samples"), required=True)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--delta", type=float, default=None, help="screening tolerance [NU] (default: problem's)")
    s.add_argument("--workers", type=_positive_int("--workers"), default=os.cpu_count() or 1)
    s.add_argument("--csv", required=True, help="output solution CSV")


def _check_open_interval(name, value, lo, hi):
    if value is not None and not (lo < value < hi):
        raise CliError(f"{name} = {value}: allowed range ({lo}, {hi})")


def _write_records(args, problem, records, mask) -> None:
    from core.records import record_rows
    from store.solution_csv import write_csv

    k = int(mask.sum())
    extra = {"sampler": [args.sampler] * k, "seed": [args.seed] * k, "sample": records["sample"][mask].tolist(),
             "status": records["status"][mask].tolist(),
             "screen_violation": [repr(float(v)) for v in records["screen_violation"][mask]],
             "solve_s": [f"{v:.3f}" for v in records["solve_s"][mask]],
             "iterations": records["iterations"][mask].tolist(),
             "optimal": [int(v) for v in records["optimal"][mask]]}
    write_csv(args.csv, record_rows(records, problem.m0_kg, mask), extra)


def cmd_screen(args) -> dict:
    from cluster.local_search import run_search

    problem = load_problem(args.problem)
    alpha = problem.check_alpha(args.alpha)
    _check_open_interval("--delta", args.delta, 0, 1)
    run = run_search(args.problem, alpha, args.sampler, args.samples, args.seed, args.delta, args.workers)
    rec = run.records
    _write_records(args, problem, rec, np.ones(len(rec["status"]), dtype=bool))
    if args.plots:
        from core.records import record_rows
        _screen_plots(args, problem, alpha, record_rows(rec, problem.m0_kg))
    passed = len(rec["status"])
    return {"samples": args.samples, "passed": passed, "ratio": passed / args.samples,
            "impacts": int(run.screened["impact"].sum()), "wall_s": round(run.wall_s, 3),
            "samples_per_s": round(args.samples / run.wall_s, 1),
            "dv_mean_mps": round(float(rec["dv_mps"].mean()), 2) if passed else None}


def cmd_search(args) -> dict:
    from cluster.local_search import run_search
    from workers.search import SolveSettings, search_stats

    problem = load_problem(args.problem)
    alpha = problem.check_alpha(args.alpha)
    _check_open_interval("--delta", args.delta, 0, 1)
    _check_open_interval("--tolerance", args.tolerance, 0, 1)
    _check_open_interval("--time-limit", args.time_limit, 0, 3600)
    path = args.path or problem.path
    solve = None
    if path == "upper":
        solve = SolveSettings(mode=args.mode or problem.solver_mode,
                              tolerance=args.tolerance or problem.feasibility_tolerance,
                              time_limit=args.time_limit or problem.solver_time_limit_s,
                              free_tau_f=args.free_tau_f)
    delta = args.delta if args.delta is not None else (problem.delta if path == "upper"
                                                       else problem.feasibility_tolerance)
    run = run_search(args.problem, alpha, args.sampler, args.samples, args.seed, delta, args.workers, solve)
    rec = run.records
    stats = search_stats(args.samples, rec, solve is not None)
    _write_records(args, problem, rec, rec["status"] == ("converged" if solve else "screened"))
    out = {"samples": args.samples, "path": path, "local_over_global": stats["local_over_global"],
           "converged_over_local": stats["converged_over_local"], "feasibility_ratio": stats["feasibility_ratio"],
           "solve_s_median": stats["solve_s_median"], "wall_s": round(run.wall_s, 3), "dv_mean": stats["dv_mean"],
           "local": stats["local"], "converged": stats["converged"]}
    if solve:
        out["statuses"] = {s: int(np.sum(rec["status"] == s)) for s in sorted(set(rec["status"]))}
    return out


def cmd_generate(args) -> dict:
    from cluster.job import prepare, store_session
    from cluster.pipeline import run_pipeline
    cfg = prepare(args.config, args.store)
    with store_session(cfg.store, args.address, cfg.workers, args.wait_for_lease, ray_dashboard=True):
        _dashboard_beside(args, cfg.store)
        return run_pipeline(cfg)


def cmd_evaluate(args) -> dict:
    from cluster.evaluation import evaluate
    from cluster.evaluation_config import load_evaluation_config
    _dashboard_beside(args, args.store or load_evaluation_config(args.config).store)
    return evaluate(args.config, args.store, args.address, not args.no_report, wait_s=args.wait_for_lease)


def cmd_campaign(args) -> dict:
    from cluster.campaign import campaign
    from cluster.campaign_config import load_campaign_config
    _dashboard_beside(args, args.store or load_campaign_config(args.config).store)
    return campaign(args.config, args.store, args.address, wait_s=args.wait_for_lease)


def cmd_dashboard(args) -> dict:
    from cluster.dashboard import serve
    serve(args.store, args.host, args.port, tuple(args.model))
    return {"store": args.store}


def cmd_report(args) -> dict:
    from analysis.report import write_report
    return {"report": str(write_report(args.store, args.out))}


def cmd_export(args) -> dict:
    from store.export import export_csv
    return export_csv(args.store, args.csv, alpha=args.alpha, sampler=args.sampler)


def cmd_check(args) -> dict:
    """One line on stderr (clean / damaged: the first damage / unusable), the findings as JSON on stdout; the
    exit status is the finding's (raised as CheckResult)."""
    from store.check import check_store, repair_store
    from store.lease import Held

    result = check_store(args.store)
    print(result.summary(), file=sys.stderr)
    status = {0: "clean", 1: "damaged", 2: "unusable"}
    out = {"store": args.store, "status": status[result.exit_code],
           "groups": {g.name: {"committed": {"solutions": g.committed[0], "batches": g.committed[1]},
                               "intact": {"solutions": g.intact[0], "batches": g.intact[1]},
                               "damage": [str(d) for d in g.damage]} for g in result.groups}}
    if result.unusable:
        out["unusable"] = result.unusable
    if args.repair and result.exit_code == 1:
        with Held(args.store, wait_s=args.wait_for_lease):
            out["repaired"] = repair_store(args.store, result)
        for line in out["repaired"]:
            print(f"repaired {line}", file=sys.stderr)
        after = check_store(args.store)
        print(after.summary(), file=sys.stderr)
        out["status_after_repair"] = status[after.exit_code]
        raise CheckResult(out, after.exit_code)
    raise CheckResult(out, result.exit_code)


def cmd_migrate(args) -> dict:
    from store.check import check_store
    from store.lease import Held
    from store.migrate import migrate_store

    with Held(args.store, wait_s=args.wait_for_lease):
        lines = migrate_store(args.store)
    for line in lines:
        print(f"migrated {line}", file=sys.stderr)
    after = check_store(args.store)
    print(after.summary(), file=sys.stderr)
    if after.exit_code:
        raise StoreError(after.summary())
    return {"store": args.store, "migrated": lines, "status": "clean"}


class CheckResult(Exception):
    def __init__(self, summary: dict, code: int):
        self.summary, self.code = summary, code


def cmd_train(args) -> dict:
    _dashboard_beside(args, args.store, (args.out,))
    if args.address:
        summary = _train_on_ray(args)
        history = summary.pop("history")
    else:
        from trainer.data import fit_store
        model, summary = fit_store(args.store, args.config, args.out, tuple(args.samplers), args.resume, args.epochs)
        history = model.history
    if args.loss_plot:
        from analysis.plots import plot_loss
        plot_loss(history, args.loss_plot)
    return summary


def _train_on_ray(args) -> dict:
    """Fit inside a TrainerActor on the cluster at args.address (trainer.actors.fit_in_actor)."""
    import ray

    from trainer.actors import fit_in_actor
    ray.init(address=args.address)
    try:
        return fit_in_actor(args.store, args.config, args.out, args.samplers, args.epochs, args.resume, sys.stderr)
    finally:
        ray.shutdown()


def cmd_sample(args) -> dict:
    import time

    import trainer
    from trainer.data import costates_from_features

    model = trainer.load(args.model)
    problem = load_problem(model.meta["problem"])
    alpha = problem.check_alpha(args.alpha)
    steps = ... if args.steps is None else (None if args.steps == 0 else args.steps)
    t0 = time.perf_counter()
    x = model.sample(alpha, args.n, steps=steps, guidance=args.guidance, seed=args.seed, progress=sys.stderr)
    wall = time.perf_counter() - t0
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez(out, features=x, feature_names=np.array(problem.features), alpha=alpha,
             lam0=costates_from_features(problem, x))
    return {"out": str(out), "samples": args.n, "alpha": alpha, "wall_s": round(wall, 2)}


def _read_solutions(path: str, problem) -> np.ndarray:
    from store.solution_csv import read_csv

    rows, _ = read_csv(path)
    if len(rows) == 0:
        raise CliError(f"{path}: no solutions")
    bad = ~np.all(np.isfinite(rows), axis=1)
    if bad.any():
        raise CliError(f"{path}: row {int(np.flatnonzero(bad)[0]) + 1} has NaN or infinite values")
    for a in np.unique(rows[:, 0]):
        problem.check_alpha(float(a))
    return rows


def cmd_verify(args) -> dict:
    from workers.actor import reference_violations
    from workers.scenario import scenario_for

    problem = load_problem(args.problem)
    _check_open_interval("--tolerance", args.tolerance, 0, 1)
    tol = args.tolerance or problem.feasibility_tolerance
    rows = _read_solutions(args.csv, problem)
    v = reference_violations(scenario_for(args.problem), rows)     # the CSV's columns start as the store's
    return {"solutions": len(rows), "tolerance": tol, "meet_tolerance": int(np.sum(v <= tol)),
            "violation_max": float(v.max()), "violation_median": float(np.median(v))}


def cmd_front(args) -> dict:
    from cluster.front import front, resolve_inputs
    return front(resolve_inputs(args.store, args.model, args.alpha, args.budget, args.config, args.out))


def cmd_refine(args) -> dict:
    from cluster.local_refine import refine

    problem = load_problem(args.problem)
    for tol in args.tolerances:
        _check_open_interval("--tolerances", tol, 0, 1)
    _check_open_interval("--time-limit", args.time_limit, 0, 3600)
    rows = _read_solutions(args.csv, problem)
    summary = refine(problem, rows, args.tolerances, args.mode or problem.solver_mode,
                     args.time_limit or problem.solver_time_limit_s, args.workers)
    for tol, rate, dr, dv in zip(summary["tolerances"], summary["convergence_rate"],
                                 summary["max_position_error_m"], summary["max_velocity_error_mps"]):
        print(f"tolerance {tol:.0e} NU: converged {100 * rate:5.1f}%  (max error {dr:.4g} m, {dv:.4g} m/s)",
              file=sys.stderr)
    return summary


def _screen_plots(args, problem, alpha, rows) -> None:
    from analysis.plots import plot_dv_tau, plot_transfer
    from core.records import HDR
    from workers.scenario import scenario_for

    out = Path(args.plots)
    if len(rows) == 0:
        print("no feasible sample: no plots", file=sys.stderr)
        return
    best = rows[np.argmin(rows[:, HDR["dv_mps"]])]
    a = plot_transfer(scenario_for(args.problem), alpha, best, out / f"{problem.id}_alpha{alpha:g}_best.png")
    b = plot_dv_tau(rows, f"{problem.id}, alpha = {alpha:g}, {args.sampler}: feasible solutions",
                    out / f"{problem.id}_alpha{alpha:g}_dv_tau.png")
    print(f"wrote {a} and {b}", file=sys.stderr)


COMMANDS = {"screen": cmd_screen, "search": cmd_search, "refine": cmd_refine, "verify": cmd_verify,
            "generate": cmd_generate, "evaluate": cmd_evaluate, "campaign": cmd_campaign,
            "report": cmd_report, "export": cmd_export, "train": cmd_train, "sample": cmd_sample,
            "dashboard": cmd_dashboard, "check": cmd_check, "front": cmd_front,
            "migrate": cmd_migrate}


def main(argv=None) -> int:
    try:
        args = _build_parser().parse_args(argv)
        summary = COMMANDS[args.command](args)
    except CheckResult as res:
        print(json.dumps(res.summary))
        return res.code
    except (RunError, FrontError) as exc:
        print(f"lowthrust: error: {exc}", file=sys.stderr)
        return 1
    except (CliError, ConfigError, StoreError, ValueError) as exc:
        print(f"lowthrust: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("lowthrust: interrupted (committed batches are kept; rerun to resume)", file=sys.stderr)
        return 130
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
