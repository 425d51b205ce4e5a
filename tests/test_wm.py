"""The Wang–Manchester network: parameter count, the Lipschitz guarantee, the explicit export."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from methods.lbdn import WangManchesterStack, cayley
from methods.relu_net import load_weights, numpy_forward, relu_forward, save_weights


def random_stack(gammas: list[float], seed: int, hidden=(8, 8), n_in=4, n_out=3, scale=1.0):
    gen = torch.Generator().manual_seed(seed)
    net = WangManchesterStack(n_in, list(hidden), n_out, torch.tensor(gammas, dtype=torch.float64))
    with torch.no_grad():
        for p in net.parameters():
            p.copy_(scale * torch.randn(p.shape, generator=gen, dtype=torch.float64))
    return net


def sandwich_forward(net: WangManchesterStack, z: torch.Tensor) -> torch.Tensor:
    """The networks evaluated literally by Definitions 1-2 (no explicit weights)."""
    sg = net.gamma.sqrt().view(-1, 1, 1)
    h = sg * z
    L = len(net.widths) - 1
    for i in range(L):
        M, N = cayley(net.X[i], net.Y[i])
        if i < L - 1:
            psi = torch.exp(net.s[i]).unsqueeze(1)
            u = math.sqrt(2) * (h @ N.transpose(1, 2)) / psi + net.b[i].unsqueeze(1)
            h = math.sqrt(2) * (torch.relu(u) * psi) @ M  # rows: (sqrt2 M^T Psi relu(u))^T
        else:
            h = sg * (h @ N.transpose(1, 2)) + net.b[i].unsqueeze(1)
    return h


def test_parameter_count_is_292_for_the_paper_network() -> None:
    net = WangManchesterStack(4, [8, 8], 3, torch.tensor([10.0], dtype=torch.float64))
    assert sum(p.numel() for p in net.parameters()) == 292


def test_cayley_gives_a_contraction() -> None:
    net = random_stack([1.0], 0, scale=2.0)
    M, N = cayley(net.X[0], net.Y[0])
    # [A; B] with A = M^T, B = N^T has orthonormal columns: A^T A + B^T B = I.
    gram = M @ M.transpose(1, 2) + N @ N.transpose(1, 2)
    torch.testing.assert_close(gram, torch.eye(8, dtype=torch.float64).expand_as(gram), atol=1e-12, rtol=0)


def test_explicit_weights_equal_the_sandwich_definition() -> None:
    net = random_stack([0.5, 10.0, 300.0], 1)
    z = torch.randn(3, 64, 4, dtype=torch.float64, generator=torch.Generator().manual_seed(2))
    with torch.no_grad():
        torch.testing.assert_close(relu_forward(z, net.explicit()), sandwich_forward(net, z),
                                   atol=1e-10, rtol=1e-10)


@pytest.mark.parametrize("gamma", [0.1, 1.0, 10.0, 1000.0])
@pytest.mark.parametrize("hidden", [(8, 8), (5,), (16, 4, 9)])
def test_lipschitz_bound_holds_for_random_parameters(gamma: float, hidden: tuple[int, ...]) -> None:
    gammas = [gamma] * 6
    net = random_stack(gammas, seed=hash((gamma, hidden)) % 1000, hidden=hidden, scale=1.5)
    gen = torch.Generator().manual_seed(3)
    with torch.no_grad():
        W = net.explicit()
        z1 = 3 * torch.randn(6, 4000, 4, dtype=torch.float64, generator=gen)
        dz = torch.randn(6, 4000, 4, dtype=torch.float64, generator=gen) * torch.logspace(
            -4, 1, 4000, dtype=torch.float64).view(1, -1, 1)
        ratio = (relu_forward(z1 + dz, W) - relu_forward(z1, W)).norm(dim=-1) / dz.norm(dim=-1)
    assert ratio.max() <= gamma * (1 + 1e-9)
    # Jacobian norms at random points (the network is piecewise linear: J = W_L D ... D W_0).
    for k in range(6):
        Ws = [(w[k].detach().numpy(), b[k].detach().numpy()) for w, b in W]
        for z in z1[k, :200].numpy():
            J = np.eye(4)
            h = z
            for i, (Wi, bi) in enumerate(Ws):
                pre = Wi @ h + bi
                J = Wi @ J
                if i < len(Ws) - 1:
                    J = (pre > 0)[:, None] * J
                    h = np.maximum(pre, 0)
            assert np.linalg.norm(J, 2) <= gamma * (1 + 1e-9)


def test_weights_npz_round_trip(tmp_path) -> None:
    net = random_stack([10.0], 4)
    z = torch.randn(1, 100, 4, dtype=torch.float64)
    with torch.no_grad():
        W = net.explicit()
        out = relu_forward(z, W)[0].numpy()
    save_weights(tmp_path / "weights.npz", [(w[0].detach().numpy(), b[0].detach().numpy()) for w, b in W])
    loaded = load_weights(tmp_path / "weights.npz")
    assert all(w.dtype == np.float64 for pair in loaded for w in pair)
    np.testing.assert_allclose(numpy_forward(z[0].numpy(), loaded), out, atol=1e-12)
