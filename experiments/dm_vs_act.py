"""Productivity of the diffusion model against ACT at thrust levels the model never saw (the paper's Tables 4 and
6): the two run configs (same levels, same sample budget; configs/runs/europa_lab_{act,dm}.yaml by default) run
one after the other on a local Ray into fresh stores, and for each sampler and level we report samples,
solutions, the yield per sample and solutions per minute of wall time (DM: costate generation included), with
DM / ACT ratios. One JSON line; --plots DIR also draws both samplers' solutions per level (PNG).

    .venv/bin/python experiments/dm_vs_act.py [--act configs/runs/europa_lab_act.yaml]
        [--dm configs/runs/europa_lab_dm.yaml] [--cpus 2] [--plots out/dm_vs_act]
"""
from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
import ray

from analysis.plots import plot_samplers
from cluster.job import prepare
from cluster.pipeline import run_pipeline
from core.records import SOL
from store.zarr_store import SolutionStore


def run(config: str, store: str) -> tuple[dict, np.ndarray]:
    """(figures, stored solution rows) of one run config."""
    summary = run_pipeline(prepare(config, store), progress=None)
    rows = SolutionStore.open(store).solutions()
    levels = {}
    for lv in summary["levels"]:
        dv = rows[np.isclose(rows[:, SOL["alpha"]], lv["alpha"]), SOL["dv_mps"]]
        levels[lv["alpha"]] = {"samples": lv["samples"], "solutions": lv["solutions"],
                               "yield_pct": round(100 * lv["solutions"] / lv["samples"], 3),
                               "dv_mean_mps": round(float(dv.mean()), 1) if len(dv) else None}
    total = sum(lv["solutions"] for lv in levels.values())
    return {"wall_s": summary["wall_s"], "solutions_per_min": round(60 * total / summary["wall_s"], 1),
            "levels": levels}, rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--act", default="configs/runs/europa_lab_act.yaml")
    ap.add_argument("--dm", default="configs/runs/europa_lab_dm.yaml")
    ap.add_argument("--cpus", type=int, default=2)
    ap.add_argument("--plots", default=None, help="directory for one PNG per level")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    ray.init(num_cpus=args.cpus, include_dashboard=False, log_to_driver=False)
    try:
        (act, act_rows), (dm, dm_rows) = run(args.act, str(tmp / "act.zarr")), run(args.dm, str(tmp / "dm.zarr"))
    finally:
        ray.shutdown()
    out = {"act": act, "dm": dm}
    out["dm_over_act_per_sample"] = {a: round(dm["levels"][a]["yield_pct"] / act["levels"][a]["yield_pct"], 1)
                                     if act["levels"][a]["yield_pct"] else None for a in act["levels"]}
    out["dm_over_act_per_minute"] = round(dm["solutions_per_min"] / act["solutions_per_min"], 1) \
        if act["solutions_per_min"] else None
    if args.plots:
        rows = {"act": act_rows, "dm": dm_rows}
        out["plots"] = [str(plot_samplers({k.upper(): r[np.isclose(r[:, SOL["alpha"]], a)] for k, r in rows.items()},
                                          f"unseen alpha = {a:g}", Path(args.plots) / f"dm_vs_act_alpha_{a:g}.png"))
                        for a in act["levels"]]
    print(json.dumps(out))


if __name__ == "__main__":
    main()
