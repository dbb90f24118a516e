"""Noise schedule and samplers of a DDPM, independent of the network (as diffusers separates them).

Cosine schedule (Nichol & Dhariwal 2021): alpha_bar(n) = f(n) / f(0), f(n) = cos^2(((n/N + s)/(1 + s)) pi/2),
beta_n = 1 - alpha_bar_n / alpha_bar_{n-1} (clipped at 0.999). Index n = 1..N; arrays hold n-1.
  q(z_n | z_0) = N(sqrt(alpha_bar_n) z_0, (1 - alpha_bar_n) I)
  posterior variance beta_tilde_n = (1 - alpha_bar_{n-1}) / (1 - alpha_bar_n) beta_n
  DDPM step  z_{n-1} = (z_n - beta_n / sqrt(1 - alpha_bar_n) eps) / sqrt(alpha_n) + sqrt(beta_tilde_n) y,
             y ~ N(0, I) for n > 1 and y = 0 at n = 1 (the paper's sampling equation; its printed
             (1 - alpha_n)/sqrt(1 - alpha_n) factor is read as beta_n / sqrt(1 - alpha_bar_n), as in Ho et al.)
  DDIM step  (Song et al.) over any decreasing subsequence of steps, stochasticity eta.
"""
from __future__ import annotations

import math

import torch


class CosineSchedule:
    def __init__(self, steps: int, s: float = 0.008, max_beta: float = 0.999):
        self.N = steps
        n = torch.arange(steps + 1, dtype=torch.float64)
        f = torch.cos(((n / steps + s) / (1 + s)) * math.pi / 2) ** 2
        alpha_bar = f / f[0]
        betas = torch.clamp(1 - alpha_bar[1:] / alpha_bar[:-1], max=max_beta)
        self.betas = betas
        self.alphas = 1 - betas
        self.alpha_bars = torch.cumprod(self.alphas, 0)                         # n = 1..N
        prev = torch.cat([torch.ones(1, dtype=torch.float64), self.alpha_bars[:-1]])
        self.alpha_bars_prev = prev
        self.posterior_variance = (1 - prev) / (1 - self.alpha_bars) * betas     # beta_tilde_n

    def _at(self, values: torch.Tensor, n: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
        """values[n - 1] broadcast against `like` (batch first)."""
        v = values.to(like.device)[n - 1].to(like.dtype)
        return v.reshape(-1, *([1] * (like.dim() - 1)))

    def q_sample(self, z0: torch.Tensor, n: torch.Tensor, eps: torch.Tensor) -> torch.Tensor:
        ab = self._at(self.alpha_bars, n, z0)
        return ab.sqrt() * z0 + (1 - ab).sqrt() * eps

    def predict_z0(self, z: torch.Tensor, n: torch.Tensor, eps: torch.Tensor) -> torch.Tensor:
        ab = self._at(self.alpha_bars, n, z)
        return (z - (1 - ab).sqrt() * eps) / ab.sqrt()

    def ddpm_step(self, z: torch.Tensor, n: int, eps: torch.Tensor, noise: torch.Tensor,
                  clip: float | None = None) -> torch.Tensor:
        """Ancestral step n -> n-1. With `clip`, the implied z0 is clipped to [-clip, clip] first and the
        posterior mean is formed from it (without clipping this is the same mean, written with eps)."""
        nn = torch.full((z.shape[0],), n, dtype=torch.long)
        beta, alpha = self._at(self.betas, nn, z), self._at(self.alphas, nn, z)
        ab = self._at(self.alpha_bars, nn, z)
        if clip is None:
            mean = (z - beta / (1 - ab).sqrt() * eps) / alpha.sqrt()
        else:
            ab_prev = self._at(self.alpha_bars_prev, nn, z)
            x0 = self.predict_z0(z, nn, eps).clamp(-clip, clip)
            mean = (ab_prev.sqrt() * beta * x0 + alpha.sqrt() * (1 - ab_prev) * z) / (1 - ab)
        if n == 1:
            return mean
        return mean + self._at(self.posterior_variance, nn, z).sqrt() * noise

    def ddim_steps(self, count: int) -> list[int]:
        """Decreasing steps N = n_1 > ... > n_count >= 1, evenly spaced."""
        count = max(1, min(count, self.N))
        return sorted({round(x) for x in torch.linspace(self.N, 1, count).tolist()}, reverse=True)

    def ddim_step(self, z: torch.Tensor, n: int, n_prev: int, eps: torch.Tensor, noise: torch.Tensor,
                  eta: float = 0.0, clip: float | None = None) -> torch.Tensor:
        """From step n to n_prev < n (n_prev = 0: the final sample). With `clip`, the implied z0 is clipped
        and eps recomputed from it (near n = N, alpha_bar ~ 1e-9 makes the unclipped z0 estimate explode)."""
        nn = torch.full((z.shape[0],), n, dtype=torch.long)
        ab = self._at(self.alpha_bars, nn, z)
        ab_prev = (self._at(self.alpha_bars, torch.full_like(nn, n_prev), z) if n_prev > 0
                   else torch.ones_like(ab))
        x0 = self.predict_z0(z, nn, eps)
        if clip is not None:
            x0 = x0.clamp(-clip, clip)
            eps = (z - ab.sqrt() * x0) / (1 - ab).sqrt()
        sigma = eta * ((1 - ab_prev) / (1 - ab)).sqrt() * (1 - ab / ab_prev).sqrt()
        direction = (1 - ab_prev - sigma**2).clamp(min=0).sqrt() * eps
        out = ab_prev.sqrt() * x0 + direction
        return out + sigma * noise if n_prev > 0 else out
