"""The model-based observers' discrete model: x_{k+1} = Phi(x_k, u_k), Phi = n_sub RK4 steps of
size dt / n_sub of x' = f(x, u) with the input held at its sample u_k over the step (as the KKL
filter holds y), and its exact Jacobian dPhi/dx (the chain rule through the RK4 stages).

Batched: x has shape (..., n), u (..., m) broadcasting against it (or None: no input); dt is a
float, or one step per trajectory ``(B,)`` for states ``(B, ..., n)`` (recorded time stamps)."""

from __future__ import annotations

import numpy as np

from systems.base import System


def _per_state(dt: float | np.ndarray, n_sub: int, ndim: int) -> float | np.ndarray:
    """The sub-step, shaped to broadcast against arrays of ``ndim`` dimensions."""
    h = dt / n_sub
    return h if np.ndim(h) == 0 else np.reshape(h, (-1,) + (1,) * (ndim - 1))


def _held(fn, u: np.ndarray | None):  # noqa: ANN001, ANN202 - x -> fn(x, u), u broadcast to x's batch
    if u is None:
        return fn
    return lambda x: fn(x, np.broadcast_to(u, (*x.shape[:-1], u.shape[-1])))


def rk4_step(system: System, x: np.ndarray, dt: float | np.ndarray, n_sub: int,
             u: np.ndarray | None = None) -> np.ndarray:
    h = _per_state(dt, n_sub, x.ndim)
    f = _held(system.f, u)
    for _ in range(n_sub):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def rk4_step_jacobian(system: System, x: np.ndarray, dt: float | np.ndarray,
                      n_sub: int, u: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(Phi(x), dPhi/dx(x)) for states ``x (..., n)``; the Jacobian has shape ``(..., n, n)``."""
    h = _per_state(dt, n_sub, x.ndim)
    hJ = _per_state(dt, n_sub, x.ndim + 1)
    eye = np.eye(x.shape[-1])
    Phi = eye
    f, jac = _held(system.f, u), _held(system.jacobian, u)
    for _ in range(n_sub):
        k1 = f(x)
        J1 = jac(x)
        x2 = x + 0.5 * h * k1
        k2 = f(x2)
        J2 = jac(x2) @ (eye + 0.5 * hJ * J1)
        x3 = x + 0.5 * h * k2
        k3 = f(x3)
        J3 = jac(x3) @ (eye + 0.5 * hJ * J2)
        x4 = x + h * k3
        k4 = f(x4)
        J4 = jac(x4) @ (eye + hJ * J3)
        x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        Phi = (eye + (hJ / 6.0) * (J1 + 2 * J2 + 2 * J3 + J4)) @ Phi
    return x, Phi
