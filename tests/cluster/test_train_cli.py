"""`lowthrust train` on a real Zarr store and `lowthrust sample` from its checkpoint."""
import json
import subprocess
import sys

import numpy as np
import ray
import yaml

from analysis.dashboard_data import StoreView, training
from store.zarr_store import SolutionStore
from tests.cluster.synthetic_store import TINY
from tests.cluster.synthetic_store import make_store as _store
from workers.scenario import scenario_for
from workers.transfer import carry_costates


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
    # the history beside the checkpoint, as the dashboard reads it (without torch)
    view = StoreView(str(tmp_path / "s.zarr"))
    view.refresh()
    (panel,) = training(view, (str(model),))
    assert panel["epochs_done"] == panel["epochs"] == 2 and panel["samples"] == 400
    assert len(panel["history"]["val_loss"]) == 2 and all(v > 0 for v in panel["history"]["epoch_s"])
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
    # --problem: the same samples, their costates carried to Titan through the ACT controls
    res = _cli("sample", "--model", str(model), "--alpha", "0.75", "-n", "500", "--steps", "5", "--problem",
               "titan_dro", "--out", str(tmp_path / "t.npz"))
    assert res.returncode == 0, res.stderr
    carried = np.load(tmp_path / "t.npz")
    assert str(carried["problem"]) == "titan_dro" and np.array_equal(carried["features"], out["features"])
    np.testing.assert_allclose(carried["lam0"], carry_costates(lam, scenario_for("europa_dro"),
                                                               scenario_for("titan_dro"), 0.75), atol=1e-14)
    res = _cli("sample", "--model", str(model), "--alpha", "0.75", "-n", "5", "--problem", "gto_halo", "--out",
               str(tmp_path / "g.npz"))
    assert res.returncode == 2 and "cannot be carried to gto_halo" in res.stderr


def test_train_in_a_trainer_actor_on_a_ray_cluster(ray_local, tmp_path):
    """--address: the fit runs in a TrainerActor on the session's Ray on all of the node's CPUs (Ray gives an
    actor as many torch threads as CPUs it asks for); its epoch lines reach the caller."""
    _store(tmp_path / "s.zarr")
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(yaml.safe_dump({**TINY, "threads": 0}))      # 0: torch's default, the actor's CPUs
    res = _cli("train", "--store", str(tmp_path / "s.zarr"), "--config", str(cfg), "--out", str(tmp_path / "m.pt"),
               "--address", ray.get_runtime_context().gcs_address, "--loss-plot", str(tmp_path / "loss.png"))
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout.strip().splitlines()[-1])
    assert summary["samples"] == 400 and summary["epochs"] == 2 and summary["device"] == "cpu"
    assert summary["threads"] == ray.cluster_resources()["CPU"] == 2
    assert "epoch 1/2" in res.stderr and "epoch 2/2" in res.stderr
    assert (tmp_path / "m.pt").is_file() and (tmp_path / "loss.png").stat().st_size > 1000


def test_train_refuses_an_empty_store(tmp_path):
    SolutionStore.create_or_open(str(tmp_path / "e.zarr"), "europa_dro", 1, {})
    res = _cli("train", "--store", str(tmp_path / "e.zarr"), "--out", str(tmp_path / "m.pt"))
    assert res.returncode == 2 and "no solutions" in res.stderr
