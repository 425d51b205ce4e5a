"""``pf``: a bootstrap particle filter on the model (Gordon, Salmond & Smith, *Novel approach to
nonlinear/non-Gaussian Bayesian state estimation*, IEE Proc. F 140(2), 1993), the reference where
the EKF's and the UKF's linearizations fail.

The filter's model is the EKF's and the UKF's (:mod:`methods.kalman_base`: the system's equations,
``method.model`` / ``model_error`` / ``params``, RK4 with the input held over each step) with
additive Gaussian process noise Q = q I per step, and the output noise R = max(sigma^2, r_floor).
Each of ``method.particles`` particles starts from N(x0, P0) (the EKF's initial guess), is
propagated through the model with its own process noise (the bootstrap proposal: the prior
transition), and is weighted by the Gaussian likelihood of each measurement; the estimate is the
weighted mean. When the effective sample size 1 / sum w_i^2 falls below ``method.resample_below``
times the particle count the particles are resampled by filterpy's scheme (``method.resample``:
systematic by default; ``resample_below=1`` resamples at every step, the original bootstrap
filter). Every random draw comes from the run's seed, one stream per trajectory (so that a
trajectory's estimate does not depend on the others estimated with it); filterpy's schemes draw
from numpy's global generator, which is seeded from that stream for each resampling and restored.
q and the particle count are chosen by a validation sweep (the leaderboard's grid,
``conf/search/pf.yaml``) as the other filters' q is; the divergence rule is every observer's.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import numpy as np
from filterpy.monte_carlo import (
    multinomial_resample,
    residual_resample,
    stratified_resample,
    systematic_resample,
)

from bench.data.datasets import stream
from bench.records import at_least, setting
from methods.base import BuildContext
from methods.kalman_base import FilterParams, KalmanConfig, KalmanObserver
from methods.model_step import rk4_step

RESAMPLERS = {"systematic": systematic_resample, "stratified": stratified_resample,
              "residual": residual_resample, "multinomial": multinomial_resample}
STREAM_PF = 15  # the particles' draws (bench.data.datasets.stream), spawned per trajectory


@dataclass(frozen=True, kw_only=True)
class PFConfig(KalmanConfig):
    """``method=pf``: the bootstrap particle filter (the module docstring); q from the tuning
    table where it lists pf, else 1e-3."""

    name: ClassVar[str] = "pf"
    lockstep: ClassVar[bool] = False  # its draws are its own: a run's particles never share a batch
    particles: int = at_least(10, 1000, "particles per trajectory")
    resample: Literal["systematic", "stratified", "residual", "multinomial"] = setting(
        "systematic", doc="filterpy's resampling scheme")
    resample_below: float = setting(0.5, gt=0.0, le=1.0, doc="resample when the effective sample size falls "
                                    "below this fraction of the particles (1: at every step)")

    def build(self, ctx: BuildContext) -> PFObserver:
        return PFObserver(**self.kalman_kwargs(ctx), particles=self.particles, resample=self.resample,
                          resample_below=self.resample_below)


@contextmanager
def seeded_global(seed: int) -> Iterator[None]:
    """numpy's global generator seeded for a block and restored after it (filterpy's resampling
    schemes draw from it and take no generator)."""
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


class PFObserver(KalmanObserver):
    name = "pf"

    def __init__(self, *args: Any, particles: int, resample: str, resample_below: float, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.particles, self.resample, self.resample_below = int(particles), str(resample), float(resample_below)

    def lockstep_key(self) -> None:
        return None

    def settings(self) -> dict[str, Any]:
        return {**super().settings(), "particles": self.particles, "resample": self.resample,
                "resample_below": self.resample_below}

    def run_batched(self, y: np.ndarray, steps: np.ndarray | None = None, params: FilterParams | None = None,
                    u: np.ndarray | None = None) -> np.ndarray:
        """The filter for a batch of trajectories: particles ``(B, N, n)``, measurements
        ``y (B, T)`` (or ``(B, T, p)``), the inputs ``u (B, T, m)`` held over each step."""
        B, T = y.shape[:2]
        n, N = self.system.n, self.particles
        x0, P0, q, R = self.filter_params(B) if params is None else params
        # One generator per trajectory: a trajectory's estimate does not depend on the others in its call.
        rngs = stream(self.seed, STREAM_PF).spawn(B)
        chol = np.linalg.cholesky(P0 + 1e-12 * np.eye(n))
        x = x0[:, None] + np.einsum("bij,bkj->bki", chol, np.stack([r.standard_normal((N, n)) for r in rngs]))
        log_w = np.zeros((B, N))
        out = np.empty((B, T, n))
        traces = np.empty((T, B))
        resample = RESAMPLERS[self.resample]
        y = y.reshape(B, T, -1)
        for k in range(T):
            h = np.asarray(self.model.h(x)).reshape(B, N, -1)
            log_w = log_w - 0.5 * np.sum((y[:, k, None] - h) ** 2, axis=-1) / R[:, None]
            log_w = log_w - np.max(log_w, axis=1, keepdims=True)  # an underflow-free normalization
            w = np.exp(log_w)
            w /= np.sum(w, axis=1, keepdims=True)
            out[:, k] = np.einsum("bk,bki->bi", w, x)
            traces[k] = np.einsum("bk,bki->b", w, (x - out[:, k, None]) ** 2)
            if k == T - 1:
                break
            for b in np.flatnonzero(1.0 / np.sum(w ** 2, axis=1) < self.resample_below * N):
                if np.all(np.isfinite(w[b])):
                    with seeded_global(int(rngs[b].integers(2**32))):
                        x[b] = x[b, resample(w[b])]
                    log_w[b] = 0.0
            u_k = None if u is None else u[:, k, None]  # (B, 1, m): every particle's
            x = rk4_step(self.model, x, self.step_of(steps, k), self.n_sub, u_k)
            x = x + np.sqrt(q)[:, None, None] * np.stack([r.standard_normal((N, n)) for r in rngs])
        self.set_traces(traces)
        return out
