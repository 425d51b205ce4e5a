"""Simulation of a System on the dt grid and the noisy measurement model.

Each trajectory is integrated on its own by scipy's ``odeint`` (ODEPACK's LSODA: Adams
methods up to order 12, switching to BDF where the problem is stiff), rtol = atol = 1e-12, and
sampled on ``t_k = k * dt``. A system's input enters as its signal u(t) in continuous time
(``bench.data.inputs``; the solver meets a square wave's jumps where they are). Its steps are taken in Fortran, with one Python call of ``f`` per
stage, and it agrees with a tighter reference (``tests/test_simulate.py``). Trajectories
are not stacked into one ODE: an adaptive solver shares one step size over a stack, so a
trajectory's numbers would depend on which others share its batch; one solve per trajectory
keeps every trajectory a function of its own initial condition. The trajectories of a sweep are
spread over processes instead (``bench.sweep.batched``).
"""

from __future__ import annotations

import hashlib
import os
import warnings
from pathlib import Path

import numpy as np
from scipy.integrate import ODEintWarning, odeint

from bench.data.inputs import Signal
from bench.stages import stage
from bench.store.identity import system_source
from bench.store.seal import seal, sealed
from systems.base import System

RTOL = 1e-12
ATOL = 1e-12
MAX_STEPS = 5_000  # LSODA steps allowed between two grid points (~3 suffice here; a blow-up exhausts them)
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
# the noise, gamma or method of its runs, and an edit of the system's f simulates anew. A
# trajectory's input signal is part of its key (its repr holds every drawn number).
CACHE_DIR: Path | None = None
_MEMORY: dict[str, np.ndarray] = {}


def _cache_key(system: System, x0: np.ndarray, t: np.ndarray, signals: list[Signal] | None = None) -> str:
    parts = (system, system_source(system), x0.tobytes(), x0.shape, float(t[0]), float(t[-1]), len(t), RTOL, ATOL)
    blob = repr(parts if signals is None else (*parts, signals))
    return hashlib.sha256(blob.encode()).hexdigest()[:24]


def simulate(system: System, x0: np.ndarray, t: np.ndarray, signals: list[Signal] | None = None) -> np.ndarray:
    """States on the grid ``t`` from initial conditions ``x0`` of shape ``(batch, n)`` (cached),
    each trajectory driven by its own input signal (``signals``, one per trajectory; None: no
    input, the autonomous vector field).

    Returns an array of shape ``(batch, len(t), n)``.
    """
    x0 = np.atleast_2d(np.asarray(x0, dtype=float))
    if signals is not None and len(signals) != len(x0):
        raise ValueError(f"simulate: {len(signals)} input signals for {len(x0)} initial states")
    key = _cache_key(system, x0, t, signals)
    if key in _MEMORY:
        return _MEMORY[key]
    path = CACHE_DIR / f"traj-{key}.npz" if CACHE_DIR is not None else None
    if path is not None and path.exists():
        x = _read_entry(path, key, x0, len(t))
        if x is not None:
            _MEMORY[key] = x
            return x
    with stage("simulation"):
        x = _integrate(system, x0, t, signals)
    _MEMORY[key] = x
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        with open(tmp, "wb") as fh:
            np.savez(fh, x=x, seal=np.array(seal(key, str(x.shape), x.tobytes())))
        os.replace(tmp, path)
    return x


def _read_entry(path: Path, key: str, x0: np.ndarray, T: int) -> np.ndarray | None:
    """A cached trajectory, or None (then it is simulated again) unless it is what this key
    names: sealed by this user's runs (:mod:`bench.store.seal`), of shape ``(batch, T, n)``,
    finite, and starting at ``x0``."""
    try:
        with np.load(path, allow_pickle=False) as f:
            x, tag = f["x"], str(f["seal"])
    except (OSError, ValueError, KeyError, EOFError):  # torn, foreign or not an npz
        return None
    if x.dtype != np.float64 or x.shape != (x0.shape[0], T, x0.shape[1]):
        return None
    if not (sealed(tag, key, str(x.shape), x.tobytes()) and np.isfinite(x).all()
            and np.array_equal(x[:, 0], x0)):
        return None
    return x


def _integrate(system: System, x0: np.ndarray, t: np.ndarray, signals: list[Signal] | None = None) -> np.ndarray:
    batch, n = x0.shape
    out = np.empty((batch, len(t), n))

    for i in range(batch):
        signal = None if signals is None else signals[i]

        def rhs(x: np.ndarray, tk: float, signal: Signal | None = signal) -> np.ndarray:  # f's float path
            return system.f(x) if signal is None else system.f(x, signal(tk))

        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", ODEintWarning)  # reported below as a SimulationError
            x, info = odeint(rhs, x0[i], t, rtol=RTOL, atol=ATOL, mxstep=MAX_STEPS, full_output=True)
        finite = np.all(np.isfinite(x), axis=1) & (np.max(np.abs(x), axis=1) <= BLOW_UP)
        if not finite.all():
            k = int(np.argmin(finite))
            raise SimulationError(f"simulation of {system.name} blew up (|x| > {BLOW_UP:g}) at t = {t[k]:.4g}")
        if info["message"] != "Integration successful.":
            raise SimulationError(f"simulation of {system.name} failed: {info['message']}")
        out[i] = x
    return out


def measure(system: System, x: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """Noisy output ``y_k = h(x_k) + sigma * eps_k``, eps_k iid N(0, 1) per sample.

    ``sigma`` is the standard deviation per sample at the simulation step dt; as a white noise of
    the paper's analysis (Assumption 2) this is the continuous intensity ``sigma**2 * dt``.
    """
    y = system.h(x)
    if sigma > 0:
        y = y + sigma * rng.standard_normal(y.shape)
    return y
