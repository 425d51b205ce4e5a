"""The integrator: as accurate as the one it replaced (DOP853 at 1e-10), on the same attractor,
and each trajectory a function of its own initial condition (not of its batch)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from bench.config.registry import get_system
from bench.data import simulate


def dop853(system, x0: np.ndarray, t: np.ndarray, tol: float) -> np.ndarray:
    sol = solve_ivp(lambda _t, x: system.f(x), (t[0], t[-1]), x0, method="DOP853", t_eval=t,
                    rtol=tol, atol=tol)
    return sol.y.T


@pytest.mark.parametrize("name", ["lorenz", "rossler", "vanderpol", "duffing"])
def test_short_horizon_error_is_at_most_the_old_solvers(name: str) -> None:
    """Before chaotic divergence (10 time units, ~9 Lyapunov times of Lorenz), against DOP853 at
    rtol = atol = 1e-13: the new trajectories are at least as close as the old solver's."""
    system = get_system(name)
    t = simulate.time_grid(10.0, 0.01)
    for x0 in system.sample_x0(np.random.default_rng(3), 3):
        reference = dop853(system, x0, t, 1e-13)
        old = np.abs(dop853(system, x0, t, 1e-10) - reference).max()
        new = np.abs(simulate._integrate(system, x0[None], t)[0] - reference).max()
        print(f"{name}: max error over [0, 10]: new {new:.2e}, old {old:.2e}")
        assert new <= max(old, 1e-9), (new, old)


@pytest.mark.slow
def test_attractor_statistics_agree_with_the_old_solver() -> None:
    """Over the paper's horizon the trajectories of two solvers part (chaos), but they sample the
    same attractor: per-component means and standard deviations after the burn-in agree."""
    system = get_system("lorenz")
    t = simulate.time_grid(500.0, 0.01)
    x0 = system.sample_x0(np.random.default_rng(0), 1)[0]
    old = dop853(system, x0, t, 1e-10)[2000:]
    new = simulate._integrate(system, x0[None], t)[0, 2000:]
    assert np.abs(new - old).max() > 0.1  # they do part: the comparison is statistical
    np.testing.assert_allclose(new.mean(0), old.mean(0), atol=0.05)
    np.testing.assert_allclose(new.std(0), old.std(0), rtol=0.05)


def test_a_trajectory_does_not_depend_on_its_batch() -> None:
    system = get_system("lorenz")
    t = simulate.time_grid(30.0, 0.01)
    x0 = system.sample_x0(np.random.default_rng(1), 3)
    together = simulate._integrate(system, x0, t)
    for i in range(3):
        assert np.array_equal(simulate._integrate(system, x0[i:i + 1], t)[0], together[i])


@pytest.mark.slow
def test_a_stacked_simulation_agrees_with_the_suites_to_the_lyapunov_time() -> None:
    """benchmarks.perf's batching measurement, a sweep's trajectories as one stacked ODE (slower there,
    so not what the suite does), against one solve per trajectory (bench.data.simulate): the same
    trajectories within the first time unit (before chaotic divergence), the same attractor's
    statistics after the burn-in (each state's mean and standard deviation)."""
    from bench.data.datasets import STREAM_TRAIN_X0, stream
    from bench.data.simulate import _integrate
    from benchmarks.perf import attractor_difference, short_horizon_error, stacked_simulation
    from systems.lorenz import Lorenz

    system = Lorenz()
    x0 = np.vstack([system.sample_x0(stream(s, STREAM_TRAIN_X0), 1) for s in range(3)])
    t = simulate.time_grid(220.0, system.dt)
    alone = _integrate(system, x0, t)
    stacked = stacked_simulation(system, x0, t)
    assert stacked.shape == alone.shape
    assert short_horizon_error(stacked, alone, system.dt) < 1e-8
    assert np.max(np.abs(stacked[:, -1] - alone[:, -1])) > 1e-3  # diverged later, as chaos does
    assert attractor_difference(stacked, alone, t >= system.burn_in) < 0.2
