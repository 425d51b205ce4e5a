"""The System interface: a plant x' = f(x, u), y = h(x), with m inputs (m = 0: autonomous).

Every system is a small frozen dataclass; arrays are 1-D per state and batched on a leading
axis: ``f(x, u)`` takes ``x`` of shape ``(..., n)`` and ``u`` of shape ``(..., m)`` (m = ``n_u``; or None: no
input, the autonomous vector field computed exactly as without the input term) and returns the
shape of ``x``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar

import numpy as np


def components(x: np.ndarray) -> list:
    """The state components of ``x (..., n)`` for writing ``f`` once for every shape: plain floats
    for a single state (the ODE right-hand side of one trajectory, called ~10^5 times per
    simulation: Python float arithmetic is ~10x faster than numpy's on 1-element arrays and
    rounds identically, IEEE double either way), arrays ``x[..., i]`` otherwise."""
    if x.ndim == 1:
        return x.tolist()
    return [x[..., i] for i in range(x.shape[-1])]


def input_components(u: np.ndarray | None, x: np.ndarray, m: int) -> list:
    """The input components of ``u (..., m)`` as :func:`components` gives the state's (floats
    for one state, arrays otherwise); ``m`` zeros when ``u`` is None."""
    if u is None:
        return [0.0] * m
    u = np.asarray(u, float)
    if x.ndim == 1 and u.ndim == 1:
        return u.tolist()
    return [u[..., j] for j in range(m)]


def assemble(parts: list, x: np.ndarray) -> np.ndarray:
    """The inverse of :func:`components`: ``f``'s value with the shape of ``x``."""
    if x.ndim == 1:
        return np.array(parts, dtype=float)
    out = np.empty(x.shape)
    for i, part in enumerate(parts):
        out[..., i] = part
    return out


def assemble_matrix(rows: list[list], x: np.ndarray) -> np.ndarray:
    """A Jacobian ``(..., n, n)`` from its entries (floats or arrays over the batch of ``x``),
    filled in place (a nest of ``np.stack`` costs ~40 us per call in the Kalman filters)."""
    out = np.empty((*x.shape[:-1], len(rows), len(rows[0])))
    for i, row in enumerate(rows):
        for j, entry in enumerate(row):
            out[..., i, j] = entry
    return out


def state_error(x_hat: np.ndarray, x: np.ndarray, angle_states: tuple[int, ...] = ()) -> np.ndarray:
    """``x_hat - x``, the differences of the states ``angle_states`` wrapped to [-pi, pi)."""
    err = np.asarray(x_hat, float) - np.asarray(x, float)
    if angle_states:
        idx = list(angle_states)
        err[..., idx] = np.mod(err[..., idx] + np.pi, 2 * np.pi) - np.pi
    return err


def per_output_pair(A1: Any, B1: Any, p: int) -> tuple[list, list]:
    """The filter pair of ``p`` outputs, each with its own copy of the one-output pair
    ``(A1, B1)``: A = diag(A1, ..., A1), B = diag(B1, ..., B1)."""
    A1, B1 = np.asarray(A1, float), np.asarray(B1, float)
    n_z = len(B1)
    A = np.kron(np.eye(p), A1)
    B = np.zeros((p * n_z, p))
    for k in range(p):
        B[k * n_z:(k + 1) * n_z, k] = B1
    return A.tolist(), B.tolist()


