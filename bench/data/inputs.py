"""Input signals u(t) of the systems with inputs: the ``input`` and ``test_input`` config groups.

Each family is a config record (its keys, e.g. ``input.amplitude``, with their defaults) whose
:meth:`InputConfig.draw` makes one :class:`Signal` per trajectory from a named random stream,
so that a trajectory's input is a function of the seed and the trajectory alone. Amplitudes and
frequencies are drawn per trajectory and per input channel:

- ``zero``: u = 0 (the autonomous system, exactly);
- ``constant``: u = c, c ~ U(-amplitude, amplitude);
- ``sinusoid``: u = A sin(w t + phi), A ~ U(amplitude_min, amplitude), w ~ U(omega_min,
  omega_max), phi ~ U(0, 2 pi);
- ``square``: u = A sign(sin(w t + phi)), drawn as the sinusoid (``phase=zero``: phi = 0,
  HyperKKL's ``input=square_hyperkkl``);
- ``multisine``: ``n_sines`` sines at frequencies spread evenly over [omega_min, omega_max], each
  of amplitude A / sqrt(n_sines) (the power of one sinusoid of amplitude A) with a random phase;
- ``steps``: levels ~ U(-amplitude, amplitude) held for durations ~ U(hold_min, hold_max);
- ``chirp``: u = A sin(phi + w0 t + (w1 - w0) t^2 / (2 T)), the frequency swept linearly from
  omega_min to omega_max over the trajectory's horizon T, random phase.

Time runs from each trajectory's start. Signals are evaluated in continuous time by the
simulation (the solver sees a square wave's jumps where they are) and sampled on the grid for
the filters and the table.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np

from bench.records import ConfigError, Record, nonneg, positive, setting


@dataclass(frozen=True)
class Signal:
    """One drawn input of m channels: ``u(t)`` is ``(m,)`` for a float ``t``, and
    :meth:`sample` gives ``(T, m)`` on a grid. Its repr names it exactly (a trajectory's cache key)."""

    def value(self, t: float) -> list[float]:  # pragma: no cover - abstract
        raise NotImplementedError

    def __call__(self, t: float) -> np.ndarray:
        return np.array(self.value(float(t)))

    def sample(self, t: np.ndarray) -> np.ndarray:
        """``(T, m)``: u at every time of ``t``, the same numbers as :meth:`value` at each."""
        return np.array([self.value(float(tk)) for tk in np.asarray(t, float)]).reshape(len(t), -1)


@dataclass(frozen=True)
class Constant(Signal):
    levels: tuple[float, ...]

    def value(self, t: float) -> list[float]:
        return list(self.levels)

    def sample(self, t: np.ndarray) -> np.ndarray:
        return np.tile(np.array(self.levels, float), (len(t), 1))


@dataclass(frozen=True)
class SineSum(Signal):
    """Per channel a sum of sines ``sum_k a_k sin(w_k t + phi_k)``; ``square``: its sign times
    the amplitude (one sine per channel)."""

    amplitudes: tuple[tuple[float, ...], ...]
    omegas: tuple[tuple[float, ...], ...]
    phases: tuple[tuple[float, ...], ...]
    square: bool = False

    def value(self, t: float) -> list[float]:
        out = []
        for a, w, p in zip(self.amplitudes, self.omegas, self.phases):
            s = sum(ak * math.sin(wk * t + pk) for ak, wk, pk in zip(a, w, p))
            out.append(math.copysign(a[0], s) if self.square else s)
        return out

    def sample(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, float)
        out = np.empty((len(t), len(self.amplitudes)))
        for i, (a, w, p) in enumerate(zip(self.amplitudes, self.omegas, self.phases)):
            s = np.zeros(len(t))
            for ak, wk, pk in zip(a, w, p):  # (summed in value's order)
                s += ak * np.sin(wk * t + pk)
            out[:, i] = np.copysign(a[0], s) if self.square else s
        return out


@dataclass(frozen=True)
class Steps(Signal):
    """Per channel, level ``levels[i]`` from ``starts[i]`` to the next start."""

    starts: tuple[tuple[float, ...], ...]
    levels: tuple[tuple[float, ...], ...]

    def value(self, t: float) -> list[float]:
        out = []
        for s, lv in zip(self.starts, self.levels):
            out.append(lv[max(bisect.bisect_right(s, t) - 1, 0)])
        return out

    def sample(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, float)
        return np.stack([np.asarray(lv, float)[np.maximum(np.searchsorted(np.asarray(s, float), t, side="right") - 1, 0)]
                         for s, lv in zip(self.starts, self.levels)], axis=-1).reshape(len(t), -1)


@dataclass(frozen=True)
class Chirp(Signal):
    amplitudes: tuple[float, ...]
    omega0: float
    omega1: float
    horizon: float
    phases: tuple[float, ...]

    def value(self, t: float) -> list[float]:
        arg = self.omega0 * t + (self.omega1 - self.omega0) * t * t / (2.0 * self.horizon)
        return [a * math.sin(p + arg) for a, p in zip(self.amplitudes, self.phases)]

    def sample(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, float)
        arg = self.omega0 * t + (self.omega1 - self.omega0) * t * t / (2.0 * self.horizon)
        return np.stack([a * np.sin(p + arg) for a, p in zip(self.amplitudes, self.phases)], axis=-1).reshape(len(t), -1)


@dataclass(frozen=True, kw_only=True)
class InputConfig(Record):
    """An input family's record: its keys and :meth:`draw`. ``conf/input/NAME.yaml`` names it by
    ``_target_`` (and ``conf/test_input/NAME.yaml`` likewise)."""

    name: ClassVar[str] = ""

    def draw(self, rng: np.random.Generator, m: int, horizon: float) -> Signal | None:  # pragma: no cover
        """One trajectory's signal of ``m`` channels over ``[0, horizon]`` (None: zero)."""
        raise NotImplementedError

    def draw_many(self, rng: np.random.Generator, count: int, m: int, horizon: float) -> list[Signal] | None:
        """``count`` trajectories' signals, in order (None when the input is zero)."""
        if self.name == "zero" or m == 0:
            return None
        return [self.draw(rng, m, horizon) for _ in range(count)]


@dataclass(frozen=True, kw_only=True)
class ZeroInput(InputConfig):
    """``input=zero``: no input (the autonomous systems' only option)."""

    name: ClassVar[str] = "zero"

    def draw(self, rng: np.random.Generator, m: int, horizon: float) -> Signal | None:
        return None


@dataclass(frozen=True, kw_only=True)
class ConstantInput(InputConfig):
    name: ClassVar[str] = "constant"
    amplitude: float = nonneg(1.0, "the level is drawn from U(-amplitude, amplitude)")

    def draw(self, rng: np.random.Generator, m: int, horizon: float) -> Signal:
        return Constant(tuple(float(v) for v in rng.uniform(-self.amplitude, self.amplitude, m)))


@dataclass(frozen=True, kw_only=True)
class Periodic(InputConfig):
    """The keys of the families with an amplitude and a frequency band."""

    amplitude: float = nonneg(1.0, "largest amplitude: A ~ U(amplitude_min, amplitude)")
    amplitude_min: float = nonneg(0.1, "smallest amplitude")
    omega_min: float = positive(0.5, "lowest angular frequency [rad per time unit]")
    omega_max: float = positive(3.0, "highest angular frequency [rad per time unit]")

    def check(self, key: str) -> None:
        if self.amplitude_min > self.amplitude:
            raise ConfigError(f"{key}.amplitude_min: must not exceed {key}.amplitude = {self.amplitude}, "
                              f"got {self.amplitude_min}")
        if self.omega_min > self.omega_max:
            raise ConfigError(f"{key}.omega_min: must not exceed {key}.omega_max = {self.omega_max}, "
                              f"got {self.omega_min}")

    def _amplitudes(self, rng: np.random.Generator, m: int) -> np.ndarray:
        return rng.uniform(self.amplitude_min, self.amplitude, m)


@dataclass(frozen=True, kw_only=True)
class SinusoidInput(Periodic):
    name: ClassVar[str] = "sinusoid"

    def draw(self, rng: np.random.Generator, m: int, horizon: float) -> Signal:
        a, w, p = self._amplitudes(rng, m), rng.uniform(self.omega_min, self.omega_max, m), rng.uniform(0, 2 * np.pi, m)
        return SineSum(*(tuple((float(v),) for v in arr) for arr in (a, w, p)))


@dataclass(frozen=True, kw_only=True)
class SquareInput(Periodic):
    name: ClassVar[str] = "square"
    omega_max: float = positive(2.0, "highest angular frequency [rad per time unit]")
    phase: Literal["random", "zero"] = setting(
        "random", doc="random: phi ~ U(0, 2 pi) per trajectory; zero: A sign(sin(w t)) (HyperKKL's)")

    def draw(self, rng: np.random.Generator, m: int, horizon: float) -> Signal:
        a, w, p = self._amplitudes(rng, m), rng.uniform(self.omega_min, self.omega_max, m), rng.uniform(0, 2 * np.pi, m)
        if self.phase == "zero":  # (drawn all the same: the amplitudes and frequencies stay the random phase's)
            p = np.zeros(m)
        return SineSum(*(tuple((float(v),) for v in arr) for arr in (a, w, p)), square=True)


@dataclass(frozen=True, kw_only=True)
class MultisineInput(Periodic):
    name: ClassVar[str] = "multisine"
    n_sines: int = setting(5, ge=1, doc="sines per channel, at frequencies spread evenly over [omega_min, omega_max]")

    def draw(self, rng: np.random.Generator, m: int, horizon: float) -> Signal:
        a = self._amplitudes(rng, m) / math.sqrt(self.n_sines)
        w = np.linspace(self.omega_min, self.omega_max, self.n_sines)
        p = rng.uniform(0, 2 * np.pi, (m, self.n_sines))
        return SineSum(tuple((float(ai),) * self.n_sines for ai in a), tuple(tuple(map(float, w)) for _ in range(m)),
                       tuple(tuple(map(float, row)) for row in p))


@dataclass(frozen=True, kw_only=True)
class StepsInput(InputConfig):
    name: ClassVar[str] = "steps"
    amplitude: float = nonneg(1.0, "levels are drawn from U(-amplitude, amplitude)")
    hold_min: float = positive(1.0, "shortest time a level is held")
    hold_max: float = positive(5.0, "longest time a level is held")

    def check(self, key: str) -> None:
        if self.hold_min > self.hold_max:
            raise ConfigError(f"{key}.hold_min: must not exceed {key}.hold_max = {self.hold_max}, got {self.hold_min}")

    def draw(self, rng: np.random.Generator, m: int, horizon: float) -> Signal:
        starts, levels = [], []
        for _ in range(m):
            s = [0.0]
            while s[-1] <= horizon:
                s.append(s[-1] + float(rng.uniform(self.hold_min, self.hold_max)))
            starts.append(tuple(s[:-1]))
            levels.append(tuple(float(v) for v in rng.uniform(-self.amplitude, self.amplitude, len(s) - 1)))
        return Steps(tuple(starts), tuple(levels))


@dataclass(frozen=True, kw_only=True)
class ChirpInput(Periodic):
    name: ClassVar[str] = "chirp"

    def draw(self, rng: np.random.Generator, m: int, horizon: float) -> Signal:
        a, p = self._amplitudes(rng, m), rng.uniform(0, 2 * np.pi, m)
        return Chirp(tuple(map(float, a)), self.omega_min, self.omega_max, float(horizon), tuple(map(float, p)))


def sampled(signals: list[Signal] | None, t: np.ndarray, count: int, m: int) -> np.ndarray | None:
    """The signals on the grid ``t``: ``(count, T, m)``, or None for no input."""
    if signals is None or m == 0:
        return None
    return np.stack([s.sample(t) for s in signals])


def windows(u: np.ndarray, trajectory: np.ndarray, k: np.ndarray, points: int, stride: int) -> np.ndarray:
    """The recent input past of samples ``(trajectory[i], k[i])`` of ``u (b, T, m)``: ``(N, points,
    m)``, the samples ``k - stride (points - 1), ..., k - stride, k``, oldest first (zero before the
    trajectory's start, where the system had no input yet)."""
    lags = stride * np.arange(points - 1, -1, -1)
    idx = np.asarray(k)[:, None] - lags[None, :]
    out = u[np.asarray(trajectory)[:, None], np.clip(idx, 0, None)]
    out[idx < 0] = 0.0
    return out

