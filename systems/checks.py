"""Checks of a user's own system, for their tests (and this suite's)."""

from __future__ import annotations

import numpy as np

from systems.base import System


def jacobian_error(system: System, points: int = 16, seed: int = 0, eps: float = 1e-6) -> float:
    """The largest relative gap between ``system.jacobian`` and central differences of
    ``system.f`` over random states from the system's initial-condition box (checked batched, the
    shape the EKF calls it with)."""
    x = system.sample_x0(np.random.default_rng(seed), points)
    J = system.jacobian(x)
    fd = np.stack([(system.f(x + eps * e) - system.f(x - eps * e)) / (2 * eps) for e in np.eye(system.n)], -1)
    return float(np.max(np.abs(J - fd) / (1.0 + np.abs(fd))))


def assert_jacobian_matches(system: System, tol: float = 1e-5, **kwargs: object) -> None:
    """Raise AssertionError, naming the system, if its Jacobian disagrees with f."""
    err = jacobian_error(system, **kwargs)  # type: ignore[arg-type]
    assert err <= tol, f"{system.name}: jacobian differs from finite differences of f by {err:.3g}"


def assert_f_batches(system: System, points: int = 7, seed: int = 0) -> None:
    """f of one state (the float path the ODE solver calls) equals f of a batch, bit for bit."""
    x = system.sample_x0(np.random.default_rng(seed), points)
    batch = system.f(x)
    assert batch.shape == x.shape, f"{system.name}: f changed the shape {x.shape} -> {batch.shape}"
    for i in range(len(x)):
        assert np.array_equal(system.f(x[i]), batch[i]), f"{system.name}: f of one state != f of a batch"
