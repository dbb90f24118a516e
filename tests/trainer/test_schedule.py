"""Cosine schedule, forward process, posterior variance, and DDPM/DDIM consistency."""
import math

import torch

from trainer.schedule import CosineSchedule


def test_alpha_bar_matches_the_cosine_formula():
    N, s = 1000, 0.008
    sch = CosineSchedule(N, s)
    def f(n):
        return math.cos(((n / N + s) / (1 + s)) * math.pi / 2) ** 2

    for n in (1, 10, 500, 900):
        assert abs(sch.alpha_bars[n - 1].item() - f(n) / f(0)) < 1e-12
    assert torch.all(sch.betas > 0) and torch.all(sch.betas <= 0.999)
    assert sch.alpha_bars[-1] < 1e-4                                   # z_N is (nearly) pure noise


def test_q_sample_moments():
    sch = CosineSchedule(1000)
    g = torch.Generator().manual_seed(0)
    z0 = torch.tensor([0.7, -0.3, 0.1], dtype=torch.float64).repeat(200_000, 1)
    n = torch.full((len(z0),), 300)
    zn = sch.q_sample(z0, n, torch.randn(z0.shape, generator=g, dtype=torch.float64))
    ab = sch.alpha_bars[299]
    torch.testing.assert_close(zn.mean(0), ab.sqrt() * z0[0], atol=5e-3, rtol=0)
    torch.testing.assert_close(zn.var(0), (1 - ab).expand(3), atol=5e-3, rtol=0)


def test_posterior_variance_is_beta_tilde():
    sch = CosineSchedule(200)
    for n in (2, 50, 199):
        ab_prev, beta = sch.alpha_bars[n - 2], sch.betas[n - 1]
        # q(z_{n-1} | z_n, z_0) variance from the Gaussian product rule
        var = 1 / (1 / (1 - ab_prev) + (1 - beta) / beta)
        assert abs(sch.posterior_variance[n - 1].item() - var.item()) < 1e-12
    assert sch.posterior_variance[0].item() == 0.0


def test_ddim_eta_one_over_all_steps_is_the_ddpm_step():
    sch = CosineSchedule(100)
    g = torch.Generator().manual_seed(1)
    z, eps, noise = (torch.randn(64, 6, generator=g, dtype=torch.float64) for _ in range(3))
    for n in (100, 50, 2):
        torch.testing.assert_close(sch.ddim_step(z, n, n - 1, eps, noise, eta=1.0),
                                   sch.ddpm_step(z, n, eps, noise), atol=1e-10, rtol=1e-10)
    torch.testing.assert_close(sch.ddim_step(z, 1, 0, eps, noise, eta=1.0), sch.ddpm_step(z, 1, eps, noise))


def test_ddim_eta_zero_is_deterministic_and_inverts_q_sample():
    sch = CosineSchedule(1000)
    g = torch.Generator().manual_seed(2)
    z0, eps = torch.randn(16, 6, generator=g, dtype=torch.float64), torch.randn(16, 6, generator=g,
                                                                             dtype=torch.float64)
    n = 400
    zn = sch.q_sample(z0, torch.full((16,), n), eps)
    a = sch.ddim_step(zn, n, 0, eps, torch.randn(16, 6, dtype=torch.float64), eta=0.0)
    torch.testing.assert_close(a, z0)                      # with the true noise, one jump recovers z0
    seq = sch.ddim_steps(50)
    assert seq[0] == 1000 and seq[-1] == 1 and len(seq) == 50 and seq == sorted(seq, reverse=True)


def test_clipped_steps_equal_the_eps_form_when_nothing_is_clipped():
    sch = CosineSchedule(100)
    g = torch.Generator().manual_seed(3)
    z, eps, noise = (torch.randn(32, 6, generator=g, dtype=torch.float64) for _ in range(3))
    for n in (90, 10, 1):
        torch.testing.assert_close(sch.ddpm_step(z, n, eps, noise, clip=1e9), sch.ddpm_step(z, n, eps, noise))
        torch.testing.assert_close(sch.ddim_step(z, n, n - 1, eps, noise, 0.3, clip=1e9),
                                   sch.ddim_step(z, n, n - 1, eps, noise, 0.3))
    # at n = N the implied z0 is huge; clipping bounds it
    big = sch.ddim_step(z, 100, 0, eps, noise, 0.0, clip=1.0)
    assert big.abs().max() <= 1.0 + 1e-12
