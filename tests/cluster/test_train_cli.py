"""`lowthrust train` on a real Zarr store and `lowthrust sample` from its checkpoint."""
import json
import subprocess
import sys

import numpy as np
import yaml

from store.zarr_store import BATCH_COLUMNS, SOLUTION_COLUMNS, SolutionStore

COL = {n: i for i, n in enumerate(SOLUTION_COLUMNS)}
TINY = {"encoder_input_dim": 8, "encoder_dims": [8, 8, 16], "class_embedding_dims": [8, 8], "time_embedding_dim": 8,
        "diffusion_steps": 50, "batch_size": 256, "epochs": 2, "learning_rate": 1e-3, "weight_decay": 0.0,
        "ema_decay": 0.0, "p_uncond": 0.1, "guidance": 0.0, "sample_steps": 10, "eta": 0.0,
        "normalization_percentile": 0.1, "normalization_margin": 0.05, "validation_fraction": 0.1, "seed": 0,
        "device": "auto", "threads": 1}


def _store(path, n=400):
    """A Europa store holding n solution rows (values spread like the ACT image) at two levels."""
    store = SolutionStore.create_or_open(str(path), "europa_dro", 1, {"test": True})
    rng = np.random.default_rng(0)
    for b, alpha in enumerate((0.5, 1.0)):
        rows = np.zeros((n // 2, len(SOLUTION_COLUMNS)))
        rows[:, COL["alpha"]] = alpha
        rows[:, COL["lr1"]] = rng.uniform(-0.55, -0.25, n // 2)
        rows[:, COL["lr2"]] = rng.uniform(-0.01, 0.01, n // 2)
        rows[:, COL["lv1"]] = rng.uniform(-0.005, 0.005, n // 2)
        rows[:, COL["lv2"]] = rows[:, COL["lr1"]] / 1.3692
        rows[:, COL["lm"]] = -1.0
        rows[:, COL["tau_s"]] = rng.uniform(30, 70, n // 2) / alpha
        rows[:, COL["tau_f"]] = rng.uniform(0, 4.1, n // 2)
        batch = np.zeros(len(BATCH_COLUMNS))
        batch[[BATCH_COLUMNS.index("alpha"), BATCH_COLUMNS.index("batch"), BATCH_COLUMNS.index("feasible")]] = (
            alpha, b, n // 2)
        store.append_batch(rows, batch)


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "cluster.cli", *args], capture_output=True, text=True,
                          timeout=600, check=False)


def test_train_then_sample(tmp_path):
    _store(tmp_path / "s.zarr")
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(yaml.safe_dump(TINY))
    model = tmp_path / "m.pt"
    res = _cli("train", "--store", str(tmp_path / "s.zarr"), "--config", str(cfg), "--out", str(model),
               "--loss-plot", str(tmp_path / "loss.png"))
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout.strip().splitlines()[-1])
    assert summary["samples"] == 400 and summary["epochs"] == 2 and "epoch 2/2" in res.stderr
    assert (tmp_path / "loss.png").stat().st_size > 1000
    res = _cli("sample", "--model", str(model), "--alpha", "0.75", "-n", "500", "--steps", "5", "--out",
               str(tmp_path / "x.npz"))
    assert res.returncode == 0, res.stderr
    out = np.load(tmp_path / "x.npz")
    assert out["features"].shape == (500, 6) and list(out["feature_names"]) == ["tau_s", "tau_f", "lr1", "lr2",
                                                                                 "lv1", "lv2"]
    lam = out["lam0"]
    assert lam.shape == (500, 7) and np.all(lam[:, 6] == -1) and np.all(lam[:, [2, 5]] == 0)
    assert np.allclose(lam[:, 0], out["features"][:, 2])
    res = _cli("sample", "--model", str(model), "--alpha", "1.5", "-n", "5", "--out", str(tmp_path / "y.npz"))
    assert res.returncode == 2 and "outside its range" in res.stderr


def test_train_refuses_an_empty_store(tmp_path):
    SolutionStore.create_or_open(str(tmp_path / "e.zarr"), "europa_dro", 1, {})
    res = _cli("train", "--store", str(tmp_path / "e.zarr"), "--out", str(tmp_path / "m.pt"))
    assert res.returncode == 2 and "no solutions" in res.stderr
