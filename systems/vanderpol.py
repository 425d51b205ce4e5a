"""Van der Pol oscillator, x1' = x2, x2' = mu (1 - x1^2) x2 - x1 + u, y = x1 (mu = 1).

The input u is a force on the second equation (the forced Van der Pol oscillator). HyperKKL's
benchmark's horizon is ``system=vanderpol_hyperkkl``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from systems.base import System, assemble, assemble_matrix, components, input_components


@dataclass(frozen=True)
class VanDerPol(System):
    name: str = "vanderpol"
    n: int = 2
    t_end: float = 200.0
    burn_in: float = 20.0
    x0_low: tuple[float, ...] = (-3.0, -3.0)
    x0_high: tuple[float, ...] = (3.0, 3.0)
    kkl_A: tuple[tuple[float, ...], ...] = tuple(
        tuple(-float(k) if i == j else 0.0 for j in range(5)) for i, k in enumerate(range(1, 6))
    )
    kkl_B: tuple[float, ...] = (1.0,) * 5
    source: str = "n_z = 2n + 1 = 5 (Brivadis et al. 2023); eigenvalues -1..-5 chosen here"
    mu: float = 1.0

    inputs: ClassVar[tuple[str, ...]] = ("u",)
    input_doc: ClassVar[str] = "x2' = mu (1 - x1^2) x2 - x1 + u: a force on the second equation"

    def f(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        x1, x2 = components(x)
        if u is None:
            return assemble([x2, self.mu * (1.0 - x1 * x1) * x2 - x1], x)
        (u1,) = input_components(u, x, 1)
        return assemble([x2, self.mu * (1.0 - x1 * x1) * x2 - x1 + u1], x)

    def jacobian(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        x1, x2 = components(x)
        return assemble_matrix([[0.0, 1.0],
                                [-2.0 * self.mu * x1 * x2 - 1.0, self.mu * (1.0 - x1 * x1)]], x)

    def h(self, x: np.ndarray) -> np.ndarray:
        return x[..., 0]


@dataclass(frozen=True)
class VanDerPolHyperKKL(VanDerPol):
    """Van der Pol as HyperKKL's benchmark sets it up: mu = 1, initial states in [-3, 3]^2 (the
    suite's own), their horizon of 50 time units."""

    name: str = "vanderpol_hyperkkl"
    source: str = "HyperKKL's Van der Pol: A = -diag(1..5), B = 1, their horizon"
    t_end: float = 50.0
    t_test: float = 50.0
