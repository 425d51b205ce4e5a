"""``edmd``: the EDMD observer's lifted model, its LMI gains, and its error decay where the
lifted model is exact."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bench.data.datasets import Trajectories
from bench.data.simulate import simulate, time_grid
from bench.store.results import load
from methods.edmd import EDMDConfig, EDMDObserver, exponents, fit_lifted, lift, synthesize
from systems.base import System, assemble, assemble_matrix, components


@dataclass(frozen=True)
class DampedOscillator(System):
    """x1' = x2, x2' = -x1 - 0.2 x2, y = x1: linear, so a dictionary of the states is exact."""

    name: str = "damped_oscillator"
    n: int = 2

    def f(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        x1, x2 = components(x)
        return assemble([x2, -x1 - 0.2 * x2], x)

    def jacobian(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        return assemble_matrix([[0.0, 1.0], [-1.0, -0.2]], x)

    def h(self, x: np.ndarray) -> np.ndarray:
        return x[..., 0]


def _trajectories(system: System, t_end: float = 20.0) -> Trajectories:
    t = time_grid(t_end, 0.01)
    x = simulate(system, np.array([[1.0, 0.0], [-0.5, 1.5], [2.0, -1.0]]), t)
    held = [np.zeros(len(t), dtype=bool) for _ in x]
    return Trajectories(tuple(t for _ in x), tuple(x), tuple(system.h(xi) for xi in x), None, tuple(held))


def test_the_lifted_model_of_a_linear_system_is_the_system() -> None:
    system = DampedOscillator()
    powers = exponents(2, 1)
    model = fit_lifted(_trajectories(system), powers, np.array([[1.0, 0.0]]), 2000, seed=0)
    np.testing.assert_allclose(model.A, [[0.0, 1.0], [-1.0, -0.2]], atol=1e-3)
    assert model.delta < 1e-2


def test_the_dictionary_starts_with_the_states() -> None:
    powers = exponents(3, 2)
    assert len(powers) == 3 + 6
    x = np.array([[2.0, 3.0, 5.0]])
    np.testing.assert_array_equal(lift(x, powers)[0, :3], x[0])
    assert sorted(lift(x, powers)[0, 3:]) == sorted([4.0, 6.0, 10.0, 9.0, 15.0, 25.0])


def test_the_error_decays_at_the_lmis_rate_where_the_lifted_model_is_exact() -> None:
    system = DampedOscillator()
    rate = 0.5
    cfg = EDMDConfig(degree=1, rate=rate)
    obs = EDMDObserver(system, None, 0, cfg)
    traj = _trajectories(system)

    class Data:  # what fit reads of a data set
        trajectories = traj
        x_mean = np.zeros(2)

    obs.fit(Data())  # type: ignore[arg-type]
    t = time_grid(15.0, 0.01)
    x = simulate(system, np.array([[3.0, -2.0]]), t)
    x_hat = obs.estimate(t, system.h(x))
    e = x - x_hat
    # V = e^T P e decays at 2 alpha: with P's condition number c, ||e(t)|| <= sqrt(c) e^(-alpha t) ||e(0)||
    import cvxpy  # noqa: F401 - the synthesis' solver is installed

    L, alpha = synthesize(obs.model.A, obs.model.C, obs.model.delta, "decay", rate)
    assert alpha == rate
    closed = obs.model.A - L @ obs.model.C
    assert np.max(np.linalg.eigvals(closed).real) <= -rate + 1e-6
    norms = np.linalg.norm(e[0], axis=1)
    later = t > 5.0
    assert np.all(norms[later] <= 50 * np.exp(-rate * t[later]) * norms[0])
    assert norms[-1] < 1e-2 * norms[0]  # and the state is recovered


def test_an_infeasible_lmi_is_a_failed_run_with_the_solvers_status(run_cli, fast_overrides, tmp_path) -> None:
    code = run_cli(*fast_overrides, "method=edmd", "system=vanderpol", "method.synthesis=decay", "method.rate=50")
    row = load(tmp_path / "res").iloc[0]
    assert row.status == "failed:fit"
    error = json.loads(Path(row.run_dir, "metrics.json").read_text())["error"]
    assert "LMI is infeasible" in error and code == 1  # the row is written, the command says it failed


def test_the_l2_synthesis_runs_and_is_read_back(run_cli, fast_overrides, tmp_path) -> None:
    from bench.pipeline.estimate import load_run

    run_cli(*fast_overrides, "method=edmd", "system=vanderpol")  # the default synthesis, l2
    row = load(tmp_path / "res").iloc[0]
    assert row.status == "ok" and row.test_rmse < row.trivial_rmse
    _, observer = load_run(Path(row.run_dir))
    assert observer.L is not None and np.isfinite(observer.certified)


def test_a_decay_rate_without_the_decay_synthesis_is_refused(run_cli, fast_overrides, tmp_path) -> None:
    code = run_cli(*fast_overrides, "method=edmd", "system=vanderpol", "method.rate=0.5")
    assert code != 0 and not (tmp_path / "res").exists()


@dataclass(frozen=True)
class SineOutput(DampedOscillator):
    """The oscillator measured through y = sin(x1): dh/dx at the origin is a coordinate's, h is not."""

    def h(self, x: np.ndarray) -> np.ndarray:
        return np.sin(x[..., 0])


def test_an_output_that_is_not_a_state_coordinate_is_refused() -> None:
    import pytest

    from bench.records import ConfigError

    EDMDConfig().check_system(DampedOscillator(), "method")  # y = x1: accepted
    with pytest.raises(ConfigError, match="output is not one"):
        EDMDConfig().check_system(SineOutput(), "method")
