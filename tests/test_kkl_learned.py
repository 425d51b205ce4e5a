"""``kkl_learned``: with the filter's learning rate at zero it is the fixed-filter KKL observer
(its filter states are the data's filter's to round-off, on the grid and on recorded time
stamps); its A is Hurwitz after any step; a training window (real poles, a complex pair; grid and
recorded stamps) is the real block's exact hold; a
trained observer is read back from its run directory; a filter mode it does not learn is refused
at the boundary."""

from __future__ import annotations

import numpy as np
import pytest

from bench.data.kkl import KKLFilter
from bench.training.relu_net import numpy_forward
from methods.kkl_learned import BlockFilter, KKLLearnedConfig, KKLLearnedObserver, block_form, block_matrix
from tests.test_sequence_models import LightlyDamped, _data, _training

A0 = -np.diag([1.0, 2.0, 3.0])
B0 = np.ones(3)


def _observer(**keys) -> KKLLearnedObserver:
    cfg = KKLLearnedConfig(**{"steps": 60, "batch": 8, "window": 32, "warmup": 40, **keys})
    return KKLLearnedObserver(LightlyDamped(), KKLFilter.from_config(A0.tolist(), B0.tolist(), 0.1), 0, cfg)


def _fitted(**keys) -> KKLLearnedObserver:
    observer = _observer(**keys)
    data = _training()
    data.k_burn = 40
    observer.fit(data)
    return observer


def test_with_the_filters_rate_at_zero_it_is_the_fixed_filter_observer() -> None:
    observer = _fitted(lr_filter=0.0)
    A, B = observer.filter.matrices()
    np.testing.assert_allclose(np.diag(A), np.diag(A0), rtol=1e-15)  # the task's filter, kept (to exp(log(.)))
    np.testing.assert_array_equal(B[:, 0], B0)
    t, x, system = _data(2, 3)
    y = system.h(x)
    z = observer.kkl.filter(y)
    np.testing.assert_allclose(observer.filter_states(t, y), z, rtol=0, atol=1e-12 * np.abs(z).max())
    np.testing.assert_allclose(observer.estimate(t, y), numpy_forward(z, observer.map_weights), atol=1e-10)
    stamps = np.cumsum(np.random.default_rng(0).uniform(0.05, 0.15, (2, len(t))), axis=1)  # a recording's own
    z_rec = observer.kkl.filter(y, t=stamps)
    np.testing.assert_allclose(observer.filter_states(stamps, y), z_rec, rtol=0, atol=1e-12 * np.abs(z_rec).max())


def test_the_learned_a_is_hurwitz_after_any_step() -> None:
    import torch

    observer = _fitted(lr_filter=5.0, lr=5.0)  # steps far too large: the parameterization holds anyway
    A, _ = observer.filter.matrices()
    assert np.all(np.linalg.eigvals(A).real < 0)
    flt = BlockFilter(np.array([-1.0]), np.array([[-0.5, 2.0]]), np.ones((3, 1)))
    gen = torch.Generator().manual_seed(0)
    for _ in range(20):  # any parameter values
        with torch.no_grad():
            for p in flt.parameters():
                p.copy_(20 * torch.randn(p.shape, generator=gen, dtype=torch.float64))
        assert np.all(np.linalg.eigvals(flt.matrices()[0]).real < 0)


@pytest.mark.parametrize("A, B", [
    (np.array([[-1.0, 3.0, 0.0], [-2.0, -1.5, 0.0], [0.5, 0.0, -4.0]]), np.array([1.0, -0.5, 2.0])),  # a pair, a pole
    (-np.diag([0.5, 2.0, 7.0]), np.array([1.0, 2.0, -1.0])),  # real poles only
])
def test_a_training_window_is_the_exact_hold_of_the_real_block(A: np.ndarray, B: np.ndarray) -> None:
    import torch

    real, pairs, Bt = block_form(A, B)
    assert np.allclose(np.sort_complex(np.linalg.eigvals(block_matrix(real, pairs))), np.sort_complex(np.linalg.eigvals(A)))
    flt = BlockFilter(real, pairs, Bt)
    ref = KKLFilter.from_config(block_matrix(real, pairs).tolist(), Bt[:, 0].tolist(), 0.05)
    y = np.random.default_rng(1).normal(size=(2, 200))
    v = torch.as_tensor(y[..., None])
    for warmup in (0, 1, 150):
        z = flt.window(v, 0.05, warmup).detach().numpy()
        want = ref.filter(y)[:, warmup:]
        np.testing.assert_allclose(z, want, rtol=0, atol=1e-12 * np.abs(want).max())
    for low, high in ((0.03, 0.07), (3.0, 5.0)):  # (the second: e^{-mu t} out of range, step by step)
        stamps = np.cumsum(np.random.default_rng(2).uniform(low, high, (2, 200)), axis=1)
        z = flt.window(v, torch.as_tensor(np.diff(stamps, axis=1)), 150).detach().numpy()
        want = ref.filter(y, t=stamps)[:, 150:]
        np.testing.assert_allclose(z, want, rtol=0, atol=1e-12 * np.abs(want).max())


def test_a_trained_observer_is_read_back(tmp_path) -> None:
    observer = _fitted()
    observer.save(tmp_path)
    again = _observer()
    again.load(tmp_path)
    t, x, system = _data(1, 4)
    np.testing.assert_array_equal(again.estimate(t, system.h(x)), observer.estimate(t, system.h(x)))
    assert (tmp_path / "filter.json").read_text().count("poles") == 2


@pytest.mark.parametrize("mode, message", [
    ("affine", "kkl.input_mode: method=kkl_learned learns a filter of mode ignore or filter; got affine"),
    ("hyper", "kkl.input_mode: hyper is HyperKKL's decoder"),
])
def test_a_filter_mode_it_does_not_learn_is_refused(run_cli, tmp_path, capsys, mode: str, message: str) -> None:
    assert run_cli("system=vanderpol", "method=kkl_learned", f"kkl.input_mode={mode}",
                   f"results_dir={tmp_path / 'res'}") != 0
    err = capsys.readouterr().err
    assert message in err, err
    assert not (tmp_path / "res" / "runs.csv").exists()
