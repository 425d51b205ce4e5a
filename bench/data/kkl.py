"""The LTI part of the KKL observer, z' = A z + B y (paper eq. 2), discretized exactly.

With y held constant over each step (zero-order hold) the exact recursion is
``z_{k+1} = Ad z_k + Bd y_k`` with ``Ad = e^{A dt}`` and ``Bd = int_0^dt e^{A s} ds B``, both
read off one matrix exponential of the augmented matrix ``[[A, B], [0, 0]] dt``. On recorded
time stamps whose steps h_k are not uniform the same hold is exact per step (``Ad_k = e^{A h_k}``,
one exponential per step, batched). B is ``(n_z,)`` for one output, ``(n_z, p)`` for p outputs.

A system's input u enters the observer as ``kkl.input_mode`` says: ``ignore``, the static KKL
observer of the paper, z from y alone; ``filter``, the input filtered too, z_u' = A_u z_u + B_u u
(held likewise), and the network maps (z, z_u) to x, so that every network design (and its prior
bound and certificates) applies unchanged to the input-aware observer; ``affine``, the input-affine
observer z' = A z + B y + Psi(z) u with Psi learned (:mod:`bench.data.input_gain`); ``hyper``,
HyperKKL's input-conditioned decoder (``methods.hyper``): z from y alone, and an encoder of the
recent input past (a window of :class:`HyperSettings`) correcting the decoder's weights.
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from scipy.linalg import expm, solve_continuous_lyapunov

from bench.data.input_gain import GainSettings, InputGain
from bench.records import ConfigError, Record, at_least, nonneg, positive, setting
from bench.stages import stage
from systems.base import per_output_pair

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
    # Each column of B scaled to a largest entry of 1 (a right multiplication of the B block),
    # then each row (a left multiplication): neither changes the rank, and entries of very
    # different sizes (B of 1e300 beside A of 1) do not hide a rank that is there.
    B2 = B.reshape(n_z, -1)
    cols = np.abs(B2).max(axis=0, keepdims=True)
    B2 = np.divide(B2, cols, out=np.zeros_like(B2), where=cols > 0)
    for lam in eig:
        pbh = np.hstack([A - lam * np.eye(n_z), B2])
        norms = np.abs(pbh).max(axis=1, keepdims=True)  # (a 2-norm would overflow at 1e300)
        pbh = np.divide(pbh, norms, out=np.zeros_like(pbh), where=norms > 0)
        if np.linalg.matrix_rank(pbh, tol=1e-10 * n_z) < n_z:
            raise KKLError("kkl.A, kkl.B: (A, B) must be controllable (PBH rank < n_z at an eigenvalue of A, to "
                           "1e-10 relative)")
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
class HyperSettings:
    """``kkl.input_mode=hyper``: the decoder reads ``points`` input samples ``stride`` grid steps
    apart (the last one the current), through an LSTM of ``hidden`` units whose state sets the
    rank-``rank`` corrections of the first and last layers' weights."""

    points: int
    stride: int
    hidden: int
    rank: int


