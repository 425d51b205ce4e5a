"""The Lipschitz designs sn, orth and aol: the bound by construction, the export, the libraries
they stand in for, and batched training."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from bench.certificates.lipsdp import certify
from bench.data.kkl import KKLFilter
from bench.training.relu_net import load_weights, numpy_forward, save_weights
from bench.training.train import StackModel, TrainConfig, train_stack
from methods.aol import AOLObserver, aol_normalize
from methods.base import fit_together
from methods.normalized_stack import NormalizedStack
from methods.orth import OrthObserver, bjorck, orthonormalize
from methods.sn import SNObserver, spectral_normalize

DESIGNS = {"sn": SNObserver, "orth": OrthObserver, "aol": AOLObserver}
f64 = torch.float64


def random_stack(design: str, gammas: list[float], widths: list[int], seed: int, scale: float = 1.0
                 ) -> NormalizedStack:
    cls = DESIGNS[design]
    net = NormalizedStack(widths, torch.tensor(gammas, dtype=f64), cls.normalize, cls.split)
    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in net.parameters():
            p.copy_(scale * torch.randn(p.shape, generator=gen, dtype=f64))
    return net


@pytest.mark.slow
@pytest.mark.parametrize("design", DESIGNS)
@pytest.mark.parametrize("widths", [[4, 3], [4, 8, 3], [4, 8, 8, 3], [3, 16, 5, 7, 2]])
@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e3])
def test_the_bound_holds_by_construction(design: str, widths: list[int], scale: float) -> None:
    """prod_l ||W_l||_2 <= gamma on random parameters of any depth and scale (sn: equal), and the
    certificate of each network respects it."""
    gammas = [0.5, 1.0, 10.0, 1000.0]
    net = random_stack(design, gammas, widths, seed=len(widths), scale=scale)
    with torch.no_grad():
        weights = net.explicit()
    norms = torch.stack([torch.linalg.matrix_norm(W, ord=2) for W, _ in weights])  # (L, K)
    prod = norms.prod(0)
    g = torch.tensor(gammas, dtype=f64)
    assert (prod <= g * (1 + 1e-12)).all(), prod / g
    if design == "sn":
        torch.testing.assert_close(prod, g, rtol=1e-12, atol=0)
    else:  # every layer but the input's is 1-Lipschitz
        assert (norms[1:] <= 1 + 1e-12).all()
    k = 2
    net_k = [(W[k].detach().numpy(), b[k].detach().numpy()) for W, b in weights]
    cert = certify(net_k, np.random.default_rng(0).standard_normal((64, widths[0])))
    assert cert.lip_lower <= cert.lip_sdp <= gammas[k] * (1 + 1e-6)


@pytest.mark.slow
def test_spectral_normalization_equals_torchs_parametrization() -> None:
    """torch.nn.utils.parametrizations.spectral_norm (power iteration, run to convergence) on the
    same weight gives the same normalized weight."""
    from torch.nn.utils import parametrizations

    gen = torch.Generator().manual_seed(3)
    for out, inp in [(8, 4), (8, 8), (3, 8)]:
        V = torch.randn(out, inp, generator=gen, dtype=f64)
        layer = torch.nn.Linear(inp, out, dtype=f64)
        with torch.no_grad():
            layer.weight.copy_(V)
        parametrizations.spectral_norm(layer, n_power_iterations=2000)
        torch.testing.assert_close(layer.weight.detach(), spectral_normalize(V[None])[0], rtol=0, atol=1e-10)


def test_bjorck_equals_deel_torchlip_values_and_gradients() -> None:
    """deel-torchlip's bjorck_normalization, network by network, against the batched iteration:
    the same weights and the same gradients (the library cuts the cubic term's gradient after
    four iterations; so does bjorck)."""
    from deel.torchlip.normalizers import bjorck_normalization

    gen = torch.Generator().manual_seed(4)
    for out, inp in [(8, 4), (8, 8), (3, 8)]:
        V = torch.randn(3, out, inp, generator=gen, dtype=f64, requires_grad=True)
        W = orthonormalize(V)
        G = torch.randn(W.shape, generator=gen, dtype=f64)
        (grad,) = torch.autograd.grad((W * G).sum(), V)
        for k in range(3):
            v = V[k].detach().clone().requires_grad_(True)
            w = bjorck_normalization(v / torch.linalg.matrix_norm(v, ord=2))
            (g,) = torch.autograd.grad((w * G[k]).sum(), v)
            torch.testing.assert_close(w, W[k], rtol=0, atol=1e-14)
            torch.testing.assert_close(g, grad[k], rtol=0, atol=1e-12)
            sv = torch.linalg.svdvals(W[k].detach())
            assert sv.max() <= 1 + 1e-12 and sv.min() > 0.99  # orthonormal up to the stopping rule


def test_bjorck_stops_each_network_on_its_own() -> None:
    """A network's orthonormalized weight does not depend on the others in its stack."""
    gen = torch.Generator().manual_seed(5)
    V = spectral_normalize(torch.randn(4, 8, 8, generator=gen, dtype=f64))
    V[1] = torch.eye(8, dtype=f64) * 0.999  # converges in very few iterations
    together = bjorck(V)
    for k in range(4):
        torch.testing.assert_close(bjorck(V[k:k + 1])[0], together[k], rtol=0, atol=0)


