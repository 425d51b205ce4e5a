"""Metrics of one run: the paper's losses and the test error on fresh trajectories."""

from __future__ import annotations

import time

import numpy as np

from bench.data.datasets import Dataset
from bench.stages import stage
from methods.base import Observer
from systems.base import state_error


def state_mse(x_hat: np.ndarray, x: np.ndarray, angle_states: tuple[int, ...] = ()) -> float:
    """Mean over samples of ||x_hat - x||^2 (summed over the state components, eq. 10), the
    angles' differences wrapped."""
    return _mse(state_error(x_hat, x, angle_states))


def _mse(err: np.ndarray) -> float:
    """Mean over samples of the squared norm of the errors ``err (..., n)``."""
    return float(np.mean(np.sum(err ** 2, axis=-1)))


def smape(err: np.ndarray, x_hat: np.ndarray, x: np.ndarray) -> float:
    """HyperKKL's symmetric mean absolute percentage error, in percent: the mean over samples of
    200 ||x - x_hat|| / (||x|| + ||x_hat||) (0 where both are 0), ``err = x_hat - x`` (angles
    wrapped). Bounded by 200 (an overflowing estimate counts 200); scale-free, so systems of
    different sizes can be set side by side."""
    with np.errstate(all="ignore"):
        num = 200.0 * np.linalg.norm(err, axis=-1)
        den = np.linalg.norm(x, axis=-1) + np.linalg.norm(x_hat, axis=-1)
        ratio = np.divide(num, den, out=np.zeros_like(num), where=den > 0)
    return float(np.mean(np.where(np.isfinite(ratio), ratio, 200.0)))


def smape_component(x_hat: np.ndarray, x: np.ndarray) -> float:
    """HyperKKL's other SMAPE (``evaluate_method`` of their pipeline), in percent: the mean over
    samples *and state components* of 200 |x - x_hat| / (|x| + |x_hat| + 1e-8), as they write it.
    A component near zero (Rossler's x3) counts near 200 wherever the estimate is not exact, so
    this reads far above :func:`smape` on the same estimate. Bounded by 200 as :func:`smape`."""
    with np.errstate(all="ignore"):
        ratio = 200.0 * np.abs(x - x_hat) / (np.abs(x) + np.abs(x_hat) + 1e-8)
    return float(np.mean(np.where(np.isfinite(ratio), ratio, 200.0)))


DIVERGED_RANGE = 20.0  # an estimate this many training spreads from the training mean has diverged


def divergence(x_hat: np.ndarray, data: Dataset) -> str:
    """Why an estimate ``x_hat`` (the scored samples) diverged, or "": one rule for every
    observer, learned or model-based, from the estimate and the training data alone (never the
    test truth): some estimate lies more than DIVERGED_RANGE times the training states' rms
    spread from their mean (angles by wrapped differences)."""
    radius = float(np.sqrt(np.sum(np.var(data.x_train, axis=0))))
    if not np.all(np.isfinite(x_hat)):
        return "non-finite estimates"
    dist = np.linalg.norm(state_error(x_hat, np.broadcast_to(data.x_mean, x_hat.shape), data.angle_states), axis=-1)
    far = float(np.max(dist)) if dist.size else 0.0
    if far > DIVERGED_RANGE * radius:
        return f"estimate {far:.3g} from the training mean (> {DIVERGED_RANGE:g} x the training spread {radius:.3g})"
    return ""


# y (b, T), x (b, T, n), k_burn, t, u (b, T, m) or None
Validation = tuple[np.ndarray, np.ndarray, int, np.ndarray, "np.ndarray | None"]
Call = tuple[np.ndarray, np.ndarray, "np.ndarray | None"]  # t, y, u


def estimate_calls(data: Dataset, validation: Validation | None) -> list[Call]:
    """The ``(t, y, u)`` of the estimates :func:`evaluate` asks for: the test trajectories, with
    the validation trajectories in the same call where they share the test's grid (the simulated
    systems), else in a call of their own (a recorded system's)."""
    t, y, u = data.t_test, data.y_test, data.u_test
    if validation is None:
        return [(t, y, u)]
    if np.array_equal(validation[3], t):
        u_val = validation[4]
        both = None if u is None and u_val is None else np.concatenate(
            [np.zeros_like(u_val) if u is None else u, np.zeros_like(u) if u_val is None else u_val])
        return [(t, np.concatenate([data.y_test, validation[0]]), both)]
    return [(t, y, u), (validation[3], validation[0], validation[4])]


