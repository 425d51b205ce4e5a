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


# HyperKKL's filter matrix for the Rössler system (``M`` in configs/systems/rossler.yaml of
# yehias21/HyperKKL at commit c947972; a later version of that file dropped it): dense and
# Hurwitz, its slowest eigenvalue's real part -0.42.
HYPERKKL_M = (
    (-2.12116939, 2.73877907, -0.75338041, 3.13947511, 1.00581224, -5.34548426, -5.34544528),
    (-5.91811463, -1.99160105, -0.26953991, 0.45654273, -0.56750459, -3.79023002, -3.00480715),
    (-1.27814843, -2.08375366, -2.60781906, -4.11186517, 0.33087248, 0.08191241, -2.81998688),
    (0.69080313, 2.00687664, 3.02478991, -3.53231915, -0.89704804, -5.19153027, 3.16796666),
    (-1.16566857, -0.53979687, -0.30300461, -3.79753229, -2.7939018, -0.30176078, -2.61480264),
    (2.97899741, 3.97265572, -2.04951338, -1.08716448, -0.98741222, -4.7047881, -1.38218644),
    (0.95887295, 0.43056828, -1.39564903, -3.18608794, 3.74388666, -3.88509855, -3.07468653),
)


@dataclass(frozen=True)
class RosslerHyperKKL(Rossler):
    """HyperKKL's Rössler as their benchmark sets it up: a = b = 0.1, c = 14, their dense filter
    matrix A = M with B = 1, initial states in [-10, 10]^3, 50 time units (the input and output as
    above)."""

    name: str = "rossler_hyperkkl"
    source: str = "HyperKKL's Rössler: their parameters, initial box, horizon and dense 7 x 7 A = M, B = 1"
    t_end: float = 50.0
    t_test: float = 50.0
    x0_low: tuple[float, ...] = (-10.0, -10.0, -10.0)
    x0_high: tuple[float, ...] = (10.0, 10.0, 10.0)
    kkl_A: tuple[tuple[float, ...], ...] = HYPERKKL_M
    a: float = 0.1
    b: float = 0.1
    c: float = 14.0
