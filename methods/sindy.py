"""A model of x' = f(x, u) identified from trajectories by SINDy (PySINDy), for filters that
learn their model instead of being given it.

PySINDy (Brunton, Proctor & Kutz 2016; de Silva et al. 2020) estimates the derivatives from
the trajectories (its ``FiniteDifference``, never the simulator's f) and fits x' = Theta(x, u) Xi
by sequentially thresholded least squares (``STLSQ``) over a polynomial library of the states and
the inputs. The library degree and the threshold are chosen on validation trajectories, by the
one-step prediction error of the identified model (RK4 over one sample step, the discrete
model a filter uses). The identified vector field is evaluated here from the library's exponents
(``PolynomialLibrary.powers_``) and the coefficients, with its exact Jacobian: PySINDy's own
``predict`` costs milliseconds a call, and a filter evaluates the model at every step.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

# The library degrees and STLSQ thresholds tried (chosen between on validation).
DEGREES = (2, 3)
THRESHOLDS = (0.01, 0.05, 0.1, 0.5)


@dataclass(frozen=True)
class IdentifiedModel:
    """x' = Xi Theta(x, u): ``powers (n_features, n + m)`` the library's exponents of (x, u),
    ``coefficients (n, n_features)``, and the equations as PySINDy prints them."""

    powers: np.ndarray
    coefficients: np.ndarray
    equations: tuple[str, ...]
    degree: int
    threshold: float
    n_u: int = 0
    validation_error: float = float("nan")
    feature_names: tuple[str, ...] = field(default_factory=tuple)

    @property
    def n(self) -> int:
        return self.coefficients.shape[0]

    def _joined(self, x: np.ndarray, u: np.ndarray | None) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if self.n_u == 0:
            return x
        if u is None:  # the zero input
            u = np.zeros((*x.shape[:-1], self.n_u))
        return np.concatenate([x, np.broadcast_to(u, (*x.shape[:-1], self.n_u))], axis=-1)

    def features(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        """Theta(x, u): ``(..., n) -> (..., n_features)``."""
        v = self._joined(x, u)
        return np.prod(v[..., None, :] ** self.powers, axis=-1)

    def f(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        """The identified vector field, ``(..., n) -> (..., n)``."""
        return self.features(x, u) @ self.coefficients.T

    def jacobian(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        """d f / d x, ``(..., n) -> (..., n, n)``: each monomial's derivative
        p_i v_i^(p_i - 1) prod_{j != i} v_j^p_j, in closed form."""
        v = self._joined(x, u)
        n = self.n
        grads = []
        for i in range(n):
            p = self.powers[:, i]
            lowered = self.powers.copy()
            lowered[:, i] = np.maximum(p - 1, 0)
            grads.append(p * np.prod(v[..., None, :] ** lowered, axis=-1))  # (..., n_features)
        dtheta = np.stack(grads, axis=-1)  # (..., n_features, n)
        return np.einsum("kf,...fi->...ki", self.coefficients, dtheta)

    def nonzero(self) -> dict[tuple[int, str], float]:
        """The identified terms: (equation, feature name) -> coefficient."""
        return {(k, self.feature_names[j]): float(c) for k, row in enumerate(self.coefficients)
                for j, c in enumerate(row) if c != 0.0}


def rk4(model: IdentifiedModel, x: np.ndarray, dt: float, u: np.ndarray | None = None) -> np.ndarray:
    """One RK4 step of the identified model with the input held over the step."""
    k1 = model.f(x, u)
    k2 = model.f(x + 0.5 * dt * k1, u)
    k3 = model.f(x + 0.5 * dt * k2, u)
    k4 = model.f(x + dt * k3, u)
    return x + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)


def one_step_error(model: IdentifiedModel, trajectories: Sequence[np.ndarray], dt: float,
                   inputs: Sequence[np.ndarray] | None = None) -> float:
    """The mean squared error of the model's one-step predictions x_{k+1} ~ RK4(x_k, u_k) over
    ``trajectories`` (each ``(T, n)``), relative to the mean squared one-step change, so that
    systems of any scale compare (a model predicting no change scores about 1); inf where a
    prediction is not finite."""
    err = ref = 0.0
    for i, x in enumerate(trajectories):
        u = None if inputs is None else np.asarray(inputs[i], dtype=float)[:-1]
        with np.errstate(all="ignore"):
            pred = rk4(model, x[:-1], dt, u)
        if not np.all(np.isfinite(pred)):
            return float("inf")
        err += float(np.sum((pred - x[1:]) ** 2))
        ref += float(np.sum((x[1:] - x[:-1]) ** 2))
    return err / ref if ref > 0 else float("inf")


def fit_sindy(trajectories: Sequence[np.ndarray], dt: float, degree: int, threshold: float,
              inputs: Sequence[np.ndarray] | None = None) -> IdentifiedModel:
    """SINDy on ``trajectories`` (each ``(T, n)``, sampled every ``dt``; their inputs ``(T, m)``
    as SINDy's control inputs): finite-difference derivatives, a polynomial library of ``degree``
    over the states and inputs, STLSQ at ``threshold``."""
    import pysindy as ps

    model = ps.SINDy(optimizer=ps.STLSQ(threshold=threshold), feature_library=ps.PolynomialLibrary(degree=degree),
                     differentiation_method=ps.FiniteDifference())
    xs = [np.asarray(x, dtype=float) for x in trajectories]
    us = None if inputs is None else [np.asarray(u, dtype=float).reshape(len(x), -1) for u, x in zip(inputs, xs)]
    model.fit(xs, t=dt, u=us)
    n_u = 0 if us is None else us[0].shape[1]
    names = tuple(model.get_feature_names())
    return IdentifiedModel(np.asarray(model.feature_library.powers_, dtype=int), np.asarray(model.coefficients(), float),
                           tuple(model.equations()), degree, threshold, n_u, feature_names=names)


def identify(trajectories: Sequence[np.ndarray], dt: float, validation: Sequence[np.ndarray],
             inputs: Sequence[np.ndarray] | None = None, validation_inputs: Sequence[np.ndarray] | None = None,
             degrees: Sequence[int] = DEGREES, thresholds: Sequence[float] = THRESHOLDS) -> IdentifiedModel:
    """The SINDy model of lowest one-step validation error (:func:`one_step_error` on
    ``validation``) over the library ``degrees`` and STLSQ ``thresholds``; ties go to the
    sparser model. Raises ValueError if no candidate predicts the validation data finitely."""
    best: tuple[float, int, IdentifiedModel] | None = None
    for degree in degrees:
        for threshold in thresholds:
            model = fit_sindy(trajectories, dt, degree, threshold, inputs)
            err = one_step_error(model, validation, dt, validation_inputs)
            key = (err, int(np.count_nonzero(model.coefficients)))
            if np.isfinite(err) and (best is None or key < best[:2]):
                best = (*key, model)
    if best is None:
        raise ValueError("SINDy: no library degree and threshold gives a model that predicts the validation "
                         "trajectories finitely")
    err, _, model = best
    return replace(model, validation_error=err)
