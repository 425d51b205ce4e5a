"""A user's own system with an input: the damped pendulum driven by a torque u,
theta'' = -(g/l) sin(theta) - c theta' + u, y = theta.

A system with inputs names them in ``inputs`` (its columns in ``bench.estimate``'s CSV) and takes
them in ``f(x, u)`` and ``jacobian(x, u)``, ``u`` of shape ``(..., m)``; ``u = None`` is no input and
must give the autonomous value exactly. Then every ``input=`` family and ``kkl.input_mode`` runs
on it: ``python -m bench.run hydra.searchpath=[file://PATH/examples/conf] system=forced_pendulum
input=sinusoid kkl.input_mode=filter``."""

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from systems.base import System, assemble, assemble_matrix, components, input_components


@dataclass(frozen=True)
class ForcedPendulum(System):
    name: str = "forced_pendulum"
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

    inputs: ClassVar[tuple[str, ...]] = ("u",)
    input_doc: ClassVar[str] = "a torque on the second equation"

    def f(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        theta, omega = components(x)
        accel = -self.g_over_l * np.sin(theta) - self.damping * omega
        if u is not None:
            accel = accel + input_components(u, x, 1)[0]
        return assemble([omega, accel], x)

    def jacobian(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        theta, _ = components(x)
        return assemble_matrix([[0.0, 1.0], [-self.g_over_l * np.cos(theta), -self.damping]], x)

    def h(self, x: np.ndarray) -> np.ndarray:
        return x[..., 0]
