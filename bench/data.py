"""Data sets by the paper's protocol (Sec. IV).

One training trajectory (``data.n_train`` of them; the paper has one) from x0 ~ the system's
initial distribution, simulated on [0, t_end]; the filter starts from z(0) = 0; m instants drawn
uniformly without replacement from the grid points in [burn_in, t_end] of all of them; a random
split into training (1 - val_fraction) and validation. Test data are
n_test fresh trajectories on [0, t_test], the observer again started at z(0) = 0, scored after the
burn-in. Every random draw comes from its own stream of ``seed`` so that, e.g., changing the test
noise leaves the training data unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

import bench.simulate as simulate_module
from bench.kkl import KKLFilter
from bench.records import ConfigError, Record, at_least, nonneg, positive, setting
from bench.simulate import measure, simulate, time_grid
from bench.stages import stage
from systems.base import System

if TYPE_CHECKING:
    from bench.config import RunSpec

# Independent random streams of one seed (np.random.default_rng([seed, stream])).
STREAM_TRAIN_X0, STREAM_TRAIN_NOISE, STREAM_SAMPLE, STREAM_TEST_X0, STREAM_TEST_NOISE = range(5)
STREAM_VAL_X0, STREAM_VAL_NOISE = 5, 6
STREAM_INIT, STREAM_BATCHES = 10, 11


def stream(seed: int, which: int) -> np.random.Generator:
    """The generator of one named random stream of ``seed``."""
    return np.random.default_rng([int(seed), int(which)])


@dataclass(frozen=True)
class DataConfig(Record):
    """The ``data.*`` keys. ``t_end`` and ``burn_in`` left null take the system's defaults
    (:meth:`for_system`); ``t_test`` is the length of each test trajectory (burn-in included)."""

    t_end: float | None = positive(None, "training horizon (null: the system's)")
    dt: float = positive(0.01, "the sampling step of simulation, output and filter")
    m: int = at_least(2, 2000, "instants sampled from the training trajectories")
    n_train: int | None = at_least(1, None, "training trajectories, each from its own initial state (null: the system's)")
    burn_in: float | None = nonneg(None, "time dropped before sampling and scoring (null: the system's)")
    val_fraction: float = setting(0.2, gt=0, lt=1, doc="share of the m samples held out for validation")
    n_test: int = at_least(1, 5, "fresh test trajectories")
    t_test: float = positive(120.0, "length of each test trajectory")

    def for_system(self, system: System, key: str = "data") -> DataConfig:
        """The record with the system's defaults filled in and every cross-key rule checked."""
        t_end = system.t_end if self.t_end is None else self.t_end
        n_train = system.n_train if self.n_train is None else self.n_train
        burn_in = system.burn_in if self.burn_in is None else self.burn_in
        if burn_in >= t_end:
            raise ConfigError(f"{key}.burn_in: must be below {key}.t_end = {t_end}, got {burn_in}")
        n_grid = (int(round(t_end / self.dt)) - int(round(burn_in / self.dt)) + 1) * n_train
        if self.m > n_grid:
            raise ConfigError(f"{key}.m: at most {n_grid} grid points lie in [burn_in, t_end] "
                              f"({n_train} trajectories), got {self.m}")
        n_val = int(round(self.val_fraction * self.m))
        if n_val < 1 or self.m - n_val < 1:
            raise ConfigError(f"{key}.val_fraction: must leave both splits non-empty (with {key}.m = "
                              f"{self.m}), got {self.val_fraction}")
        if self.t_test <= burn_in:
            raise ConfigError(f"{key}.t_test: must exceed {key}.burn_in = {burn_in}, got {self.t_test}")
        return replace(self, t_end=float(t_end), burn_in=float(burn_in), n_train=int(n_train))


@dataclass
class Dataset:
    """Training / validation samples (z_i, x_i) and test trajectories.

    Shapes: ``z_train (m_train, n_z)``, ``x_train (m_train, n)`` and likewise for val;
    ``z_train_clean`` is z at the same instants from the noiseless output (for lip_T);
    ``t_test (T,)``, ``x_test (n_test, T, n)``, ``y_test (n_test, T)`` (at ``test_noise``) and
    ``y_test_clean`` (noiseless); ``k_burn`` is the grid index where scoring starts. ``eps`` is the
    size of z - T(x) left after the burn-in (Assumption 3), measured as the largest distance, over
    the sampled instants, between two noiseless filters started apart (z(0) = 0 and z(0) = the
    filter's final value, a point of T(attractor)).
    """

    z_train: np.ndarray
    x_train: np.ndarray
    z_val: np.ndarray
    x_val: np.ndarray
    z_train_clean: np.ndarray
    t_test: np.ndarray
    x_test: np.ndarray
    y_test: np.ndarray
    y_test_clean: np.ndarray
    k_burn: int
    eps: float
    x_mean: np.ndarray
    noise: float
    test_noise: float
    state_names: tuple[str, ...] = ()


