"""What the sequence-to-sequence estimators share (``gru``, ``ssm``): a torch model that maps the
measured outputs and inputs of a trajectory, (y_k, u_k) for k = 0..T-1, to the state estimates
x_hat_k, trained on windows of the training trajectories.

No KKL filter and no model: the recursion itself is learned. Training draws ``method.batch``
windows of ``method.window`` consecutive instants per step (their starts uniform over each
training trajectory, trajectories in proportion to their lengths), runs the model over each
window from a zero state and scores the squared error of the standardized states at every
instant of the window after its first ``method.warmup`` (the model's own burn-in) that is on the
training side of the validation split; ``method.steps`` Adam steps at ``method.lr``, annealed by a
cosine to a hundredth. Estimation runs the model as it was trained: over windows of
``method.window`` instants that overlap by ``method.warmup``, each from a zero state, keeping each
window's estimates after its warm-up (:func:`windows`; a recurrence trained on short windows
drifts when run much longer), all windows of a trajectory in one batch; the test's burn-in is not
scored, as for every observer. The validation loss (``val_mse``, as the other observers': the
squared error summed over the states, in the states' units) is that estimate of each whole
training trajectory at the instants of the validation side. Outputs, inputs and states are standardized by the training trajectories' mean and
standard deviation. Float32 (the networks are small and their training is what costs); every draw
comes from the run's seed. The model's parameters are saved as ``sequence.npz`` (arrays only)
and read back by ``python -m bench.estimate``.
"""

from __future__ import annotations

import time
from abc import abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from bench.data.datasets import Dataset, Trajectories, stream
from bench.records import ConfigError, at_least, positive
from methods.base import FitReport, MethodConfig, Observer

if TYPE_CHECKING:
    import torch

STREAM_WINDOWS = 16  # the training windows' draws (bench.data.datasets.stream)


@dataclass(frozen=True, kw_only=True)
class SequenceConfig(MethodConfig):
    """The keys every sequence-to-sequence estimator shares (the module docstring)."""

    validates_on_trajectory: ClassVar[bool] = False
    window: int = at_least(2, 128, "instants per training window")
    warmup: int = at_least(0, 32, "a window's first instants, not scored (the model's own burn-in)")
    steps: int = at_least(1, 1500, "Adam steps")
    batch: int = at_least(1, 16, "windows per step")
    lr: float = positive(3e-3, "Adam's learning rate (annealed by a cosine to a hundredth of it)")

    @property
    def learns_from_trajectories(self) -> bool:
        return True  # the states of every instant of its windows

    def check(self, key: str) -> None:
        if self.warmup >= self.window:
            raise ConfigError(f"{key}.warmup: must be below {key}.window = {self.window}, got {self.warmup}")


class Scaler:
    """Standardization by a mean and a standard deviation per column (a zero spread kept at 1)."""

    def __init__(self, mean: np.ndarray, std: np.ndarray) -> None:
        self.mean, self.std = np.asarray(mean, float), np.where(np.asarray(std, float) > 0, std, 1.0)

    @classmethod
    def of(cls, rows: np.ndarray) -> Scaler:
        return cls(rows.mean(axis=0), rows.std(axis=0))

    def __call__(self, a: np.ndarray) -> np.ndarray:
        return (a - self.mean) / self.std

    def back(self, a: np.ndarray) -> np.ndarray:
        return a * self.std + self.mean


def windows(T: int, window: int, warmup: int) -> list[tuple[int, int, int]]:
    """How a trajectory of T instants is estimated by a model trained on windows: pieces of
    ``window`` instants, each run from a zero state, ``(start, keep_from, keep_to)``; the first
    keeps all its instants, every later one those after its first ``warmup`` (the last one ends at
    T and keeps what the others left), so that every estimate has the context the model was
    trained with and the model never runs longer than its windows (one piece of T instants where
    T is shorter)."""
    if T <= window:
        return [(0, 0, T)]
    pieces, covered, stride = [(0, 0, window)], window, window - warmup
    while covered < T:
        start = min(covered - warmup, T - window)
        pieces.append((start, covered, min(covered + stride, T)))
        covered = pieces[-1][2]
    return pieces


def trajectory_errors(estimate: Callable[..., np.ndarray], traj: Trajectories, warmup: int) -> tuple[float, float]:
    """The squared error summed over the states of ``estimate(t, y, u)`` on each whole training
    trajectory, averaged over its training-side instants after the first ``warmup`` and over its
    validation-side instants (NaN where there are none)."""
    sums, counts = np.zeros(2), np.zeros(2)
    for j, (x, y) in enumerate(zip(traj.x, traj.y)):
        err = np.sum((estimate(traj.t[j], y, None if traj.u is None else traj.u[j]) - x) ** 2, axis=-1)
        scored = np.arange(len(x)) >= warmup
        for i, side in enumerate((~traj.held[j] & scored, traj.held[j])):
            sums[i] += err[side].sum()
            counts[i] += side.sum()
    train, val = sums / np.maximum(counts, 1)
    return float(train), float(val) if counts[1] else float("nan")


