"""The model-based observers' discrete model: x_{k+1} = Phi(x_k), Phi = n_sub RK4 steps of size
dt / n_sub of x' = f(x), and its exact Jacobian dPhi/dx (the chain rule through the RK4 stages).

Batched: x has shape (..., n); dt is a float, or one step per trajectory ``(B,)`` for states
``(B, ..., n)`` (recorded time stamps)."""

from __future__ import annotations

import numpy as np

from systems.base import System


def _per_state(dt: float | np.ndarray, n_sub: int, ndim: int) -> float | np.ndarray:
    """The sub-step, shaped to broadcast against arrays of ``ndim`` dimensions."""
    h = dt / n_sub
    return h if np.ndim(h) == 0 else np.reshape(h, (-1,) + (1,) * (ndim - 1))


def rk4_step(system: System, x: np.ndarray, dt: float | np.ndarray, n_sub: int) -> np.ndarray:
    h = _per_state(dt, n_sub, x.ndim)
    for _ in range(n_sub):
        k1 = system.f(x)
        k2 = system.f(x + 0.5 * h * k1)
        k3 = system.f(x + 0.5 * h * k2)
        k4 = system.f(x + h * k3)
        x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def rk4_step_jacobian(system: System, x: np.ndarray, dt: float | np.ndarray,
                      n_sub: int) -> tuple[np.ndarray, np.ndarray]:
    """(Phi(x), dPhi/dx(x)) for states ``x (..., n)``; the Jacobian has shape ``(..., n, n)``."""
    h = _per_state(dt, n_sub, x.ndim)
    hJ = _per_state(dt, n_sub, x.ndim + 1)
    eye = np.eye(x.shape[-1])
    Phi = eye
    for _ in range(n_sub):
        k1 = system.f(x)
        J1 = system.jacobian(x)
        x2 = x + 0.5 * h * k1
        k2 = system.f(x2)
        J2 = system.jacobian(x2) @ (eye + 0.5 * hJ * J1)
        x3 = x + 0.5 * h * k2
        k3 = system.f(x3)
        J3 = system.jacobian(x3) @ (eye + 0.5 * hJ * J2)
        x4 = x + h * k3
        k4 = system.f(x4)
        J4 = system.jacobian(x4) @ (eye + hJ * J3)
        x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        Phi = (eye + (hJ / 6.0) * (J1 + 2 * J2 + 2 * J3 + J4)) @ Phi
    return x, Phi
