"""Does the loop's training set drift away from ACT's solutions? The energy distance of a campaign's training
set at the diversity level (every row a model trains on there, not only a round's additions) to the campaign's
held-out ACT solutions, after the seed and after each round, with the distance between two halves of the seed's
own rows there as the noise floor. One JSON line per stage.

    .venv/bin/python experiments/training_energy.py --campaign configs/campaigns/europa_laptop.yaml
"""
from __future__ import annotations

import argparse
import json

import numpy as np
import zarr

from analysis.campaign_rounds import in_window
from cluster.campaign_config import load_campaign_config
from core.metrics import costate_space
from core.records import SAMPLERS, SOL
from store.zarr_store import SolutionStore
from trainer.rows import TRAINING_SAMPLERS, training_rows
from trainer.synthetic import energy_distance


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--campaign", required=True)
    ap.add_argument("--store", default=None, help="override the campaign's store URL")
    args = ap.parse_args()
    cfg = load_campaign_config(args.campaign, args.store)
    rows = training_rows(SolutionStore.open(cfg.url("training")).solutions(), TRAINING_SAMPLERS)
    reference = SolutionStore.open(cfg.url("reference")).solutions()
    attrs = zarr.open_group(cfg.store, mode="r").attrs
    starts = {k: v["marks"] for k, v in sorted(dict(attrs.get("round_starts", {})).items())}
    carries = dict(attrs.get("carry_marks", {}))
    seed_end = carries["0"]["marks"] if "0" in carries else starts.get("1", {})
    free, ranges = costate_space(rows)
    at = np.isclose(rows[:, SOL["alpha"]], cfg.diversity_alpha)

    def distance(a: np.ndarray, b: np.ndarray) -> float:
        return round(energy_distance(a[:, free] / ranges, b[:, free] / ranges, np.random.default_rng(0)), 4)

    seed_rows = rows[at & ~in_window(rows, SOL, seed_end) & (rows[:, SOL["sampler"]] == SAMPLERS.index("act"))]
    half = len(seed_rows) // 2
    print(json.dumps({"noise_floor": distance(seed_rows[:half], seed_rows[half:]), "rows": len(seed_rows)}))
    stages = [("seed", seed_end)] + [(f"before round {r}", m) for r, m in starts.items() if r != "1"] + [("final", None)]
    for name, marks in stages:
        sel = at & (~in_window(rows, SOL, marks) if marks is not None else True)
        print(json.dumps({"stage": name, "training_rows": int(sel.sum()), "alpha": cfg.diversity_alpha,
                          "energy_distance": distance(rows[sel], reference)}), flush=True)


if __name__ == "__main__":
    main()
