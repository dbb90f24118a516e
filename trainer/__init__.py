"""Conditional diffusion model over initial costates: `fit`, `load`, `Model` (see trainer/train.py). Imported
lazily, so that torch-free parts (trainer.history, read by the dashboard) do not load torch."""
import os

# torch's OpenMP threads spin while they wait for work; beside another busy process on a small machine that made a
# one-step epoch 13-50x slower (docs/notes.md "The trainer beside other work"). The runtime reads this when torch
# loads, so it is set before any trainer module imports torch; a user's own setting wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__all__ = ["Model", "fit", "load", "load_config"]
INTERPOLATIONS = ("none", "linear")     # alpha_interpolation values (Model.condition_mix); torch-free
GUIDANCE_RANGE = (-1.0, 100.0)          # classifier-free guidance w (trainer/diffusion.py); -1: the unconditional
                                        # model alone, the training mixture of every level


def __getattr__(name):
    if name in __all__:
        from . import train
        return getattr(train, name)
    raise AttributeError(f"module 'trainer' has no attribute {name!r}")