class SequenceObserver(Observer):
    """A torch sequence model fitted on windows of the training trajectories (the module
    docstring); subclasses make the model (:meth:`make_model`)."""

    def __init__(self, system: Any, kkl: Any, seed: int, cfg: SequenceConfig) -> None:
        super().__init__(system, kkl, seed)
        self.cfg = cfg
        self.model: torch.nn.Module | None = None
        self.scale_in: Scaler | None = None
        self.scale_x: Scaler | None = None
        self.n_in = 0

    @abstractmethod
    def make_model(self, n_in: int, n_out: int) -> torch.nn.Module:
        """The model: ``(B, T, n_in) -> (B, T, n_out)`` float32, from a zero state."""

    def _inputs(self, y: np.ndarray, u: np.ndarray | None) -> np.ndarray:
        """The model's input per instant, ``(..., T, p + m)``: the outputs, then the inputs."""
        y = np.asarray(y, float)
        y = y[..., None] if self.system.n_y == 1 else y
        return y if u is None else np.concatenate([y, np.asarray(u, float)], axis=-1)

    def fit(self, data: Dataset) -> FitReport:
        import torch

        start = time.perf_counter()
        traj = data.trajectories
        if traj is None:
            raise ValueError(f"{self.name}: the data set has no training trajectories")
        ins = [self._inputs(y, None if traj.u is None else traj.u[j]) for j, y in enumerate(traj.y)]
        self.n_in = ins[0].shape[-1]
        self.scale_in = Scaler.of(np.concatenate(ins))
        self.scale_x = Scaler.of(np.concatenate(traj.x))
        ins_s = [self.scale_in(a) for a in ins]
        xs_s = [self.scale_x(x) for x in traj.x]
        W, warm = self.cfg.window, self.cfg.warmup
        starts = [np.arange(max(len(a) - W + 1, 0)) for a in ins_s]
        weights = np.array([len(s) for s in starts], float)
        if weights.sum() == 0:
            raise ValueError(f"{self.name}: every training trajectory is shorter than method.window = {W}")
        rng = stream(self.seed, STREAM_WINDOWS)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(int(rng.integers(2**31)))
            self.model = self.make_model(self.n_in, self.system.n)
        opt = torch.optim.Adam(self.model.parameters(), lr=self.cfg.lr)
        sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, self.cfg.steps, eta_min=self.cfg.lr / 100)
        history = []
        for _ in range(self.cfg.steps):
            which = rng.choice(len(starts), size=self.cfg.batch, p=weights / weights.sum())
            first = [int(rng.choice(starts[j])) for j in which]
            xb = np.stack([ins_s[j][s:s + W] for j, s in zip(which, first)])
            tb = np.stack([xs_s[j][s:s + W] for j, s in zip(which, first)])
            mask = np.stack([~traj.held[j][s:s + W] for j, s in zip(which, first)])
            mask[:, :warm] = False
            m = torch.as_tensor(mask, dtype=torch.float32)[..., None]
            out = self.model(torch.as_tensor(xb, dtype=torch.float32))
            loss = (((out - torch.as_tensor(tb, dtype=torch.float32)) ** 2) * m).sum() / m.sum().clamp(min=1.0)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            history.append(float(loss.detach()))
        train_err, val_err = trajectory_errors(self.estimate, traj, self.cfg.warmup)
        n_params = sum(int(p.numel()) for p in self.model.parameters())
        return FitReport(train_mse=train_err, val_mse=val_err, n_params=n_params, history={"train_loss": history},
                         fit_seconds=time.perf_counter() - start)

    def estimate(self, t: np.ndarray, y: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        import torch

        if self.model is None or self.scale_in is None or self.scale_x is None:
            raise RuntimeError(f"{self.name}: estimate() before fit()")
        a = self._inputs(y, u)
        single = a.ndim == 2
        a = self.scale_in(a[None] if single else a)
        B, T = a.shape[:2]
        pieces = windows(T, self.cfg.window, self.cfg.warmup)
        batch = np.stack([a[:, s:s + self.cfg.window] for s, _, _ in pieces], axis=1)  # each piece's instants
        with torch.no_grad():
            flat = torch.as_tensor(batch.reshape(-1, *batch.shape[2:]), dtype=torch.float32)
            est = self.model(flat).double().numpy().reshape(B, len(pieces), batch.shape[2], -1)
        out = np.empty((B, T, est.shape[-1]))
        for j, (s, keep_from, keep_to) in enumerate(pieces):
            out[:, keep_from:keep_to] = est[:, j, keep_from - s:keep_to - s]
        out = self.scale_x.back(out)
        return out[0] if single else out

    def save(self, run_dir: Path) -> None:
        assert self.model is not None and self.scale_in is not None and self.scale_x is not None
        arrays = {f"param.{k}": v.detach().numpy() for k, v in self.model.state_dict().items()}
        np.savez(run_dir / "sequence.npz", in_mean=self.scale_in.mean, in_std=self.scale_in.std,
                 x_mean=self.scale_x.mean, x_std=self.scale_x.std, n_in=np.array(self.n_in), **arrays)

    def load(self, run_dir: Path) -> None:
        import torch

        with np.load(run_dir / "sequence.npz", allow_pickle=False) as f:
            self.n_in = int(f["n_in"])
            self.scale_in, self.scale_x = Scaler(f["in_mean"], f["in_std"]), Scaler(f["x_mean"], f["x_std"])
            state = {k[len("param."):]: torch.as_tensor(f[k]) for k in f.files if k.startswith("param.")}
        self.model = self.make_model(self.n_in, self.system.n)
        self.model.load_state_dict(state)
