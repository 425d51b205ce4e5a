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

import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property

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
    angles: tuple[int, ...] = ()  # states whose sine and cosine join the library's variables

    @property
    def n(self) -> int:
        return self.coefficients.shape[0]

    def _joined(self, x: np.ndarray, u: np.ndarray | None) -> np.ndarray:
        """The library's variables: the states, the inputs, then sin and cos of each angle."""
        x = np.asarray(x, dtype=float)
        parts = [x]
        if self.n_u:
            u = np.zeros((*x.shape[:-1], self.n_u)) if u is None else u  # (None: the zero input)
            parts.append(np.broadcast_to(u, (*x.shape[:-1], self.n_u)))
        if self.angles:
            a = x[..., list(self.angles)]
            parts += [np.sin(a), np.cos(a)]
        return np.concatenate(parts, axis=-1) if len(parts) > 1 else x

    def _variables_jacobian(self, x: np.ndarray) -> np.ndarray:
        """d v / d x of the library's variables, ``(..., n_v, n)``."""
        n, k = self.n, len(self.angles)
        J = np.zeros((*x.shape[:-1], n + self.n_u + 2 * k, n))
        J[..., np.arange(n), np.arange(n)] = 1.0
        for j, i in enumerate(self.angles):
            J[..., n + self.n_u + j, i] = np.cos(x[..., i])
            J[..., n + self.n_u + k + j, i] = -np.sin(x[..., i])
        return J

    @cached_property
    def _tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Index tables of the library's monomials: the variables' column ``(1, n_v)``, the
        powers ``(F, n_v)``, the lowered powers of each variable's derivative ``(n_d, F, n_v)``
        (p_i - 1 in column i, at least 0) and their factors p_i ``(n_d, F)``."""
        n_v = self.powers.shape[1]
        wanted = n_v if self.angles else self.n  # (the inputs' derivatives are not needed)
        lowered = np.repeat(self.powers[None], wanted, axis=0)
        for i in range(wanted):
            lowered[i, :, i] = np.maximum(self.powers[:, i] - 1, 0)
        return np.arange(n_v)[None, :], self.powers, lowered, self.powers[:, :wanted].T.copy()

    def _power_table(self, v: np.ndarray) -> np.ndarray:
        """v_j ** p for every variable j and every power p the library uses, ``(..., n_v, p_max + 1)``."""
        return v[..., :, None] ** np.arange(int(self.powers.max(initial=0)) + 1)

    def features(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        """Theta(x, u): ``(..., n) -> (..., n_features)``: each monomial the product of its
        variables' powers, read from one table of powers."""
        cols, powers, _, _ = self._tables
        return np.prod(self._power_table(self._joined(x, u))[..., cols, powers], axis=-1)

    def f(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        """The identified vector field, ``(..., n) -> (..., n)``."""
        return self.features(x, u) @ self.coefficients.T

    def jacobian(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        """d f / d x, ``(..., n) -> (..., n, n)``: each monomial's derivative
        p_i v_i^(p_i - 1) prod_{j != i} v_j^p_j, in closed form, every variable at once."""
        x = np.asarray(x, dtype=float)
        cols, _, lowered, factors = self._tables
        table = self._power_table(self._joined(x, u))
        dtheta = factors * np.prod(table[..., cols, lowered], axis=-1)  # (..., n_d, n_features)
        dtheta = np.swapaxes(dtheta, -1, -2)  # (..., n_features, n_d)
        if self.angles:  # through the sines and cosines: the chain rule
            dtheta = dtheta @ self._variables_jacobian(x)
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


def derivatives(trajectories: Sequence[np.ndarray], dt: float | Sequence[np.ndarray]) -> list[np.ndarray]:
    """Each trajectory's time derivative by PySINDy's ``FiniteDifference`` (second order), on
    the uniform step ``dt`` or each trajectory's own time stamps."""
    import pysindy as ps

    fd = ps.FiniteDifference()
    # (recordings: one array of time stamps per trajectory, of their own lengths)
    stamps = list(dt) if isinstance(dt, (list, tuple)) else [dt] * len(trajectories)
    return [np.asarray(fd(np.asarray(x, dtype=float), t), dtype=float) for x, t in zip(trajectories, stamps)]


def fit_sindy(trajectories: Sequence[np.ndarray], dt: float, degree: int, threshold: float,
              inputs: Sequence[np.ndarray] | None = None, x_dot: Sequence[np.ndarray] | None = None,
              angles: tuple[int, ...] = ()) -> IdentifiedModel:
    """SINDy on ``trajectories`` (each ``(T, n)``, sampled every ``dt``; their inputs ``(T, m)``
    as SINDy's control inputs): finite-difference derivatives (or ``x_dot``, given: the rows of
    a trajectory need then not be consecutive), a polynomial library of ``degree`` over the
    states, the inputs and, for the ``angles``, their sines and cosines (passed to SINDy beside
    the inputs), STLSQ at ``threshold``."""
    import pysindy as ps

    model = ps.SINDy(optimizer=ps.STLSQ(threshold=threshold), feature_library=ps.PolynomialLibrary(degree=degree),
                     differentiation_method=ps.FiniteDifference())
    xs = [np.asarray(x, dtype=float) for x in trajectories]
    us = None if inputs is None else [np.asarray(u, dtype=float).reshape(len(x), -1) for u, x in zip(inputs, xs)]
    n_u = 0 if us is None else us[0].shape[1]
    if angles:  # sin and cos of the angles: more control inputs of SINDy's, as the evaluator joins them
        trig = [np.concatenate([np.sin(x[:, list(angles)]), np.cos(x[:, list(angles)])], axis=1) for x in xs]
        us = trig if us is None else [np.concatenate([u, c], axis=1) for u, c in zip(us, trig)]
    with warnings.catch_warnings():  # a threshold that removes every term is a candidate that loses, not news
        warnings.filterwarnings("ignore", message="Sparsity parameter is too big", category=UserWarning)
        model.fit(xs, t=dt, u=us, x_dot=None if x_dot is None else [np.asarray(d, dtype=float) for d in x_dot])
    names = tuple(model.get_feature_names())
    return IdentifiedModel(np.asarray(model.feature_library.powers_, dtype=int), np.asarray(model.coefficients(), float),
                           tuple(model.equations()), degree, threshold, n_u, feature_names=names,
                           angles=tuple(angles))


def pair_error(model: IdentifiedModel, x0: np.ndarray, x1: np.ndarray, dt: float | np.ndarray,
               u0: np.ndarray | None = None) -> float:
    """:func:`one_step_error` of separate pairs ``x0 (P, n) -> x1 (P, n)`` (steps ``dt``,
    inputs ``u0 (P, m)`` held): validation instants scattered over the trajectories."""
    h = dt if np.ndim(dt) == 0 else np.reshape(dt, (-1, 1))
    with np.errstate(all="ignore"):
        pred = rk4(model, x0, h, u0)  # type: ignore[arg-type]
    if not np.all(np.isfinite(pred)):
        return float("inf")
    ref = float(np.sum((x1 - x0) ** 2))
    return float(np.sum((pred - x1) ** 2)) / ref if ref > 0 else float("inf")


def identify(trajectories: Sequence[np.ndarray], dt: float, validation: Sequence[np.ndarray],
             inputs: Sequence[np.ndarray] | None = None, validation_inputs: Sequence[np.ndarray] | None = None,
             degrees: Sequence[int] = DEGREES, thresholds: Sequence[float] = THRESHOLDS) -> IdentifiedModel:
    """The SINDy model of lowest one-step validation error (:func:`one_step_error` on
    ``validation``) over the library ``degrees`` and STLSQ ``thresholds``; ties go to the
    sparser model. Raises ValueError if no candidate predicts the validation data finitely."""
    return best_model((fit_sindy(trajectories, dt, d, th, inputs) for d in degrees for th in thresholds),
                      lambda model: one_step_error(model, validation, dt, validation_inputs), "trajectories")


def best_model(candidates: Iterable[IdentifiedModel], error: Callable[[IdentifiedModel], float],
               what: str) -> IdentifiedModel:
    """The candidate of lowest validation ``error`` (ties to the sparser), with it recorded;
    ValueError if none predicts the validation ``what`` finitely."""
    best: tuple[float, int, IdentifiedModel] | None = None
    for model in candidates:
        err = error(model)
        key = (err, int(np.count_nonzero(model.coefficients)))
        if np.isfinite(err) and (best is None or key < best[:2]):
            best = (*key, model)
    if best is None:
        raise ValueError(f"SINDy: no library degree and threshold gives a model that predicts the validation {what} "
                         "finitely")
    return replace(best[2], validation_error=best[0])
