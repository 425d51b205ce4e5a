"""Rössler system, x1' = -x2 - x3, x2' = x1 + a x2 + u, x3' = b + x3 (x1 - c), y = x2
(a = b = 0.2, c = 5.7: the chaotic regime).

The input u is added to the second equation, the measured state's (as HyperKKL's). HyperKKL's own
parameter set, a = b = 0.1 and c = 14, is ``system=rossler_hyperkkl``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from systems.base import System, assemble, assemble_matrix, components, input_components


@dataclass(frozen=True)
class Rossler(System):
    name: str = "rossler"
    n: int = 3
    t_end: float = 500.0
    burn_in: float = 20.0
    x0_low: tuple[float, ...] = (-5.0, -5.0, 0.0)
    x0_high: tuple[float, ...] = (5.0, 5.0, 1.0)
    kkl_A: tuple[tuple[float, ...], ...] = tuple(
        tuple(-float(k) if i == j else 0.0 for j in range(7)) for i, k in enumerate(range(1, 8))
    )
    kkl_B: tuple[float, ...] = (1.0,) * 7
    source: str = "n_z = 2n + 1 = 7 (Brivadis et al. 2023); eigenvalues -1..-7 chosen here"
    a: float = 0.2
    b: float = 0.2
    c: float = 5.7

    inputs: ClassVar[tuple[str, ...]] = ("u",)
    input_doc: ClassVar[str] = "x2' = x1 + a x2 + u: added to the measured state's equation"

    def f(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        x1, x2, x3 = components(x)
        dx2 = x1 + self.a * x2
        if u is not None:
            dx2 = dx2 + input_components(u, x, 1)[0]
        return assemble([-x2 - x3, dx2, self.b + x3 * (x1 - self.c)], x)

    def jacobian(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        x1, _x2, x3 = components(x)
        return assemble_matrix([[0.0, -1.0, -1.0], [1.0, self.a, 0.0], [x3, 0.0, x1 - self.c]], x)

    def h(self, x: np.ndarray) -> np.ndarray:
        return x[..., 1]


@dataclass(frozen=True)
class RosslerHyperKKL(Rossler):
    """HyperKKL's Rössler parameters, a = b = 0.1, c = 14 (the input and output as above). Their
    filter is a dense 7 x 7 A whose entries they do not list; this one keeps the suite's
    -diag(1..7)."""

    name: str = "rossler_hyperkkl"
    source: str = "HyperKKL's Rössler parameters; A = -diag(1..7), B = 1 (theirs is a dense 7 x 7 A)"
    a: float = 0.1
    b: float = 0.1
    c: float = 14.0
