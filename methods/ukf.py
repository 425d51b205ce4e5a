"""``ukf``: filterpy's unscented Kalman filter with Merwe scaled sigma points and the RK4 model.

The sigma points (of all trajectories' filters at once) are propagated by the same RK4 map as
the EKF's, vectorized; P is symmetrized after every step and, if its Cholesky factor fails,
nudged by a small diagonal. Sigma-point spread: alpha = ``method.alpha`` (default 0.5), beta = 2,
kappa = 3 - n.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

from bench.data.kkl import KKLFilter
from bench.records import setting
from methods.base import BuildContext
from methods.kalman_base import FilterParams, KalmanConfig, KalmanObserver
from methods.model_step import rk4_step
from systems.base import System


class _PrecomputedUKF(UnscentedKalmanFilter):
    """predict() uses sigma points propagated outside (``next_sigmas_f``)."""

    next_sigmas_f: np.ndarray

    def compute_process_sigmas(self, dt, fx=None, **fx_args):  # noqa: ANN001, ANN201
        self.sigmas_f = self.next_sigmas_f


@dataclass(frozen=True, kw_only=True)
class UKFConfig(KalmanConfig):
    """``method=ukf``: q from the tuning table (conf/tuning/kalman.yaml), else 1e-4."""

    name: ClassVar[str] = "ukf"
    fallback_q: ClassVar[float] = 1e-4
    alpha: float = setting(0.5, gt=0, le=1, doc="sigma-point spread")

    def build(self, ctx: BuildContext) -> UKFObserver:
        return UKFObserver(**self.kalman_kwargs(ctx), alpha=self.alpha)


class UKFObserver(KalmanObserver):
    name = "ukf"

    def __init__(self, system: System, kkl: KKLFilter, seed: int, sigma: float, *,
                 alpha: float, **kwargs: object) -> None:
        super().__init__(system, kkl, seed, sigma, **kwargs)  # type: ignore[arg-type]
        self.alpha = float(alpha)

    def new_filter(self) -> _PrecomputedUKF:
        n = self.system.n
        points = MerweScaledSigmaPoints(n, alpha=self.alpha, beta=2.0, kappa=3.0 - n)
        p = self.system.n_y
        ukf = _PrecomputedUKF(dim_x=n, dim_z=p, dt=self.dt, points=points,
                              fx=lambda x, dt: x, hx=lambda x: np.atleast_1d(self.model.h(x)))
        ukf.x = self.x0.copy()
        ukf.P = self.P0.copy()
        ukf.Q = self.q * np.eye(n)
        ukf.R = self.R * np.eye(p)
        # The first update needs sigma points at the prior (filterpy: predict before update).
        ukf.next_sigmas_f = points.sigma_points(ukf.x, ukf.P)
        ukf.predict()
        ukf.P = self.P0.copy()
        return ukf

    def run_batched(self, y: np.ndarray, steps: np.ndarray | None = None,
                    params: FilterParams | None = None, u: np.ndarray | None = None) -> np.ndarray:
        """filterpy's UnscentedKalmanFilter (Merwe points, its weights) for a batch of filters:
        x (B, n), P (B, n, n), sigma points (B, 2n + 1, n), measurements y (B, T) (or
        (B, T, p)), the model's steps dt or ``steps``; each filter's own x0, P0, q and R in
        ``params`` (default: this observer's); the inputs ``u (B, T, m)`` (None: none) held
        over each step."""
        B, T = y.shape[:2]
        n, p = self.system.n, self.system.n_y
        points = MerweScaledSigmaPoints(n, alpha=self.alpha, beta=2.0, kappa=3.0 - n)
        Wm, Wc = points.Wm, points.Wc
        scale = points.alpha ** 2 * (n + points.kappa)  # lambda + n
        x, P, q, R = self.filter_params(B) if params is None else params
        Q = q[:, None, None] * np.eye(n)  # (B, n, n)
        # The first predict (filterpy's order: predict before update), from the prior's points;
        # then P is reset to P0 and the points stay those of the predicted (x, P).
        sigmas = self._sigma_points(x, P, scale)
        x, P_pred = self._unscented(sigmas, Wm, Wc, Q)
        sigmas = self._sigma_points(x, P_pred, scale)
        out = np.empty((B, T, n))
        traces = np.empty((T, B))
        for k in range(T):
            if p == 1:
                h = self.model.h(sigmas)  # (B, 2n + 1)
                zp = h @ Wm
                dz = h - zp[:, None]
                S = (dz * dz) @ Wc + R
                dx = sigmas - x[:, None]
                Pxz = np.einsum("i,bij,bi->bj", Wc, dx, dz)
                K = Pxz * (1.0 / S)[:, None]
                x = x + K * (y[:, k] - zp)[:, None]
                P = P - S[:, None, None] * K[:, :, None] * K[:, None, :]
            else:
                h = self.model.h(sigmas)  # (B, 2n + 1, p)
                zp = np.einsum("i,bip->bp", Wm, h)
                dz = h - zp[:, None]
                S = np.einsum("bip,i,biq->bpq", dz, Wc, dz) + R[:, None, None] * np.eye(p)
                Pxz = np.einsum("i,bij,bip->bjp", Wc, sigmas - x[:, None], dz)
                K = Pxz @ np.linalg.inv(S)
                x = x + (K @ (y[:, k] - zp)[..., None])[..., 0]
                P = P - K @ S @ K.transpose(0, 2, 1)
            P = 0.5 * (P + P.transpose(0, 2, 1))
            out[:, k] = x
            traces[k] = np.einsum("bii->b", P)
            if k < T - 1:
                u_k = None if u is None else u[:, k, None]  # (B, 1, m): every sigma point's
                propagated = rk4_step(self.model, self._sigma_points(x, P, scale), self.step_of(steps, k),
                                      self.n_sub, u_k)
                x, P = self._unscented(propagated, Wm, Wc, Q)
                sigmas = self._sigma_points(x, P, scale)  # filterpy's predict redraws the points
        self.set_traces(traces)
        return out

    @staticmethod
    def _unscented(sigmas: np.ndarray, Wm: np.ndarray, Wc: np.ndarray, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """filterpy's unscented_transform, batched: the weighted mean and covariance (+ Q)."""
        x = np.einsum("i,bij->bj", Wm, sigmas)
        d = sigmas - x[:, None]
        return x, np.einsum("bij,i,bik->bjk", d, Wc, d) + Q

    def lockstep_key(self) -> tuple:
        return (*super().lockstep_key(), self.alpha)

    def _sigma_points(self, x: np.ndarray, P: np.ndarray, scale: float) -> np.ndarray:
        """Merwe's points x, x + U_k, x - U_k with U the upper Cholesky factor of scale * P;
        a P that lost positive definiteness is nudged as in the filterpy path."""
        n = x.shape[-1]
        try:
            L = np.linalg.cholesky(scale * P)
        except np.linalg.LinAlgError:
            jitter = 1e-9 * np.eye(n)
            L = np.empty_like(P)
            for b in range(len(P)):
                for attempt in range(7):
                    try:
                        L[b] = np.linalg.cholesky(scale * P[b])
                        break
                    except np.linalg.LinAlgError:
                        P[b] = 0.5 * (P[b] + P[b].T) + jitter * 10.0**attempt * max(np.trace(P[b]), 1.0)
                else:
                    raise np.linalg.LinAlgError("ukf: covariance lost positive definiteness") from None
        U = L.transpose(0, 2, 1)  # rows of U are the columns of L
        return np.concatenate([x[:, None], x[:, None] + U, x[:, None] - U], axis=1)

    def predict_all(self, filters: list[_PrecomputedUKF], dt: float | np.ndarray, u: np.ndarray | None = None) -> None:
        n = self.system.n
        jitter = 1e-9 * np.eye(n)
        sigmas = []
        for f in filters:
            for attempt in range(7):
                try:
                    sigmas.append(f.points_fn.sigma_points(f.x, f.P))
                    break
                except np.linalg.LinAlgError:
                    f.P = 0.5 * (f.P + f.P.T) + jitter * 10.0**attempt * max(np.trace(f.P), 1.0)
            else:
                raise np.linalg.LinAlgError("ukf: covariance lost positive definiteness")
        propagated = rk4_step(self.model, np.stack(sigmas), dt, self.n_sub, None if u is None else u[:, None])
        for f, s in zip(filters, propagated):
            f.next_sigmas_f = s
            f.predict()
