"""The Quanser QUBE-Servo 2 rotary pendulum: ten recordings of the real plant in free motion
(``systems/recordings/qube``) and the physical model identified on that hardware.

State x = (theta, alpha, theta_dot, alpha_dot): the arm angle, the pendulum angle, their rates.
**Convention**: the device writes alpha wrapped to [-pi, pi] with 0 upright; here alpha is
measured from the hanging position, ``alpha = mod(alpha_device, 2 pi) - pi`` (0 hanging, same
direction), which is continuous on every recording (the pendulum never swings over the top:
|alpha| < 2.7 rad, tested). Angle errors are scored as wrapped differences (``angle_states``).

Output (``system.output``): ``theta`` (default, the arm encoder), ``alpha`` or ``both``.

The model (``f``): the rotary-pendulum equations of motion of Quanser's QUBE-Servo 2
documentation with the parameters the recordings' authors identified on this hardware (mr, Lr,
mp, Lp, rod inertias m L^2 / 12, Rm = 14, km = 0.01, Dr = 5e-4, Dp = -3e-5, g = 9.81), motor
voltage V the input (the motor torque km (V - km theta_dot) / Rm); the recordings are of free
motion, V = 0, so the recorded system takes only ``input=zero`` and the motor acts as the back-EMF
torque. Written in the upright angle a = alpha + pi. Its Jacobian is taken by complex-step
differentiation (exact to round-off for this analytic f). ``system=qube_model`` is the same model
as a simulated system driven by V (initial states in the recordings' box).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np

from systems.recorded import MeasuredStates, read_csv_gz, values_digest

RECORDINGS = Path(__file__).parent / "recordings" / "qube"
COLUMNS = ("id", "alpha", "theta", "alpha_dot", "theta_dot", "time")
OUTPUTS: dict[str, tuple[int, ...]] = {"theta": (0,), "alpha": (1,), "both": (0, 1)}


@functools.cache
def _read(number: int) -> np.ndarray:
    """One recording as the device wrote it: the columns of :data:`COLUMNS`."""
    return read_csv_gz(RECORDINGS / f"example_csv_fin{number}.csv.gz", COLUMNS)


def hanging_angle(alpha_device: np.ndarray) -> np.ndarray:
    """The device's alpha (0 upright, wrapped) measured from the hanging position."""
    return np.mod(np.asarray(alpha_device, float), 2 * np.pi) - np.pi


def device_angle(alpha: np.ndarray) -> np.ndarray:
    """The inverse of :func:`hanging_angle`, wrapped to [-pi, pi) as the device writes it."""
    return np.mod(np.asarray(alpha, float), 2 * np.pi) - np.pi


