"""Conditional diffusion model over initial costates: `fit` (trainer/train.py), `load` and `Model`
(trainer/model.py), `load_config` (trainer/config.py). Imported lazily, so that torch-free parts (trainer.history, read by the dashboard) do not load torch."""
import os

# torch's OpenMP threads spin while they wait for work, against any other busy process on a small machine: beside
# one, a one-step epoch took 2.0-2.2x as long, waiting passively 1.3-1.6x (docs/notes.md "The trainer beside other
# work"). The runtime reads this when torch loads, so it is set before any trainer module imports torch; a user's
# own setting wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__all__ = ["Model", "fit", "load", "load_config"]
INTERPOLATIONS = ("none", "linear")     # alpha_interpolation values (Model.condition_mix); torch-free
GUIDANCE_RANGE = (-1.0, 100.0)          # classifier-free guidance w (trainer/diffusion.py); -1: the unconditional
                                        # model alone, the training mixture of every level


_HOMES = {"Model": "model", "fit": "train", "load": "model", "load_config": "config"}


def __getattr__(name):
    if name in _HOMES:
        import importlib
        return getattr(importlib.import_module(f"{__name__}.{_HOMES[name]}"), name)
    raise AttributeError(f"module 'trainer' has no attribute {name!r}")
