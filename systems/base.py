"""The System interface: an autonomous plant x' = f(x), y = h(x) with a scalar output.

Every system is a small frozen dataclass; arrays are 1-D per state and batched on a leading
axis: ``f(x)`` takes ``x`` of shape ``(..., n)`` and returns the same shape.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field, fields

import numpy as np


def components(x: np.ndarray) -> list:
    """The state components of ``x (..., n)`` for writing ``f`` once for every shape: plain floats
    for a single state (the ODE right-hand side of one trajectory, called ~10^5 times per
    simulation: Python float arithmetic is ~10x faster than numpy's on 1-element arrays and
    rounds identically, IEEE double either way), arrays ``x[..., i]`` otherwise."""
    if x.ndim == 1:
        return x.tolist()
    return [x[..., i] for i in range(x.shape[-1])]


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


@dataclass(frozen=True)
class System:
    """Base class. Subclasses set ``name``, ``n`` and override :meth:`f`, :meth:`jacobian`, :meth:`h`.

    Defaults for the benchmark protocol live beside the model so that a new system is one file:
    ``t_end`` (training horizon), ``burn_in`` (time dropped before sampling / scoring),
    ``x0_low``/``x0_high`` (the box the initial conditions are drawn from, uniformly), the default
    KKL pair ``kkl_A``/``kkl_B``, ``n_train`` (training trajectories: more than one where one orbit
    cannot cover the test set), ``state_names`` (the per-state columns; default x1, ..., xn) and
    ``output_name`` (the measured output's column in a recording, ``python -m bench.estimate``).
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
    state_names: tuple[str, ...] = field(default_factory=tuple)
    output_name: str = "y"
    source: str = ""

    def f(self, x: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        """The vector field x' = f(x), ``(..., n) -> (..., n)``."""
        raise NotImplementedError

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """df/dx at ``x`` of shape ``(..., n)``, returned with shape ``(..., n, n)`` (optional:
        only the EKF needs it)."""
        raise NotImplementedError(f"system {self.name} defines no jacobian")

    @classmethod
    def has_jacobian(cls) -> bool:
        return cls.jacobian is not System.jacobian

    def h(self, x: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        """The measured output, shape ``(...,)`` (one output, as in the paper)."""
        raise NotImplementedError

    def h_jacobian(self, x: np.ndarray) -> np.ndarray:
        """dh/dx, shape ``(..., n)``. Default: h is linear (a coordinate), found by unit probes."""
        return np.broadcast_to(self._h_row, x.shape).copy()

    @functools.cached_property
    def _h_row(self) -> np.ndarray:
        e = np.eye(self.n)
        return np.array([self.h(e[i]) - self.h(np.zeros(self.n)) for i in range(self.n)])

    def sample_x0(self, rng: np.random.Generator, count: int) -> np.ndarray:
        """Initial conditions, uniform in the box ``[x0_low, x0_high]``, shape ``(count, n)``."""
        low, high = np.asarray(self.x0_low, float), np.asarray(self.x0_high, float)
        return rng.uniform(low, high, size=(count, self.n))

    def names(self) -> tuple[str, ...]:
        """The states' names (``rmse_NAME`` columns)."""
        return self.state_names or tuple(f"x{i + 1}" for i in range(self.n))

    @classmethod
    def param_names(cls) -> list[str]:
        """The model parameters (``system.params.*``): the fields a subclass adds to this base."""
        base = {f.name for f in fields(System)}
        return [f.name for f in fields(cls) if f.name not in base]

    def params(self) -> dict[str, float]:
        """The model parameters' values."""
        return {name: getattr(self, name) for name in self.param_names()}

    def with_params(self, **params: float) -> System:
        """A copy with some model parameters changed (used to test a model-based observer
        with a deliberately wrong model)."""
        from dataclasses import replace

        return replace(self, **params)
