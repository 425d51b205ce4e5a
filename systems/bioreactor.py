"""A continuous bioreactor (chemostat) with Monod kinetics, the case study of Woelk, Morris & Tang
(2026): biomass X and substrate S, the dilution rate D the manipulated input.

    X' = mu(S) X - D X,   S' = -mu(S) X / Y + D (S_in - S),   mu(S) = mu_max S / (K_s + S),

measured y = X (the biomass, e.g. by optical density). The input u is the dilution rate's deviation
from its nominal value: D = D0 + d_gain u, so that the input families' unit amplitudes stay within
the physical range (D > 0) and ``input=zero`` is the chemostat at its nominal operating point,
where every trajectory settles to one steady state (X*, S*) = (Y (S_in - S*), K_s D0 / (mu_max - D0)).
The parameters are a standard textbook set (Bastin & Dochain's form); the paper's own values are
not restated here, and each is a ``system.params`` key. Time in hours.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from systems.base import System, assemble, assemble_matrix, components, input_components


@dataclass(frozen=True)
class Bioreactor(System):
    name: str = "bioreactor"
    n: int = 2
    t_end: float = 60.0
    burn_in: float = 10.0  # five time constants of the slowest filter state (1 / 0.5 h)
    dt: float = 0.05
    m: int = 2000
    n_train: int = 10  # the zero input settles every trajectory: several initial states
    t_test: float = 60.0
    x0_low: tuple[float, ...] = (1.0, 0.2)
    x0_high: tuple[float, ...] = (6.0, 8.0)
    kkl_A: tuple[tuple[float, ...], ...] = tuple(
        tuple(-0.5 * (i + 1) if i == j else 0.0 for j in range(5)) for i in range(5))
    kkl_B: tuple[float, ...] = (1.0,) * 5
    state_names: tuple[str, ...] = ("X", "S")
    source: str = "n_z = 2n + 1 = 5; eigenvalues -0.5 .. -2.5 per hour chosen here (the plant's 1 / D0 = 5 h)"
    mu_max: float = 0.4
    K_s: float = 1.0
    Y: float = 0.5
    S_in: float = 10.0
    D0: float = 0.2
    d_gain: float = 0.1

    inputs: ClassVar[tuple[str, ...]] = ("u",)
    input_doc: ClassVar[str] = "the dilution rate D = D0 + d_gain u, on both equations"
    known_params: ClassVar[tuple[str, ...]] = ("S_in", "D0", "d_gain")  # the operator's settings

    def _dilution(self, x: np.ndarray, u: np.ndarray | None):  # noqa: ANN202 - float or array
        return self.D0 if u is None else self.D0 + self.d_gain * input_components(u, x, 1)[0]

    def f(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        X, S = components(x)
        D = self._dilution(x, u)
        mu = self.mu_max * S / (self.K_s + S)
        return assemble([mu * X - D * X, -mu * X / self.Y + D * (self.S_in - S)], x)

    def jacobian(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        X, S = components(x)
        D = self._dilution(x, u)
        mu = self.mu_max * S / (self.K_s + S)
        dmu = self.mu_max * self.K_s / ((self.K_s + S) * (self.K_s + S))
        return assemble_matrix([[mu - D, dmu * X], [-mu / self.Y, -dmu * X / self.Y - D]], x)

    def h(self, x: np.ndarray) -> np.ndarray:
        return x[..., 0]