@dataclass(frozen=True)
class System:
    """Base class. Subclasses set ``name``, ``n`` and override :meth:`f`, :meth:`jacobian`, :meth:`h`.

    Defaults for the benchmark protocol live beside the model so that a new system is one file:
    ``t_end`` (training horizon), ``burn_in`` (time dropped before sampling / scoring),
    ``x0_low``/``x0_high`` (the box the initial conditions are drawn from, uniformly), the default
    KKL pair ``kkl_A``/``kkl_B``, ``n_train`` (training trajectories: more than one where one orbit
    cannot cover the test set), ``state_names`` (the per-state columns; default x1, ..., xn) and
    ``output_name`` (the measured output's column in a recording, ``python -m bench.estimate``).

    A system with inputs names them in :attr:`inputs` (their columns, ``u`` for one by default)
    and takes them in ``f(x, u)`` and ``jacobian(x, u)``; ``u = None`` is the zero input, and its
    value must be the autonomous one to the last bit (the suite's results at ``input=zero`` do
    not move when a system gains an input).
    """

    name: str = "system"
    n: int = 1
    t_end: float = 100.0
    burn_in: float = 10.0
    x0_low: tuple[float, ...] = field(default_factory=tuple)
    x0_high: tuple[float, ...] = field(default_factory=tuple)
    kkl_A: tuple[tuple[float, ...], ...] = field(default_factory=tuple)
    kkl_B: tuple[float, ...] = field(default_factory=tuple)
    n_train: int = 1
    dt: float = 0.01
    m: int = 2000
    n_test: int = 5
    t_test: float = 120.0
    state_names: tuple[str, ...] = field(default_factory=tuple)
    output_name: str = "y"
    source: str = ""

    # Not fields (not model parameters): what the benchmark needs to know of the system.
    # ``options``: fields a subclass adds that are settings of the run, not of the model
    # (``system.output`` of qube), set as ``system.KEY`` and not in ``system.params``;
    # ``angle_states``: the states that are angles, scored by wrapped differences;
    # ``method_defaults``: the system's own defaults of method keys, by method name (a key the
    # user sets wins); ``recorded``: trajectories come from recordings (:class:`RecordedSystem`).
    options: ClassVar[tuple[str, ...]] = ()
    angle_states: ClassVar[tuple[int, ...]] = ()
    method_defaults: ClassVar[dict[str, dict[str, Any]]] = {}
    recorded: ClassVar[bool] = False
    # ``inputs``: the inputs' names (empty: autonomous); ``input_doc``: where they enter, in words.
    inputs: ClassVar[tuple[str, ...]] = ()
    input_doc: ClassVar[str] = ""
    # ``known_params``: model parameters that are settings or constants of nature (gravity, an
    # inflow's concentration), not estimates: a wrong model (``method.model_error``) keeps them.
    known_params: ClassVar[tuple[str, ...]] = ()

    def f(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:  # pragma: no cover - abstract
        """The vector field x' = f(x, u), ``(..., n), (..., m) -> (..., n)``."""
        raise NotImplementedError

    def jacobian(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        """df/dx at ``x`` of shape ``(..., n)`` (and input ``u``), returned with shape
        ``(..., n, n)`` (optional: only the EKF needs it)."""
        raise NotImplementedError(f"system {self.name} defines no jacobian")

    @property
    def n_u(self) -> int:
        """The number of inputs, m (``self.m`` is the protocol's sample count)."""
        return len(self.inputs)

    @classmethod
    def has_jacobian(cls) -> bool:
        return cls.jacobian is not System.jacobian

    def h(self, x: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        """The measured output: shape ``(...,)`` for one output (as in the paper), ``(..., p)``
        for p outputs (:meth:`output_names`)."""
        raise NotImplementedError

    def output_names(self) -> tuple[str, ...]:
        """The outputs' names (their columns in a recording); one output by default."""
        return (self.output_name,)

    @property
    def n_y(self) -> int:
        return len(self.output_names())

    def h_jacobian(self, x: np.ndarray) -> np.ndarray:
        """dh/dx, shape ``(..., n)`` for one output, ``(..., p, n)`` for p. Default: h is
        linear (coordinates), found by unit probes."""
        return np.broadcast_to(self._h_rows, (*x.shape[:-1], *self._h_rows.shape)).copy()

    @functools.cached_property
    def _h_rows(self) -> np.ndarray:
        e = np.eye(self.n)
        rows = np.array([np.atleast_1d(self.h(e[i]) - self.h(np.zeros(self.n))) for i in range(self.n)]).T
        return rows[0] if self.n_y == 1 else rows

    def kkl_pair(self) -> tuple[Any, Any]:
        """The default filter pair (A, B) (``kkl.A``, ``kkl.B`` left null); B is ``(n_z,)`` for
        one output, ``(n_z, p)`` for p."""
        return self.kkl_A, self.kkl_B

    def state_error(self, x_hat: np.ndarray, x: np.ndarray) -> np.ndarray:
        """``x_hat - x``, with the angles' differences wrapped to [-pi, pi)."""
        return state_error(x_hat, x, self.angle_states)

    def sample_x0(self, rng: np.random.Generator, count: int) -> np.ndarray:
        """Initial conditions, uniform in the box ``[x0_low, x0_high]``, shape ``(count, n)``."""
        low, high = np.asarray(self.x0_low, float), np.asarray(self.x0_high, float)
        return rng.uniform(low, high, size=(count, self.n))

    def names(self) -> tuple[str, ...]:
        """The states' names (``rmse_NAME`` columns)."""
        return self.state_names or tuple(f"x{i + 1}" for i in range(self.n))

    @classmethod
    def param_names(cls) -> list[str]:
        """The model parameters (``system.params.*``): the fields a subclass adds to this base,
        less its :attr:`options`."""
        base = {f.name for f in fields(System)} | set(cls.options)
        return [f.name for f in fields(cls) if f.name not in base]

    @classmethod
    def uncertain_params(cls) -> list[str]:
        """The model parameters a wrong model scales (``method.model_error``): all but
        :attr:`known_params`."""
        return [name for name in cls.param_names() if name not in cls.known_params]

    def option_values(self) -> dict[str, Any]:
        """The run settings among the fields (``system.KEY``), with their values."""
        return {name: getattr(self, name) for name in self.options}

    def params(self) -> dict[str, float]:
        """The model parameters' values."""
        return {name: getattr(self, name) for name in self.param_names()}

    def with_params(self, **params: float) -> System:
        """A copy with some model parameters changed (used to test a model-based observer
        with a deliberately wrong model)."""
        from dataclasses import replace

        return replace(self, **params)


@dataclass(frozen=True)
class RecordedSystem(System):
    """A system whose trajectories are recordings of a real plant, not simulations.

    ``f`` (and ``jacobian``) are the plant's identified model: what the model-based filters use
    and what ``data.train_on=model`` trains the neural observers on. A subclass says which
    recordings exist and how to read one (:meth:`load_recording`: time stamps from 0 and states
    in the system's convention), and which are its default training and test recordings.
    """

    recorded: ClassVar[bool] = True
    # The recordings are the consecutive pieces of one recording (time stamps on its clock):
    # the filters run over consecutive pieces as one signal (bench.data.datasets.recording_runs).
    continuous: ClassVar[bool] = False
    default_train_files: ClassVar[tuple[int, ...]] = ()
    default_test_files: ClassVar[tuple[int, ...]] = ()

    def recording_numbers(self) -> tuple[int, ...]:  # pragma: no cover - abstract
        """The numbers of the recordings that exist."""
        raise NotImplementedError

    def load_recording(self, number: int) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
        """``(t (T,), x (T, n))`` of one recording, t starting at 0 (steps need not be uniform;
        a piece of a continuous recording: t on the recording's clock)."""
        raise NotImplementedError

    def recordings_digest(self) -> str:  # pragma: no cover - abstract
        """A hash of the recordings' bytes (part of every run's identity on this system)."""
        raise NotImplementedError

    def from_recording(self, columns: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """A recording's columns (as the device wrote them) in the system's convention."""
        return columns

    def to_recording(self, columns: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The inverse of :meth:`from_recording` (``bench.pipeline.estimate`` writes the device's)."""
        return columns
