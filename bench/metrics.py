"""Metrics of one run: the paper's losses and the test error on fresh trajectories."""

from __future__ import annotations

import time

import numpy as np

from bench.data import Dataset
from bench.stages import stage
from methods.base import Observer


def state_mse(x_hat: np.ndarray, x: np.ndarray) -> float:
    """Mean over samples of ||x_hat - x||^2 (summed over the state components, eq. 10)."""
    return float(np.mean(np.sum((x_hat - x) ** 2, axis=-1)))


Validation = tuple[np.ndarray, np.ndarray, int]  # y (b, T), x (b, T, n), k_burn


def evaluate(observer: Observer, data: Dataset, generalized: bool = True,
             validation: Validation | None = None) -> dict[str, float | None]:
    with stage("evaluation"):
        return _evaluate(observer, data, generalized, validation)


def _evaluate(observer: Observer, data: Dataset, generalized: bool,
              validation: Validation | None) -> dict[str, float | None]:
    """Run the observer on the test trajectories (started at z = 0 / its initial guess) and
    score after the burn-in: ``test_mse``, ``test_rmse = sqrt(test_mse)`` and, for scale, the
    RMSE of the trivial predictor x_hat = the training trajectory's mean (``trivial_rmse``), and
    ``estimate_seconds_per_step``, the estimate's wall time per time step of one trajectory
    (the whole observer online: filter plus network, or predict plus update), and ``gen_mse``,
    the same loss from noiseless outputs: the generalized loss R_S of Theorem 1
    (``generalized=False`` skips it: the model-based filters are not what the theorem bounds).
    ``validation`` (trajectories of the test's length) is estimated in the same call, for the
    methods without validation samples: its loss is ``val_mse``."""
    y = data.y_test if validation is None else np.concatenate([data.y_test, validation[0]])
    start = time.perf_counter()
    x_all = observer.estimate(data.t_test, y)
    per_step = (time.perf_counter() - start) / y.size  # filter + map, or predict + update
    x_hat = x_all[:len(data.y_test)]
    k = data.k_burn
    if not np.all(np.isfinite(x_hat[:, k:])):
        raise FloatingPointError("estimate: non-finite state estimates on the test trajectories")
    test_mse = state_mse(x_hat[:, k:], data.x_test[:, k:])
    trivial = state_mse(np.broadcast_to(data.x_mean, data.x_test[:, k:].shape), data.x_test[:, k:])
    gen_mse = None
    if generalized:
        x_clean = observer.estimate(data.t_test, data.y_test_clean) if data.test_noise > 0 else x_hat
        gen_mse = state_mse(x_clean[:, k:], data.x_test[:, k:])
    per_state = np.sqrt(np.mean((x_hat[:, k:] - data.x_test[:, k:]) ** 2, axis=(0, 1)))
    out = {"test_mse": test_mse, "test_rmse": float(np.sqrt(test_mse)), "estimate_seconds_per_step": per_step,
           **{f"rmse_{name}": float(v) for name, v in zip(data.state_names, per_state)},
           "trivial_rmse": float(np.sqrt(trivial)), "gen_mse": gen_mse}
    if validation is not None:
        _, x_val, kv = validation
        out["val_mse"] = state_mse(x_all[len(data.y_test):, kv:], x_val[:, kv:])
    return out
