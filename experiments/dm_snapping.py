"""Where the model's samples at an unseen level land: the samples drawn at alpha screened at alpha and at the two
training levels around it (workers.warm_starts.neighbour_levels). A model that interpolates in alpha puts its
samples on alpha's own thin feasible set; one that snaps to the levels it saw puts them on a neighbour's (feasible
there, not at alpha). With --blend, beside it the samples of the denoiser blended between the neighbours,
eps(z, n, alpha) := (1 - t) eps(z, n, a1) + t eps(z, n, a2), t = (alpha - a1) / (a2 - a1): what a denoiser
exactly linear in alpha between the levels would give. One JSON line per level.

    .venv/bin/python experiments/dm_snapping.py --store out/campaigns/europa_laptop.zarr/training \\
        --model out/campaigns/europa_laptop.zarr/models/round_2.pt --alpha 0.75 0.9 --samples 1500 --blend
"""
from __future__ import annotations

import argparse
import json

import numpy as np
import torch

from cluster.local_search import feasible_at
from core.problem import load_problem
from core.records import SOL
from store.zarr_store import SolutionStore
from trainer.data import costates_from_features
from trainer.model import load
from workers.warm_starts import neighbour_levels


class BlendedDenoiser(torch.nn.Module):
    """The net's output at two fixed conditions u1, u2 (unit alpha), mixed (1 - t) : t, whatever alpha it is given."""

    def __init__(self, net: torch.nn.Module, u1: float, u2: float, t: float):
        super().__init__()
        self.inner, self.u1, self.u2, self.t = net, u1, u2, t

    def forward(self, z, n, alpha, drop):
        a1, a2 = torch.full_like(alpha, self.u1), torch.full_like(alpha, self.u2)
        return (1 - self.t) * self.inner(z, n, a1, drop) + self.t * self.inner(z, n, a2, drop)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--store", required=True, help="the model's training store (its levels)")
    ap.add_argument("--model", required=True)
    ap.add_argument("--alpha", type=float, nargs="+", required=True)
    ap.add_argument("--samples", type=int, default=1500)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--blend", action="store_true", help="also sample the denoiser blended between the neighbours")
    args = ap.parse_args()

    store = SolutionStore.open(args.store)
    problem = load_problem(store.problem_id)
    levels = np.unique(np.round(store.solutions()[:, SOL["alpha"]], 9))
    for alpha in args.alpha:
        a1, a2 = neighbour_levels(levels, alpha)
        model = load(args.model, problem=problem.id)
        lam = costates_from_features(problem, model.sample(alpha, args.samples, seed=args.seed))
        at = {a: feasible_at(problem, lam, a, args.workers) for a in (alpha, a1, a2)}
        either = at[a1] | at[a2]
        out = {"alpha": alpha, "neighbours": [a1, a2], "samples": args.samples,
               "feasible_pct": round(100 * at[alpha].mean(), 2),
               "feasible_at_neighbour_pct": {f"{a1:g}": round(100 * at[a1].mean(), 2),
                                             f"{a2:g}": round(100 * at[a2].mean(), 2)},
               "feasible_at_a_neighbour_only_pct": round(100 * (either & ~at[alpha]).mean(), 2)}
        if args.blend:
            t = (alpha - a1) / (a2 - a1)
            blended = BlendedDenoiser(model.net, float(model.alpha_unit(a1)), float(model.alpha_unit(a2)), t)
            model.net = model.diffusion.net = blended
            lam_b = costates_from_features(problem, model.sample(alpha, args.samples, seed=args.seed))
            out["blended_feasible_pct"] = round(100 * feasible_at(problem, lam_b, alpha, args.workers).mean(), 2)
        print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
