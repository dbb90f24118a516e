"""Conditional diffusion model over initial costates: `fit`, `load`, `Model` (see trainer/train.py)."""
from .train import Model, fit, load, load_config

__all__ = ["Model", "fit", "load", "load_config"]
