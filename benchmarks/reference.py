"""Re-check throughput of the DOP853 reference on stored solutions, one core: one JSON line with seconds per row
when the rows are integrated in lockstep (as a campaign's or evaluation's verification does, one share per
worker) beside the same engine run one row at a time on the first --alone rows, in the same run; both give the
same terminal violations.

    .venv/bin/python benchmarks/reference.py --store out/campaigns/europa_laptop.zarr/training --rows 1000
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

from store.zarr_store import SolutionStore
from workers.actor import reference_violations
from workers.scenario import scenario_for


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", required=True, help="a solution store (its problem's rows are re-checked)")
    ap.add_argument("--rows", type=int, default=1000, help="rows re-checked in one lockstep batch")
    ap.add_argument("--alone", type=int, default=8, help="of them, re-checked one at a time as the baseline")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    store = SolutionStore.open(args.store)
    rows = store.solutions()
    if len(rows) == 0:
        raise SystemExit(f"{args.store}: no solutions")
    rows = rows[np.random.default_rng(args.seed).permutation(len(rows))[:args.rows]]
    scenario = scenario_for(store.problem_id)
    t0 = time.process_time()
    batch = reference_violations(scenario, rows)
    batch_s = time.process_time() - t0
    k = min(args.alone, len(rows))
    t0 = time.process_time()
    alone = np.array([reference_violations(scenario, r)[0] for r in rows[:k]])
    alone_s = time.process_time() - t0
    out = {"problem": store.problem_id, "rows": len(rows), "s_per_row_lockstep": round(batch_s / len(rows), 4),
           "s_per_row_alone": round(alone_s / k, 4), "speedup": round(alone_s / k / (batch_s / len(rows)), 1),
           "violation_max": float(batch.max()), "same_violations": bool(np.allclose(batch[:k], alone, atol=1e-10))}
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
