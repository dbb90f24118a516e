"""An MLP denoiser (`arch: mlp`): the features, the sinusoidal embedding of the diffusion step n and the
embedding of the condition alpha (two linear + activation layers, or a learned null embedding when the condition
is dropped) are concatenated and passed through residual blocks of pre-norm two-layer MLPs; the step/condition
embedding is also added in every block. Same call as the U-Net: (z (B, 1, L), n, alpha, drop) -> (B, 1, L).

Why beside the paper's U-Net: the six features of a costate vector have no neighbourhood order for a convolution
to exploit, and on a 2-core CPU the cost of a denoiser pass is per operation, not per FLOP."""
from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from .unet1d import condition_columns, sinusoidal


class Block(nn.Module):
    def __init__(self, width: int):
        super().__init__()
        self.norm = nn.LayerNorm(width)
        self.fc1, self.fc2 = nn.Linear(width, 2 * width), nn.Linear(2 * width, width)

    def forward(self, x: torch.Tensor, e: torch.Tensor) -> torch.Tensor:
        return x + self.fc2(F.silu(self.fc1(self.norm(x + e))))


class MLPDenoiser(nn.Module):
    def __init__(self, length: int, width: int = 256, depth: int = 4, class_dims: tuple = (64, 128),
                 time_dim: int = 64, conditions: int = 1):
        super().__init__()
        self.length, self.time_dim = length, time_dim
        self.time_mlp = nn.Sequential(nn.Linear(time_dim, width), nn.SiLU(), nn.Linear(width, width))
        self.class_mlp = nn.Sequential(nn.Linear(conditions, class_dims[0]), nn.SiLU(),
                                       nn.Linear(class_dims[0], class_dims[1]), nn.SiLU())
        self.null = nn.Parameter(torch.zeros(class_dims[1]))     # the dropped condition, alpha = empty set
        self.class_out = nn.Linear(class_dims[1], width)
        self.inp = nn.Linear(length + 2 * width, width)
        self.blocks = nn.ModuleList([Block(width) for _ in range(depth)])
        self.norm = nn.LayerNorm(width)
        self.out = nn.Linear(width, length)

    def forward(self, z: torch.Tensor, n: torch.Tensor, alpha: torch.Tensor, drop: torch.Tensor) -> torch.Tensor:
        # While sampling every row has the same (n, alpha, drop): embed it once and broadcast (a fifth of a
        # pass's multiply-adds: the embeddings and their columns of the input layer).
        k = 1 if bool((n == n[0]).all() and (alpha == alpha[0]).all() and (drop == drop[0]).all()) else len(n)
        c = self.class_mlp(condition_columns(alpha)[:k].float())
        c = self.class_out(torch.where(drop[:k, None], self.null.expand_as(c), c))
        t = self.time_mlp(sinusoidal(n[:k], self.time_dim))
        w = self.inp.weight
        x = F.linear(z[:, 0, :], w[:, :self.length]) + F.linear(torch.cat([t, c], dim=1), w[:, self.length:],
                                                               self.inp.bias)
        e = t + c
        for block in self.blocks:
            x = block(x, e)
        return self.out(F.silu(self.norm(x)))[:, None, :]