def estimate(observer: Observer, t: np.ndarray, y: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
    """``observer.estimate``, given the inputs only where there are some (an observer of the
    autonomous systems need not take them)."""
    return observer.estimate(t, y) if u is None else observer.estimate(t, y, u)


def evaluate(observer: Observer, data: Dataset, generalized: bool = True,
             validation: Validation | None = None) -> dict[str, float | None]:
    with stage("evaluation"):
        return _evaluate(observer, data, generalized, validation)


def _evaluate(observer: Observer, data: Dataset, generalized: bool,
              validation: Validation | None) -> dict[str, float | None]:
    """Run the observer on the test trajectories (started at z = 0 / its initial guess) and
    score after the burn-in: ``test_mse``, ``test_rmse = sqrt(test_mse)`` and, for scale, the
    RMSE of the trivial predictor x_hat = the training trajectory's mean (``trivial_rmse``), ``test_smape``
    (:func:`smape`, on the same samples), and
    ``estimate_seconds_per_step``, the estimate's wall time per time step of one trajectory
    (the whole observer online: filter plus network, or predict plus update), and ``gen_mse``,
    the same loss from noiseless outputs: the generalized loss R_S of Theorem 1
    (``generalized=False`` skips it: the model-based filters are not what the theorem bounds).
    ``validation`` (trajectories of the test's length) is estimated in the same call, for the
    methods without validation samples: its loss is ``val_mse``. Angle states (a recorded
    pendulum's) are scored by wrapped differences."""
    angles = data.angle_states
    (t, y, u), *rest = estimate_calls(data, validation)
    same_grid = validation is not None and not rest
    start = time.perf_counter()
    x_all = estimate(observer, t, y, u)
    per_step = (time.perf_counter() - start) / (y.shape[0] * y.shape[1])  # filter + map, or predict + update
    if observer.ahead_seconds_per_step is not None:  # computed in lockstep with other runs'
        per_step = observer.ahead_seconds_per_step
    x_hat = x_all[:len(data.y_test)]
    k, k1 = data.k_burn, data.k_end
    # The divergence rule, on the scored window: the training spread it compares with is that of
    # the states after the burn-in, and a transient from the initial state is not a divergence.
    diverged = divergence(x_hat[:, k:k1], data)
    if not np.all(np.isfinite(x_all[:, k:k1])):  # a failed row (that says why), never a number
        raise FloatingPointError("estimate: non-finite state estimates")
    x_test = data.x_test[:, k:k1]
    err = state_error(x_hat[:, k:k1], x_test, angles)
    err_trivial = state_error(np.broadcast_to(data.x_mean, x_test.shape), x_test, angles)
    test_mse, trivial = _mse(err), _mse(err_trivial)
    gen_mse = None
    if generalized:
        x_clean = estimate(observer, t, data.y_test_clean, data.u_test) if data.test_noise > 0 else x_hat
        gen_mse = state_mse(x_clean[:, k:k1], x_test, angles)
    per_state = np.sqrt(np.mean(err ** 2, axis=(0, 1)))
    trivial_state = np.sqrt(np.mean(err_trivial ** 2, axis=(0, 1)))
    out = {"test_mse": test_mse, "test_rmse": float(np.sqrt(test_mse)),
           "test_smape": smape(err, x_hat[:, k:k1], x_test),
           "test_smape_component": smape_component(x_hat[:, :k1], data.x_test[:, :k1]),
           "estimate_seconds_per_step": per_step,
           **{f"rmse_{name}": float(v) for name, v in zip(data.state_names, per_state)},
           "trivial_rmse": float(np.sqrt(trivial)),
           **{f"trivial_rmse_{name}": float(v) for name, v in zip(data.state_names, trivial_state)},
           "gen_mse": gen_mse}
    out["diverged"], out["divergence"] = bool(diverged), diverged  # the row says whether; metrics.json why
    if observer.health_note():
        out["note"] = observer.health_note()
    out["trajectory_mse"] = np.mean(np.sum(err ** 2, axis=-1), axis=1)  # per test trajectory (not a column)
    if validation is not None:
        y_val, x_val, kv, t_val, u_val = validation
        x_v = x_all[len(data.y_test):] if same_grid else estimate(observer, t_val, y_val, u_val)
        out["val_mse"] = state_mse(x_v[:, kv:], x_val[:, kv:], angles)
    return out
