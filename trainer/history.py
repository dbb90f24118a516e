"""The training history beside a checkpoint, as JSON (`<checkpoint>.json`): what the dashboard and reports read
without loading torch. Written with every checkpoint: losses per epoch, epoch seconds, where the run stands."""
from __future__ import annotations

import json
import os
import time
from pathlib import Path


def history_location(checkpoint: str | Path) -> str:
    return f"{checkpoint}.json"


def write_history(checkpoint: str | Path, history: dict, meta: dict, config: dict, epoch: int, epochs: int) -> str:
    """Write the history of a training run at epoch of epochs next to checkpoint (local: through a temporary
    file; fsspec URL: one object write)."""
    location = history_location(checkpoint)
    text = json.dumps({"history": history, "meta": meta, "config": config, "epoch": epoch, "epochs": epochs,
                       "checkpoint": str(checkpoint), "written": time.time()}, default=float)
    if "://" in location and not location.startswith("file://"):
        import fsspec
        with fsspec.open(location, "w") as f:
            f.write(text)
        return location
    path = Path(location.removeprefix("file://"))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
    return str(path)


def read_history(checkpoint: str | Path) -> dict | None:
    """The history written beside checkpoint, or None if there is none (or it is being replaced)."""
    import fsspec
    try:
        with fsspec.open(history_location(checkpoint), "r") as f:
            return json.loads(f.read())
    except (FileNotFoundError, json.JSONDecodeError):
        return None
