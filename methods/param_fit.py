"""A recorded system's physical parameters identified on its training recordings alone
(``method.params=identified`` of the model-based filters), so that no test recording shapes the
model a filter is given.

The fit minimizes the simulation error of the filter's own discrete model (n_sub RK4 steps
over each recorded time step, :mod:`methods.model_step`) over short windows: from the recorded
state at a window's start, :data:`HORIZON` steps, residuals x_k - x_hat_k with the angles
wrapped and each state divided by its spread so that angles and rates weigh alike, over windows
on the training side of the validation split (no held instant in a window). (One-step errors
leave the parameters unidentified: over one sample the recorded noise dwarfs what a parameter
changes.) The unknowns are log(p_i / p_i^published) of the system's uncertain
parameters (:meth:`systems.base.System.uncertain_params`; gravity stays), bounded to a factor
of e^2 either way, solved by ``scipy.optimize.least_squares`` (trust-region reflective) from
the published values. At most :data:`MAX_WINDOWS` windows, evenly spaced, enter the fit.
"""

from __future__ import annotations

import hashlib

import numpy as np

from bench.data.datasets import Trajectories
from methods.model_step import rk4_step
from systems.base import System

HORIZON = 60  # instants each window is simulated over (of 5, 20, 60: the filters' lowest validation loss on the double pendulum)
MAX_WINDOWS = 500
PRIOR = 0.01  # a parameter e times its published value costs this share of the published model's error
LOG_BOUND = 2.0  # each parameter within e^-2 .. e^2 of its published value
_FITTED: dict[str, dict[str, float]] = {}  # per process: a sweep's filters share the recordings


def training_windows(trajectories: Trajectories, horizon: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Windows of ``horizon + 1`` consecutive instants of the training trajectories, none held
    out, starting every ``horizon`` instants: their first states ``(W, n)``, the states that
    follow ``(W, horizon, n)`` and the steps between them ``(W, horizon)``."""
    starts, follow, steps = [], [], []
    for t, x, held in zip(trajectories.t, trajectories.x, trajectories.held):
        for k in range(0, len(t) - horizon, horizon):
            if not held[k:k + horizon + 1].any():
                starts.append(x[k])
                follow.append(x[k + 1:k + horizon + 1])
                steps.append(np.diff(t[k:k + horizon + 1]))
    if not starts:
        raise ValueError(f"method.params=identified: no window of {horizon + 1} training instants off the validation "
                         "split")
    x0, x1, dt = np.stack(starts), np.stack(follow), np.stack(steps)
    if len(x0) > MAX_WINDOWS:
        idx = np.linspace(0, len(x0) - 1, MAX_WINDOWS).round().astype(int)
        x0, x1, dt = x0[idx], x1[idx], dt[idx]
    return x0, x1, dt


def simulation_residuals(system: System, x0: np.ndarray, x1: np.ndarray, dt: np.ndarray, n_sub: int,
                         scale: np.ndarray) -> np.ndarray:
    """The scaled errors of ``system``'s model run from each window's first state over its
    steps, against the recorded states, flat (a state that is not finite counts 1e6)."""
    x, out = x0, []
    with np.errstate(all="ignore"):
        for j in range(dt.shape[1]):
            x = rk4_step(system, x, dt[:, j], n_sub)
            out.append(system.state_error(x, x1[:, j]) / scale)
    r = np.stack(out, axis=1)
    return np.where(np.isfinite(r), r, 1e6).reshape(-1)


def identify_params(system: System, trajectories: Trajectories, n_sub: int) -> dict[str, float]:
    """The uncertain parameters of ``system`` fitted on ``trajectories`` (the module docstring);
    returns every model parameter, the known ones as published. Memoized per process."""
    from scipy.optimize import least_squares

    x0, x1, dt = training_windows(trajectories, HORIZON)
    digest = hashlib.sha256(repr((system, n_sub)).encode())
    for a in (x0, x1, dt):
        digest.update(np.ascontiguousarray(a, dtype=float).tobytes())
    key = digest.hexdigest()
    if key in _FITTED:
        return dict(_FITTED[key])
    names = [n for n in system.uncertain_params() if getattr(system, n) != 0.0]
    published = np.array([float(getattr(system, n)) for n in names])
    scale = np.std(x1.reshape(-1, x1.shape[-1]), axis=0)
    scale = np.where(scale > 0, scale, 1.0)

    def data_residuals(theta: np.ndarray) -> np.ndarray:
        model = system.with_params(**dict(zip(names, (published * np.exp(theta)).tolist())))
        return simulation_residuals(model, x0, x1, dt, n_sub, scale)

    weight = np.sqrt(PRIOR * float(np.sum(data_residuals(np.zeros(len(names))) ** 2)))

    def residuals(theta: np.ndarray) -> np.ndarray:
        return np.concatenate([data_residuals(theta), weight * theta])

    fit = least_squares(residuals, np.zeros(len(names)), bounds=(-LOG_BOUND, LOG_BOUND), method="trf",
                        x_scale=1.0, max_nfev=200 * max(1, len(names)))
    params = {**system.params(), **dict(zip(names, (published * np.exp(fit.x)).tolist()))}
    _FITTED[key] = params
    return dict(params)
