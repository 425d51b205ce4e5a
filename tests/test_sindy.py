"""SINDy-identified models (methods.sindy): on noise-free trajectories of the simulated systems
the identified equations have the true terms, and only those, with coefficients within 5 %; the
closed-form Jacobian is the derivative of the identified field."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from bench.config.registry import get_system
from methods.sindy import fit_sindy, identify, one_step_error

# The true equations in PySINDy's feature names (x0, x1, ... the states, then the inputs).
TRUE = {
    "lorenz": {(0, "x0"): -10.0, (0, "x1"): 10.0, (1, "x0"): 28.0, (1, "x1"): -1.0, (1, "x0 x2"): -10.0,
               (2, "x2"): -8.0 / 3.0, (2, "x0 x1"): 10.0},  # the paper's scaled Lorenz
    "vanderpol": {(0, "x1"): 1.0, (1, "x0"): -1.0, (1, "x1"): 1.0, (1, "x0^2 x1"): -1.0, (1, "u0"): 1.0},
    "duffing": {(0, "x1^3"): 1.0, (1, "x0"): -1.0},
    "rossler": {(0, "x1"): -1.0, (0, "x2"): -1.0, (1, "x0"): 1.0, (1, "x1"): 0.2, (2, "1"): 0.2,
                (2, "x0 x2"): 1.0, (2, "x2"): -5.7},
}


def trajectories(name: str, n: int, seed: int, t_end: float = 20.0):  # noqa: ANN201
    system = get_system(name)
    rng = np.random.default_rng(seed)
    dt = system.dt
    t = np.arange(0.0, t_end + dt / 2, dt)
    xs, us = [], []
    for _ in range(n):
        x0 = rng.uniform(system.x0_low, system.x0_high)
        a, w = rng.uniform(0.2, 1.0), rng.uniform(0.5, 2.0)
        u = (lambda s, a=a, w=w: np.array([a * np.sin(w * s)])) if name == "vanderpol" else None
        sol = solve_ivp(lambda s, x, u=u: system.f(x, None if u is None else u(s)), (0.0, t_end), x0, t_eval=t,
                        rtol=1e-10, atol=1e-10, method="LSODA")
        xs.append(sol.y.T)
        if u is not None:
            us.append(np.stack([u(s) for s in t]))
    return xs, (us or None), dt


@pytest.mark.parametrize("name", sorted(TRUE))
def test_sindy_recovers_the_true_equations(name: str) -> None:
    xs, us, dt = trajectories(name, 4, 0)
    val_x, val_u, _ = trajectories(name, 2, 1)
    model = identify(xs, dt, val_x, us, val_u)
    found = {(k, f.replace("x2", "u0") if name == "vanderpol" else f): c for (k, f), c in model.nonzero().items()}
    assert set(found) == set(TRUE[name]), model.equations
    for term, c in TRUE[name].items():
        assert found[term] == pytest.approx(c, rel=0.05), (term, model.equations)
    assert model.validation_error < 1e-3


def test_the_jacobian_is_the_fields_derivative() -> None:
    xs, _, dt = trajectories("lorenz", 2, 0)
    model = fit_sindy(xs, dt, 3, 0.01)
    x = np.random.default_rng(0).normal(size=(5, 3)) * 5
    J = model.jacobian(x)
    h = 1e-6
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        fd = (model.f(x + e) - model.f(x - e)) / (2 * h)
        np.testing.assert_allclose(J[..., i], fd, rtol=1e-6, atol=1e-6)


def test_a_model_that_blows_up_scores_inf_not_a_crash() -> None:
    xs, _, dt = trajectories("lorenz", 1, 0)
    model = fit_sindy(xs, dt, 2, 0.5)
    wild = [np.full((10, 3), 1e200)]
    assert one_step_error(model, wild, dt) == float("inf")
