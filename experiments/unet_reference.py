"""The sampling goal's reference at a campaign's unseen test levels: the paper's U-Net (`unet_small`, DDIM 50
steps, no projections) trained on the campaign's final training rows (every sampler, its thinning: what its last
model trained on), beside that last model at its own sampler settings and at a fast one, each drawing the same
number of samples at every test level, screened there on the lower path (local processes). One JSON line per
(level, sampler): feasible share, novel distinct solutions (against the training set, at the campaign's distinct
fraction) and the sampling CPU seconds. The 50,000-sample timing of a setting is benchmarks/sampler.py's.

    .venv/bin/python experiments/unet_reference.py --campaign configs/campaigns/europa_laptop.yaml \\
        --samples 3000 --fast 3:5:none
"""
from __future__ import annotations

import argparse
import json
import time

from analysis.evaluation import novel_distinct_count
from cluster.campaign_config import load_campaign_config
from cluster.local_search import feasible_at
from core.metrics import costate_space
from core.problem import load_problem
from store.zarr_store import SolutionStore
from trainer import INTERPOLATIONS
from trainer.data import costates_from_features, fit_store
from trainer.model import load


def fast_setting(text: str) -> tuple[int, int, str]:
    steps, _, rest = text.partition(":")
    k, _, interpolation = rest.partition(":")
    if not (steps.isdigit() and k.isdigit() and interpolation in INTERPOLATIONS):
        raise argparse.ArgumentTypeError(f"{text!r}: expected STEPS:PROJECTIONS:INTERPOLATION, the last one of "
                                         f"{', '.join(INTERPOLATIONS)}")
    return int(steps), int(k), interpolation


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--campaign", required=True)
    ap.add_argument("--samples", type=int, default=3000)
    ap.add_argument("--fast", type=fast_setting, default=(3, 5, "none"),
                    help="the last model's fast sampler setting, STEPS:PROJECTIONS:INTERPOLATION")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--out", default="/tmp/unet_reference.pt", help="the U-Net's checkpoint")
    args = ap.parse_args()
    cfg = load_campaign_config(args.campaign)
    problem = load_problem(cfg.problem)
    url = cfg.url("training")
    training = SolutionStore.open(url).solutions()
    space = costate_space(training)
    t0 = time.perf_counter()
    unet, summary = fit_store(url, "unet_small", args.out, ("act", "us", "dm"), thin=cfg.thin_fraction,
                              progress=None)
    print(json.dumps({"trained": "unet_small", "wall_s": round(time.perf_counter() - t0, 1),
                      **{k: summary[k] for k in ("samples", "epochs", "val_loss")}}), flush=True)
    last = load(cfg.url("models", f"round_{cfg.rounds}.pt"))
    steps, k, interpolation = args.fast
    samplers = [("unet_small DDIM 50", unet, {"steps": 50}),
                (f"round_{cfg.rounds} as configured", last, {}),
                (f"round_{cfg.rounds} DDIM {steps} + K {k} {interpolation}", last,
                 {"steps": steps, "projection": last.projection(k), "interpolation": interpolation})]
    for alpha in cfg.evaluation.test_alphas:
        for label, model, kwargs in samplers:
            c0 = time.process_time()
            x = model.sample(alpha, args.samples, seed=args.seed, **kwargs)
            sampling = time.process_time() - c0
            lam = costates_from_features(problem, x)
            ok = feasible_at(problem, lam, alpha, args.workers)
            novel = novel_distinct_count(lam[ok], training, space, cfg.distinct_fraction)
            print(json.dumps({"alpha": alpha, "sampler": label, "samples": args.samples,
                              "feasible_pct": round(100 * ok.mean(), 2), "novel_distinct": novel,
                              "sampling_cpu_s": round(sampling, 2)}), flush=True)


if __name__ == "__main__":
    main()
