"""The Lorenz system in the paper's scaled form (Sec. IV): the classical Lorenz-63 state divided
by 10, so that x1' = 10(x2 - x1), x2' = x1(28 - 10 x3) - x2 + u, x3' = 10 x1 x2 - (8/3) x3, y = x2.

The input u is added to the second equation, the measured state's (HyperKKL's choice: the
input then reaches the output directly, and through x2 the other states); in the classical
coordinates it is a forcing 10 u."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from systems.base import System, assemble, assemble_matrix, components, input_components


@dataclass(frozen=True)
class Lorenz(System):
    name: str = "lorenz"
    n: int = 3
    t_end: float = 500.0
    burn_in: float = 20.0
    x0_low: tuple[float, ...] = (-2.0, -2.0, 0.5)
    x0_high: tuple[float, ...] = (2.0, 2.0, 4.5)
    kkl_A: tuple[tuple[float, ...], ...] = (
        (-8.0, 0.0, 0.0, 0.0),
        (0.0, -4.0, 0.0, 0.0),
        (0.0, 0.0, -2.0, 0.0),
        (0.0, 0.0, 0.0, -1.0),
    )
    kkl_B: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)
    source: str = "Tang, Sec. IV: A = -diag(8, 4, 2, 1), B = ones (n_z = 4 < 2n + 1 = 7)"
    sigma: float = 10.0
    rho: float = 28.0
    beta: float = 8.0 / 3.0

    inputs: ClassVar[tuple[str, ...]] = ("u",)
    input_doc: ClassVar[str] = "x2' = x1 (28 - 10 x3) - x2 + u: added to the measured state's equation"

    def f(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        x1, x2, x3 = components(x)
        dx2 = x1 * (self.rho - 10.0 * x3) - x2
        if u is not None:
            dx2 = dx2 + input_components(u, x, 1)[0]
        return assemble([self.sigma * (x2 - x1), dx2, 10.0 * x1 * x2 - self.beta * x3], x)

    def jacobian(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        x1, x2, x3 = components(x)
        return assemble_matrix([[-self.sigma, self.sigma, 0.0],
                                [self.rho - 10.0 * x3, -1.0, -10.0 * x1],
                                [10.0 * x2, 10.0 * x1, -self.beta]], x)

    def h(self, x: np.ndarray) -> np.ndarray:
        return x[..., 1]
