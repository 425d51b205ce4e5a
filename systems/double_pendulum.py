"""The experimental double pendulum of Kaheman et al. (arXiv:2205.06231): one free-swing recording
at 1 kHz (``systems/recordings/double_pendulum``: 26 consecutive pieces of 2.667 s) and the
physical model the authors identified on that hardware.

State x = (phi1, phi2, dphi1, dphi2): the absolute angles of the inner and outer arm (0 upright,
hanging at rest near pi, as the encoders read them: continuous, never wrapped, within 1.3-4.9 rad
over the recording) and their rates. The pieces are one recording (``continuous``): the filters
run over consecutive pieces as one signal.

Output (``system.output``): ``phi1`` (default, the inner encoder), ``phi2`` or ``both``.

The model (``f``): a mounted double pendulum with viscous friction at both joints (the authors'
``DoublePendulumODE_Mounted``), from its Lagrangian in absolute angles, M(phi) phi_ddot = rhs, with

    M11 = m1 a1^2 + I1 + m2 L1^2,  M12 = m2 L1 a2 cos(phi1 - phi2),  M22 = m2 a2^2 + I2,
    rhs1 = -m2 L1 a2 sin(phi1 - phi2) dphi2^2 + (m1 a1 + m2 L1) g sin(phi1) - k1 dphi1 + k2 (dphi2 - dphi1),
    rhs2 = m2 L1 a2 sin(phi1 - phi2) dphi1^2 + m2 a2 g sin(phi2) - k2 (dphi2 - dphi1),

and the parameters they estimated (``SOURCE.md``). Its Jacobian is taken by complex steps.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np

from systems.recorded import MeasuredStates, read_csv_gz, values_digest

RECORDINGS = Path(__file__).parent / "recordings" / "double_pendulum"
COLUMNS = ("time", "phi1", "phi2", "dphi1", "dphi2")
OUTPUTS: dict[str, tuple[int, ...]] = {"phi1": (0,), "phi2": (1,), "both": (0, 1)}
PIECES = tuple(range(1, 27))


@functools.cache
def _read(number: int) -> np.ndarray:
    """One piece as shipped: the columns of :data:`COLUMNS`."""
    return read_csv_gz(RECORDINGS / f"piece{number:02d}.csv.gz", COLUMNS)


def _filter_pair(n_z: int = 9) -> tuple[tuple[tuple[float, ...], ...], tuple[float, ...]]:
    """A = -diag(10, 20, ..., 10 n_z), B = -diag(A): unit-gain low-passes of the output."""
    poles = [10.0 * (k + 1) for k in range(n_z)]
    return (tuple(tuple(-p if i == j else 0.0 for j in range(n_z)) for i, p in enumerate(poles)),
            tuple(poles))


@dataclass(frozen=True)
class DoublePendulum(MeasuredStates):
    name: str = "double_pendulum"
    n: int = 4
    t_end: float = 3.0  # the model's trajectories (data.train_on=model), about a piece each
    burn_in: float = 0.5  # five time constants of the slowest filter state (1 / 10 s)
    dt: float = 0.001  # the recording's step: the model's grid and the burn-in's samples
    m: int = 8000
    n_train: int = 20  # model trajectories, as many as the training pieces
    # n_z = 9 = 2n + 1; eigenvalues -10 ... -90: the arms swing at 1-2 Hz, the fastest filter
    # state settles in 11 ms (11 samples), the slowest in 0.5 s, a fifth of a piece.
    kkl_A: tuple[tuple[float, ...], ...] = _filter_pair()[0]
    kkl_B: tuple[float, ...] = _filter_pair()[1]
    state_names: tuple[str, ...] = ("phi1", "phi2", "dphi1", "dphi2")
    source: str = ("Experimental double pendulum (Kaheman et al. 2022, MIT); n_z = 9 = 2n + 1, "
                   "A = -diag(10, 20, ..., 90), B = -diag(A)")
    output: Literal["phi1", "phi2", "both"] = "phi1"
    # The identified model (SI units; SOURCE.md).
    m1: float = 0.0938440
    m2: float = 0.137596
    a1: float = 0.108565
    a2: float = 0.116779
    L1: float = 0.172719
    I1: float = 4.37529e-4
    I2: float = 1.26883e-3
    k1: float = 2.37143e-4
    k2: float = 1.0e-5
    g: float = 9.80858

    options: ClassVar[tuple[str, ...]] = ("output",)
    known_params: ClassVar[tuple[str, ...]] = ("g",)  # gravity
    outputs: ClassVar[dict[str, tuple[int, ...]]] = OUTPUTS
    angle_states: ClassVar[tuple[int, ...]] = (0, 1)
    continuous: ClassVar[bool] = True
    default_train_files: ClassVar[tuple[int, ...]] = tuple(range(1, 21))
    default_test_files: ClassVar[tuple[int, ...]] = tuple(range(21, 27))
    # 32-32 ReLU networks on standardized states (the rates are 3-10 times the angles' spread),
    # as for the Qube recordings, fed standardized filter states (z is phi1 low-passed: near pi,
    # its components differ by a few percent of their mean; unscaled, the fit stalls). The Kalman filters' q and r_floor: the lowest val_mse on the
    # training pieces over q in {1e-8, ..., 1e-4} and r_floor in {1e-6, 1e-5, 1e-4}.
    method_defaults: ClassVar[dict[str, dict[str, Any]]] = {
        **{name: {"hidden": [32, 32], "scale_states": True, "scale_inputs": True} for name in ("wm", "mlp", "pon", "sn", "orth", "aol")},
        # The filters' model: parameters identified on the training pieces (the published ones were
        # estimated on pieces 1-26, which hold the test pieces 21-26).
        "ekf": {"q": 1e-8, "r_floor": 1e-5, "params": "identified"},
        "ukf": {"q": 1e-8, "r_floor": 1e-5, "params": "identified"}}

    # --- the model ---------------------------------------------------------------------------
    def _accelerations(self, sin: Any, cos: Any, p1: Any, p2: Any, d1: Any, d2: Any) -> tuple[Any, Any]:
        m1, m2, a1, a2, L1 = self.m1, self.m2, self.a1, self.a2, self.L1
        s12, c12 = sin(p1 - p2), cos(p1 - p2)
        M11 = m1 * a1 * a1 + self.I1 + m2 * L1 * L1
        M12 = m2 * L1 * a2 * c12
        M22 = m2 * a2 * a2 + self.I2
        rel = self.k2 * (d2 - d1)
        r1 = -m2 * L1 * a2 * s12 * d2 * d2 + (m1 * a1 + m2 * L1) * self.g * sin(p1) - self.k1 * d1 + rel
        r2 = m2 * L1 * a2 * s12 * d1 * d1 + m2 * a2 * self.g * sin(p2) - rel
        det = M11 * M22 - M12 * M12
        return (M22 * r1 - M12 * r2) / det, (M11 * r2 - M12 * r1) / det

    def f(self, x: np.ndarray) -> np.ndarray:
        if x.ndim == 1 and not np.iscomplexobj(x):  # one state: the ODE solver's float path
            p1, p2, d1, d2 = x.tolist()
            dd1, dd2 = self._accelerations(math.sin, math.cos, p1, p2, d1, d2)
            return np.array([d1, d2, dd1, dd2])
        dd1, dd2 = self._accelerations(np.sin, np.cos, x[..., 0], x[..., 1], x[..., 2], x[..., 3])
        return np.stack([x[..., 2], x[..., 3], dd1, dd2], axis=-1)

    def energy(self, x: np.ndarray) -> np.ndarray:
        """The mechanical energy [J] of states ``x (..., 4)``, zero hanging at rest: kinetic
        (phi_dot^T M phi_dot / 2) plus potential (0 upright, so hanging is its minimum)."""
        p1, p2, d1, d2 = (x[..., i] for i in range(4))
        m1, m2, a1, a2, L1 = self.m1, self.m2, self.a1, self.a2, self.L1
        M11, M22 = m1 * a1 * a1 + self.I1 + m2 * L1 * L1, m2 * a2 * a2 + self.I2
        M12 = m2 * L1 * a2 * np.cos(p1 - p2)
        kinetic = 0.5 * (M11 * d1 * d1 + 2.0 * M12 * d1 * d2 + M22 * d2 * d2)
        c1, c2 = (m1 * a1 + m2 * L1) * self.g, m2 * a2 * self.g
        return kinetic + c1 * (np.cos(p1) + 1.0) + c2 * (np.cos(p2) + 1.0)

    # --- the recording -----------------------------------------------------------------------
    def recording_numbers(self) -> tuple[int, ...]:
        return PIECES

    def load_recording(self, number: int) -> tuple[np.ndarray, np.ndarray]:
        d = _read(int(number))
        return d[:, 0].copy(), d[:, 1:].copy()

    def recordings_digest(self) -> str:
        return values_digest(_read, self.recording_numbers())
