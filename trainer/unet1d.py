"""The paper's 1-D U-Net denoiser (appendix A): input conv to the encoder input dimension; three down stages of
two ResNet blocks (group norm), an attention block and a downsample; a bottleneck ResNet-attention-ResNet; three
mirrored up stages with skip connections; a final ResNet block and conv. The diffusion step n (sinusoidal
embedding + MLP) and the condition alpha (two linear + activation layers, or a learned null embedding when the
condition is dropped) are added inside every ResNet block. Any sequence length works (L = 6: 6 -> 3 -> 2 -> 1)."""
from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F


def sinusoidal(n: torch.Tensor, dim: int) -> torch.Tensor:
    half = dim // 2
    freqs = torch.exp(-math.log(10000.0) * torch.arange(half, device=n.device, dtype=torch.float32) / half)
    args = n.float()[:, None] * freqs[None]
    return torch.cat([args.sin(), args.cos()], dim=1)


def _groups(channels: int) -> int:
    return math.gcd(channels, 8)


class ResBlock(nn.Module):
    def __init__(self, cin: int, cout: int, emb: int):
        super().__init__()
        self.norm1, self.conv1 = nn.GroupNorm(_groups(cin), cin), nn.Conv1d(cin, cout, 3, padding=1)
        self.emb = nn.Linear(emb, 2 * cout)
        self.norm2, self.conv2 = nn.GroupNorm(_groups(cout), cout), nn.Conv1d(cout, cout, 3, padding=1)
        self.skip = nn.Conv1d(cin, cout, 1) if cin != cout else nn.Identity()

    def forward(self, x: torch.Tensor, e: torch.Tensor) -> torch.Tensor:
        h = self.conv1(F.silu(self.norm1(x)))
        scale, shift = self.emb(F.silu(e))[:, :, None].chunk(2, dim=1)
        h = self.norm2(h) * (1 + scale) + shift
        return self.conv2(F.silu(h)) + self.skip(x)


class Attention(nn.Module):
    """Multi-head self-attention over the L positions. Written out rather than nn.MultiheadAttention: at L <= 6
    torch's fused kernel and softmax cost more than the convolutions (softmax over one key is the identity, so
    L = 1 reduces exactly to the value and output projections)."""

    def __init__(self, channels: int, heads: int = 4):
        super().__init__()
        self.heads = heads if channels % heads == 0 else 1
        self.norm = nn.GroupNorm(_groups(channels), channels)
        self.qkv, self.proj = nn.Conv1d(channels, 3 * channels, 1), nn.Conv1d(channels, channels, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, c, length = x.shape
        q, k, v = self.qkv(self.norm(x)).chunk(3, dim=1)
        if length == 1:
            return x + self.proj(v)
        q, k, v = (t.reshape(b, self.heads, c // self.heads, length) for t in (q, k, v))
        s = torch.einsum("bhcl,bhcm->bhlm", q, k) * (c // self.heads) ** -0.5
        w = (s - s.amax(-1, keepdim=True)).exp()
        h = torch.einsum("bhlm,bhcm->bhcl", w / w.sum(-1, keepdim=True), v)
        return x + self.proj(h.reshape(b, c, length))


def condition_columns(alpha: torch.Tensor) -> torch.Tensor:
    """The condition as (B, conditions): alpha (B,) alone, or (B, k) with its extra columns (Model's dv rank)."""
    return alpha[:, None] if alpha.ndim == 1 else alpha


class UNet1D(nn.Module):
    def __init__(self, length: int, channels: int = 1, base: int = 64, dims: tuple = (256, 256, 512),
                 class_dims: tuple = (128, 256), time_dim: int = 256, conditions: int = 1):
        super().__init__()
        self.length, self.time_dim = length, time_dim
        emb = time_dim
        self.time_mlp = nn.Sequential(nn.Linear(time_dim, emb), nn.SiLU(), nn.Linear(emb, emb))
        self.class_mlp = nn.Sequential(nn.Linear(conditions, class_dims[0]), nn.SiLU(),
                                       nn.Linear(class_dims[0], class_dims[1]), nn.SiLU())
        self.class_out = nn.Linear(class_dims[1], emb)
        self.null = nn.Parameter(torch.zeros(class_dims[1]))     # the dropped condition, alpha = empty set
        self.inp = nn.Conv1d(channels, base, 3, padding=1)
        self.down = nn.ModuleList()
        c = base
        for d in dims:
            self.down.append(nn.ModuleList([ResBlock(c, d, emb), ResBlock(d, d, emb), Attention(d),
                                            nn.Conv1d(d, d, 3, stride=2, padding=1)]))
            c = d
        self.mid = nn.ModuleList([ResBlock(c, c, emb), Attention(c), ResBlock(c, c, emb)])
        self.up = nn.ModuleList()
        for d in reversed(dims):
            self.up.append(nn.ModuleList([nn.Conv1d(c, d, 3, padding=1), ResBlock(2 * d, d, emb),
                                          ResBlock(d, d, emb), Attention(d)]))
            c = d
        self.final = ResBlock(c + base, base, emb)
        self.out = nn.Conv1d(base, channels, 1)

    def forward(self, z: torch.Tensor, n: torch.Tensor, alpha: torch.Tensor, drop: torch.Tensor) -> torch.Tensor:
        """z (B, C, L); n (B,) steps; alpha (B,) normalised condition, or (B, conditions) with more columns beside
        it; drop (B,) bool: use the null condition."""
        c = self.class_mlp(condition_columns(alpha).float())
        c = torch.where(drop[:, None], self.null.expand_as(c), c)
        e = self.time_mlp(sinusoidal(n, self.time_dim)) + self.class_out(c)
        x = self.inp(z)
        first, skips = x, []
        for res1, res2, attn, down in self.down:
            x = attn(res2(res1(x, e), e))
            skips.append(x)
            x = down(x)
        res1, attn, res2 = self.mid
        x = res2(attn(res1(x, e)), e)
        for (conv, res1, res2, attn), skip in zip(self.up, reversed(skips)):
            x = conv(F.interpolate(x, size=skip.shape[-1], mode="nearest"))
            x = attn(res2(res1(torch.cat([x, skip], dim=1), e), e))
        return self.out(self.final(torch.cat([x, first], dim=1), e))
