"""The LTI part of the KKL observer, z' = A z + B y (paper eq. 2), discretized exactly.

With y held constant over each step (zero-order hold) the exact recursion is
``z_{k+1} = Ad z_k + Bd y_k`` with ``Ad = e^{A dt}`` and ``Bd = int_0^dt e^{A s} ds B``, both
read off one matrix exponential of the augmented matrix ``[[A, B], [0, 0]] dt``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.linalg import expm, solve_continuous_lyapunov
from scipy.signal import lfilter

from bench.records import ConfigError, Record, setting
from bench.stages import stage

if TYPE_CHECKING:
    from systems.base import System


class KKLError(ValueError):
    """(A, B) is not a valid KKL pair."""


def check_pair(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Validate and return ``(A, B)`` as float arrays ``(n_z, n_z)`` and ``(n_z,)``.

    Checks: shapes consistent, A Hurwitz, (A, B) controllable (Kalman rank test).
    """
    try:
        A = np.asarray(A, dtype=float)
        B = np.asarray(B, dtype=float)
    except (TypeError, ValueError) as exc:
        raise KKLError(f"kkl.A, kkl.B: must be numeric matrices ({exc})") from None
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise KKLError(f"kkl.A: must be a square n_z x n_z matrix, got shape {A.shape}")
    B = B.reshape(-1) if B.ndim == 2 and 1 in B.shape else B
    if B.ndim != 1 or B.shape[0] != A.shape[0]:
        raise KKLError(f"kkl.B: must be a vector of length n_z = {A.shape[0]}, got shape {B.shape}")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        raise KKLError("kkl.A, kkl.B: entries must be finite")
    eig = np.linalg.eigvals(A)
    if np.max(eig.real) >= 0:
        raise KKLError(
            f"kkl.A: must be Hurwitz (all eigenvalues with negative real part); "
            f"max real part is {np.max(eig.real):.4g}"
        )
    n_z = A.shape[0]
    ctrb = np.column_stack([np.linalg.matrix_power(A, k) @ B for k in range(n_z)])
    if np.linalg.matrix_rank(ctrb) < n_z:
        raise KKLError("kkl.A, kkl.B: (A, B) must be controllable (Kalman rank < n_z)")
    return A, B


def zoh_discretize(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization ``(Ad, Bd)`` of ``z' = A z + B y``."""
    n_z = A.shape[0]
    aug = np.zeros((n_z + 1, n_z + 1))
    aug[:n_z, :n_z] = A * dt
    aug[:n_z, n_z] = B * dt
    E = expm(aug)
    return E[:n_z, :n_z], E[:n_z, n_z]


def h2_norm(A: np.ndarray, B: np.ndarray) -> float:
    """H2 norm of z' = A z + B w (output z): sqrt(trace P), A P + P A^T + B B^T = 0."""
    P = solve_continuous_lyapunov(A, -np.outer(B, B))
    return float(np.sqrt(np.trace(P)))


@dataclass(frozen=True)
class KKLFilter:
    """The observer's linear filter on a fixed grid step ``dt``."""

    A: np.ndarray
    B: np.ndarray
    dt: float

    @classmethod
    def from_config(cls, A: object, B: object, dt: float) -> KKLFilter:
        A_arr, B_arr = check_pair(np.asarray(A, dtype=float), np.asarray(B, dtype=float))
        return cls(A_arr, B_arr, float(dt))

    @property
    def n_z(self) -> int:
        return self.A.shape[0]

    @property
    def discrete(self) -> tuple[np.ndarray, np.ndarray]:
        return zoh_discretize(self.A, self.B, self.dt)

    def filter(self, y: np.ndarray, z0: np.ndarray | None = None) -> np.ndarray:
        """z on the grid from y of shape ``(batch, T)`` (or ``(T,)``), z(0) = z0 (default 0).

        Returns ``(batch, T, n_z)`` (or ``(T, n_z)``); ``z_k`` depends on ``y_0 .. y_{k-1}``.
        """
        with stage("filtering"):
            return self._filter(y, z0)

    def _filter(self, y: np.ndarray, z0: np.ndarray | None) -> np.ndarray:
        Ad, Bd = self.discrete
        y = np.asarray(y, dtype=float)
        single = y.ndim == 1
        y2 = y[None] if single else y
        batch, T = y2.shape
        z = np.empty((batch, T, self.n_z))
        z[:, 0] = 0.0 if z0 is None else z0
        if np.count_nonzero(Ad - np.diag(np.diag(Ad))) == 0:
            # Diagonal A: n_z scalar recursions z_{k+1} = a z_k + b y_k, run by lfilter in C.
            start = np.broadcast_to(z[:, 0], (batch, self.n_z))
            for i, (a, b) in enumerate(zip(np.diag(Ad), Bd)):
                # out[k] = b y_k + a out[k-1] with out[-1] = z_0: out[k] = z_{k+1}.
                out, _ = lfilter([b], [1.0, -a], y2[:, :-1], axis=1, zi=a * start[:, i:i + 1])
                z[:, 1:, i] = out
            return z[0] if single else z
        AdT = Ad.T
        for k in range(T - 1):
            z[:, k + 1] = z[:, k] @ AdT + y2[:, k, None] * Bd
        return z[0] if single else z


@dataclass(frozen=True)
class KKLConfig(Record):
    """The ``kkl.*`` keys: the filter pair as nested lists; null takes the system's default."""

    A: Any = setting(None, doc="n_z x n_z Hurwitz matrix (null: the system's)")
    B: Any = setting(None, doc="length-n_z vector with (A, B) controllable (null: the system's)")

    def filter_for(self, system: System, dt: float) -> KKLFilter:
        """The checked filter of a run (a :class:`ConfigError` naming kkl.A or kkl.B otherwise);
        warns when n_z is below the 2n + 1 of the KKL existence result."""
        A = system.kkl_A if self.A is None else self.A
        B = system.kkl_B if self.B is None else self.B
        try:
            kkl = KKLFilter.from_config(A, B, dt)
        except KKLError as exc:
            raise ConfigError(str(exc)) from None
        if kkl.n_z < 2 * system.n + 1:
            warnings.warn(
                f"kkl.A: n_z = {kkl.n_z} is below 2n + 1 = {2 * system.n + 1} for real (A, B) "
                "(Brivadis et al. 2023); the KKL map may not be injective",
                NZWarning, stacklevel=2,
            )
        return kkl


class NZWarning(UserWarning):
    """n_z below 2n + 1 (silence it with ``warnings`` filters or ``PYTHONWARNINGS``)."""
