"""What the recorded pendulums share: reading a shipped gzip CSV, the hash of the recordings, and
:class:`MeasuredStates`, a recorded system whose outputs are some of its states."""

from __future__ import annotations

import functools
import gzip
import hashlib
import io
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from systems.base import RecordedSystem, per_output_pair


def read_csv_gz(path: Path, columns: tuple[str, ...]) -> np.ndarray:
    """A shipped recording's values (read-only), after checking that its header is ``columns``."""
    with gzip.open(path, "rt") as fh:
        text = fh.read()
    header, *_ = text.split("\n", 1)
    if tuple(header.strip().split(",")) != columns:
        raise ValueError(f"{path}: columns {header.strip()!r}, expected {','.join(columns)}")
    data = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1)
    data.setflags(write=False)
    return data


@functools.cache
def values_digest(read: Callable[[int], np.ndarray], numbers: tuple[int, ...]) -> str:
    """A hash of the recordings' values (part of every run's identity on the system: computed
    once per process)."""
    return hashlib.sha256(b"".join(read(i).tobytes() for i in numbers)).hexdigest()[:16]


@dataclass(frozen=True)
class MeasuredStates(RecordedSystem):
    """A recorded system measured by some of its states: ``system.output`` (a field of the
    subclass) names them in :attr:`outputs`; each output has its own copy of the one-output
    filter pair; the model's Jacobian by complex steps (exact to round-off for an analytic ``f``
    that takes complex states)."""

    outputs: ClassVar[dict[str, tuple[int, ...]]] = {}

    def jacobian(self, x: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        """df/dx by complex steps: df/dx_j = Im f(x + i h e_j) / h, h = 1e-30 (no cancellation)."""
        h = 1e-30
        x = np.asarray(x, float)
        probes = x[..., None, :] + 1j * h * np.eye(self.n)  # (..., n_probe j, n)
        if u is None:
            return np.swapaxes(self.f(probes).imag / h, -1, -2)  # (..., i, j) = df_i / dx_j
        u_probes = np.broadcast_to(np.asarray(u, float)[..., None, :], (*probes.shape[:-1], np.shape(u)[-1]))
        return np.swapaxes(self.f(probes, u_probes).imag / h, -1, -2)

    def h(self, x: np.ndarray) -> np.ndarray:
        idx = self.outputs[self.output]
        return x[..., idx[0]] if len(idx) == 1 else x[..., list(idx)]

    def output_names(self) -> tuple[str, ...]:
        return tuple(self.state_names[i] for i in self.outputs[self.output])

    def kkl_pair(self) -> tuple[Any, Any]:
        """One filter block per output: for two, A = diag(A1, A1), B = diag(B1, B1)."""
        p = len(self.outputs[self.output])
        return (self.kkl_A, self.kkl_B) if p == 1 else per_output_pair(self.kkl_A, self.kkl_B, p)

    def sample_x0(self, rng: np.random.Generator, count: int) -> np.ndarray:
        """Points uniform over the box the default training recordings cover (every state's min
        and max): the model checks' sample points. (The model's training trajectories start from
        recorded states: ``bench.data.datasets.model_trajectories``.)"""
        x = np.concatenate([self.load_recording(i)[1] for i in self.default_train_files])
        return rng.uniform(x.min(axis=0), x.max(axis=0), size=(count, self.n))
