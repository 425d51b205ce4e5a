"""Simulation of a System on the dt grid and the noisy measurement model.

Trajectories of a batch of initial conditions are integrated together as one stacked ODE by
scipy's ``solve_ivp`` (DOP853, rtol = atol = 1e-10) and sampled on ``t_k = k * dt``.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from bench.identity import system_source
from systems.base import System

RTOL = 1e-10
ATOL = 1e-10
BLOW_UP = 1e6  # |x| beyond this ends the integration as a blow-up


class SimulationError(RuntimeError):
    """The integration failed or left the finite numbers (a blow-up)."""


def time_grid(t_end: float, dt: float) -> np.ndarray:
    """``[0, dt, 2 dt, ..., t_end]`` (t_end rounded to the grid)."""
    steps = int(round(t_end / dt))
    return np.arange(steps + 1) * dt


# Trajectories are cached, in memory and (when set) on disk, keyed by everything that defines
# them: the system, its parameters and its source code (with this module's), the initial
# conditions, the grid and the tolerances. A sweep then simulates each trajectory once, whatever
# the noise, gamma or method of its runs, and an edit of the system's f simulates anew.
CACHE_DIR: Path | None = None
_MEMORY: dict[str, np.ndarray] = {}


def _cache_key(system: System, x0: np.ndarray, t: np.ndarray) -> str:
    blob = repr((system, system_source(system), x0.tobytes(), x0.shape, float(t[0]), float(t[-1]), len(t),
                 RTOL, ATOL))
    return hashlib.sha256(blob.encode()).hexdigest()[:24]


def simulate(system: System, x0: np.ndarray, t: np.ndarray) -> np.ndarray:
    """States on the grid ``t`` from initial conditions ``x0`` of shape ``(batch, n)`` (cached).

    Returns an array of shape ``(batch, len(t), n)``.
    """
    x0 = np.atleast_2d(np.asarray(x0, dtype=float))
    key = _cache_key(system, x0, t)
    if key in _MEMORY:
        return _MEMORY[key]
    path = CACHE_DIR / f"traj-{key}.npy" if CACHE_DIR is not None else None
    if path is not None and path.exists():
        try:
            _MEMORY[key] = np.load(path)
            return _MEMORY[key]
        except (OSError, ValueError):
            pass  # a torn file from a killed job: simulate again
    x = _integrate(system, x0, t)
    _MEMORY[key] = x
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        with open(tmp, "wb") as fh:
            np.save(fh, x)
        os.replace(tmp, path)
    return x


def _integrate(system: System, x0: np.ndarray, t: np.ndarray) -> np.ndarray:
    batch, n = x0.shape

    def rhs(_t: float, flat: np.ndarray) -> np.ndarray:
        return system.f(flat.reshape(batch, n)).ravel()

    def rhs_one(_t: float, x: np.ndarray) -> np.ndarray:  # one trajectory: f's float path
        return system.f(x)

    def blow_up(_t: float, flat: np.ndarray) -> float:
        return BLOW_UP - np.max(np.abs(flat))

    blow_up.terminal = True  # type: ignore[attr-defined]
    sol = solve_ivp(rhs_one if batch == 1 else rhs, (t[0], t[-1]), x0.ravel(), method="DOP853",
                    t_eval=t, rtol=RTOL, atol=ATOL, events=blow_up)
    if sol.status == 1:
        raise SimulationError(f"simulation of {system.name} blew up (|x| > {BLOW_UP:g}) at t = "
                              f"{sol.t_events[0][0]:.4g}")
    if sol.status != 0 or sol.y.shape[1] != len(t) or not np.all(np.isfinite(sol.y)):
        raise SimulationError(f"simulation of {system.name} failed: {sol.message}")
    return sol.y.reshape(batch, n, len(t)).transpose(0, 2, 1)


def measure(system: System, x: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """Noisy output ``y_k = h(x_k) + sigma * eps_k``, eps_k iid N(0, 1) per sample.

    ``sigma`` is the standard deviation per sample at the simulation step dt; as a white noise of
    the paper's analysis (Assumption 2) this is the continuous intensity ``sigma**2 * dt``.
    """
    y = system.h(x)
    if sigma > 0:
        y = y + sigma * rng.standard_normal(y.shape)
    return y
