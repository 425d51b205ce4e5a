"""Every method on every system through one interface; the baselines really use the model."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from bench.config.identity import run_id
from bench.config.registry import CONF_DIR, get_system, options
from bench.config.spec import resolve
from bench.pipeline.execute import base_row, execute
from bench.store.results import COLUMNS, is_setting_column
from systems.checks import assert_f_batches, assert_jacobian_matches

# The simulated ones (the recorded: tests/test_qube.py, tests/test_double_pendulum.py).
# The simulated systems on their own defaults (the Qube's model standardizes its states, so its
# prior bound holds for the standardized map, as the recorded Qube's: tests/test_qube.py).
SYSTEMS = sorted(s for s in options("system") if not get_system(s).recorded
                 and not any(d.get("scale_states") for d in get_system(s).method_defaults.values()))

BOUNDED = ("wm", "sn", "orth", "aol")  # a prior bound gamma by construction
TINY = ["data.t_end=50", "data.m=300", "data.n_test=1", "data.t_test=30", "train.epochs=3",
        "data.burn_in=10"]


def run(tmp_path: Path, *overrides: str) -> dict:
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=[*overrides, f"results_dir={tmp_path}"])
    spec = resolve(cfg)
    d = tmp_path / run_id(spec)
    d.mkdir(parents=True, exist_ok=True)
    return execute(spec, d, base_row(spec, run_id(spec), d, ""))


@pytest.mark.parametrize("system", SYSTEMS)
def test_system_f_is_one_function_on_every_shape(system: str) -> None:
    """f of one state (the float path the ODE solver calls) equals f of a batch, bit for bit,
    and the Jacobian matches central differences."""
    sys_ = get_system(system)
    assert_f_batches(sys_)
    assert_jacobian_matches(sys_)


def test_the_jacobian_check_catches_a_wrong_jacobian() -> None:
    from dataclasses import dataclass

    from systems.vanderpol import VanDerPol

    @dataclass(frozen=True)
    class Wrong(VanDerPol):
        def jacobian(self, x):  # noqa: ANN001, ANN202
            return 1.01 * super().jacobian(x)

    with pytest.raises(AssertionError, match="jacobian differs"):
        assert_jacobian_matches(Wrong())


@pytest.mark.slow
@pytest.mark.parametrize("system", SYSTEMS)
@pytest.mark.parametrize("method", ["mlp", "wm", "pon", "sn", "orth", "aol", "ekf", "ukf"])
def test_every_method_runs_on_every_system(tmp_path: Path, system: str, method: str) -> None:
    row = run(tmp_path, *TINY, f"system={system}", f"method={method}", "noise=0.5")
    assert row["status"] == "ok"
    assert all(c in COLUMNS or is_setting_column(c) for c in row)
    assert np.isfinite(row["test_rmse"]) and row["test_rmse"] > 0
    assert (row["gamma"] is not None) == (method in BOUNDED)
    assert (row["weight"] is not None) == (method == "pon")
    # One test RMSE per state, named after the system's states; their mean square is test_mse.
    per_state = [v for k, v in row.items() if k.startswith("rmse_")]
    assert len(per_state) == get_system(system).n
    assert np.mean(np.square(per_state)) * len(per_state) == pytest.approx(row["test_mse"], rel=1e-9)
    neural = method in ("mlp", "pon", *BOUNDED)
    assert (row.get("lip_sdp") is not None) == neural
    if method in BOUNDED:  # the prior bound holds, certified
        assert row["lip_lower"] <= row["lip_sdp"] <= row["gamma"] * (1 + 1e-6)
    if neural and row.get("lip_exact") is not None:  # where computed, inside the bracket
        assert row["lip_lower"] <= row["lip_exact"] * (1 + 1e-9) <= row["lip_sdp"] * (1 + 2e-9)
    assert (row.get("train_mse") is not None) == neural


# Enough data and training for a meaningful comparison, still a few seconds each.
FAIR = ["data.t_end=200", "data.n_test=2", "data.t_test=60", "train.epochs=60", "noise=1"]


@pytest.fixture(scope="module")
def lorenz_noise_1(tmp_path_factory) -> dict[str, dict]:
    tmp = tmp_path_factory.mktemp("fair")
    return {m: run(tmp / m, *FAIR, f"method={m}", *(["gamma=30"] if m == "wm" else []))
            for m in ("ekf", "ukf", "mlp", "wm", "pon")}


@pytest.mark.slow
@pytest.mark.parametrize("method", ["ekf", "ukf", "mlp", "wm", "pon"])
def test_every_observer_beats_the_trivial_predictor(lorenz_noise_1, method: str) -> None:
    row = lorenz_noise_1[method]
    assert row["status"] == "ok"
    assert row["test_rmse"] < 0.6 * row["trivial_rmse"], (row["test_rmse"], row["trivial_rmse"])


def test_pon_weight_shrinks_the_product_of_norms(tmp_path: Path) -> None:
    light = run(tmp_path / "a", *TINY, "method=pon", "method.weight=0.0", "train.epochs=20")
    heavy = run(tmp_path / "b", *TINY, "method=pon", "method.weight=0.5", "train.epochs=20")
    assert heavy["lip_pon"] < light["lip_pon"]


@pytest.mark.slow
def test_ekf_with_a_wrong_model_does_worse(tmp_path: Path) -> None:
    base = ["method=ekf", "noise=1", "data.t_end=60", "data.n_test=2", "data.t_test=60"]
    true = run(tmp_path / "a", *base)
    wrong = run(tmp_path / "b", *base, "+method.model.rho=20.0")
    assert wrong["test_rmse"] > 1.5 * true["test_rmse"], (true["test_rmse"], wrong["test_rmse"])


@pytest.mark.parametrize("method", ["mlp", "wm"])
def test_scale_states_trains_on_standardized_states_and_saves_physical_units(tmp_path: Path, method: str) -> None:
    """method.scale_states: the network trained on the raw states is the one trained (without it)
    on the states standardized by hand, its output layer scaled back; the reported losses are in
    physical units; for wm the certified constant is at most gamma times the largest spread."""
    from dataclasses import replace

    from bench.certificates.lipsdp import certify
    from bench.pipeline.data import dataset_for
    from methods.base import fit_together

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name="config", overrides=[*TINY, f"method={method}", "gamma=3",
                                                       f"results_dir={tmp_path}", "train.epochs=5"])
    spec = resolve(cfg)
    data = dataset_for(spec)
    mean, std = data.x_train.mean(0), data.x_train.std(0, ddof=1)
    by_hand = replace(data, x_train=(data.x_train - mean) / std, x_val=(data.x_val - mean) / std)
    plain, scaled = spec.build_observer(), spec.build_observer()
    scaled.scale_states = True
    fit_together([plain], [by_hand], progress=False)
    report = fit_together([scaled], [data], progress=False)[0]
    (W, b), (Ws, bs) = plain.weights[-1], scaled.weights[-1]
    assert np.allclose(std[:, None] * W, Ws, rtol=1e-7, atol=1e-9) and np.allclose(std * b + mean, bs, rtol=1e-7)
    for (A, a), (B, c) in zip(plain.weights[:-1], scaled.weights[:-1]):
        assert np.allclose(A, B, rtol=1e-7, atol=1e-9) and np.allclose(a, c, rtol=1e-7, atol=1e-9)
    x_hat = scaled.estimate(None, data.y_test)
    assert x_hat.shape == data.x_test.shape
    from bench.training.relu_net import numpy_forward

    physical = np.mean(np.sum((numpy_forward(data.z_train, scaled.weights) - data.x_train) ** 2, -1))
    assert report.train_mse == pytest.approx(physical, rel=1e-12)
    if method == "wm":
        cert = certify(scaled.weights, data.z_train, log_multipliers=scaled.lipsdp_log_multipliers())
        assert cert.lip_sdp <= 3 * std.max() * (1 + 1e-6)


def test_sigma_max_is_the_spectral_norm_with_its_gradient() -> None:
    import torch

    from bench.training.relu_net import sigma_max

    gen = torch.Generator().manual_seed(0)
    for shape in ((5, 8, 4), (5, 3, 8), (5, 8, 8)):
        V = torch.randn(*shape, generator=gen, dtype=torch.float64, requires_grad=True)
        W = V.detach().clone().requires_grad_(True)
        sigma_max(V).sum().backward()
        torch.linalg.matrix_norm(W, ord=2).sum().backward()
        torch.testing.assert_close(sigma_max(V.detach()), torch.linalg.matrix_norm(W.detach(), ord=2),
                                   rtol=1e-12, atol=0)
        torch.testing.assert_close(V.grad, W.grad, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("stack_of", ["mlp", "pon", "pon by autograd", "sn", "wm with a regularizer"])
def test_the_training_steps_gradients_equal_autograd_through_everything(stack_of: str) -> None:
    """The step's written-out backward pass (the network's, and pon's regularizer's) gives the
    gradients of autograd through the whole objective, and the same loss and objective."""
    import torch

    from bench.training.train import per_network_mse
    from methods.lbdn import WangManchesterStack
    from methods.mlp_stack import MLPStack
    from methods.normalized_stack import NormalizedStack
    from methods.pon import ProductOfNorms
    from methods.sn import spectral_normalize

    K, f64 = 4, torch.float64
    gen = torch.Generator().manual_seed(1)
    lam = torch.tensor([0.0, 1e-3, 1e-1, 1.0], dtype=f64)
    regularizer = None
    if stack_of.startswith("wm"):
        stack = WangManchesterStack(4, [8, 8], 3, torch.tensor([1.0, 3.0, 10.0, 30.0], dtype=f64))
        for k in range(K):
            stack.init_member(k, gen, torch.zeros(3, dtype=f64))
        regularizer = ProductOfNorms(lam).__call__  # a plain callable: autograd
    elif stack_of == "sn":
        stack = NormalizedStack([4, 8, 8, 3], torch.tensor([1.0, 3.0, 10.0, 30.0], dtype=f64),
                                spectral_normalize, "even")
        for k in range(K):
            stack.init_member(k, gen, torch.zeros(3, dtype=f64))
    else:
        stack = MLPStack([4, 8, 8, 3], K)
        for k in range(K):
            stack.init_member(k, gen, torch.zeros(3, dtype=f64))
        if stack_of == "pon":
            regularizer = ProductOfNorms(lam)
        elif stack_of == "pon by autograd":
            regularizer = ProductOfNorms(lam).__call__
    z = torch.randn(K, 32, 4, generator=gen, dtype=f64)
    x = torch.randn(K, 32, 3, generator=gen, dtype=f64)
    loss, objective = stack.loss_and_grads(z, x, regularizer)
    written = [p.grad.clone() for p in stack.parameters()]
    for p in stack.parameters():
        p.grad = None
    weights = stack.explicit()
    ref_loss = per_network_mse(weights, z, x)
    ref_objective = ref_loss if regularizer is None else ref_loss + ProductOfNorms(lam)(weights)
    ref_objective.sum().backward()
    torch.testing.assert_close(loss, ref_loss.detach(), rtol=1e-12, atol=0)
    torch.testing.assert_close(objective, ref_objective.detach(), rtol=1e-12, atol=0)
    for g, p in zip(written, stack.parameters()):
        torch.testing.assert_close(g, p.grad, rtol=1e-9, atol=1e-12)


def _train_both_ways(stack_of: str, other: dict) -> None:
    """Train the same stack of 3 (``stack_of``) for 4 epochs of Adam with the default step and
    with ``other``'s train keys: the same weights and losses, up to round-off."""
    import torch

    from bench.training.train import TrainConfig, train_stack
    from methods.lbdn import WangManchesterStack
    from methods.mlp_stack import MLPStack
    from methods.normalized_stack import NormalizedStack
    from methods.pon import ProductOfNorms
    from methods.sn import spectral_normalize

    f64, K = torch.float64, 3
    gammas = torch.tensor([1.0, 10.0, 100.0], dtype=f64)

    def build() -> tuple[object, object]:
        gen = torch.Generator().manual_seed(3)
        if stack_of == "wm":
            stack = WangManchesterStack(4, [8, 8], 3, gammas)
        elif stack_of == "sn":
            stack = NormalizedStack([4, 8, 8, 3], gammas, spectral_normalize, "even")
        else:
            stack = MLPStack([4, 8, 8, 3], K)
        for k in range(K):
            stack.init_member(k, gen, torch.zeros(3, dtype=f64))
        reg = ProductOfNorms(torch.tensor([1e-3, 1e-2, 1e-1], dtype=f64)) if stack_of == "pon" else None
        return stack, reg

    gen = torch.Generator().manual_seed(0)
    z = torch.randn(K, 100, 4, generator=gen, dtype=f64)  # (100 = 6 batches of 16 and one of 4)
    x = torch.randn(K, 100, 3, generator=gen, dtype=f64)
    trained = []
    for keys in ({}, other):
        stack, reg = build()
        cfg = TrainConfig(epochs=4, batch_size=16, lr=1e-2, **keys)
        result = train_stack(stack, z, x, z[:, :16], x[:, :16], cfg, [0, 1, 2], reg, progress=False)
        with torch.no_grad():
            trained.append(([W.clone() for W, _ in stack.explicit()], result.train_mse))
    for Wm, Wa in zip(trained[0][0], trained[1][0], strict=True):
        torch.testing.assert_close(Wm, Wa, rtol=1e-8, atol=1e-10)
    torch.testing.assert_close(trained[0][1], trained[1][1], rtol=1e-8, atol=0)


