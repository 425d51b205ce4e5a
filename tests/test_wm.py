"""The Wang–Manchester network: parameter count, the Lipschitz guarantee, the explicit export."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from bench.training.relu_net import load_weights, mse_and_grads, numpy_forward, relu_forward, save_weights
from bench.training.train import StackModel, TrainConfig, train_stack
from methods.lbdn import WangManchesterStack, cayley, direct_to_explicit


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


@pytest.mark.parametrize("hidden", [(8, 8), (5,), (), (16, 4, 9)])
def test_hand_written_adjoint_equals_autograd(hidden: tuple[int, ...]) -> None:
    """explicit() differentiates by the hand-written adjoint; direct_to_explicit by autograd
    through the same forward. Their gradients agree for random parameters and cotangents."""
    net = random_stack([0.5, 10.0, 300.0], 5, hidden=hidden)
    gen = torch.Generator().manual_seed(6)
    cot = [torch.randn(W.shape, generator=gen, dtype=torch.float64) for W, _ in direct_to_explicit(net)]

    def grads(weights):
        net.zero_grad(set_to_none=True)
        sum((W * G).sum() for (W, _), G in zip(weights, cot)).backward()
        return [p.grad.clone() for p in [*net.X, *net.Y, *net.s]]

    for a, b in zip(grads(net.explicit()), grads(direct_to_explicit(net))):
        torch.testing.assert_close(a, b, rtol=1e-10, atol=1e-12)


def test_written_out_backprop_equals_autograd() -> None:
    gen = torch.Generator().manual_seed(7)
    z = torch.randn(4, 50, 4, dtype=torch.float64, generator=gen)
    x = torch.randn(4, 50, 3, dtype=torch.float64, generator=gen)
    ws = [(torch.randn(4, o, i, dtype=torch.float64, generator=gen).requires_grad_(),
           torch.randn(4, o, dtype=torch.float64, generator=gen).requires_grad_())
          for i, o in ((4, 8), (8, 6), (6, 3))]
    loss = (relu_forward(z, ws) - x).pow(2).sum(-1).mean(-1)
    loss.sum().backward()
    loss2, grads = mse_and_grads(z, x, [(W.detach(), b.detach()) for W, b in ws])
    torch.testing.assert_close(loss2, loss.detach(), rtol=1e-13, atol=0)
    for (W, b), (gW, gb) in zip(ws, grads):
        torch.testing.assert_close(gW, W.grad, rtol=1e-12, atol=1e-14)
        torch.testing.assert_close(gb, b.grad, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("optimizer", ["adam", "sgd"])
def test_training_by_the_written_out_step_equals_training_by_autograd(optimizer: str) -> None:
    """WangManchesterStack.loss_and_grads (no graph) against StackModel's autograd step over a
    whole short training, through the fused optimizers (which need grads laid out as params)."""
    gen = torch.Generator().manual_seed(8)
    z = torch.randn(3, 200, 4, dtype=torch.float64, generator=gen)
    x = torch.sin(z[..., :3]) * 2
    results = []
    for written_out in (True, False):
        net = WangManchesterStack(4, [8, 8], 3, torch.tensor([1.0, 30.0, 300.0], dtype=torch.float64))
        g = torch.Generator().manual_seed(0)
        for k in range(3):
            net.init_member(k, g, torch.zeros(3, dtype=torch.float64))
        if not written_out:
            net.loss_and_grads = lambda zz, xx, reg=None, net=net: StackModel.loss_and_grads(net, zz, xx, reg)
        cfg = TrainConfig(optimizer=optimizer, lr=1e-2, epochs=5, batch_size=32)
        train_stack(net, z[:, :160], x[:, :160], z[:, 160:], x[:, 160:], cfg, [1, 2, 3], progress=False)
        results.append([p.detach().clone() for p in net.parameters()])
    for a, b in zip(*results):
        torch.testing.assert_close(a, b, rtol=1e-9, atol=1e-11)


@pytest.mark.parametrize("gamma", [1.0, 3.0, 1000.0])
@pytest.mark.parametrize("hidden", [(8, 8), (5,), (16, 4, 9)])
def test_structural_multipliers_prove_the_prior_bound(gamma: float, hidden: tuple[int, ...]) -> None:
    """T_l = gamma Psi_l^2 makes the LipSDP-Neuron LMI hold at rho = gamma^2 (to round-off: the
    smallest rho for these multipliers is at most gamma^2), and bench.certificates.lipsdp verifies them, so
    a wm certificate never exceeds gamma beyond the verification margin, whatever the SDP solver
    returns."""
    from bench.certificates.lipsdp import exact_rho, lipsdp_upper_bound, verified_sqrt_rho
    from methods.lbdn import structural_log_multipliers

    net = random_stack([gamma] * 3, seed=len(hidden), hidden=hidden, scale=1.0)
    with torch.no_grad():
        W = net.explicit()
    for k in range(3):
        Ws = [(w[k].detach().numpy(), b[k].detach().numpy()) for w, b in W]
        logs = structural_log_multipliers(gamma, [s[k].detach().numpy() for s in net.s])
        lams = [np.exp(v) for v in logs]
        assert exact_rho([w for w, _ in Ws], lams) <= gamma**2 * (1 + 1e-9)
        proven = verified_sqrt_rho([w for w, _ in Ws], lams)
        assert proven is not None and proven <= gamma * (1 + 1e-6)
        value, _, _ = lipsdp_upper_bound(Ws, log_multipliers=logs)
        assert value <= gamma * (1 + 1e-6)
    # and they are not a formality: multipliers of another layer scaling fail
    wrong = [lam * np.linspace(0.2, 5.0, lam.size) for lam in lams]
    rho = exact_rho([w for w, _ in Ws], wrong)
    assert rho is None or rho > gamma**2 * (1 + 1e-6)


def test_a_network_with_psi_of_e_to_the_500_is_still_certified_within_gamma() -> None:
    """A WM layer with s of several hundred (as batch-1 SGD at gamma = 1000 trains: s = -517) has
    incoming rows near 1e224 and outgoing columns near 1e-224; the certificate rebalances in
    logarithms and stays within gamma, and the exact constant lies inside the bracket."""
    from bench.certificates.lipsdp import certify
    from methods.lbdn import structural_log_multipliers

    gamma = 1000.0
    net = random_stack([gamma], seed=3)
    with torch.no_grad():
        net.s[0][0, 1] = -516.7
        net.s[0][0, 3] = 300.0
        net.s[1][0, 2] = 20.0
        W = net.explicit()
    weights = [(w[0].detach().numpy(), b[0].detach().numpy()) for w, b in W]
    assert max(np.abs(w).max() for w, _ in weights) > 1e200  # the scales of the trained network
    logs = structural_log_multipliers(gamma, [s[0].detach().numpy() for s in net.s])
    cert = certify(weights, np.random.default_rng(0).standard_normal((400, 4)), log_multipliers=logs)
    assert cert.lip_sdp <= gamma * (1 + 1e-6)
    assert cert.lip_lower <= cert.lip_exact * (1 + 1e-9) and cert.lip_exact <= cert.lip_sdp * (1 + 1e-9)
