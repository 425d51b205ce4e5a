"""The FitzHugh-Nagumo neuron model as HyperKKL's benchmark writes it:
v' = v - v^3 / 3 - w + current + u, w' = eps (v + a - b w), y = v (current = 0.5, eps = 0.08, a = 0.7, b = 0.8:
a limit cycle). The input u is a current added to the first equation, as theirs."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from systems.base import System, assemble, assemble_matrix, components, input_components


@dataclass(frozen=True)
class FitzHughNagumo(System):
    name: str = "fitzhugh_nagumo"
    n: int = 2
    t_end: float = 100.0  # HyperKKL's horizon and initial box
    t_test: float = 100.0
    burn_in: float = 20.0
    dt: float = 0.05
    n_train: int = 3
    x0_low: tuple[float, ...] = (-2.5, -1.5)
    x0_high: tuple[float, ...] = (2.5, 1.5)
    kkl_A: tuple[tuple[float, ...], ...] = tuple(
        tuple(-float(k) if i == j else 0.0 for j in range(5)) for i, k in enumerate(range(1, 6)))
    kkl_B: tuple[float, ...] = (1.0,) * 5
    state_names: tuple[str, ...] = ("v", "w")
    source: str = "HyperKKL's FitzHugh-Nagumo; A = -diag(1..5), B = 1 (their 2-state filter)"
    current: float = 0.5
    eps: float = 0.08
    a: float = 0.7
    b: float = 0.8

    inputs: ClassVar[tuple[str, ...]] = ("u",)
    known_params: ClassVar[tuple[str, ...]] = ("current",)  # the applied current: a setting
    input_doc: ClassVar[str] = "v' = v - v^3 / 3 - w + current + u: a current on the first equation"

    def f(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        v, w = components(x)
        dv = v - v * v * v / 3.0 - w + self.current
        if u is not None:
            dv = dv + input_components(u, x, 1)[0]
        return assemble([dv, self.eps * (v + self.a - self.b * w)], x)

    def jacobian(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        v, _w = components(x)
        return assemble_matrix([[1.0 - v * v, -1.0], [self.eps, -self.eps * self.b]], x)

    def h(self, x: np.ndarray) -> np.ndarray:
        return x[..., 0]
