"""Conditional DDPM around a denoiser: the eps-prediction loss with the condition dropped with probability
p_uncond (classifier-free guidance training), and guided sampling
    eps_bar = (w + 1) eps(z, n, alpha) - w eps(z, n, empty)
(eps(z, n, alpha) optionally a weighted sum over several conditions: `mix`, between training levels)
by DDPM ancestral steps (all N) or DDIM (any number of steps, eta), with the final samples clipped to the
feature bounds ([-1, 1] in normalised units) and, by default, each step's z0 estimate clipped too (as diffusers'
clip_sample)."""
from __future__ import annotations

import torch
from torch.nn import functional as F

from .schedule import CosineSchedule


class Diffusion:
    def __init__(self, net: torch.nn.Module, schedule: CosineSchedule, p_uncond: float = 0.1):
        self.net, self.schedule, self.p_uncond = net, schedule, p_uncond

    def loss(self, z0: torch.Tensor, alpha: torch.Tensor, generator: torch.Generator | None = None,
             power: float = 1.0) -> torch.Tensor:
        """Mean squared error of the predicted noise; z0 (B, L) normalised features, alpha (B,) condition.
        The step n is drawn as ceil(N u^power), u uniform: power 1 is the paper's uniform n, power > 1 spends
        more of the training on the small noise levels that decide whether a sample lands in a thin feasible
        set."""
        b = z0.shape[0]
        dev = z0.device
        if power == 1.0:
            n = torch.randint(1, self.schedule.N + 1, (b,), generator=generator, device="cpu")
        else:
            u = torch.rand(b, generator=generator, device="cpu")
            n = torch.ceil(self.schedule.N * u.pow(power)).long().clamp(1, self.schedule.N)
        n = n.to(dev)
        eps = torch.randn(z0.shape, generator=generator, device="cpu").to(dev)
        drop = (torch.rand(b, generator=generator, device="cpu") < self.p_uncond).to(dev)
        zn = self.schedule.q_sample(z0, n, eps)
        return F.mse_loss(self.net(zn[:, None, :], n, alpha, drop)[:, 0, :], eps)

    def _eps(self, z: torch.Tensor, n: int, mix: list[tuple[torch.Tensor, float]], guidance: float) -> torch.Tensor:
        """The guided noise prediction; its conditional part sum_i c_i eps(z, n, alpha_i) over mix [(alpha_i (B,),
        c_i)] (one term: the plain condition). One denoiser call per term, each with a single (n, alpha) for all
        rows, which the MLP embeds once. guidance -1 is the unconditional prediction alone (no conditional call)."""
        b = z.shape[0]
        nn_ = torch.full((b,), n, dtype=torch.long, device=z.device)
        keep = torch.zeros(b, dtype=torch.bool, device=z.device)
        cond = None if guidance == -1 else sum(c * self.net(z[:, None, :], nn_, a, keep)[:, 0, :] for a, c in mix)
        if guidance == 0:
            return cond
        uncond = self.net(z[:, None, :], nn_, mix[0][0], ~keep)[:, 0, :]
        return uncond if cond is None else (guidance + 1) * cond - guidance * uncond

    @torch.no_grad()
    def sample(self, alpha: torch.Tensor, length: int, steps: int | None = None, guidance: float = 0.0,
               eta: float = 0.0, generator: torch.Generator | None = None, unconditional: bool = False,
               clip: bool = True, clip_denoised: bool = True, trace: dict | None = None,
               projection: tuple[int, int] = (0, 0), temperature: float = 1.0,
               mix: list[tuple[float, float]] | None = None, extra: torch.Tensor | None = None) -> torch.Tensor:
        """Samples (B, L) for conditions alpha (B,): DDPM over all N steps when steps is None or N, else DDIM.
        Noise comes from `generator` on the CPU, so a seed gives the same samples on any device. trace: a dict
        that receives the predicted z0 at every step n (the reverse process, for figures).
        projection (n_c, K): then K times z <- E[z0 | z_{n_c} = z] (Tweedie's denoiser at the small step n_c),
        which pulls each sample toward the learned solution set along its normals: a feasible set about 1e-3
        of the ranges thick rewards that precision more than the sampler's last step gives it.
        temperature: the standard deviation of the initial noise z_N (the later steps' noise is not scaled).
        mix [(alpha_i, c_i)]: the conditional noise prediction as sum_i c_i eps(z, n, alpha_i) instead of at alpha
        (conditions in the units of alpha; see Model.condition_mix). extra (B, k): condition columns beside alpha
        in every term (Model's dv rank)."""
        dev = next(self.net.parameters()).device
        b = alpha.shape[0]
        alpha = alpha.to(dev)
        terms = [(alpha, 1.0)] if mix is None else [(torch.full((b,), a, dtype=alpha.dtype, device=dev), c)
                                                    for a, c in mix]
        if extra is not None:
            extra = extra.to(dev, alpha.dtype)
            terms = [(torch.cat([a[:, None], extra], dim=1), c) for a, c in terms]

        def noise():
            return torch.randn((b, length), generator=generator).to(dev)

        z = noise() * temperature
        cd = 1.0 if clip_denoised else None          # clip each step's z0 estimate to the feature bounds
        guidance = -1.0 if unconditional else guidance      # the unconditional model: guidance -1

        def eps_fn(z, n):
            return self._eps(z, n, terms, guidance)

        def eps_traced(z, n):
            eps = eps_fn(z, n)
            if trace is not None:
                trace[n] = self.schedule.predict_z0(z, torch.full((b,), n, dtype=torch.long), eps).clamp(-1, 1).cpu()
            return eps

        if steps is None or steps >= self.schedule.N:
            for n in range(self.schedule.N, 0, -1):
                z = self.schedule.ddpm_step(z, n, eps_traced(z, n), noise() if n > 1 else torch.zeros_like(z), cd)
        else:
            seq = self.schedule.ddim_steps(steps)
            for n, n_prev in zip(seq, seq[1:] + [0]):
                z = self.schedule.ddim_step(z, n, n_prev, eps_traced(z, n), noise() if n_prev > 0 else 0.0, eta,
                                            cd)
        level, count = projection
        if level > 0:                               # (0, 0): no projection
            nn_ = torch.full((b,), level, dtype=torch.long)
            for _ in range(count):
                z = self.schedule.predict_z0(z, nn_, eps_fn(z, level)).clamp(-1.0, 1.0)
        return z.clamp(-1.0, 1.0) if clip else z
