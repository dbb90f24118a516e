"""act: auto through the Ray service on a real local Ray and Zarr: a run of a user's problem YAML (named by its
path) finds its ranges with the pilot on the SearchWorkers at its level, records them in the store, draws every
batch from them (the stored solutions' thrust angles at t0 lie in the box found); a run at one more level
searches that level alone, and a rerun none."""
import io
from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml

from analysis.evaluation import level_rows
from cluster.pipeline import run_pipeline
from cluster.run_config import load_run_config
from core.problem import PROBLEM_DIR
from core.records import SOL
from store.zarr_store import SolutionStore
from workers.act import thrust_angles
from workers.ranges import SamplingRanges
from workers.scenario import scenario_for


def _problem(tmp_path: Path) -> Path:
    d = yaml.safe_load((PROBLEM_DIR / "europa_dro.yaml").read_text())
    d["id"] = "europa_auto"
    d["thrust"].update(alpha_range=[0.9, 1.0], tmax_range_n=[4.4856, 4.984])
    d["act"], d["uniform"] = "auto", "auto"
    d["pilot"] = {"levels": 2, "samples": 256, "generations": 15, "min_feasible": 15}
    path = tmp_path / "europa_auto.yaml"
    path.write_text(yaml.safe_dump(d))
    return path


def test_a_run_finds_records_and_reuses_its_ranges(ray_local, tmp_path):
    problem = _problem(tmp_path)
    run = tmp_path / "run.yaml"
    run.write_text(yaml.safe_dump({"problem": str(problem), "alphas": [0.95], "sampler": "act", "workers": 2,
                                   "solutions_per_level": 4, "sample_budget_per_level": 3000, "batch_size": 200,
                                   "max_inflight": 4, "store": str(tmp_path / "run.zarr"), "seed": 0}))
    cfg = load_run_config(str(run))
    log = io.StringIO()
    summary = run_pipeline(cfg, progress=log)
    assert "pilot alpha 0.95" in log.getvalue()
    store = SolutionStore.open(cfg.store)
    ranges = SamplingRanges.from_dict(store.sampling_ranges)
    assert ranges.source == "pilot" and ranges.alphas == (0.95,)
    assert ranges.pilot[0]["samples"] > 0 and ranges.pilot[0]["feasible"] >= 1
    assert summary["levels"][0]["solutions"] >= 4
    # every solution was drawn from the box at 0.95: its thrust direction and S at t0 (the ACT's inverse)
    sc = scenario_for(str(problem))
    rows = store.solutions()
    y0 = np.array([sc.initial_full_state(lam) for lam in rows[:, SOL["lr1"]:SOL["lm"] + 1]])
    p = sc.problem
    phi, _, s = thrust_angles(y0, p.mu, p.tmax(0.95), p.c)
    lo, hi = ranges.act_box(0.95)
    phi = lo[0] + np.mod(phi - lo[0], 2 * np.pi)
    assert np.all((phi >= lo[0] - 1e-9) & (phi <= hi[0] + 1e-9))
    assert np.all((s >= lo[4] - 1e-9) & (s <= hi[4] + 1e-9))
    # one more level: the pilot searches it alone; the same config again: no pilot, the same ranges
    more = replace(cfg, alphas=(0.95, 1.0))
    log2 = io.StringIO()
    run_pipeline(more, progress=log2)
    assert "pilot alpha 1" in log2.getvalue() and "pilot alpha 0.95" not in log2.getvalue()
    both = SolutionStore.open(cfg.store).sampling_ranges
    assert both["alphas"] == [0.95, 1.0] and both["act_low"][0] == store.sampling_ranges["act_low"][0]
    log3 = io.StringIO()
    run_pipeline(more, progress=log3)
    assert "pilot" not in log3.getvalue()
    assert SolutionStore.open(cfg.store).sampling_ranges == both
    # the evaluation charges each level's pilot CPU to the ACT it served (ACT's own draws cost the workers' CPU)
    cost = {lv["alpha"]: lv["cpu_s"] for lv in both["pilot"]}
    for alpha in (0.95, 1.0):
        assert level_rows(SolutionStore.open(cfg.store), alpha)[2] == cost[alpha] > 0
