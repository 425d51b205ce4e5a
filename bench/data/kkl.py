"""The LTI part of the KKL observer, z' = A z + B y (paper eq. 2), discretized exactly.

With y held constant over each step (zero-order hold) the exact recursion is
``z_{k+1} = Ad z_k + Bd y_k`` with ``Ad = e^{A dt}`` and ``Bd = int_0^dt e^{A s} ds B``, both
read off one matrix exponential of the augmented matrix ``[[A, B], [0, 0]] dt``. On recorded
time stamps whose steps h_k are not uniform the same hold is exact per step (``Ad_k = e^{A h_k}``,
one exponential per step, batched). B is ``(n_z,)`` for one output, ``(n_z, p)`` for p outputs.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.linalg import expm, solve_continuous_lyapunov

from bench.records import ConfigError, Record, positive, setting
from bench.stages import stage

if TYPE_CHECKING:
    from systems.base import System


class KKLError(ValueError):
    """(A, B) is not a valid KKL pair."""


def check_pair(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Validate and return ``(A, B)`` as float arrays ``(n_z, n_z)`` and ``(n_z,)`` (one
    output) or ``(n_z, p)`` (p outputs).

    Checks: shapes consistent, A Hurwitz, (A, B) controllable (PBH rank test).
    """
    for key, value in (("A", A), ("B", B)):
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise KKLError(f"kkl.{key}: must be a matrix of numbers (a list of equal-length lists), "
                           f"got {value!r}"[:200]) from None
        A, B = (arr, B) if key == "A" else (A, arr)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise KKLError(f"kkl.A: must be a square n_z x n_z matrix, got shape {A.shape}")
    if B.ndim == 2 and (B.shape[1] == 1 or B.shape == (1, A.shape[0])):  # a column or row vector
        B = B.reshape(-1)
    if B.ndim not in (1, 2) or B.shape[0] != A.shape[0]:
        raise KKLError(f"kkl.B: must be a vector of length n_z = {A.shape[0]} (or n_z x p for p outputs), "
                       f"got shape {B.shape}")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        raise KKLError("kkl.A, kkl.B: entries must be finite")
    eig = np.linalg.eigvals(A)
    if np.max(eig.real) >= 0:
        raise KKLError(
            f"kkl.A: must be Hurwitz (all eigenvalues with negative real part); "
            f"max real part is {np.max(eig.real):.4g}"
        )
    n_z = A.shape[0]
    # The PBH test, rank [A - lambda I, B] = n_z at every eigenvalue: Kalman's matrix
    # [B, AB, ..., A^{n_z-1} B] is too ill-conditioned to rank once |eigenvalues| spread widely.
    # Each row scaled to a largest entry of 1 first (a left multiplication: the rank is the same), so that
    # entries of very different sizes do not hide a rank that is there.
    B2 = B.reshape(n_z, -1)
    for lam in eig:
        pbh = np.hstack([A - lam * np.eye(n_z), B2])
        norms = np.abs(pbh).max(axis=1, keepdims=True)  # (a 2-norm would overflow at 1e300)
        pbh = np.divide(pbh, norms, out=np.zeros_like(pbh), where=norms > 0)
        if np.linalg.matrix_rank(pbh, tol=1e-10 * n_z) < n_z:
            raise KKLError("kkl.A, kkl.B: (A, B) must be controllable (PBH rank < n_z at an eigenvalue of A)")
    return A, B


