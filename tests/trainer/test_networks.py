"""The denoisers: the paper's 1-D U-Net and the residual MLP, their layouts and conditions."""

import pytest
import torch

from trainer.mlp import MLPDenoiser
from trainer.unet1d import UNet1D


@pytest.mark.parametrize("length", [6, 7, 5])
def test_unet_keeps_any_length(length):
    net = UNet1D(length, 1, 8, (8, 8, 16), (8, 8), 8)
    z = torch.randn(3, 1, length)
    out = net(z, torch.tensor([1, 20, 50]), torch.rand(3), torch.tensor([True, False, True]))
    assert out.shape == z.shape


@pytest.mark.parametrize("length", [6, 2])
def test_mlp_denoiser_keeps_the_layout_and_uses_the_condition(length):
    torch.manual_seed(0)
    net = MLPDenoiser(length, 32, 2, (8, 8), 8)
    z = torch.randn(3, 1, length)
    n = torch.tensor([1, 20, 50])
    out = net(z, n, torch.rand(3), torch.tensor([True, False, True]))
    assert out.shape == z.shape
    with torch.no_grad():                       # the null embedding replaces alpha where the condition drops
        net.null.fill_(0.3)
        a, b = torch.tensor([0.1, 0.1, 0.1]), torch.tensor([0.9, 0.9, 0.9])
        drop, keep = torch.ones(3, dtype=torch.bool), torch.zeros(3, dtype=torch.bool)
        assert torch.equal(net(z, n, a, drop), net(z, n, b, drop))
        assert not torch.allclose(net(z, n, a, keep), net(z, n, b, keep))


def test_mlp_embeds_a_condition_shared_by_every_row_once_with_the_same_result():
    """Sampling's batches share (n, alpha, drop): embedded once and broadcast, each row's output is the one it
    gets embedded on its own (beside a row of another step)."""
    torch.manual_seed(0)
    net = MLPDenoiser(6, 32, 2, (8, 8), 8).eval()
    z = torch.randn(5, 1, 6)
    n, a, d = torch.full((5,), 17), torch.full((5,), 0.3), torch.zeros(5, dtype=torch.bool)
    with torch.no_grad():
        shared = net(z, n, a, d)
        mixed = net(torch.cat([z, z[:1]]), torch.cat([n, torch.tensor([3])]), torch.cat([a, a[:1]]),
                    torch.cat([d, d[:1]]))[:5]
    torch.testing.assert_close(shared, mixed, rtol=1e-5, atol=1e-6)