@dataclass(frozen=True)
class KKLFilter:
    """The observer's linear filter on a fixed grid step ``dt``: the output's pair (A, B) and,
    for ``kkl.input_mode=filter``, the input's pair (A_u, B_u) beside it (B_u ``(n_zu, m)``)."""

    A: np.ndarray
    B: np.ndarray
    dt: float
    A_u: np.ndarray | None = None
    B_u: np.ndarray | None = None
    # input_mode=affine: how Psi is learned, and once learned from a data set, Psi itself.
    affine: GainSettings | None = None
    gain: InputGain | None = None
    hyper: HyperSettings | None = None  # input_mode=hyper: the decoder's input window and encoder

    @classmethod
    def from_config(cls, A: object, B: object, dt: float) -> KKLFilter:
        A_arr, B_arr = check_pair(A, B)
        return cls(A_arr, B_arr, float(dt))

    @property
    def n_z(self) -> int:
        """The observer state's size, the network's input: n_z of the output's filter plus the
        input's."""
        return self.A.shape[0] + (0 if self.A_u is None else self.A_u.shape[0])

    @property
    def n_zy(self) -> int:
        """The output filter's state size."""
        return self.A.shape[0]

    @property
    def n_u(self) -> int:
        """The inputs the observer filters (0 unless ``input_mode=filter``)."""
        return 0 if self.B_u is None else self.B_u.shape[1]

    @property
    def mode(self) -> str:
        """``kkl.input_mode``: ignore, filter, affine or hyper."""
        if self.hyper is not None:
            return "hyper"
        return "filter" if self.A_u is not None else "affine" if self.affine is not None else "ignore"

    def key(self) -> tuple:
        """What defines the filter (a data set's memo key)."""
        extra = () if self.A_u is None else (self.A_u.tobytes(), self.B_u.tobytes(), self.B_u.shape)
        learned = () if self.gain is None else self.gain.key()
        return (self.A.tobytes(), self.B.tobytes(), self.dt, *extra, self.affine, *learned, self.hyper)

    def with_gain(self, gain: InputGain) -> KKLFilter:
        """The input-affine filter with its learned Psi."""
        return replace(self, gain=gain)

    @functools.cached_property
    def _input_filter(self) -> KKLFilter:
        B_u = self.B_u[:, 0] if self.B_u.shape[1] == 1 else self.B_u
        return KKLFilter(self.A_u, B_u, self.dt)

    @property
    def discrete(self) -> tuple[np.ndarray, np.ndarray]:
        return zoh_discretize(self.A, self.B, self.dt)

    @property
    def n_y(self) -> int:
        return 1 if self.B.ndim == 1 else self.B.shape[1]

    def filter(self, y: np.ndarray, z0: np.ndarray | None = None, t: np.ndarray | None = None,
               u: np.ndarray | None = None) -> np.ndarray:
        """z from y of shape ``(batch, T)`` (or ``(T,)``; ``(batch, T, p)`` or ``(T, p)`` for p
        outputs), z(0) = z0 (default 0), on the grid of step ``dt`` or, given, on the time stamps
        ``t`` (``(T,)`` shared or ``(batch, T)``; steps equal to dt take the grid's path); with an
        input filter, the inputs ``u`` (``(batch, T, m)`` or ``(T, m)``; None: zero) filtered
        beside it, their states after y's.

        Returns ``(batch, T, n_z)`` (or ``(T, n_z)``); ``z_k`` depends on ``y_0 .. y_{k-1}``
        (and ``u_0 .. u_{k-1}``).
        """
        if self.gain is not None and u is not None:
            return self._affine_filter(y, z0, t, u)
        if self.A_u is None:
            return self._output_filter(y, z0, t)
        n_zy = self.n_zy
        z = self._output_filter(y, None if z0 is None else z0[..., :n_zy], t)
        if u is None:
            u = np.zeros((*z.shape[:-1], self.n_u))
        u = np.asarray(u, float)
        if u.shape[:-1] != z.shape[:-1] or u.shape[-1] != self.n_u:
            raise ValueError(f"filter: u must have shape {(*z.shape[:-1], self.n_u)}, got {u.shape}")
        z_u = self._input_filter._output_filter(u[..., 0] if self.n_u == 1 else u,
                                                None if z0 is None else z0[..., n_zy:], t)
        return np.concatenate([z, z_u], axis=-1)

    def _affine_filter(self, y: np.ndarray, z0: np.ndarray | None, t: np.ndarray | None, u: np.ndarray) -> np.ndarray:
        """z_{k+1} = Ad z_k + Bd y_k + Gd Psi(z_k) u_k (input_mode=affine), on the grid of step dt."""
        with stage("filtering"):
            y = np.asarray(y, dtype=float)
            single = y.ndim == (1 if self.n_y == 1 else 2)
            y2 = y[None] if single else y
            y2 = y2.reshape(*y2.shape[:2], -1)
            u2 = np.asarray(u, float)
            u2 = u2[None] if single else u2
            if recorded_steps(t, self.dt, y2.shape[0], y2.shape[1]) is not None:
                raise ValueError("filter: the input-affine observer runs on the grid of step dt only")
            Ad, Bd = self.discrete
            Gd = zoh_discretize(self.A, np.eye(self.n_zy), self.dt)[1]
            batch, T, _ = y2.shape
            z = np.empty((batch, T, self.n_zy))
            z[:, 0] = 0.0 if z0 is None else z0
            drive = np.einsum("ip,bkp->bki", Bd.reshape(self.n_zy, -1), y2)
            term, AdT = self.gain.driven(Gd), Ad.T.copy()
            for k in range(T - 1):
                z[:, k + 1] = z[:, k] @ AdT + drive[:, k] + term(z[:, k], u2[:, k])
            return z[0] if single else z

    def _output_filter(self, y: np.ndarray, z0: np.ndarray | None, t: np.ndarray | None) -> np.ndarray:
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
        z = np.empty((batch, T, self.n_zy))
        z[:, 0] = 0.0 if z0 is None else z0
        if _is_diagonal(self.A):
            # Diagonal A: e^{a h} and (e^{a h} - 1) / a B, in closed form for every step.
            a = np.diag(self.A)
            Ad = np.exp(steps[..., None] * a)  # (batch, T - 1, n_z)
            u = np.einsum("ij,bkj->bki", self.B.reshape(self.n_zy, -1), y[:, :-1]) * ((Ad - 1.0) / a)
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
        z = np.empty((batch, T, self.n_zy))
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

            start = np.broadcast_to(z[:, 0], (batch, self.n_zy))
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
    input_mode: Literal["ignore", "filter", "affine", "hyper"] = setting(
        "ignore", doc="how the observer uses the system's input: ignore it (the static KKL map of the paper), "
        "or filter it too (z_u' = A_u z_u + B_u u) and map (z, z_u) to x, or the input-affine observer "
        "z' = A z + B y + Psi(z) u with Psi learned (Woelk, Morris & Tang; bench/data/input_gain.py), or "
        "HyperKKL's decoder with input-dependent low-rank weight corrections (methods/hyper.py; method=mlp)")
    A_u: Any = setting(None, doc="input_mode=filter: the input filter's Hurwitz matrix (null: a copy of the "
                       "output's one-output A per input)")
    B_u: Any = setting(None, doc="input_mode=filter: n_zu x m (null: a copy of the output's one-output B per input)")
    affine_hidden: list[int] = setting([32, 32], ge=1, doc="input_mode=affine: hidden widths of the tanh MLPs "
                                       "Psi and T_phi (the forward map Psi is learned with)")
    affine_steps: int = at_least(1, 1000, "input_mode=affine: full-batch Adam steps of Psi's training")
    affine_lr: float = positive(3e-3, "input_mode=affine: Adam's learning rate for Psi")
    hyper_window: float | None = positive(None, "input_mode=hyper: the input past the encoder reads [time] "
                                          "(null: 5 time constants of the slowest eigenvalue of A)")
    hyper_points: int = at_least(2, 20, "input_mode=hyper: samples of the input past, evenly spaced over the window")
    hyper_hidden: int = at_least(1, 16, "input_mode=hyper: the LSTM encoder's hidden size")
    hyper_rank: int = at_least(1, 2, "input_mode=hyper: rank of the corrections of the first and last layers' weights")
    affine_noise: float = nonneg(0.05, "input_mode=affine: Psi is fitted at z perturbed by this share of its "
                                 "spread (it is otherwise unconstrained off the set T(X) the data cover)")
    affine_samples: int = at_least(10, 3000, "input_mode=affine: samples of each kind (autonomous, input-driven) "
                                   "Psi is learned from")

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
        if self.input_mode != "filter":
            for name in ("A_u", "B_u"):
                if getattr(self, name) is not None:
                    raise ConfigError(f"kkl.{name}: only with kkl.input_mode=filter (got input_mode={self.input_mode})")
        if self.input_mode != "ignore" and system.recorded:
            raise ConfigError(f"kkl.input_mode: {system.name}'s recordings have no input; use input_mode=ignore "
                              "(a simulated twin driven by its input: e.g. system=qube_model)")
        if self.input_mode != "ignore" and system.n_u == 0:
            raise ConfigError(f"kkl.input_mode: {self.input_mode} needs a system with inputs; {system.name} has "
                              "none (use input_mode=ignore)")
        if self.input_mode == "filter":
            kkl = self._with_input_filter(kkl, system)
        elif self.input_mode == "affine":
            kkl = replace(kkl, affine=GainSettings(tuple(self.affine_hidden), self.affine_steps, self.affine_lr,
                                                   self.affine_samples, self.affine_noise))
        elif self.input_mode == "hyper":
            slowest = float(np.min(np.abs(np.linalg.eigvals(kkl.A).real)))
            window = 5.0 / slowest if self.hyper_window is None else self.hyper_window
            stride = max(1, int(round(window / dt / (self.hyper_points - 1))))
            kkl = replace(kkl, hyper=HyperSettings(self.hyper_points, stride, self.hyper_hidden, self.hyper_rank))
        if kkl.n_zy < 2 * system.n + 1:
            warnings.warn(
                f"kkl.A: n_z = {kkl.n_zy} is below 2n + 1 = {2 * system.n + 1}, the filter size that makes the "
                "KKL map injective for almost every real (A, B) (Brivadis et al. 2023); fewer often suffice "
                "(the paper's Lorenz uses n_z = 4), and the validation loss tells",
                NZWarning, stacklevel=2,
            )
        return kkl

    def _with_input_filter(self, kkl: KKLFilter, system: System) -> KKLFilter:
        """``kkl`` with the input's pair (A_u, B_u) beside it: the keys', or one copy per input of
        the output's one-output pair (for p outputs, of the first output's block)."""
        if (self.A_u is None) != (self.B_u is None):
            raise ConfigError("kkl.A_u, kkl.B_u: set both or neither")
        if self.A_u is None:
            A1, B1 = kkl.A, kkl.B
            if B1.ndim == 2:  # p outputs: the first output's block
                rows = np.flatnonzero(B1[:, 0])
                A1, B1 = A1[np.ix_(rows, rows)], B1[rows, 0]
            A_u, B_u = per_output_pair(A1, B1, system.n_u)
        else:
            A_u, B_u = self.A_u, self.B_u
        try:
            A_u, B_u = check_pair(A_u, B_u)
        except KKLError as exc:
            raise ConfigError(str(exc).replace("kkl.A", "kkl.A_u").replace("kkl.B", "kkl.B_u")) from None
        B_u = B_u.reshape(len(B_u), -1)
        if B_u.shape[1] != system.n_u:
            raise ConfigError(f"kkl.B_u: must have one column per input of {system.name} ({system.n_u}), "
                              f"got {B_u.shape[1]}")
        return KKLFilter(kkl.A, kkl.B, kkl.dt, A_u, B_u)


class NZWarning(UserWarning):
    """n_z below 2n + 1 (silence it with ``warnings`` filters or ``PYTHONWARNINGS``)."""
