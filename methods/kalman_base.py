"""What the EKF and the UKF share: the model, the noise settings and the initial guess.

Settings (``method.*``): ``q`` (process noise Q = q I per step; the true model has none, a
little keeps the filter from over-trusting its linearization), ``p0`` (P0 = p0 diag(var x) of the
training trajectory), ``r_floor`` (R = max(sigma^2, r_floor)), ``noise_from`` (which sigma the
filter is told: ``test``, the test environment's, with q tuned for it, the suite's reference
lines as the paper's figures draw them; or ``train``, the training data's, with q tuned for that,
told no more than the learned observers are), ``n_sub`` (RK4 sub-steps per dt) and ``model``
(model parameters the filter uses instead of the true ones, e.g. ``{rho: 20}``, to test a wrong
model). Either way a filter knows the model's equations, and a system's input enters its model
(held at its sample over each step, :mod:`methods.model_step`). The initial guess is the attractor's
mean (the training trajectory's, after burn-in).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np
import yaml

from bench.data.datasets import Dataset, stream
from bench.data.kkl import KKLFilter, recorded_steps
from bench.records import ConfigError, at_least, nonneg, positive, setting
from bench.store.paths import conf_dir
from methods.base import FitReport, MethodConfig, Observer
from systems.base import System


@dataclass(frozen=True, kw_only=True)
class KalmanConfig(MethodConfig):
    """The keys the EKF and the UKF share (see the module docstring)."""

    lockstep: ClassVar[bool] = True
    validates_on_trajectory: ClassVar[bool] = True

    q: float | None = nonneg(None, "process noise Q = q I per step (null: the tuned table's, "
                             "conf/tuning/kalman.yaml, else fallback_q)")
    p0: float = positive(1.0, "P0 = p0 diag(var x) of the training trajectory")
    r_floor: float = positive(1e-6, "R = max(sigma^2, r_floor), sigma the noise level noise_from names")
    noise_from: Literal["test", "train"] = setting(
        "test", doc="the noise level the filter is told (R, and the tuned q): the test environment's, or the "
        "training data's (as the learned observers)")
    n_sub: int = at_least(1, 1, "RK4 sub-steps per dt")
    model: dict[str, float] = setting({}, doc="model parameters the filter uses instead of the true ones")
    model_error: float = setting(0.0, ge=0.0, lt=1.0, doc="a wrong model: each uncertain model parameter p_i "
                                 "scaled by (1 + model_error s_i), signs s_i = +-1 drawn from the seed (0: the model "
                                 "as given)")
    params: Literal["published", "identified"] = setting(
        "published", doc="recorded systems: the model's published parameters, or parameters identified on the "
        "training recordings alone (methods/param_fit.py)")

    @property
    def learns_from_trajectories(self) -> bool:
        return self.params == "identified"  # parameters fitted on every state of the training recordings

    def check_system(self, system: System, key: str) -> None:
        allowed = system.param_names()
        for name in self.model:
            if name not in allowed:
                raise ConfigError(f"{key}.model.{name}: not a model parameter of {system.name}; "
                                  f"allowed: {', '.join(allowed) or 'none'}")
        if self.model_error > 0 and not system.uncertain_params():
            raise ConfigError(f"{key}.model_error: {system.name} has no uncertain model parameter to scale; "
                              f"use {key}.model_error=0")
        if self.params == "identified" and self.model:
            raise ConfigError(f"{key}.model: the model's parameters are identified ({key}.params=identified); "
                              f"set {key}.params=published to give them")
        if self.params == "identified" and not system.recorded:
            raise ConfigError(f"{key}.params: identified applies to recorded systems (e.g. system=double_pendulum); "
                              f"{system.name} is simulated: its model is the simulator's")

    fallback_q: ClassVar[float] = 1e-3  # a system the tuning table does not list

    def for_run(self, system: System, test_noise: float, noise: float = 0.0) -> KalmanConfig:
        if self.q is not None:
            return self
        q = tuned_q(system.name, self.name, test_noise if self.noise_from == "test" else noise)
        return dataclasses.replace(self, q=self.fallback_q if q is None else q)

    def kalman_kwargs(self, ctx: Any) -> dict[str, Any]:
        told = ctx.test_noise if self.noise_from == "test" else ctx.noise
        return dict(system=ctx.system, kkl=ctx.kkl, seed=ctx.seed, sigma=told, q=self.q,
                    p0=self.p0, r_floor=self.r_floor, n_sub=self.n_sub, model=self.model,
                    model_error=self.model_error, identified=self.params == "identified")


STREAM_MODEL_ERROR = 14  # the signs of a wrong model's parameter errors (bench.data.datasets.stream)


def wrong_model(system: System, model: dict[str, float], error: float, seed: int) -> dict[str, float]:
    """The parameters ``method.model`` sets with each uncertain one scaled by (1 + error s_i),
    s_i = +-1 from the seed's own stream, one sign per parameter in
    :meth:`~systems.base.System.uncertain_params` order; ``error = 0`` returns ``model`` itself."""
    if error == 0:
        return dict(model)
    names = system.uncertain_params()
    signs = stream(seed, STREAM_MODEL_ERROR).choice([-1.0, 1.0], size=len(names))
    base = {**system.params(), **model}
    return {**model, **{n: float(base[n]) * (1.0 + error * s) for n, s in zip(names, signs)}}


TUNING_FILE = conf_dir() / "tuning" / "kalman.yaml"


@functools.lru_cache(maxsize=4)
def tuning_table(path: Path = TUNING_FILE) -> dict[str, dict[str, dict[float, float]]]:
    """``{system: {method: {test sigma: q}}}`` as ``python -m bench.tune_kalman`` wrote it
    (empty if there is no file)."""
    if not path.exists():
        return {}
    raw = yaml.safe_load(path.read_text()) or {}
    return {s: {m: {float(k): float(v) for k, v in qs.items()} for m, qs in ms.items()}
            for s, ms in raw.get("q", {}).items()}


def tuned_q(system: str, method: str, sigma: float) -> float | None:
    """The tuned q of the test sigma nearest to ``sigma`` (in log sigma; sigma = 0 takes the
    smallest tabulated), or None if the table has no entry for this system and method."""
    entries = tuning_table(TUNING_FILE).get(system, {}).get(method)
    if not entries:
        return None
    sigmas = np.array(sorted(entries))
    if sigma <= 0:
        return entries[float(sigmas[0])]
    nearest = sigmas[np.argmin(np.abs(np.log(sigmas) - np.log(sigma)))]
    return entries[float(nearest)]


# Each filter's initial state (B, n), covariance (B, n, n), q (B,) and R (B,).
FilterParams = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]

# Estimates computed ahead, in lockstep with other runs' (:func:`estimate_together`), by their
# inputs (:meth:`KalmanObserver.input_key`): the estimate, its max_trace, seconds per step.
_AHEAD: dict[str, tuple[np.ndarray, float, float]] = {}


DIVERGED_TRACE = 1e6  # a covariance whose trace grew this many times P0's: noted in metrics.json


class KalmanObserver(Observer):
    def __init__(self, system: System, kkl: KKLFilter, seed: int, sigma: float, *,
                 q: float, p0: float, r_floor: float, n_sub: int,
                 model: dict[str, float] | None = None, model_error: float = 0.0, identified: bool = False) -> None:
        super().__init__(system, kkl, seed)
        self.model_error, self.identified = float(model_error), bool(identified)
        model = wrong_model(system, model or {}, self.model_error, seed)
        self.model = system.with_params(**model) if model else system
        self.q, self.p0, self.n_sub = float(q), float(p0), int(n_sub)
        self.R = max(float(sigma) ** 2, float(r_floor))  # sigma: the noise level the filter is told
        self.dt = kkl.dt
        self.x0: np.ndarray | None = None
        self.P0: np.ndarray | None = None
        self.max_trace = 0.0  # the largest trace(P) of the last estimate, over trajectories and steps
        self.trace_max = np.zeros(0)  # and per trajectory
        self.lengths: np.ndarray | None = None  # each filter's own steps in a padded lockstep

    def fit(self, data: Dataset) -> FitReport:
        """The initial guess and P0 come from the training trajectory; with ``method.params=
        identified`` the model's parameters are fitted to the training recordings
        (:mod:`methods.param_fit`), a wrong model's errors then applied to them."""
        self.x0 = np.asarray(data.x_mean, dtype=float)
        self.P0 = self.p0 * np.diag(np.var(data.x_train, axis=0))
        if self.identified:
            from methods.param_fit import identify_params

            start = time.perf_counter()
            assert data.trajectories is not None
            fitted = identify_params(self.system, data.trajectories, self.n_sub)
            self.model = self.system.with_params(**wrong_model(self.system, fitted, self.model_error, self.seed))
            return FitReport(fit_seconds=time.perf_counter() - start)
        return FitReport()

    def health_note(self) -> str:
        """"" or a note on the last :meth:`estimate`'s covariance: a trace that grew beyond
        DIVERGED_TRACE times P0's (or is not finite) says the filter's own error model is lost,
        even where its estimates stay in range (the divergence flag itself is the suite's one rule
        for every observer, :func:`bench.pipeline.metrics.divergence`)."""
        assert self.P0 is not None
        trace0 = float(np.trace(self.P0))
        if not self.max_trace <= DIVERGED_TRACE * trace0:
            return f"covariance trace {self.max_trace:.3g} (> {DIVERGED_TRACE:g} x P0's {trace0:.3g})"
        return ""

    def save(self, run_dir: Path) -> None:
        """The initial guess and covariance (what fit learned), for ``python -m bench.estimate``."""
        np.savez(run_dir / "kalman.npz", x0=self.x0, P0=self.P0)

    def load(self, run_dir: Path) -> None:
        with np.load(run_dir / "kalman.npz", allow_pickle=False) as f:
            self.x0, self.P0 = f["x0"], f["P0"]

    def h_jacobian(self, x: np.ndarray) -> np.ndarray:
        return self.model.h_jacobian(x).reshape(self.system.n_y, -1)

    def hx(self, x: np.ndarray) -> np.ndarray:
        return np.atleast_1d(self.model.h(x))

    def estimate(self, t: np.ndarray, y: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        """Every trajectory's filter at once, in numpy arrays with a leading batch axis
        (:meth:`run_batched`): filterpy's equations, without its per-filter Python (about 5x
        faster at 4 trajectories). :meth:`estimate_filterpy` is the reference it is tested
        against (equal to 1e-10)."""
        if self.x0 is None:
            raise RuntimeError(f"{self.name}: estimate() before fit()")
        ahead = _AHEAD.pop(self.input_key(t, y, u), None)
        if ahead is not None:  # computed in lockstep with other runs' (estimate_together)
            x_hat, self.max_trace, self.ahead_seconds_per_step = ahead
            return x_hat
        self.ahead_seconds_per_step = None
        y = self._outputs(y)
        return self.run_batched(y, self._steps(t, y.shape[0], y.shape[1]), u=self._inputs(u, y))

    def filter_params(self, batch: int) -> FilterParams:
        """This observer's x0, P0, q and R for ``batch`` filters (new arrays)."""
        assert self.x0 is not None and self.P0 is not None
        return (np.repeat(self.x0[None], batch, axis=0), np.repeat(self.P0[None], batch, axis=0),
                np.full(batch, self.q), np.full(batch, self.R))

    def set_traces(self, traces: np.ndarray) -> None:
        """Keep the largest trace(P) of an estimate (``traces (T, B)``), overall and per filter
        (over each filter's own steps when a lockstep padded the shorter ones: ``lengths``)."""
        if self.lengths is not None:  # a trace is >= 0: the padding's steps count as 0
            traces = np.where(np.arange(len(traces))[:, None] < self.lengths[None], traces, 0.0)
        finite = np.all(np.isfinite(traces), axis=0)
        self.trace_max = np.where(finite, np.max(traces, axis=0), np.inf)
        self.max_trace = float(np.max(self.trace_max)) if len(self.trace_max) else 0.0

    @classmethod
    def estimate_together(cls, calls: list[tuple]) -> list[np.ndarray]:
        return estimate_together(calls)

    def lockstep_key(self) -> tuple:
        """What filters must share to run in one lockstep (:func:`estimate_together`): the
        method, the model and its parameters, the integration; not x0, P0, q or R."""
        return (type(self).__name__, type(self.model).__name__, repr(sorted(self.model.params().items())),
                repr(sorted(self.model.option_values().items())), self.n_sub, self.dt)

    def input_key(self, t: np.ndarray | None, y: np.ndarray, u: np.ndarray | None = None) -> str:
        """An estimate's inputs, as a key: the observer's settings and what it estimates from."""
        digest = hashlib.sha256(repr((self.lockstep_key(), self.q, self.R, u is None)).encode())
        for a in (self.x0, self.P0, y, t, u):
            a = np.zeros(0) if a is None else np.ascontiguousarray(a, dtype=float)
            digest.update(repr(a.shape).encode())
            digest.update(a.tobytes())
        return digest.hexdigest()

    def _outputs(self, y: np.ndarray) -> np.ndarray:
        """y as ``(batch, T)`` (one output) or ``(batch, T, p)``."""
        y = np.asarray(y, dtype=float)
        return y[None] if y.ndim == (1 if self.system.n_y == 1 else 2) else y

    def _inputs(self, u: np.ndarray | None, y: np.ndarray) -> np.ndarray | None:
        """u as ``(batch, T, m)`` beside ``y (batch, T[, p])``, or None (no input)."""
        if u is None:
            return None
        u = np.asarray(u, dtype=float)
        u = u[None] if u.ndim == 2 else u
        if u.shape[:2] != y.shape[:2]:
            raise ValueError(f"{self.name}: inputs of shape {u.shape} for outputs of shape {y.shape}")
        return u

    @staticmethod
    def input_at(u: np.ndarray | None, k: int) -> np.ndarray | None:
        """The inputs held over step k, ``(B, m)`` (None: no input)."""
        return None if u is None else u[:, k]

    def _steps(self, t: np.ndarray | None, batch: int, T: int) -> np.ndarray | None:
        """Each trajectory's steps ``(batch, T - 1)`` on recorded time stamps; ``None`` on the
        grid of step dt (the model's step is then the float dt, as before)."""
        return recorded_steps(t, self.dt, batch, T)

    def step_of(self, steps: np.ndarray | None, k: int) -> float | np.ndarray:
        """The model's step from sample k to k + 1: dt, or each trajectory's own."""
        return self.dt if steps is None else steps[:, k]

    def run_batched(self, y: np.ndarray, steps: np.ndarray | None = None, params: FilterParams | None = None,
                    u: np.ndarray | None = None) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def estimate_filterpy(self, t: np.ndarray, y: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        """One filterpy filter per trajectory, advanced in lockstep so that the model is
        evaluated once per step for all of them (the same arithmetic as one at a time)."""
        if self.x0 is None:
            raise RuntimeError(f"{self.name}: estimate() before fit()")
        y = self._outputs(y)
        u = self._inputs(u, y)
        steps = self._steps(t, y.shape[0], y.shape[1])
        filters = [self.new_filter() for _ in range(y.shape[0])]
        out = np.empty((*y.shape[:2], self.system.n))
        for k in range(y.shape[1]):
            for i, f in enumerate(filters):
                f.update(np.atleast_1d(y[i, k]), *self.update_args())
                f.P = 0.5 * (f.P + f.P.T)
                out[i, k] = f.x
            if k < y.shape[1] - 1:
                self.predict_all(filters, self.step_of(steps, k), self.input_at(u, k))
        return out

    def new_filter(self) -> Any:  # pragma: no cover - abstract
        raise NotImplementedError

    def update_args(self) -> tuple:
        return ()

    def predict_all(self, filters: list[Any], dt: float | np.ndarray,
                    u: np.ndarray | None = None) -> None:  # pragma: no cover
        raise NotImplementedError

    def settings(self) -> dict[str, Any]:
        return {"q": self.q, "p0": self.p0, "R": self.R, "n_sub": self.n_sub}


def estimate_together(calls: list[tuple]) -> list[np.ndarray]:
    """Several filters' estimates (``(observer, t, y)`` or ``(observer, t, y, u)`` each, as
    :meth:`KalmanObserver.estimate` takes them) advanced in one lockstep: every trajectory of every call is one filter of one
    batch, with its own x0, P0, q and R, so that the per-step cost of the numpy calls is paid
    once for all of them. The observers must share :meth:`KalmanObserver.lockstep_key`; calls
    of different lengths are padded to the longest (one run's test and validation recordings
    share one lockstep, not two loops in turn); each estimate equals the observer's own (tested) and each observer
    gets the max_trace of its own trajectories. The answers are also kept for the observers'
    next :meth:`~KalmanObserver.estimate` of the same inputs (the run's own call), with the
    lockstep's seconds per step and trajectory."""
    calls = [(*c, None) if len(c) == 3 else tuple(c) for c in calls]
    first = calls[0][0]
    ys, us, steps, params = [], [], [], []
    for obs, t, y, u in calls:
        if obs.lockstep_key() != first.lockstep_key():
            raise ValueError("estimate_together: the filters differ in method, model or integration")
        if obs.x0 is None:
            raise RuntimeError(f"{obs.name}: estimate() before fit()")
        yy = obs._outputs(y)
        ys.append(yy)
        us.append(obs._inputs(u, yy))
        steps.append(obs._steps(t, yy.shape[0], yy.shape[1]))
        params.append(obs.filter_params(yy.shape[0]))
    if len({y.shape[2:] for y in ys}) != 1 or len({u is None for u in us}) != 1:
        raise ValueError("estimate_together: the calls differ in their outputs or inputs")
    if any(s is not None for s in steps):  # time stamps beside the grid: the grid's steps spelled out
        steps = [np.full((y.shape[0], y.shape[1] - 1), first.dt) if s is None else s for s, y in zip(steps, ys)]
    # Calls of different lengths (a recording's test and validation pieces): the shorter ones
    # padded at their end, by their last sample and steps of dt; a filter is causal, so its
    # estimates up to its own end are those it makes alone, and the padding's are dropped.
    T = max(y.shape[1] for y in ys)
    lengths = np.concatenate([np.full(y.shape[0], y.shape[1]) for y in ys])
    start = time.perf_counter()
    Y = np.concatenate([_padded(y, T) for y in ys])
    S = None if steps[0] is None else np.concatenate([_padded(s, T - 1, first.dt) for s in steps])
    P = tuple(np.concatenate([pp[i] for pp in params]) for i in range(4))
    U = None if us[0] is None else np.concatenate([_padded(u, T) for u in us])
    first.lengths = lengths if np.any(lengths < T) else None
    try:
        with np.errstate(all="ignore"):  # the padding may take a filter anywhere
            x_all = first.run_batched(Y, S, P, u=U)  # type: ignore[arg-type]
    finally:
        first.lengths = None
    per_step = (time.perf_counter() - start) / float(lengths.sum())
    traces, out, at = first.trace_max, [], 0
    for (obs, t, y, u), yy in zip(calls, ys, strict=True):
        b = yy.shape[0]
        x_hat = x_all[at:at + b, :yy.shape[1]]
        own = traces[at:at + b]
        max_trace = float(np.max(own)) if len(own) else 0.0
        at += b
        _AHEAD[obs.input_key(t, y, u)] = (x_hat, max_trace, per_step)
        out.append(x_hat)
    return out


def _padded(a: np.ndarray, T: int, value: float | None = None) -> np.ndarray:
    """``a (batch, T_a, ...)`` to T along its second axis: its last entry repeated, or ``value``."""
    if a.shape[1] == T:
        return a
    tail = np.repeat(a[:, -1:], T - a.shape[1], axis=1) if value is None else \
        np.full((a.shape[0], T - a.shape[1], *a.shape[2:]), value)
    return np.concatenate([a, tail], axis=1)


def forget_ahead() -> None:
    """Drop the estimates computed ahead that no run asked for (a run that failed first)."""
    _AHEAD.clear()
