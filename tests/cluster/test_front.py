"""`lowthrust front` on a real Zarr store with real Europa solutions and a real (tiny) model: the front's CSV,
PNG and OEM files, every front point re-checked with DOP853 and polished in optimal mode; bad input refused
with one line, exit 2, the store unchanged."""
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from oem import OrbitEphemerisMessage

from core.metrics import pareto_mask
from core.records import BATCH_COLUMNS, solution_rows
from store.solution_csv import read_csv
from store.zarr_store import SolutionStore
from tests.cli import lowthrust
from tests.cluster.synthetic_store import TINY
from tests.cluster.synthetic_store import make_store as synthetic_store
from workers.actor import reference_violations
from workers.samplers import draw
from workers.screening import Screener
from workers.search import records_from_screen


def _tree_digest(path: Path) -> str:
    h = hashlib.sha256()
    for f in sorted(p for p in path.rglob("*") if p.is_file()):
        h.update(str(f.relative_to(path)).encode())
        h.update(f.read_bytes())
    return h.hexdigest()


@pytest.fixture(scope="module")
def europa_store(tmp_path_factory, europa):
    """A Europa store holding the ACT solutions of 3,000 samples at alpha 1 (seed 0), and a tiny model trained on
    a synthetic store (its samples find nothing at alpha 1: the front comes from the stored solutions)."""
    root = tmp_path_factory.mktemp("front")
    lam = draw("act", europa, 1.0, 3000, np.random.default_rng(0))
    p = europa.problem
    screened = Screener(europa).screen(lam, 1.0, p.feasibility_tolerance)
    idx = np.flatnonzero(screened["feasible"])
    assert len(idx) >= 2
    rows = solution_rows(records_from_screen(screened, 1.0, idx), p.m0_kg, "act", 0, 0, 0, np.ones(len(idx), bool))
    store = SolutionStore.create_or_open(str(root / "s.zarr"), p.id, p.version, {"test": True})
    batch = np.zeros(len(BATCH_COLUMNS))
    batch[[BATCH_COLUMNS.index(c) for c in ("alpha", "samples", "passed", "feasible")]] = (1.0, 3000, len(idx),
                                                                                           len(idx))
    store.append_batch(rows, batch)
    synthetic_store(root / "synthetic.zarr")
    cfg = root / "tiny.yaml"
    cfg.write_text(yaml.safe_dump(TINY))
    res = lowthrust("train", "--store", root / "synthetic.zarr", "--config", cfg, "--out", root / "m.pt")
    assert res.returncode == 0, res.stderr
    return root, rows


def test_front_of_stored_solutions_polished_verified_and_exported(europa_store, europa, tmp_path):
    root, rows = europa_store
    before = _tree_digest(root / "s.zarr")
    out = tmp_path / "front"
    res = lowthrust("front", "--store", root / "s.zarr", "--model", root / "m.pt", "--alpha", "1.0", "--budget",
                    "0.02", "--out", out)
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout.strip().splitlines()[-1])
    assert _tree_digest(root / "s.zarr") == before                  # the store is only read
    assert summary["stored_solutions"] == len(rows) and summary["model_samples"] >= 2000
    front, extra = read_csv(out / "front.csv")
    assert len(front) == summary["front_points"] >= 1
    # every front point re-checks with the DOP853 reference, and none of them is dominated by another
    v = reference_violations(europa, front)
    assert np.all(v <= europa.problem.feasibility_tolerance)
    np.testing.assert_allclose(v, [float(x) for x in extra["reference_violation"]], rtol=1e-6, atol=1e-12)
    assert pareto_mask(front[:, 8], front[:, 18]).all()
    # polished in optimal mode at their own tau_s: never worse than the best stored solution of that tau_s
    assert summary["optimal_points"] >= 1 and "1" in extra["optimal"]
    stored_best = rows[:, 18].min()
    assert summary["best"]["dv_mps"] <= stored_best + 1e-9
    assert set(tau for tau in front[:, 8]) <= set(rows[:, 8])       # fixed-time polish keeps each tau_s
    marks = "+".join(extra["mark"])
    assert all(m in marks for m in ("cheapest", "knee", "fastest"))
    assert (out / "front.png").stat().st_size > 20_000
    for name in extra["oem"]:
        segs = list(OrbitEphemerisMessage.open(out / name))
        assert segs and all(s.metadata["CENTER_NAME"] == "JUPITER" for s in segs)