def test_aol_equals_orthogonium_on_dense_kernels() -> None:
    """orthogonium's AOL reparametrizer on a 1 x 1 convolution kernel (a dense layer) rescales
    the kernel's rows (its output channels) where the paper's dense formula rescales columns:
    its result is aol_normalize of the transpose, transposed. Both have norm <= 1 (Theorem 1)."""
    from orthogonium.layers.conv.AOL.aol import AOLReparametrizer

    gen = torch.Generator().manual_seed(6)
    for out, inp in [(5, 5), (8, 4), (3, 8)]:
        V = torch.randn(out, inp, generator=gen, dtype=f64)
        theirs = AOLReparametrizer(out, 1).double()(V.reshape(out, inp, 1, 1)).reshape(out, inp).detach()
        torch.testing.assert_close(theirs, aol_normalize(V.T[None])[0].T, rtol=0, atol=1e-14)
        assert torch.linalg.matrix_norm(aol_normalize(V[None])[0], ord=2) <= 1 + 1e-12


def test_aol_leaves_an_orthogonal_matrix_unchanged_and_a_zero_column_zero() -> None:
    Q = torch.linalg.qr(torch.randn(6, 6, generator=torch.Generator().manual_seed(7), dtype=f64))[0]
    torch.testing.assert_close(aol_normalize(Q[None])[0], Q, rtol=0, atol=1e-14)
    V = torch.randn(1, 4, 3, dtype=f64)
    V[0, :, 1] = 0.0
    W = aol_normalize(V)
    assert torch.isfinite(W).all() and (W[0, :, 1] == 0).all()


def _layer_by_layer(net: NormalizedStack, z: torch.Tensor) -> torch.Tensor:
    """The design's forward pass from its definition, layer by layer: h <- relu(c_l N(V_l) h + b_l)."""
    h = z
    L = len(net.V)
    for i, (c, V, b) in enumerate(zip(net.scales(), net.V, net.b, strict=True)):
        h = torch.einsum("koi,kbi->kbo", c * net.normalize(V), h) + b.unsqueeze(1)
        if i < L - 1:
            h = torch.relu(h)
    return h


@pytest.mark.parametrize("design", DESIGNS)
def test_exported_weights_reproduce_the_forward_pass(design: str, tmp_path) -> None:
    net = random_stack(design, [3.0, 300.0], [4, 8, 8, 3], seed=9)
    z = torch.randn(2, 50, 4, generator=torch.Generator().manual_seed(1), dtype=f64)
    with torch.no_grad():
        ref = _layer_by_layer(net, z)
        weights = net.explicit()
    for k in range(2):
        save_weights(tmp_path / "w.npz", [(W[k].detach().numpy(), b[k].detach().numpy()) for W, b in weights])
        out = numpy_forward(z[k].numpy(), load_weights(tmp_path / "w.npz"))
        np.testing.assert_allclose(out, ref[k].numpy(), rtol=0, atol=1e-12 * max(1.0, float(ref.abs().max())))


@pytest.mark.parametrize("design", DESIGNS)
def test_written_out_step_equals_autograd(design: str) -> None:
    """NormalizedStack.loss_and_grads (autograd through the normalization only) against autograd
    through the whole network over a short training."""
    gen = torch.Generator().manual_seed(8)
    z = torch.randn(3, 200, 4, dtype=f64, generator=gen)
    x = torch.sin(z[..., :3]) * 2
    results = []
    for written_out in (True, False):
        net = random_stack(design, [1.0, 30.0, 300.0], [4, 8, 8, 3], seed=2)
        if not written_out:
            net.loss_and_grads = lambda zz, xx, reg=None, net=net: StackModel.loss_and_grads(net, zz, xx, reg)
        cfg = TrainConfig(optimizer="adam", lr=1e-2, epochs=5, batch_size=32)
        train_stack(net, z[:, :160], x[:, :160], z[:, 160:], x[:, 160:], cfg, [1, 2, 3], progress=False)
        results.append([p.detach().clone() for p in net.parameters()])
    for a, b in zip(*results, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-9, atol=1e-11)


@pytest.mark.parametrize("design", DESIGNS)
def test_batched_training_equals_training_alone(design: str) -> None:
    """A stack of three networks (own gamma, seed and data each) gives each the weights it gets
    when trained alone."""
    from types import SimpleNamespace

    from systems.lorenz import Lorenz

    system = Lorenz()
    kkl = KKLFilter.from_config(*system.kkl_pair(), 0.01)
    gen = torch.Generator().manual_seed(11)
    data = []
    for _ in range(3):
        z = torch.randn(250, kkl.n_z, generator=gen, dtype=f64).numpy()
        x = np.tanh(z[:, :3] @ np.ones((3, 3))) + z[:, 1:4] ** 2
        data.append(SimpleNamespace(z_train=z[:200], x_train=x[:200], z_val=z[200:], x_val=x[200:]))
    train = TrainConfig(epochs=4)
    cls = DESIGNS[design]
    members = [cls(system, kkl, s, [8, 8], train, gamma=g) for s, g in zip(range(3), [1.0, 10.0, 1000.0])]
    fit_together(members, data, progress=False)
    for k in range(3):
        alone = cls(system, kkl, k, [8, 8], train, gamma=members[k].gamma)
        fit_together([alone], [data[k]], progress=False)
        for (W, b), (W1, b1) in zip(members[k].weights, alone.weights, strict=True):
            np.testing.assert_allclose(W, W1, rtol=0, atol=1e-12)
            np.testing.assert_allclose(b, b1, rtol=0, atol=1e-12)
