"""Checkpoints: a model's state (config, weights, normaliser, history) written to a local path or any fsspec URL,
atomically for a local path, and read back."""
from __future__ import annotations

from pathlib import Path

import torch

from .history import write_history


CHECKPOINT_VERSION = 4              # 4: noise_level_power and the sampling projection in the config


def _is_url(location) -> bool:
    return "://" in str(location) and not str(location).startswith("file://")


def write_checkpoint(state: dict, location: str | Path) -> str:
    """torch.save state to a local path (through a temporary file, so a crash never leaves half a checkpoint)
    or to any fsspec URL (s3://, gs://, memory://: one whole-object write); its history beside it as JSON."""
    if _is_url(location):
        import fsspec
        with fsspec.open(str(location), "wb") as f:
            torch.save(state, f)
    else:
        path = Path(str(location).removeprefix("file://"))
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(path.suffix + ".tmp")
        torch.save(state, tmp)
        tmp.replace(path)
        location = str(path)
    done = len(state["history"]["val_loss"])
    write_history(location, state["history"], state["meta"], state["config"], done,
                  state.get("train", {}).get("epochs", done))
    return str(location)


def read_checkpoint(location: str | Path):
    """The saved object at a local path or fsspec URL, or None if there is none."""
    import io

    import fsspec
    fs, path = fsspec.core.url_to_fs(str(location))
    if not fs.isfile(path):
        return None
    with fs.open(path, "rb") as f:
        return torch.load(io.BytesIO(f.read()), map_location="cpu", weights_only=False)
