"""A user's own system: the damped pendulum theta'' = -(g/l) sin(theta) - c theta', y = theta.

Everything a system defines: its name and state dimension n, f (batched over a leading axis),
h (the measured output), the box of initial conditions, the default KKL pair (A, B) and, for the
EKF, the Jacobian of f. Its dataclass fields after the base class's are its model parameters
(``system.params.g_over_l=4``)."""

from dataclasses import dataclass

import numpy as np

from systems.base import System, assemble, assemble_matrix, components


@dataclass(frozen=True)
class Pendulum(System):
    name: str = "pendulum"
    n: int = 2
    t_end: float = 200.0
    burn_in: float = 10.0
    x0_low: tuple[float, ...] = (-2.5, -2.0)
    x0_high: tuple[float, ...] = (2.5, 2.0)
    kkl_A: tuple[tuple[float, ...], ...] = tuple(
        tuple(-float(i + 1) if i == j else 0.0 for j in range(5)) for i in range(5))
    kkl_B: tuple[float, ...] = (1.0,) * 5
    g_over_l: float = 9.81
    damping: float = 0.05

    def f(self, x: np.ndarray) -> np.ndarray:
        theta, omega = components(x)
        return assemble([omega, -self.g_over_l * np.sin(theta) - self.damping * omega], x)

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        theta, _ = components(x)
        return assemble_matrix([[0.0, 1.0], [-self.g_over_l * np.cos(theta), -self.damping]], x)

    def h(self, x: np.ndarray) -> np.ndarray:
        return x[..., 0]