@pytest.mark.parametrize("stack_of", ["mlp", "pon", "sn", "wm"])
def test_manual_and_autograd_backprop_train_the_same_networks(stack_of: str) -> None:
    """``train.backprop=manual`` (the written-out passes) and ``autograd`` (the reference) give
    the same weights after a few epochs of Adam, up to round-off."""
    _train_both_ways(stack_of, {"backprop": "autograd"})


@pytest.mark.slow
@pytest.mark.parametrize("stack_of", ["mlp", "pon", "sn", "wm"])
def test_compiled_and_eager_steps_train_the_same_networks(stack_of: str) -> None:
    """``train.compile=on`` (the written-out step compiled by torch.compile) and the eager step
    give the same weights after a few epochs, up to round-off, and the step was compiled."""
    from bench.training import compiled

    assert compiled.usable(), "torch.compile does not work here"
    _train_both_ways(stack_of, {"compile": "on"})
    assert compiled._compiled, "nothing was compiled"


def test_a_new_design_trains_with_autograd_alone() -> None:
    """A stack that defines only ``explicit`` (no written-out pass, no adjoint) trains with
    ``train.backprop=autograd``, and its loss goes down."""
    import torch
    from torch import nn

    from bench.training.train import StackModel, TrainConfig, train_stack

    class TanhScaled(StackModel):  # weights W = tanh(V) per layer: a made-up design
        def __init__(self) -> None:
            super().__init__()
            gen = torch.Generator().manual_seed(0)
            self.V = nn.ParameterList([nn.Parameter(torch.randn(2, o, i, generator=gen, dtype=torch.float64))
                                       for i, o in ((4, 8), (8, 3))])
            self.b = nn.ParameterList([nn.Parameter(torch.zeros(2, o, dtype=torch.float64)) for o in (8, 3)])

        def explicit(self):  # noqa: ANN202
            return [(torch.tanh(V), b) for V, b in zip(self.V, self.b, strict=True)]

    gen = torch.Generator().manual_seed(1)
    z = torch.randn(2, 128, 4, generator=gen, dtype=torch.float64)
    x = z[..., :3].sin()
    cfg = TrainConfig(epochs=30, batch_size=32, backprop="autograd")
    result = train_stack(TanhScaled(), z, x, z, x, cfg, [0, 1], progress=False)
    first = torch.tensor([h["train"][0] for h in result.history])
    assert (result.train_mse < 0.5 * first).all()