_DATASETS: dict[str, Dataset] = {}


def make_dataset(
    system: System, kkl: KKLFilter, cfg: DataConfig, noise: float, test_noise: float, seed: int
) -> Dataset:
    """Simulate, measure, filter and sample by the paper's protocol (memoized per process: the
    runs of a sweep that share system, filter, data settings, noise levels and seed share it).
    Keys left null in ``cfg`` take the system's defaults."""
    if None in (cfg.t_end, cfg.burn_in, cfg.n_train):
        cfg = cfg.for_system(system)
    key = repr((system, kkl.A.tobytes(), kkl.B.tobytes(), kkl.dt, cfg, float(noise), float(test_noise),
                int(seed)))
    if key not in _DATASETS:
        if len(_DATASETS) >= 64:
            _DATASETS.clear()
        with stage("data"):
            _DATASETS[key] = _make_dataset(system, kkl, cfg, noise, test_noise, seed)
    return _DATASETS[key]


def dataset_for(spec: RunSpec) -> Dataset:
    """The data set of one run, its trajectories cached in the run's cache directory (none when
    the run's ``cache`` is off)."""
    simulate_module.CACHE_DIR = spec.cache_dir
    return make_dataset(spec.system, spec.kkl, spec.data, spec.noise, spec.test_noise, spec.seed)


def validation_trajectory(spec: RunSpec) -> tuple[np.ndarray, np.ndarray, int]:
    """For methods without validation samples (the model-based filters): one fresh trajectory of
    ``data.t_test`` (the test grid) from the seed's own validation stream, measured at the
    training noise level (the environment a model is selected in); its loss after the burn-in
    is their ``val_mse``, so that every method has one to tune on (e.g. by Optuna). Returns
    ``(y (1, T), x (1, T, n), k_burn)``, what :func:`bench.metrics.evaluate` takes."""
    simulate_module.CACHE_DIR = spec.cache_dir
    cfg, system = spec.data, spec.system
    t = time_grid(cfg.t_test, cfg.dt)
    x = simulate(system, system.sample_x0(stream(spec.seed, STREAM_VAL_X0), 1), t)
    y = measure(system, x, spec.noise, stream(spec.seed, STREAM_VAL_NOISE))
    return y, x, int(round(cfg.burn_in / cfg.dt))


def _make_dataset(
    system: System, kkl: KKLFilter, cfg: DataConfig, noise: float, test_noise: float, seed: int
) -> Dataset:
    t = time_grid(cfg.t_end, cfg.dt)
    k_traj = cfg.n_train
    x = simulate(system, system.sample_x0(stream(seed, STREAM_TRAIN_X0), k_traj), t)  # (k, T, n)
    y_clean = system.h(x)
    y = measure(system, x, noise, stream(seed, STREAM_TRAIN_NOISE))
    z = kkl.filter(y)
    z_clean = kkl.filter(y_clean) if noise > 0 else z
    z_apart = kkl.filter(y_clean, z0=z_clean[:, -1])

    # The m instants are drawn from every (trajectory, grid point) pair after the burn-in; with
    # one trajectory this is the paper's protocol, draw for draw.
    k_burn = int(round(cfg.burn_in / cfg.dt))
    per_traj = len(t) - k_burn
    if cfg.m > k_traj * per_traj:
        raise ValueError(f"data.m: {cfg.m} exceeds the {k_traj * per_traj} grid points after burn-in")
    rng = stream(seed, STREAM_SAMPLE)
    flat = rng.choice(k_traj * per_traj, size=cfg.m, replace=False)
    perm = rng.permutation(cfg.m)
    n_val = int(round(cfg.val_fraction * cfg.m))
    traj, idx = flat // per_traj, k_burn + flat % per_traj
    train, val = perm[n_val:], perm[:n_val]

    t_test = time_grid(cfg.t_test, cfg.dt)
    x_test = simulate(system, system.sample_x0(stream(seed, STREAM_TEST_X0), cfg.n_test), t_test)
    y_test_clean = system.h(x_test)
    y_test = measure(system, x_test, test_noise, stream(seed, STREAM_TEST_NOISE))
    return Dataset(
        z_train=z[traj[train], idx[train]],
        x_train=x[traj[train], idx[train]],
        z_val=z[traj[val], idx[val]],
        x_val=x[traj[val], idx[val]],
        z_train_clean=z_clean[traj[train], idx[train]],
        t_test=t_test,
        x_test=x_test,
        y_test=y_test,
        y_test_clean=y_test_clean,
        k_burn=k_burn,
        eps=float(np.linalg.norm(z_apart[traj, idx] - z_clean[traj, idx], axis=1).max()),
        x_mean=x[:, k_burn:].reshape(-1, system.n).mean(axis=0),
        noise=float(noise),
        test_noise=float(test_noise),
        state_names=system.names(),
    )