@dataclass(frozen=True)
class Qube(MeasuredStates):
    name: str = "qube"
    n: int = 4
    t_end: float = 12.0  # the model's trajectories (data.train_on=model)
    burn_in: float = 1.0  # five time constants of the slowest filter state (1 / 5 s)
    dt: float = 0.004  # the recordings' median step: the model's grid and the burn-in's samples
    m: int = 6000
    n_train: int = 7  # model trajectories, as many as the training recordings
    # n_z = 9 = 2n + 1 per output; eigenvalues -5 ... -45 (transients under 1 s of a 12 s
    # recording); B = -diag(A): each z_i a unit-gain low-pass of the output.
    kkl_A: tuple[tuple[float, ...], ...] = tuple(
        tuple(-float(k) if i == j else 0.0 for j in range(9)) for i, k in enumerate(range(5, 50, 5)))
    kkl_B: tuple[float, ...] = tuple(float(k) for k in range(5, 50, 5))
    state_names: tuple[str, ...] = ("theta", "alpha", "theta_dot", "alpha_dot")
    source: str = ("Quanser QUBE-Servo 2 recordings (learn_observe_KKL, MIT); n_z = 9 = 2n + 1, "
                   "A = -diag(5, 10, ..., 45), B = -diag(A)")
    output: Literal["theta", "alpha", "both"] = "theta"
    # The identified model (SI units).
    mr: float = 0.095
    Lr: float = 0.085
    mp: float = 0.024
    Lp: float = 0.129
    Rm: float = 14.0
    km: float = 0.01
    Dr: float = 0.0005
    Dp: float = -3e-5
    g: float = 9.81

    options: ClassVar[tuple[str, ...]] = ("output",)
    known_params: ClassVar[tuple[str, ...]] = ("g",)  # gravity
    outputs: ClassVar[dict[str, tuple[int, ...]]] = OUTPUTS
    angle_states: ClassVar[tuple[int, ...]] = (0, 1)
    default_train_files: ClassVar[tuple[int, ...]] = (1, 2, 3, 4, 5, 6, 7)
    default_test_files: ClassVar[tuple[int, ...]] = (8, 9, 10)
    # 32-32 ReLU networks: the default 8-8 of the simulated systems underfits the recordings.
    # Standardized states (method.scale_states): the rates are 10-25 times the angles, and one
    # unweighted loss (and one Lipschitz bound) on physical units spends the fit on the rates.
    # The Kalman filters' q: the lowest val_mse (on the training recordings) over q in
    # {1e-6, ..., 1e-2}; R's floor is the encoders' quantization (2 pi / 1024 / sqrt 12 ~ 2e-3 rad).
    method_defaults: ClassVar[dict[str, dict[str, Any]]] = {
        **{name: {"hidden": [32, 32], "scale_states": True} for name in ("wm", "mlp", "pon", "sn", "orth", "aol")},
        "ekf": {"q": 1e-5, "r_floor": 1e-5}, "ukf": {"q": 1e-6, "r_floor": 1e-5}}

    # --- the model ---------------------------------------------------------------------------
    inputs: ClassVar[tuple[str, ...]] = ("V",)
    input_doc: ClassVar[str] = "the motor voltage V [volt], torque km (V - km theta_dot) / Rm on the arm"

    def _accelerations(self, sin: Any, cos: Any, alpha: Any, thd: Any, ald: Any, V: Any = None) -> tuple[Any, Any]:
        a = alpha + math.pi  # the model's angle: 0 upright
        s, c = sin(a), cos(a)
        s2 = 2.0 * s * c  # sin(2a)
        mp, Lp, Lr = self.mp, self.Lp, self.Lr
        Jr, Jp = self.mr * Lr * Lr / 12.0, mp * Lp * Lp / 12.0
        tau = self.km * self.km * thd / self.Rm  # -km (V - km theta_dot) / Rm: minus the motor's torque
        if V is not None:
            tau = tau - self.km * V / self.Rm
        # Four times the generalized forces on theta (e1) and alpha (e2, times -2), and the
        # determinant of four times the mass matrix (den, negative).
        e1 = 4.0 * self.Dr * thd + Lp * Lp * mp * ald * thd * s2 + 2.0 * Lp * Lr * mp * ald * ald * s - 4.0 * tau
        e2 = -8.0 * self.Dp * ald + Lp * Lp * mp * thd * thd * s2 + 4.0 * Lp * self.g * mp * s
        m11 = 4.0 * Jr + Lp * Lp * mp * s * s + 4.0 * Lr * Lr * mp
        m22 = 4.0 * Jp + Lp * Lp * mp
        m12 = 2.0 * Lp * Lr * mp * c
        den = m12 * m12 - m11 * m22
        return (m22 * e1 - 0.5 * m12 * e2) / den, (m12 * e1 - 0.5 * m11 * e2) / den

    def f(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        if x.ndim == 1 and not np.iscomplexobj(x):  # one state: the ODE solver's float path
            _, alpha, thd, ald = x.tolist()
            V = None if u is None else float(np.asarray(u).reshape(-1)[0])
            thdd, aldd = self._accelerations(math.sin, math.cos, alpha, thd, ald, V)
            return np.array([thd, ald, thdd, aldd])
        V = None if u is None else np.asarray(u)[..., 0]
        thdd, aldd = self._accelerations(np.sin, np.cos, x[..., 1], x[..., 2], x[..., 3], V)
        return np.stack([x[..., 2], x[..., 3], thdd, aldd], axis=-1)

    # --- the recordings ----------------------------------------------------------------------
    def recording_numbers(self) -> tuple[int, ...]:
        return tuple(range(1, 11))

    def load_recording(self, number: int) -> tuple[np.ndarray, np.ndarray]:
        d = _read(int(number))
        t = d[:, 5] - d[0, 5]
        x = np.stack([d[:, 2], hanging_angle(d[:, 1]), d[:, 4], d[:, 3]], axis=1)
        return t, x

    def recordings_digest(self) -> str:
        return values_digest(_read, self.recording_numbers())

    def from_recording(self, columns: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        out = dict(columns)
        if "alpha" in out:
            out["alpha"] = hanging_angle(out["alpha"])
        return out

    def to_recording(self, columns: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        out = dict(columns)
        if "alpha" in out:
            out["alpha"] = device_angle(out["alpha"])
        return out


@dataclass(frozen=True)
class QubeModel(Qube):
    """The identified Qube model as a simulated system (``system=qube_model``), driven by the motor
    voltage V (``input=...``; amplitudes in volts): trajectories from initial states uniform in the
    box the training recordings cover, the test trajectories as long as the training ones."""

    name: str = "qube_model"
    n_test: int = 3
    t_test: float = 12.0
    source: str = "the Qube's identified model (systems/qube.py), simulated; the Qube's filter"

    recorded: ClassVar[bool] = False
