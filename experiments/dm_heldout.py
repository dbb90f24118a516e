"""Leave-one-level-out experiments behind the trainer defaults: each model variant is trained on a real store
with one training level held out, sampled at that level, and its samples screened there (local process pool, the
problem's lower-path tolerance); beside it the baselines that need no model (REUSE, JITTER at several
bandwidths) from the same neighbouring levels. What counts is novel distinct verified-feasible solutions per
sample at the held-out level; the validation loss is reported beside it.

    .venv/bin/python experiments/dm_heldout.py --store out/runs/europa_laptop.zarr --holdout 0.7 \\
        --variant small --variant mlp=configs/trainer/mlp.yaml,min_steps=4000 --samples 3000 [--steps 20 50]
        [--guidance 0 1] [--projection-steps 0 5 10] [--precision float32 bfloat16] [--temperature 0.8 1]
        [--interpolation none linear] [--jitter 0.001 0.003]
        [--train-fractions 0.25 0.5 1] [--workers 2] [--out results.json] [--save DIR] [--delta problem]

A variant is NAME[=CONFIG][,key=value...]: a trainer config (name or path) with overrides. --train-fractions
trains each variant on that share of every training level (a learning curve: label NAME@F); novelty is always
against the whole stored set. --save writes each trained model to DIR/NAME.pt (benchmarks/sampler.py times it);
--load DIR samples those models instead of training them (sampler settings swept on the same weights). --delta
problem screens at the problem's search delta (the upper path's candidates, e.g. GTO's) instead of its
feasibility tolerance. One JSON line per row, then a markdown table on stderr.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time

import numpy as np
import yaml

import trainer
from cluster.local_search import search_costates
from core.config import read_yaml
from core.metrics import costate_space, distinct_mask, novel_mask
from core.problem import load_problem
from core.records import SOL
from store.zarr_store import SolutionStore
from trainer import INTERPOLATIONS
from trainer.config import CONFIG_DIR, PRECISIONS
from trainer.data import costates_from_features
from trainer.model import Model
from trainer.train import fit
from workers.warm_starts import jitter_costates, neighbour_pool, reuse_costates


def variant_config(spec: str) -> tuple[str, dict]:
    name, _, rest = spec.partition("=")
    parts = rest.split(",") if rest else []
    base = parts[0] if parts and "=" not in parts[0] else name
    path = base if base.endswith((".yaml", ".yml")) else CONFIG_DIR / f"{base}.yaml"
    cfg = dict(read_yaml(path).data)
    for kv in parts[1:] if parts and "=" not in parts[0] else parts:
        key, _, value = kv.partition("=")
        cfg[key] = yaml.safe_load(value)
    return name, cfg


def print_results(results: list[dict], columns: dict) -> None:
    """One JSON line per result on stdout, then a markdown table on stderr: columns {title: key or function}."""
    for r in results:
        print(json.dumps(r))
    cells = [[str(c(r) if callable(c) else r[c]) for c in columns.values()] for r in results]
    print("| " + " | ".join(columns) + " |\n|" + "---|" * len(columns), file=sys.stderr)
    for row in cells:
        print("| " + " | ".join(row) + " |", file=sys.stderr)


def subsample_levels(alphas: np.ndarray, fraction: float, seed: int) -> np.ndarray:
    """Mask keeping round(fraction * count) random rows of every level."""
    rng = np.random.default_rng(seed)
    keep = np.zeros(len(alphas), dtype=bool)
    for a in np.unique(alphas):
        idx = np.flatnonzero(alphas == a)
        keep[rng.choice(idx, max(1, round(fraction * len(idx))), replace=False)] = True
    return keep


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--store", required=True)
    ap.add_argument("--holdout", type=float, required=True)
    ap.add_argument("--variant", action="append", default=[])
    ap.add_argument("--samples", type=int, default=3000)
    ap.add_argument("--steps", type=int, nargs="+", default=[20], help="DDIM steps (0: DDPM over all N)")
    ap.add_argument("--guidance", type=float, nargs="+", default=[0.0])
    ap.add_argument("--projection-steps", type=int, nargs="+", default=None,
                    help="Tweedie projections K after sampling, at the config's level (default: the config's K)")
    ap.add_argument("--precision", nargs="+", choices=PRECISIONS, default=None,
                    help="sample every row at each of these sample_precision values (default: the config's)")
    ap.add_argument("--temperature", type=float, nargs="+", default=None,
                    help="sample every row at each of these sample_temperature values (default: the config's)")
    ap.add_argument("--interpolation", nargs="+", choices=INTERPOLATIONS, default=None,
                    help="sample every row with each of these alpha_interpolation values (default: the config's)")
    ap.add_argument("--jitter", type=float, nargs="*", default=[1e-3, 3e-3])
    ap.add_argument("--fraction", type=float, default=1e-3, help="distinct/novel radius (fraction of ranges)")
    ap.add_argument("--train-fractions", type=float, nargs="+", default=[1.0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None)
    ap.add_argument("--delta", choices=("feasibility", "problem"), default="feasibility")
    ap.add_argument("--save", default=None, help="directory for the trained models (NAME.pt)")
    ap.add_argument("--load", default=None, help="directory of models saved by --save: NAME.pt, not retrained")
    args = ap.parse_args()

    store = SolutionStore.open(args.store)
    problem = load_problem(store.problem_id)
    rows = store.solutions()
    held = np.isclose(rows[:, SOL["alpha"]], args.holdout)
    if not held.any():
        sys.exit(f"{args.store}: no solutions at alpha {args.holdout}")
    train_rows = rows[~held]
    pool = neighbour_pool(train_rows, args.holdout)
    free, ranges = costate_space(train_rows)
    rng = np.random.default_rng(args.seed)
    candidates: dict[str, dict] = {"reuse": {"lam": reuse_costates(pool), "sampling_s": 0.0}}
    for bw in args.jitter:
        candidates[f"jitter_{bw:g}"] = {"lam": jitter_costates(pool, bw, args.samples, rng), "sampling_s": 0.0}
    feats = train_rows[:, [SOL[f] for f in problem.features]]
    for spec, frac in [(s, f) for s in args.variant for f in args.train_fractions]:
        name, cfg = variant_config(spec)
        if frac < 1:
            name = f"{name}@{frac:g}"
        cfg["threads"] = args.threads
        keep = subsample_levels(train_rows[:, SOL["alpha"]], frac, args.seed)
        t0 = time.perf_counter()
        if args.load:
            model = trainer.load(f"{args.load.rstrip('/')}/{name}.pt", problem=problem.id, device="cpu")
        else:
            model = fit(feats[keep], train_rows[keep, SOL["alpha"]], cfg, alpha_range=problem.alpha_range,
                        problem=problem.id, feature_names=list(problem.features), progress=None)
        train_s = time.perf_counter() - t0
        if args.save:
            model.save(f"{args.save.rstrip('/')}/{name}.pt")
        projections = args.projection_steps or [model.config.projection_steps]
        precisions = args.precision or [model.config.sample_precision]
        temperatures = args.temperature or [model.config.sample_temperature]
        interpolations = args.interpolation or [model.config.alpha_interpolation]
        for steps, w, k, prec, temp, ip in [(s, w, k, p, t, i) for s in args.steps for w in args.guidance
                                            for k in projections for p in precisions for t in temperatures
                                            for i in interpolations]:
            sampler = Model(model.net, dataclasses.replace(model.config, sample_precision=prec,
                                                           sample_temperature=temp, alpha_interpolation=ip),
                            model.normalizer, model.alpha_range, model.meta, model.history)
            t0 = time.perf_counter()
            x = sampler.sample(args.holdout, args.samples, steps=None if steps == 0 else steps, guidance=w,
                               seed=args.seed, projection=(model.config.projection_level if k else 0, k))
            label = (f"{name}/s{steps}/w{w:g}" + (f"/p{k}" if args.projection_steps else "")
                     + (f"/{prec}" if args.precision else "") + (f"/t{temp:g}" if args.temperature else "")
                     + (f"/{ip}" if args.interpolation else ""))
            candidates[label] = {
                "lam": costates_from_features(problem, x), "sampling_s": time.perf_counter() - t0,
                "train_s": train_s, "val_loss": model.history["val_loss"][-1],
                "val_loss_ma50": model.history["val_loss_ma50"][-1],
                "epochs_trained": len(model.history["val_loss"]), "training_solutions": int(keep.sum())}
        print(f"{name}: trained {train_s:.0f} s, val {model.history['val_loss'][-1]:.4f}", file=sys.stderr)
    lam = np.concatenate([c["lam"] for c in candidates.values()])
    delta = problem.feasibility_tolerance if args.delta == "feasibility" else None
    feasible = search_costates(problem.id, lam, args.holdout, delta, args.workers, progress=None).screened["feasible"]
    offset = 0
    results = []
    for label, c in candidates.items():
        n = len(c["lam"])
        ok = feasible[offset:offset + n]
        x = c["lam"][ok][:, [j - SOL["lr1"] for j in free]]
        distinct = distinct_mask(x, ranges, args.fraction)
        novel = novel_mask(x, train_rows[:, free], ranges, args.fraction)
        results.append({"method": label, "samples": n, "feasible": int(ok.sum()),
                        "feasible_pct": round(100 * ok.mean(), 3), "distinct": int(distinct.sum()),
                        "novel_distinct": int((distinct & novel).sum()),
                        "novel_distinct_pct": round(100 * (distinct & novel).sum() / n, 3),
                        **{k: (round(v, 4) if isinstance(v, float) else v) for k, v in c.items() if k != "lam"}})
        offset += n
    print_results(results, {"method": "method", "samples": "samples", "feasible %": "feasible_pct",
                            "distinct": "distinct", "novel distinct": "novel_distinct",
                            "novel distinct %": "novel_distinct_pct", "val loss": lambda r: r.get("val_loss", "-"),
                            "train s": lambda r: round(r.get("train_s", 0)),
                            "sampling s": lambda r: round(r["sampling_s"], 1)})
    if args.out:
        with open(args.out, "w") as fh:
            json.dump({"store": args.store, "holdout": args.holdout, "results": results}, fh, indent=1)


if __name__ == "__main__":
    main()
