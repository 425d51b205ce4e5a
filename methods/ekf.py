"""``ekf``: the extended Kalman filter (filterpy) with the true model.

Per sample k: update with y_k (H = dh/dx), then predict to k + 1 with the RK4 model Phi and its
exact Jacobian F = dPhi/dx at the posterior: x <- Phi(x), P <- F P F^T + Q. filterpy's own
``predict`` is linear (x = F x), so ``predict_x`` is replaced by the nonlinear propagation and F
is set at every step. x stays a 1-D array throughout.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from bench.records import ConfigError
from methods.base import BuildContext
from methods.kalman_base import FilterParams, KalmanConfig, KalmanObserver
from methods.model_step import rk4_step_jacobian
from systems.base import System


class _NonlinearEKF(ExtendedKalmanFilter):
    next_x: np.ndarray

    def predict_x(self, u: object = 0) -> None:
        self.x = self.next_x


@dataclass(frozen=True, kw_only=True)
class EKFConfig(KalmanConfig):
    """``method=ekf``: q from the tuning table (conf/tuning/kalman.yaml), else 1e-3."""

    name: ClassVar[str] = "ekf"

    def check_system(self, system: System, key: str) -> None:
        super().check_system(system, key)
        if not system.has_jacobian():
            raise ConfigError(f"method: ekf needs the Jacobian of f, and system {system.name} defines no "
                              "jacobian (add one, or use method=ukf)")

    def build(self, ctx: BuildContext) -> EKFObserver:
        return EKFObserver(**self.kalman_kwargs(ctx))


class EKFObserver(KalmanObserver):
    name = "ekf"

    def new_filter(self) -> _NonlinearEKF:
        n = self.system.n
        p = self.system.n_y
        ekf = _NonlinearEKF(dim_x=n, dim_z=p)
        ekf.x = self.x0.copy()
        ekf.P = self.P0.copy()
        ekf.Q = self.q * np.eye(n)
        ekf.R = self.R * np.eye(p)
        return ekf

    def update_args(self) -> tuple:
        return (self.h_jacobian, self.hx)

    def run_batched(self, y: np.ndarray, steps: np.ndarray | None = None,
                    params: FilterParams | None = None, u: np.ndarray | None = None) -> np.ndarray:
        """filterpy's ExtendedKalmanFilter.update and predict for a batch of filters: x (B, n),
        P (B, n, n), measurements y (B, T) (or (B, T, p)), the model's steps dt or ``steps``;
        each filter's own x0, P0, q and R in ``params`` (default: this observer's); the inputs
        ``u (B, T, m)`` (None: none) held over each step."""
        B, T = y.shape[:2]
        n, p = self.system.n, self.system.n_y
        Y = y.reshape(B, T, p)
        eye = np.eye(n)
        x, P, q, r = self.filter_params(B) if params is None else params
        Q, R = q[:, None, None] * eye, r[:, None, None]  # (B, n, n), (B, 1, 1)
        x, P = x.copy(), P.copy()
        out = np.empty((B, T, n))
        traces = np.empty((T, B))
        for k in range(T):
            H = self.model.h_jacobian(x).reshape(B, p, n)
            PHT = P @ H.transpose(0, 2, 1)  # (B, n, p)
            S = H @ PHT + R * np.eye(p)
            K = PHT * (1.0 / S) if p == 1 else PHT @ np.linalg.inv(S)  # 1 x 1: its inverse is 1 / S
            innovation = Y[:, k] - self.model.h(x).reshape(B, p)
            x = x + (K[..., 0] * innovation if p == 1 else (K @ innovation[..., None])[..., 0])
            I_KH = eye - K @ H
            P = I_KH @ P @ I_KH.transpose(0, 2, 1) + (K * R) @ K.transpose(0, 2, 1)
            P = 0.5 * (P + P.transpose(0, 2, 1))
            out[:, k] = x
            traces[k] = np.einsum("bii->b", P)
            if k < T - 1:
                x, F = rk4_step_jacobian(self.model, x, self.step_of(steps, k), self.n_sub, self.input_at(u, k))
                P = F @ P @ F.transpose(0, 2, 1) + Q
        self.set_traces(traces)
        return out

    def predict_all(self, filters: list[_NonlinearEKF], dt: float | np.ndarray, u: np.ndarray | None = None) -> None:
        x = np.stack([f.x for f in filters])
        x_next, F = rk4_step_jacobian(self.model, x, dt, self.n_sub, u)
        for f, xn, Fi in zip(filters, x_next, F):
            f.next_x, f.F = xn, Fi
            f.predict()
