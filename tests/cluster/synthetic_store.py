"""A Europa store of solution-like rows (values spread like the ACT image) for training tests, and a tiny
trainer configuration."""
import numpy as np

from core.records import BATCH_COLUMNS, SOL, SOLUTION_COLUMNS
from store.zarr_store import SolutionStore

TINY = {"arch": "unet", "mlp_width": 16, "mlp_depth": 2, "lr_schedule": "constant", "encoder_input_dim": 8, "encoder_dims": [8, 8, 16], "class_embedding_dims": [8, 8], "time_embedding_dim": 8,
        "diffusion_steps": 50, "batch_size": 256, "epochs": 2, "min_steps": 0, "learning_rate": 1e-3,
        "weight_decay": 0.0, "ema_decay": 0.0, "p_uncond": 0.1, "noise_level_power": 3.0, "guidance": 0.0, "sample_steps": 10, "eta": 0.0,
        "projection_level": 5, "projection_steps": 2, "sample_precision": "float32", "sample_temperature": 1.0,
        "alpha_interpolation": "linear",
        "normalization_percentile": 0.1, "normalization_margin": 0.05, "validation_fraction": 0.1,
        "checkpoint_every": 1, "checkpoint_min_s": 0, "seed": 0, "device": "auto", "threads": 1}


def make_store(path, n=400):
    """A Europa store holding n solution rows (values spread like the ACT image) at two levels."""
    store = SolutionStore.create_or_open(str(path), "europa_dro", 1, {"test": True})
    rng = np.random.default_rng(0)
    for b, alpha in enumerate((0.5, 1.0)):
        rows = np.zeros((n // 2, len(SOLUTION_COLUMNS)))
        rows[:, SOL["alpha"]] = alpha
        rows[:, SOL["lr1"]] = rng.uniform(-0.55, -0.25, n // 2)
        rows[:, SOL["lr2"]] = rng.uniform(-0.01, 0.01, n // 2)
        rows[:, SOL["lv1"]] = rng.uniform(-0.005, 0.005, n // 2)
        rows[:, SOL["lv2"]] = rows[:, SOL["lr1"]] / 1.3692
        rows[:, SOL["lm"]] = -1.0
        rows[:, SOL["tau_s"]] = rng.uniform(30, 70, n // 2) / alpha
        rows[:, SOL["tau_f"]] = rng.uniform(0, 4.1, n // 2)
        batch = np.zeros(len(BATCH_COLUMNS))
        batch[[BATCH_COLUMNS.index("alpha"), BATCH_COLUMNS.index("batch"), BATCH_COLUMNS.index("feasible")]] = (
            alpha, b, n // 2)
        store.append_batch(rows, batch)


