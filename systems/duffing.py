"""Reversed Duffing oscillator of the KKL literature (Ramos et al. 2020; Buisson-Fenet et al. 2022):
x1' = a x2^3, x2' = -b x1 + u, y = x1 (a = b = 1, ``system.params.a`` and ``.b``: the
coefficients a wrong model scales). Conservative: every orbit is closed.

The input u is a force on the second equation (as a forcing term of an oscillator enters its
velocity); ``input=zero`` is the autonomous system."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from systems.base import System, assemble, assemble_matrix, components, input_components


@dataclass(frozen=True)
class Duffing(System):
    name: str = "duffing"
    n: int = 2
    t_end: float = 200.0
    burn_in: float = 20.0
    x0_low: tuple[float, ...] = (-1.0, -1.0)
    x0_high: tuple[float, ...] = (1.0, 1.0)
    kkl_A: tuple[tuple[float, ...], ...] = tuple(
        tuple(-float(k) if i == j else 0.0 for j in range(5)) for i, k in enumerate(range(1, 6))
    )
    kkl_B: tuple[float, ...] = (1.0,) * 5
    n_train: int = 5  # each orbit keeps its energy: one trajectory covers one orbit only
    source: str = "n_z = 2n + 1 = 5 (Brivadis et al. 2023); eigenvalues -1..-5 chosen here"
    a: float = 1.0  # x1' = a x2^3
    b: float = 1.0  # x2' = -b x1 + u

    inputs: ClassVar[tuple[str, ...]] = ("u",)
    input_doc: ClassVar[str] = "x2' = -x1 + u: a force on the second equation"

    def f(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        x1, x2 = components(x)
        if u is None:
            return assemble([self.a * (x2 * x2 * x2), -(self.b * x1)], x)
        (u1,) = input_components(u, x, 1)
        return assemble([self.a * (x2 * x2 * x2), -(self.b * x1) + u1], x)

    def jacobian(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        _x1, x2 = components(x)
        return assemble_matrix([[0.0, 3.0 * self.a * x2 * x2], [-self.b, 0.0]], x)

    def h(self, x: np.ndarray) -> np.ndarray:
        return x[..., 0]


@dataclass(frozen=True)
class ForcedDuffing(System):
    """HyperKKL's Duffing oscillator, x'' + x + x^3 = u: x1' = x2, x2' = -x1 - x1^3 + u, y = x1,
    x0 ~ U[-1, 1]^2, their horizon of 50 time units (another variant than the reversed Duffing
    above; conservative at u = 0)."""

    name: str = "duffing_hyperkkl"
    n: int = 2
    t_end: float = 50.0
    t_test: float = 50.0
    burn_in: float = 20.0
    x0_low: tuple[float, ...] = (-1.0, -1.0)
    x0_high: tuple[float, ...] = (1.0, 1.0)
    kkl_A: tuple[tuple[float, ...], ...] = tuple(
        tuple(-float(k) if i == j else 0.0 for j in range(5)) for i, k in enumerate(range(1, 6)))
    kkl_B: tuple[float, ...] = (1.0,) * 5
    n_train: int = 5  # each orbit keeps its energy at u = 0
    source: str = "HyperKKL's Duffing; A = -diag(1..5), B = 1 (their 2-state filter)"

    inputs: ClassVar[tuple[str, ...]] = ("u",)
    input_doc: ClassVar[str] = "x2' = -x1 - x1^3 + u: a force on the second equation"

    def f(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        x1, x2 = components(x)
        dx2 = -x1 - x1 * x1 * x1
        if u is not None:
            dx2 = dx2 + input_components(u, x, 1)[0]
        return assemble([x2, dx2], x)

    def jacobian(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        x1, _x2 = components(x)
        return assemble_matrix([[0.0, 1.0], [-1.0 - 3.0 * x1 * x1, 0.0]], x)

    def h(self, x: np.ndarray) -> np.ndarray:
        return x[..., 0]
