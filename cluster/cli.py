"""The `lowthrust` command line."""
from __future__ import annotations

import argparse
import json
import os
import sys

from cluster.front_config import FrontError
from cluster.run_config import RunError
from core.config import ConfigError
from core.records import SAMPLERS as STORED_SAMPLERS
from store.errors import StoreError
from workers.samplers import DRAW_SAMPLERS

from .cli_args import CliError, Parser, port, positive_int
from .commands_jobs import cmd_campaign, cmd_dashboard, cmd_evaluate, cmd_front, cmd_generate, cmd_report
from .commands_local import cmd_ranges, cmd_refine, cmd_screen, cmd_search, cmd_verify
from .commands_model import cmd_sample, cmd_train
from .commands_store import CheckResult, cmd_check, cmd_export, cmd_migrate


def _build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="lowthrust", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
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
    rg = sub.add_parser("ranges", help="the pilot search: ACT and uniform sampling ranges found from the problem "
                                       "(act: auto), printed beside the problem's own")
    rg.add_argument("--problem", required=True, help="problem id (configs/problems/<id>.yaml) or a YAML path")
    rg.add_argument("--alphas", type=float, nargs="+", default=None,
                    help="thrust levels to search (default: the pilot's `levels`, evenly over the alpha range)")
    rg.add_argument("--out", default=None, help="ranges file (default: out/ranges/<problem>.yaml)")
    rg.add_argument("--workers", type=positive_int("--workers"), default=os.cpu_count() or 1)
    r = sub.add_parser("refine", help="re-solve solutions at tighter feasibility tolerances")
    r.add_argument("--problem", required=True)
    r.add_argument("--csv", required=True, help="solution CSV (lowthrust search/screen/export)")
    r.add_argument("--tolerances", type=float, nargs="+", required=True)
    r.add_argument("--time-limit", type=float, default=None, help="seconds per solve (default: problem's)")
    r.add_argument("--mode", choices=("feasible", "optimal"), default=None, help="default: the problem's")
    r.add_argument("--workers", type=positive_int("--workers"), default=os.cpu_count() or 1)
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
    t.add_argument("--epochs", type=positive_int("--epochs"), default=None, help="override the config's")
    t.add_argument("--resume", action="store_true", help="continue from --out if it exists")
    t.add_argument("--loss-plot", default=None, help="PNG of the validation loss")
    t.add_argument("--address", default=None,
                   help="train in a TrainerActor on this Ray cluster ('auto' inside `ray job submit`)")
    m = sub.add_parser("sample", help="draw initial costates from a trained model")
    m.add_argument("--model", required=True)
    m.add_argument("--alpha", type=float, required=True)
    m.add_argument("-n", type=positive_int("-n"), required=True)
    m.add_argument("--steps", type=int, default=None, help="DDIM steps (default: the model config's; 0: DDPM)")
    m.add_argument("--guidance", type=float, default=None)
    m.add_argument("--seed", type=int, default=0)
    m.add_argument("--problem", default=None,
                   help="carry lam0 to this problem through the ACT controls (default: the model's own)")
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


def _dashboard_args(p, flag: str, default) -> None:
    beside = flag == "--dashboard"
    p.add_argument(flag, type=port, default=default, metavar="PORT",
                   help="serve the progress dashboard on this port beside the run" if beside else "default 8000")
    p.add_argument("--dashboard-host" if beside else "--host", default="127.0.0.1",
                   help="interface to listen on (default 127.0.0.1; anything else is reachable from outside)")


def _search_args(s) -> None:
    s.add_argument("--problem", required=True, help="problem id (configs/problems/<id>.yaml) or a YAML path")
    s.add_argument("--alpha", type=float, required=True, help="normalised thrust level")
    s.add_argument("--sampler", choices=DRAW_SAMPLERS, default="act")
    s.add_argument("--samples", type=positive_int("--samples"), required=True)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--delta", type=float, default=None, help="screening tolerance [NU] (default: problem's)")
    s.add_argument("--workers", type=positive_int("--workers"), default=os.cpu_count() or 1)
    s.add_argument("--csv", required=True, help="output solution CSV")
    s.add_argument("--ranges", default=None, help="sampling ranges of `lowthrust ranges` (default: the problem's, "
                                                  "or for act: auto the pilot's, found first)")


COMMANDS = {"screen": cmd_screen, "search": cmd_search, "ranges": cmd_ranges, "refine": cmd_refine, "verify": cmd_verify,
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
