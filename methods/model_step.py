"""The model-based observers' discrete model: x_{k+1} = Phi(x_k), Phi = n_sub RK4 steps of size
dt / n_sub of x' = f(x), and its exact Jacobian dPhi/dx (the chain rule through the RK4 stages).

Batched: x has shape (..., n)."""

from __future__ import annotations

import numpy as np

from systems.base import System


def rk4_step(system: System, x: np.ndarray, dt: float, n_sub: int) -> np.ndarray:
    h = dt / n_sub
    for _ in range(n_sub):
        k1 = system.f(x)
        k2 = system.f(x + 0.5 * h * k1)
        k3 = system.f(x + 0.5 * h * k2)
        k4 = system.f(x + h * k3)
        x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def rk4_step_jacobian(system: System, x: np.ndarray, dt: float, n_sub: int) -> tuple[np.ndarray, np.ndarray]:
    """(Phi(x), dPhi/dx(x)) for states ``x (..., n)``; the Jacobian has shape ``(..., n, n)``."""
    h = dt / n_sub
    eye = np.eye(x.shape[-1])
    Phi = eye
    for _ in range(n_sub):
        k1 = system.f(x)
        J1 = system.jacobian(x)
        x2 = x + 0.5 * h * k1
        k2 = system.f(x2)
        J2 = system.jacobian(x2) @ (eye + 0.5 * h * J1)
        x3 = x + 0.5 * h * k2
        k3 = system.f(x3)
        J3 = system.jacobian(x3) @ (eye + 0.5 * h * J2)
        x4 = x + h * k3
        k4 = system.f(x4)
        J4 = system.jacobian(x4) @ (eye + h * J3)
        x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        Phi = (eye + (h / 6.0) * (J1 + 2 * J2 + 2 * J3 + J4)) @ Phi
    return x, Phi
