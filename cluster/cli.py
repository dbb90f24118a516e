"""The `lowthrust` command line."""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

from workers.config import ConfigError
from workers.problem import load_problem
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
    s.add_argument("--problem", required=True, help="problem id (configs/problems/<id>.yaml) or a YAML path")
    s.add_argument("--alpha", type=float, required=True, help="normalised thrust level")
    s.add_argument("--sampler", choices=SAMPLERS, default="act")
    s.add_argument("--samples", type=_positive_int("--samples"), required=True)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--delta", type=float, default=None, help="screening tolerance [NU] (default: problem's)")
    s.add_argument("--workers", type=_positive_int("--workers"), default=os.cpu_count() or 1)
    s.add_argument("--csv", required=True, help="output CSV of feasible samples")
    s.add_argument("--plots", default=None, help="folder for PNGs: best transfer, dv vs tau_s")
    return parser


def cmd_screen(args) -> dict:
    from cluster.local_screen import screen_samples
    from store.solution_csv import screen_rows, write_csv

    problem = load_problem(args.problem)
    alpha = problem.check_alpha(args.alpha)
    if args.delta is not None and not (0 < args.delta < 1):
        raise CliError(f"--delta = {args.delta}: allowed range (0, 1)")
    run = screen_samples(args.problem, alpha, args.sampler, args.samples, args.seed, args.delta, args.workers)
    r = run.result
    rows = screen_rows(r, alpha, problem.m0_kg)
    idx = np.flatnonzero(r["feasible"])
    write_csv(args.csv, rows, {"sampler": [args.sampler] * len(idx), "seed": [args.seed] * len(idx),
                               "sample": idx.tolist()})
    if args.plots:
        _screen_plots(args, problem, alpha, rows)
    return {"samples": args.samples, "passed": len(idx), "ratio": len(idx) / args.samples,
            "impacts": int(r["impact"].sum()), "wall_s": round(run.wall_s, 3),
            "samples_per_s": round(args.samples / run.wall_s, 1),
            "dv_mean_mps": round(float(rows[:, -1].mean()), 2) if len(rows) else None}


def _screen_plots(args, problem, alpha, rows) -> None:
    from analysis.plots import COL, plot_dv_tau, plot_transfer
    from workers.scenario import scenario_for

    out = Path(args.plots)
    if len(rows) == 0:
        print("no feasible sample: no plots", file=sys.stderr)
        return
    best = rows[np.argmin(rows[:, COL["dv_mps"]])]
    a = plot_transfer(scenario_for(args.problem), alpha, best, out / f"{problem.id}_alpha{alpha:g}_best.png")
    b = plot_dv_tau(rows, f"{problem.id}, alpha = {alpha:g}, {args.sampler}: feasible solutions",
                    out / f"{problem.id}_alpha{alpha:g}_dv_tau.png")
    print(f"wrote {a} and {b}", file=sys.stderr)


COMMANDS = {"screen": cmd_screen}


def main(argv=None) -> int:
    try:
        args = _build_parser().parse_args(argv)
        summary = COMMANDS[args.command](args)
    except (CliError, ConfigError, ValueError) as exc:
        print(f"lowthrust: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("lowthrust: interrupted", file=sys.stderr)
        return 130
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
