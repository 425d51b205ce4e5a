"""``pf``: the bootstrap particle filter matches the Kalman filter where the Kalman filter is
exact (a linear system with Gaussian noise), within its Monte Carlo error, and is seeded."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from bench.data.simulate import simulate, time_grid
from methods.ekf import EKFObserver
from methods.pf import PFObserver
from tests.test_edmd import DampedOscillator

SETTINGS = dict(sigma=0.1, q=1e-3, p0=1.0, r_floor=1e-6, n_sub=1)


def _problem() -> tuple[np.ndarray, np.ndarray, np.ndarray, SimpleNamespace]:
    system, dt = DampedOscillator(), 0.05
    t = time_grid(20.0, dt)
    x = simulate(system, np.array([[1.0, 0.0], [-0.5, 1.5]]), t)
    y = system.h(x) + 0.1 * np.random.default_rng(1).standard_normal(x.shape[:2])
    return t, x, y, SimpleNamespace(dt=dt)


def _started(observer):  # noqa: ANN001, ANN202 - the prior fit() would set
    observer.x0, observer.P0 = np.zeros(2), np.eye(2)
    return observer


def _pf(kkl: SimpleNamespace, particles: int, seed: int = 0) -> PFObserver:
    return _started(PFObserver(DampedOscillator(), kkl, seed, particles=particles, resample="systematic",
                               resample_below=0.5, **SETTINGS))


def test_the_particle_filter_converges_to_the_kalman_filter_on_a_linear_gaussian_system() -> None:
    t, x, y, kkl = _problem()
    kalman = _started(EKFObserver(DampedOscillator(), kkl, 0, **SETTINGS)).estimate(t, y)  # exact: f is linear
    few, many = (np.abs(_pf(kkl, n).estimate(t, y) - kalman).mean() for n in (250, 4000))
    error = np.abs(kalman - x).mean()  # the Kalman filter's own error
    assert many < 0.15 * error  # the particles' posterior mean is the Kalman filter's, to Monte Carlo error
    assert many < 0.6 * few  # which shrinks with the particle count (1 / sqrt(16) = 0.25 expected)


def test_the_particle_filter_is_seeded() -> None:
    t, _, y, kkl = _problem()
    state = np.random.get_state()[1].copy()
    a, b, c = _pf(kkl, 200).estimate(t, y), _pf(kkl, 200).estimate(t, y), _pf(kkl, 200, seed=1).estimate(t, y)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    np.testing.assert_array_equal(np.random.get_state()[1], state)  # numpy's global generator restored


def test_a_trajectorys_estimate_does_not_depend_on_the_others_in_its_call() -> None:
    t, _, y, kkl = _problem()
    together = _pf(kkl, 200).estimate(t, y)
    np.testing.assert_array_equal(_pf(kkl, 200).estimate(t, y[:1]), together[:1])
