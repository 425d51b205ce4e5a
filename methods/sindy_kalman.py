"""``sindy_ekf`` and ``sindy_ukf``: the EKF and the UKF on a model identified from the training
data by SINDy (:mod:`methods.sindy`), not given the system's equations.

What the model is identified from: the data set's training trajectories (``Dataset.trajectories``:
the states and, where the system has inputs, the inputs, at every instant on the training side of
the validation split; the learned observers see the same trajectories' states at their m
sampled instants), derivatives by PySINDy's ``FiniteDifference`` on each whole trajectory (never
the simulator's f). The library: polynomials of the states and inputs, and for a system with
angles (the pendulums) of their sines and cosines too. Its degree and STLSQ's threshold are
chosen by the one-step prediction error at the validation instants (each held instant and the
next). The filter knows the output map h (which coordinates are measured), as the learned
observers know which signal is y. q and R's floor are the filter's keys (``method.q``,
``method.r_floor``), chosen on validation by a sweep as for the other filters; the filter is told
the training noise (``method.noise_from=train``). The identified equations are saved in the run
directory (``sindy.json``, and the model in ``sindy.npz``). A model that blows up on a test
trajectory gives a diverged or failed row, as any observer's estimate that does.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np

from bench.data.datasets import Dataset, Trajectories
from bench.records import ConfigError, setting
from methods.base import BuildContext, FitReport
from methods.ekf import EKFObserver
from methods.kalman_base import KalmanConfig
from methods.sindy import DEGREES, THRESHOLDS, IdentifiedModel, best_model, derivatives, fit_sindy, pair_error
from methods.ukf import UKFConfig, UKFObserver
from systems.base import System


class LearnedModel:
    """The model a filter runs: the identified vector field, the system's output map."""

    def __init__(self, system: System, identified: IdentifiedModel) -> None:
        self.system, self.identified = system, identified
        self.n = system.n

    def f(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        return self.identified.f(x, u)

    def jacobian(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        return self.identified.jacobian(x, u)

    def h(self, x: np.ndarray) -> np.ndarray:
        return self.system.h(x)

    def h_jacobian(self, x: np.ndarray) -> np.ndarray:
        return self.system.h_jacobian(x)

    def params(self) -> dict[str, str]:
        """The model's identity for a lockstep of filters (its coefficients' digest)."""
        digest = hashlib.sha256(np.ascontiguousarray(self.identified.coefficients).tobytes())
        digest.update(np.ascontiguousarray(self.identified.powers).tobytes())
        return {"sindy": digest.hexdigest()[:16]}

    def option_values(self) -> dict[str, Any]:
        return self.system.option_values()


_IDENTIFIED: dict[str, IdentifiedModel] = {}  # per process: a sweep's filters of one data set share it


def identify_from(trajectories: Trajectories, angles: tuple[int, ...], degrees: list[int],
                  thresholds: list[float]) -> IdentifiedModel:
    """The SINDy model of the training side of ``trajectories`` of lowest one-step error at the
    validation instants (the module docstring); memoized per process."""
    digest = hashlib.sha256(repr((angles, list(degrees), list(thresholds))).encode())
    for part in (trajectories.t, trajectories.x, trajectories.held, trajectories.u or ()):
        for a in part:
            digest.update(np.ascontiguousarray(a).tobytes())
    key = digest.hexdigest()
    if key not in _IDENTIFIED:
        if len(_IDENTIFIED) > 32:
            _IDENTIFIED.clear()
        _IDENTIFIED[key] = _identify(trajectories, angles, degrees, thresholds)
    return _IDENTIFIED[key]


def _identify(trajectories: Trajectories, angles: tuple[int, ...], degrees: list[int],
              thresholds: list[float]) -> IdentifiedModel:
    x_dot = derivatives(trajectories.x, trajectories.t)
    keep = [~h for h in trajectories.held]
    xs = [x[k] for x, k in zip(trajectories.x, keep)]
    ds = [d[k] for d, k in zip(x_dot, keep)]
    us = None if trajectories.u is None else [u[k] for u, k in zip(trajectories.u, keep)]
    pairs = [(x[i], x[i + 1], t[i + 1] - t[i], None if trajectories.u is None else trajectories.u[j][i])
             for j, (t, x, h) in enumerate(zip(trajectories.t, trajectories.x, trajectories.held))
             for i in np.flatnonzero(h[:-1])]
    if not pairs:
        raise ValueError("sindy: no validation instants in the training trajectories")
    x0, x1 = np.stack([p[0] for p in pairs]), np.stack([p[1] for p in pairs])
    steps = np.array([p[2] for p in pairs])
    u0 = None if trajectories.u is None else np.stack([p[3] for p in pairs])
    candidates = (fit_sindy(xs, 1.0, d, th, us, x_dot=ds, angles=angles) for d in degrees for th in thresholds)
    return best_model(candidates, lambda model: pair_error(model, x0, x1, steps, u0), "instants")


@dataclass(frozen=True, kw_only=True)
class SindyKalmanConfig(KalmanConfig):
    """The keys of a filter on a SINDy model (the module docstring)."""

    noise_from: Literal["test", "train"] = setting(
        "train", doc="the noise level the filter is told: the training data's (default), or the test's")
    degrees: list[int] = setting(list(DEGREES), ge=1, doc="polynomial library degrees tried")
    thresholds: list[float] = setting(list(THRESHOLDS), gt=0.0, doc="STLSQ sparsity thresholds tried")

    @property
    def learns_from_trajectories(self) -> bool:
        return True  # a model identified from every state of the training trajectories

    def check_system(self, system: System, key: str) -> None:
        if self.model or self.model_error or self.params != "published":
            raise ConfigError(f"{key}: {self.name} identifies its model from the data; method.model, "
                              "method.model_error and method.params apply to ekf and ukf")

    def sindy_kwargs(self, ctx: Any) -> dict[str, Any]:
        kwargs = self.kalman_kwargs(ctx)
        for name in ("model", "model_error", "identified"):
            kwargs.pop(name)
        return {**kwargs, "degrees": list(self.degrees), "thresholds": list(self.thresholds)}


class _SindyFilter:
    """What both filters on a SINDy model add to their Kalman observer: identify in ``fit``,
    save and load the model."""

    model: Any
    system: System

    def _setup(self, degrees: list[int], thresholds: list[float]) -> None:
        self.degrees, self.thresholds = degrees, thresholds
        self.learned: IdentifiedModel | None = None

    def fit(self, data: Dataset) -> FitReport:
        super().fit(data)  # type: ignore[misc] - x0 and P0
        start = time.perf_counter()
        if data.trajectories is None:
            raise ValueError("sindy: the data set has no training trajectories")
        angles = tuple(self.system.angle_states)
        self.learned = identify_from(data.trajectories, angles, self.degrees, self.thresholds)
        self.model = LearnedModel(self.system, self.learned)
        return FitReport(n_params=int(np.count_nonzero(self.learned.coefficients)),
                         fit_seconds=time.perf_counter() - start)

    def save(self, run_dir: Path) -> None:
        super().save(run_dir)  # type: ignore[misc] - kalman.npz
        m = self.learned
        assert m is not None
        np.savez(run_dir / "sindy.npz", powers=m.powers, coefficients=m.coefficients, n_u=np.array(m.n_u),
                 angles=np.array(m.angles, dtype=int))
        (run_dir / "sindy.json").write_text(json.dumps({
            "equations": [f"({name})' = {eq}" for name, eq in zip(self.system.names(), m.equations)],
            "degree": m.degree, "threshold": m.threshold, "validation_one_step_error": m.validation_error,
            "terms": int(np.count_nonzero(m.coefficients))}, indent=1))

    def load(self, run_dir: Path) -> None:
        super().load(run_dir)  # type: ignore[misc]
        with np.load(run_dir / "sindy.npz", allow_pickle=False) as f:
            powers, coef = np.asarray(f["powers"], dtype=int), np.asarray(f["coefficients"], dtype=float)
            n_u, angles = int(f["n_u"]), tuple(int(a) for a in f["angles"])
        info = json.loads((run_dir / "sindy.json").read_text())
        if coef.shape[0] != self.system.n or powers.shape[0] != coef.shape[1]:
            raise ValueError(f"{run_dir}/sindy.npz: a model of shape {coef.shape} is not one of {self.system.name}")
        self.learned = IdentifiedModel(powers, coef, tuple(info.get("equations", ())), int(info.get("degree", 0)),
                                       float(info.get("threshold", 0.0)), n_u, angles=angles)
        self.model = LearnedModel(self.system, self.learned)


class SindyEKFObserver(_SindyFilter, EKFObserver):
    name = "sindy_ekf"

    def __init__(self, *args: Any, degrees: list[int], thresholds: list[float], **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._setup(degrees, thresholds)


class SindyUKFObserver(_SindyFilter, UKFObserver):
    name = "sindy_ukf"

    def __init__(self, *args: Any, degrees: list[int], thresholds: list[float], **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._setup(degrees, thresholds)


@dataclass(frozen=True, kw_only=True)
class SindyEKFConfig(SindyKalmanConfig):
    """``method=sindy_ekf``: the EKF on a SINDy model (the module docstring)."""

    name: ClassVar[str] = "sindy_ekf"

    def build(self, ctx: BuildContext) -> SindyEKFObserver:
        return SindyEKFObserver(**self.sindy_kwargs(ctx))


@dataclass(frozen=True, kw_only=True)
class SindyUKFConfig(SindyKalmanConfig, UKFConfig):
    """``method=sindy_ukf``: the UKF on a SINDy model (the module docstring); ukf's keys
    (``method.alpha``) and fallback q."""

    name: ClassVar[str] = "sindy_ukf"

    def build(self, ctx: BuildContext) -> SindyUKFObserver:
        return SindyUKFObserver(**self.sindy_kwargs(ctx), alpha=self.alpha)