def zoh_discretize(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization ``(Ad, Bd)`` of ``z' = A z + B y``."""
    n_z = A.shape[0]
    B2 = B.reshape(n_z, -1)
    aug = np.zeros((n_z + B2.shape[1], n_z + B2.shape[1]))
    aug[:n_z, :n_z] = A * dt
    aug[:n_z, n_z:] = B2 * dt
    E = expm(aug)
    return E[:n_z, :n_z], E[:n_z, n_z:].reshape(B.shape)


def zoh_steps(A: np.ndarray, B: np.ndarray, steps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The exact zero-order hold of every step of ``steps (...,)``: ``Ad (..., n_z, n_z)`` and
    ``Bd (..., n_z, p)``, from one batched exponential of the augmented matrix."""
    n_z = A.shape[0]
    B2 = B.reshape(n_z, -1)
    p = B2.shape[1]
    aug = np.zeros((n_z + p, n_z + p))
    aug[:n_z, :n_z], aug[:n_z, n_z:] = A, B2
    E = expm(np.asarray(steps, float)[..., None, None] * aug)
    return E[..., :n_z, :n_z], E[..., :n_z, n_z:]


def recorded_steps(t: np.ndarray | None, dt: float, batch: int, T: int) -> np.ndarray | None:
    """The steps ``(batch, T - 1)`` of time stamps ``t`` (``(T,)`` shared or ``(batch, T)``), or
    ``None`` when there are none or all equal the grid's ``dt`` (the grid's path is then taken);
    a ValueError if they are not finite and increasing."""
    if t is None:
        return None
    steps = np.diff(np.asarray(t, dtype=float), axis=-1)
    if np.max(np.abs(steps - dt), initial=0.0) <= 1e-9 * dt:
        return None
    if np.any(steps <= 0) or not np.all(np.isfinite(steps)):
        raise ValueError("time stamps must be finite and increasing")
    return np.broadcast_to(steps, (batch, T - 1))


def _is_diagonal(M: np.ndarray) -> bool:
    return np.count_nonzero(M - np.diag(np.diag(M))) == 0


def h2_norm(A: np.ndarray, B: np.ndarray) -> float:
    """H2 norm of z' = A z + B w (output z): sqrt(trace P), A P + P A^T + B B^T = 0."""
    B2 = B.reshape(A.shape[0], -1)
    P = solve_continuous_lyapunov(A, -B2 @ B2.T)
    return float(np.sqrt(np.trace(P)))


@dataclass(frozen=True)
class KKLFilter:
    """The observer's linear filter on a fixed grid step ``dt``."""

    A: np.ndarray
    B: np.ndarray
    dt: float

    @classmethod
    def from_config(cls, A: object, B: object, dt: float) -> KKLFilter:
        A_arr, B_arr = check_pair(A, B)
        return cls(A_arr, B_arr, float(dt))

    @property
    def n_z(self) -> int:
        return self.A.shape[0]

    @property
    def discrete(self) -> tuple[np.ndarray, np.ndarray]:
        return zoh_discretize(self.A, self.B, self.dt)

    @property
    def n_y(self) -> int:
        return 1 if self.B.ndim == 1 else self.B.shape[1]

    def filter(self, y: np.ndarray, z0: np.ndarray | None = None, t: np.ndarray | None = None) -> np.ndarray:
        """z from y of shape ``(batch, T)`` (or ``(T,)``; ``(batch, T, p)`` or ``(T, p)`` for p
        outputs), z(0) = z0 (default 0), on the grid of step ``dt`` or, given, on the time stamps
        ``t`` (``(T,)`` shared or ``(batch, T)``; steps equal to dt take the grid's path).

        Returns ``(batch, T, n_z)`` (or ``(T, n_z)``); ``z_k`` depends on ``y_0 .. y_{k-1}``.
        """
        with stage("filtering"):
            y = np.asarray(y, dtype=float)
            single = y.ndim == (1 if self.n_y == 1 else 2)
            y2 = y[None] if single else y
            if self.n_y == 1:
                y2 = y2[..., None]
            if y2.ndim != 3 or y2.shape[2] != self.n_y:
                raise ValueError(f"filter: y must have {self.n_y} output(s) per sample, got shape {y.shape}")
            steps = recorded_steps(t, self.dt, y2.shape[0], y2.shape[1])
            z = self._filter(y2, z0) if steps is None else self._filter_steps(y2, z0, steps)
            return z[0] if single else z

    def _filter_steps(self, y: np.ndarray, z0: np.ndarray | None, steps: np.ndarray) -> np.ndarray:
        """The exact hold per step ``steps (batch, T - 1)`` (recorded, non-uniform time stamps)."""
        batch, T, _ = y.shape
        z = np.empty((batch, T, self.n_z))
        z[:, 0] = 0.0 if z0 is None else z0
        if _is_diagonal(self.A):
            # Diagonal A: e^{a h} and (e^{a h} - 1) / a B, in closed form for every step.
            a = np.diag(self.A)
            Ad = np.exp(steps[..., None] * a)  # (batch, T - 1, n_z)
            u = np.einsum("ij,bkj->bki", self.B.reshape(self.n_z, -1), y[:, :-1]) * ((Ad - 1.0) / a)
            for k in range(T - 1):
                z[:, k + 1] = Ad[:, k] * z[:, k] + u[:, k]
            return z
        Ad, Bd = zoh_steps(self.A, self.B, steps)  # (batch, T - 1, n_z, n_z), (..., n_z, p)
        u = np.einsum("bkip,bkp->bki", Bd, y[:, :-1])
        for k in range(T - 1):
            z[:, k + 1] = np.einsum("bij,bj->bi", Ad[:, k], z[:, k]) + u[:, k]
        return z

    def _filter(self, y: np.ndarray, z0: np.ndarray | None) -> np.ndarray:
        Ad, Bd = self.discrete
        batch, T, _ = y.shape
        z = np.empty((batch, T, self.n_z))
        z[:, 0] = 0.0 if z0 is None else z0
        AdT = Ad.T
        if self.n_y > 1:  # p outputs: the input of each state is the row Bd_i . y_k
            u_all = np.einsum("ip,bkp->bki", Bd, y)
            for k in range(T - 1):
                z[:, k + 1] = z[:, k] @ AdT + u_all[:, k]
            return z
        y2 = y[..., 0]
        if _is_diagonal(Ad):
            # Diagonal A: n_z scalar recursions z_{k+1} = a z_k + b y_k, run by lfilter in C
            # (scipy.signal imported here: 0.4 s a process that only checks or simulates spares).
            from scipy.signal import lfilter

            start = np.broadcast_to(z[:, 0], (batch, self.n_z))
            for i, (a, b) in enumerate(zip(np.diag(Ad), Bd)):
                # out[k] = b y_k + a out[k-1] with out[-1] = z_0: out[k] = z_{k+1}.
                out, _ = lfilter([b], [1.0, -a], y2[:, :-1], axis=1, zi=a * start[:, i:i + 1])
                z[:, 1:, i] = out
            return z
        for k in range(T - 1):
            z[:, k + 1] = z[:, k] @ AdT + y2[:, k, None] * Bd
        return z


def bessel_pair(order: int, cutoff: float) -> tuple[np.ndarray, np.ndarray]:
    """A real pair (A, B) whose eigenvalues are the poles of ``scipy.signal.bessel(order, cutoff,
    analog=True)`` (its default phase normalization): A block-diagonal, one block
    [[re, im], [-im, re]] per complex pair and the real pole alone, B = 1 on each block's first
    state (controllable: the poles are distinct and each block's [b, A b] has determinant -im)."""
    from scipy.signal import bessel

    _, poles, _ = bessel(int(order), float(cutoff), analog=True, output="zpk")
    blocks, b = [], []
    for p in sorted(poles, key=lambda v: (v.real, v.imag)):
        if abs(p.imag) < 1e-12 * abs(p):
            blocks.append(np.array([[p.real]]))
            b.append([1.0])
        elif p.imag > 0:
            blocks.append(np.array([[p.real, p.imag], [-p.imag, p.real]]))
            b.append([1.0, 0.0])
    n = sum(len(m) for m in blocks)
    A, i = np.zeros((n, n)), 0
    for m in blocks:
        A[i:i + len(m), i:i + len(m)] = m
        i += len(m)
    return A, np.concatenate(b)


@dataclass(frozen=True)
class KKLConfig(Record):
    """The ``kkl.*`` keys: the filter pair as nested lists; null takes the system's default."""

    A: Any = setting(None, doc="n_z x n_z Hurwitz matrix (null: the system's)")
    B: Any = setting(None, doc="length-n_z vector (n_z x p for p outputs) with (A, B) controllable (null: the system's)")
    bessel_order: int | None = setting(None, ge=1, doc="instead of A and B: the poles of an analog Bessel filter of "
                                       "this order (n_z = order), one output")
    bessel_cutoff: float = positive(1.0, "bessel_order: the Bessel filter's cut-off [rad/s]")

    def filter_for(self, system: System, dt: float) -> KKLFilter:
        """The checked filter of a run (a :class:`ConfigError` naming kkl.A or kkl.B otherwise);
        warns when n_z is below the 2n + 1 of the KKL existence result."""
        default_A, default_B = system.kkl_pair()
        A = default_A if self.A is None else self.A
        B = default_B if self.B is None else self.B
        if self.bessel_order is not None:
            if self.A is not None or self.B is not None:
                raise ConfigError("kkl.bessel_order: sets A and B itself; leave kkl.A and kkl.B null")
            A, B = bessel_pair(self.bessel_order, self.bessel_cutoff)
        try:
            kkl = KKLFilter.from_config(A, B, dt)
        except KKLError as exc:
            raise ConfigError(str(exc)) from None
        if kkl.n_y != system.n_y:
            raise ConfigError(f"kkl.B: must have one column per output of {system.name} "
                              f"({system.n_y}: {', '.join(system.output_names())}), got {kkl.n_y}")
        if kkl.n_z < 2 * system.n + 1:
            warnings.warn(
                f"kkl.A: n_z = {kkl.n_z} is below 2n + 1 = {2 * system.n + 1} for real (A, B) "
                "(Brivadis et al. 2023); the KKL map may not be injective",
                NZWarning, stacklevel=2,
            )
        return kkl


class NZWarning(UserWarning):
    """n_z below 2n + 1 (silence it with ``warnings`` filters or ``PYTHONWARNINGS``)."""
