"""Metrics of one run: the paper's losses and the test error on fresh trajectories."""

from __future__ import annotations

import numpy as np

from bench.data import Dataset
from methods.base import Observer


def state_mse(x_hat: np.ndarray, x: np.ndarray) -> float:
    """Mean over samples of ||x_hat - x||^2 (summed over the state components, eq. 10)."""
    return float(np.mean(np.sum((x_hat - x) ** 2, axis=-1)))


def evaluate(observer: Observer, data: Dataset, generalized: bool = True) -> dict[str, float | None]:
    """Run the observer on the test trajectories (started at z = 0 / its initial guess) and
    score after the burn-in: ``test_mse``, ``test_rmse = sqrt(test_mse)`` and, for scale, the
    RMSE of the trivial predictor x_hat = the training trajectory's mean (``trivial_rmse``), and
    ``gen_mse``, the same loss from noiseless outputs: the generalized loss R_S of Theorem 1
    (``generalized=False`` skips it: the model-based filters are not what the theorem bounds)."""
    x_hat = observer.estimate(data.t_test, data.y_test)
    k = data.k_burn
    if not np.all(np.isfinite(x_hat[:, k:])):
        raise FloatingPointError("estimate: non-finite state estimates on the test trajectories")
    test_mse = state_mse(x_hat[:, k:], data.x_test[:, k:])
    trivial = state_mse(np.broadcast_to(data.x_mean, data.x_test[:, k:].shape), data.x_test[:, k:])
    gen_mse = None
    if generalized:
        x_clean = observer.estimate(data.t_test, data.y_test_clean) if data.test_noise > 0 else x_hat
        gen_mse = state_mse(x_clean[:, k:], data.x_test[:, k:])
    return {"test_mse": test_mse, "test_rmse": float(np.sqrt(test_mse)),
            "trivial_rmse": float(np.sqrt(trivial)), "gen_mse": gen_mse}
