"""``gru`` and ``ssm``: the sequence-to-sequence estimators learn a linear system's states from
its output alone, the diagonal recurrence's FFT form is the recurrence, and a trained model is
read back from its run directory."""

from __future__ import annotations

from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import pytest

from bench.data.datasets import Trajectories
from bench.data.simulate import simulate, time_grid
from methods.gru import GRUConfig, GRUObserver
from methods.ssm import SSMConfig, SSMObserver, diagonal_recurrence
from systems.base import System, assemble, components


@dataclass(frozen=True)
class LightlyDamped(System):
    """x1' = x2, x2' = -x1 - 0.05 x2, y = x1: a linear oscillator whose velocity is not measured."""

    name: str = "lightly_damped"
    n: int = 2

    def f(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        x1, x2 = components(x)
        return assemble([x2, -x1 - 0.05 * x2], x)

    def h(self, x: np.ndarray) -> np.ndarray:
        return x[..., 0]


def _data(count: int, seed: int, t_end: float = 120.0) -> tuple[np.ndarray, np.ndarray, System]:
    system = LightlyDamped()
    t = time_grid(t_end, 0.1)
    return t, simulate(system, np.random.default_rng(seed).uniform(-2, 2, (count, 2)), t), system


def _training() -> SimpleNamespace:
    t, x, system = _data(6, 0)
    held = [np.arange(len(t)) >= int(0.8 * len(t)) for _ in x]  # the last fifth: validation
    return SimpleNamespace(trajectories=Trajectories(tuple(t for _ in x), tuple(x), tuple(system.h(xi) for xi in x),
                                                     None, tuple(held)))


# Settings that learn the oscillator in a test's time (the defaults are the studies').
MAKE = {
    "gru": lambda: GRUObserver(LightlyDamped(), None, 0, GRUConfig(hidden=[16], steps=2000, batch=32, lr=5e-3)),
    "ssm": lambda: SSMObserver(LightlyDamped(), None, 0, SSMConfig(layers=1, steps=2000, batch=32, warmup=64, lr=1e-2)),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(MAKE))
def test_a_sequence_model_learns_a_linear_systems_state(name: str, tmp_path) -> None:
    observer = MAKE[name]()
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        report = observer.fit(_training())
    finally:
        torch.set_num_threads(threads)
    t, x, system = _data(3, 1)
    x_hat = observer.estimate(t, system.h(x))
    k = 40  # the test's burn-in (4 s)
    rmse = np.sqrt(np.mean((x_hat[:, k:] - x[:, k:]) ** 2, axis=(0, 1)))
    assert np.all(rmse < 0.01 * x[:, k:].std(axis=(0, 1))), rmse / x[:, k:].std(axis=(0, 1))
    assert np.isfinite(report.val_mse) and report.n_params > 0
    observer.save(tmp_path)
    again = MAKE[name]()
    again.load(tmp_path)
    np.testing.assert_array_equal(again.estimate(t, system.h(x)), x_hat)


def test_the_diagonal_recurrence_by_fft_is_the_recurrence() -> None:
    import torch

    gen = torch.Generator().manual_seed(0)
    v = torch.complex(torch.randn(2, 50, 3, generator=gen), torch.randn(2, 50, 3, generator=gen))
    log_lam = torch.complex(-torch.tensor([0.01, 0.2, 1.0]), torch.tensor([0.0, 1.0, 3.0]))
    h = diagonal_recurrence(v, log_lam)
    lam, state, ref = torch.exp(log_lam), torch.zeros(2, 3, dtype=torch.complex64), []
    for k in range(50):
        state = lam * state + v[:, k]
        ref.append(state)
    torch.testing.assert_close(h, torch.stack(ref, dim=1), rtol=1e-4, atol=1e-4)


def test_a_window_longer_than_every_trajectory_is_an_error() -> None:
    observer = SSMObserver(LightlyDamped(), None, 0, SSMConfig(window=100000, steps=1))
    with pytest.raises(ValueError, match="shorter than method.window"):
        observer.fit(_training())