def test_the_front_walk_takes_its_share_and_steps_from_the_first_pareto_layers(europa_store, europa, tmp_path):
    """With a walk share the model's chunks stop at (1 - share) of the budget and the walk's steps from the first
    Pareto layers of the stored solutions spend the rest; its solutions are real (they re-check at alpha 1) and
    each starts within a few step widths of a stored solution."""
    root, rows = europa_store
    cfg = yaml.safe_load(Path("configs/fronts/europa_dro.yaml").read_text())
    cfg.update(chunk_samples=200, walk={"share": 0.6, "bandwidth": 1e-3, "layers": 2, "iterations": 2},
               polish={"mode": "off", "layers": 1, "max_candidates": 1, "time_limit_s": 1.0})
    path = tmp_path / "front.yaml"
    path.write_text(yaml.safe_dump(cfg))
    res = lowthrust("front", "--store", root / "s.zarr", "--model", root / "m.pt", "--alpha", "1.0", "--budget",
                    "0.15", "--config", path, "--out", tmp_path / "front")
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout.strip().splitlines()[-1])
    assert summary["walk_steps"] >= 50 and summary["walk_solutions"] >= 1, summary
    front, extra = read_csv(tmp_path / "front" / "front.csv")
    assert np.all(reference_violations(europa, front) <= europa.problem.feasibility_tolerance)
    walked = front[np.array(extra["source"]) == "walk"]
    if len(walked):                               # a walk solution on the front starts near a stored one
        lam, base = walked[:, 1:8], rows[:, 1:8]
        span = np.percentile(base, 99, axis=0) - np.percentile(base, 1, axis=0)
        gap = np.abs(lam[:, None, [0, 1, 3, 4]] - base[None, :, [0, 1, 3, 4]]) / span[[0, 1, 3, 4]]
        assert gap.max(-1).min(1).max() < 1e-2


@pytest.mark.parametrize("args, message", [
    (["--alpha", "1.5"], "outside its range"),
    (["--alpha", "1.0", "--budget", "0"], "--budget = 0: must be > 0"),
    (["--alpha", "1.0", "--budget", "-1"], "--budget = -1: must be > 0"),
    (["--alpha", "1.0", "--no-model"], "holds no model"),
    (["--alpha", "1.0", "--gto-model"], "trained for problem 'gto_halo'"),
])
def test_bad_input_is_one_line_exit_2_and_the_store_unchanged(europa_store, tmp_path, args, message):
    root, _ = europa_store
    before = _tree_digest(root / "s.zarr")
    model = ["--model", str(root / "m.pt")]
    if "--no-model" in args:
        args, model = [a for a in args if a != "--no-model"], []
    if "--gto-model" in args:
        meta = tmp_path / "gto.pt"
        _retarget(root / "m.pt", meta, "gto_halo")
        args, model = [a for a in args if a != "--gto-model"], ["--model", str(meta)]
    res = lowthrust("front", "--store", root / "s.zarr", *model, *args, "--out", tmp_path / "o")
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], res.stderr
    assert _tree_digest(root / "s.zarr") == before
    assert not (tmp_path / "o").exists()


def _retarget(src: Path, dst: Path, problem: str) -> None:
    """A copy of a checkpoint that says it was trained for another problem."""
    import torch
    state = torch.load(src, weights_only=False)
    state["meta"]["problem"] = problem
    torch.save(state, dst)
