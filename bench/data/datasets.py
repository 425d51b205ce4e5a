"""Data sets by the paper's protocol (Sec. IV).

One training trajectory (``data.n_train`` of them; the paper has one) from x0 ~ the system's
initial distribution, simulated on [0, t_end]; the filter starts from z(0) = 0; m instants drawn
uniformly without replacement from the grid points in [burn_in, t_end] of all of them; a random
split into training (1 - val_fraction) and validation (``data.val_split=instants``, the paper's;
``blocks`` and ``trajectories`` hold out whole time blocks or trajectories instead, so that
validation is not the training data's near neighbours: :func:`validation_mask`). Test data are
n_test fresh trajectories on [0, t_test], the observer again started at z(0) = 0, scored after the
burn-in. A system with inputs is driven on every trajectory by its own draw of the input family
(``input`` for training and validation, ``test_input`` for the test trajectories): the inputs
are part of the data set, and the filter of ``kkl.input_mode=filter`` filters them beside y.
Every random draw comes from its own stream of ``seed`` so that, e.g., changing the test
noise leaves the training data unchanged.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, replace
from typing import Any, Literal, NamedTuple

import numpy as np

import bench.data.simulate as simulate_module
from bench.data.input_gain import (
    GainProblem,
    InputGain,
    central_differences,
    learn_input_gains,
    read_gain,
    write_gain,
)
from bench.data.inputs import InputConfig, ZeroInput, sampled, windows
from bench.data.kkl import KKLFilter
from bench.data.simulate import measure, simulate, time_grid
from bench.records import ConfigError, Record, at_least, nonneg, positive, setting
from bench.stages import stage
from bench.store.identity import source_hash, system_source
from systems.base import RecordedSystem, System

# Independent random streams of one seed (np.random.default_rng([seed, stream])).
STREAM_TRAIN_X0, STREAM_TRAIN_NOISE, STREAM_SAMPLE, STREAM_TEST_X0, STREAM_TEST_NOISE = range(5)
STREAM_VAL_X0, STREAM_VAL_NOISE = 5, 6
STREAM_TRAIN_INPUT, STREAM_TEST_INPUT, STREAM_VAL_INPUT, STREAM_GAIN = 7, 8, 9, 12
STREAM_INIT, STREAM_BATCHES = 10, 11
STREAM_LABELS = 13


def stream(seed: int, which: int) -> np.random.Generator:
    """The generator of one named random stream of ``seed``."""
    return np.random.default_rng([int(seed), int(which)])


class Inputs(NamedTuple):
    """A run's input families: ``train`` (training and validation trajectories) and ``test``."""

    train: InputConfig = ZeroInput()
    test: InputConfig = ZeroInput()


NO_INPUTS = Inputs()


@dataclass(frozen=True)
class DataConfig(Record):
    """The ``data.*`` keys. ``t_end`` and ``burn_in`` left null take the system's defaults
    (:meth:`for_system`); ``t_test`` is the length of each test trajectory (burn-in included)."""

    t_end: float | None = positive(None, "training horizon (null: the system's)")
    dt: float | None = positive(None, "the sampling step of simulation, output and filter (null: the system's)")
    m: int | None = at_least(2, None, "instants sampled from the training trajectories (null: the system's)")
    n_train: int | None = at_least(1, None, "training trajectories, each from its own initial state (null: the system's)")
    burn_in: float | None = nonneg(None, "time dropped before sampling and scoring (null: the system's)")
    val_fraction: float = setting(0.2, gt=0, lt=1, doc="share of the m samples held out for validation")
    n_test: int | None = at_least(1, None, "fresh test trajectories (null: the system's)")
    t_test: float | None = positive(None, "length of each test trajectory (null: the system's)")
    train_files: list[int] | None = setting(None, ge=1, doc="recorded systems: training recordings (null: the system's)")
    test_files: list[int] | None = setting(None, ge=1, doc="recorded systems: test recordings (null: the system's)")
    train_on: Literal["recordings", "model"] | None = setting(
        None, doc="recorded systems: train on the recordings or on the identified model (null: recordings)")
    val_split: Literal["instants", "blocks", "trajectories"] = setting(
        "instants", doc="validation samples: random instants (the paper's), held-out time blocks, or held-out "
        "trajectories (recordings, pieces)")
    score_from: float | None = nonneg(None, "test scoring starts this long after a test trajectory's start "
                                      "(null: burn_in; the training burn-in stays burn_in)")
    score_for: float | None = positive(None, "test scoring lasts this long (null: to the trajectory's end)")
    val_blocks: int = at_least(2, 10, "val_split=blocks: blocks each training trajectory is cut into; the middle "
                               "one of every round(1 / val_fraction) is held out")
    labels: int | None = at_least(1, None, "a label budget: the states of only this many of the training samples "
                                  "are kept (drawn once per seed; the outputs of all remain); null: every one")

    def n_val(self) -> int:
        """The validation samples among the m."""
        return int(round(self.val_fraction * self.m))

    def _check_labels(self, key: str) -> None:
        if self.labels is not None and self.labels > self.m - self.n_val():
            raise ConfigError(f"{key}.labels: at most the {self.m - self.n_val()} training samples "
                              f"({key}.m = {self.m} less the validation ones), got {self.labels}")

    def for_system(self, system: System, key: str = "data") -> DataConfig:
        """The record with the system's defaults filled in and every cross-key rule checked."""
        if system.recorded:
            return self._for_recorded(system, key)
        for name in ("train_files", "test_files", "train_on"):
            if getattr(self, name) is not None:
                raise ConfigError(f"{key}.{name}: only for recorded systems (e.g. system=qube); "
                                  f"{system.name} is simulated")
        cfg = self._defaults(system, ("t_end", "n_train", "burn_in", "dt", "m", "n_test", "t_test"))
        cfg._check_grid(key, [int(round(cfg.t_end / cfg.dt)) - int(round(cfg.burn_in / cfg.dt)) + 1] * cfg.n_train,
                        f"grid points lie in [burn_in, t_end] ({cfg.n_train} trajectories)")
        if cfg.t_test <= cfg.burn_in:
            raise ConfigError(f"{key}.t_test: must exceed {key}.burn_in = {cfg.burn_in}, got {cfg.t_test}")
        cfg._check_scoring(key, int(round(cfg.t_test / cfg.dt)) + 1)
        cfg._check_labels(key)
        return cfg

    def scored(self) -> tuple[int, int | None]:
        """The test trajectories' scored samples ``[k0, k1)`` on the grid (k1 None: to the end)."""
        k0 = int(round((self.burn_in if self.score_from is None else self.score_from) / self.dt))
        return k0, None if self.score_for is None else k0 + int(round(self.score_for / self.dt)) + 1

    def _check_scoring(self, key: str, length: int) -> None:
        k0, k1 = self.scored()
        if k0 >= length:
            raise ConfigError(f"{key}.score_from: must be shorter than the test trajectories "
                              f"({(length - 1) * self.dt:g}), got {self.score_from}")
        if k1 is not None and k1 > length:
            raise ConfigError(f"{key}.score_for: the window ends after the test trajectories' end "
                              f"({(length - 1) * self.dt:g}); got score_for = {self.score_for}")

    def _defaults(self, system: System, names: tuple[str, ...]) -> DataConfig:
        values = {name: getattr(system, name) if getattr(self, name) is None else getattr(self, name)
                  for name in names}
        for name in ("t_end", "burn_in", "dt", "t_test"):
            if name in values:
                values[name] = float(values[name])
        return replace(self, **values)

    def _check_grid(self, key: str, lengths: list[int], where: str, units: list[list[int]] | None = None) -> None:
        """``lengths``: each training trajectory's samples after the burn-in; ``units``: the
        sizes of the trajectories' units (``val_split=trajectories``; default: one each)."""
        if self.burn_in >= (self.t_end if self.t_end is not None else math.inf):
            raise ConfigError(f"{key}.burn_in: must be below {key}.t_end = {self.t_end}, got {self.burn_in}")
        lengths = [max(v, 0) for v in lengths]
        n_grid = sum(lengths)
        if self.m > n_grid:
            raise ConfigError(f"{key}.m: at most {n_grid} {where}, got {self.m}")
        n_val = self.n_val()
        if n_val < 1 or self.m - n_val < 1:
            raise ConfigError(f"{key}.val_fraction: must leave both splits non-empty (with {key}.m = "
                              f"{self.m}), got {self.val_fraction}")
        if self.val_split == "instants":
            return
        units = units if units is not None else [[v] for v in lengths]
        if self.val_split == "trajectories" and sum(len(u) for u in units) < 2:
            raise ConfigError(f"{key}.val_split: trajectories needs at least two training trajectories "
                              f"(or recordings), got one; use blocks")
        held = validation_mask(self, units)
        n_held = int(held.sum())
        if n_val > n_held or self.m - n_val > len(held) - n_held:
            raise ConfigError(f"{key}.m: {self.m} samples need {n_val} validation and {self.m - n_val} training "
                              f"samples; val_split={self.val_split} holds out {n_held} of {len(held)}")

    def _for_recorded(self, system: RecordedSystem, key: str) -> DataConfig:
        """Recorded systems: the recordings set the test horizon (``n_test``, ``t_test`` stay
        null); ``t_end`` and ``n_train`` apply only to ``train_on=model``."""
        for name in ("n_test", "t_test"):
            if getattr(self, name) is not None:
                raise ConfigError(f"{key}.{name}: {system.name} is recorded: its test recordings "
                                  f"({key}.test_files) set the test trajectories")
        train_on = self.train_on or "recordings"
        if train_on == "recordings":
            for name in ("t_end", "n_train"):
                if getattr(self, name) is not None:
                    raise ConfigError(f"{key}.{name}: applies to {key}.train_on=model only "
                                      f"({system.name} trains on its recordings, {key}.train_files)")
        names = ("burn_in", "dt", "m") + (("t_end", "n_train") if train_on == "model" else ())
        cfg = replace(self._defaults(system, names), train_on=train_on)
        files = {}
        for name, default in (("train_files", system.default_train_files),
                              ("test_files", system.default_test_files)):
            chosen = [int(v) for v in (default if getattr(self, name) is None else getattr(self, name))]
            known = system.recording_numbers()
            if not chosen:
                raise ConfigError(f"{key}.{name}: must name at least one recording of {system.name}")
            for v in chosen:
                if v not in known:
                    raise ConfigError(f"{key}.{name}: no recording {v} of {system.name}; allowed: "
                                      f"{known[0]}..{known[-1]}")
            if len(set(chosen)) < len(chosen):
                raise ConfigError(f"{key}.{name}: names a recording twice, got {chosen}")
            files[name] = chosen
        both = sorted(set(files["train_files"]) & set(files["test_files"]))
        if both and train_on == "recordings":
            raise ConfigError(f"{key}.test_files: recordings {both} are also training recordings")
        cfg = replace(cfg, **files)
        k_burn = int(round(cfg.burn_in / cfg.dt))
        if train_on == "model":
            cfg._check_grid(key, [int(round(cfg.t_end / cfg.dt)) - k_burn + 1] * cfg.n_train,
                            f"grid points lie in [burn_in, t_end] ({cfg.n_train} model trajectories)")
        else:
            runs = recording_runs(system, files["train_files"], k_burn)
            cfg._check_grid(key, [len(r.t) - k_burn for r in runs],
                            "samples of the training recordings lie after the burn-in", [r.units(k_burn) for r in runs])
        shortest = min(len(r.t) for r in recording_runs(system, files["test_files"], k_burn))
        if shortest <= k_burn:
            raise ConfigError(f"{key}.burn_in: must be shorter than the test recordings, got {cfg.burn_in}")
        cfg._check_scoring(key, shortest)
        cfg._check_labels(key)
        return cfg


def validation_mask(cfg: DataConfig, units: list[list[int]]) -> np.ndarray:
    """Which candidate samples ``val_split`` holds out for validation, over the training
    trajectories' post-burn-in samples in order (``units``: per trajectory, the sizes of its
    recordings or pieces, in time order). ``blocks``: each trajectory cut into ``val_blocks``
    contiguous blocks, the middle one of every ``round(1 / val_fraction)`` held out (spread over
    the whole horizon, and never the last block: a decaying recording's end, nearest the test
    pieces that follow it, stays in training); ``trajectories``: the
    last ``round(val_fraction * units)`` units (at least one) held out whole."""
    sizes = [int(v) for u in units for v in u]
    mask = np.zeros(sum(sizes), dtype=bool)
    if cfg.val_split == "blocks":
        every = max(int(round(1.0 / cfg.val_fraction)), 2)
        start = 0
        for u in units:
            length = int(sum(u))
            for b, block in enumerate(np.array_split(np.arange(start, start + length), cfg.val_blocks)):
                if b % every == every // 2:
                    mask[block] = True
            start += length
    elif cfg.val_split == "trajectories":
        held = max(1, int(round(cfg.val_fraction * len(sizes))))
        mask[sum(sizes[:len(sizes) - held]):] = True
    return mask


@dataclass(frozen=True)
class RecordingRun:
    """Consecutive samples of a recording: ``t (T,)`` from 0, ``x (T, n)``, and the recordings
    (or pieces) it is made of, ``numbers``, with their sample counts ``sizes`` (a warm-up prefix
    from the pieces before the first, if any, counted in none)."""

    t: np.ndarray
    x: np.ndarray
    numbers: tuple[int, ...]
    sizes: tuple[int, ...]

    def units(self, k_burn: int) -> list[int]:
        """The recordings' (pieces') sample counts after the run's first ``k_burn`` samples."""
        out, skip = [], k_burn - (len(self.t) - sum(self.sizes))
        for size in self.sizes:
            cut = min(max(skip, 0), size)
            out.append(size - cut)
            skip -= size
        return out


def recording_runs(system: RecordedSystem, numbers: list[int], k_burn: int) -> list[RecordingRun]:
    """The trajectories that the recordings ``numbers`` make. Separate recordings: one each,
    in the given order. The pieces of one continuous recording (``system.continuous``): each
    maximal run of consecutive pieces is one signal, preceded by the ``k_burn`` samples before it
    (the previous pieces' output warms the filters up, so scoring after the burn-in scores the
    pieces themselves whole; a run from the first piece has no prefix and loses its burn-in)."""
    if not system.continuous:
        out = []
        for i in numbers:
            t, x = system.load_recording(i)
            out.append(RecordingRun(t, x, (int(i),), (len(t),)))
        return out
    chosen = sorted(int(i) for i in numbers)
    groups: list[list[int]] = []
    for i in chosen:
        if groups and i == groups[-1][-1] + 1:
            groups[-1].append(i)
        else:
            groups.append([i])
    known = system.recording_numbers()
    out = []
    for group in groups:
        pieces = [system.load_recording(i) for i in group]
        before: list[tuple[np.ndarray, np.ndarray]] = []
        need, prev = k_burn, group[0] - 1
        while need > 0 and prev in known:
            t_p, x_p = system.load_recording(prev)
            before.insert(0, (t_p[-need:], x_p[-need:]))
            need -= len(before[0][0])
            prev -= 1
        t = np.concatenate([p[0] for p in (*before, *pieces)])
        x = np.concatenate([p[1] for p in (*before, *pieces)])
        out.append(RecordingRun(t - t[0], x, tuple(group), tuple(len(p[0]) for p in pieces)))
    return out


@dataclass(frozen=True)
class Trajectories:
    """A data set's training trajectories, whole, for methods that learn from trajectories and
    not from samples (a model identified from data): per trajectory its times ``t (T,)``, states
    ``x (T, n)``, measured outputs ``y (T[, p])`` (at the training noise), inputs ``u (T, m)``
    (None: no input) and ``held (T,)``, the instants on the validation side of the split (the
    validation instants, blocks or trajectories; never in the burn-in), which such a method
    keeps for its own selection."""

    t: tuple[np.ndarray, ...]
    x: tuple[np.ndarray, ...]
    y: tuple[np.ndarray, ...]
    u: tuple[np.ndarray, ...] | None
    held: tuple[np.ndarray, ...]


@dataclass
class Dataset:
    """Training / validation samples (z_i, x_i) and test trajectories.

    Shapes: ``z_train (m_train, n_z)``, ``x_train (m_train, n)`` and likewise for val;
    ``z_train_clean`` is z at the same instants from the noiseless output (for lip_T);
    ``t_test (T,)`` (recorded systems: ``(n_test, T)``, each recording's own time stamps, cut to
    the shortest test recording), ``x_test (n_test, T, n)``, ``y_test (n_test, T)`` (``(n_test,
    T, p)`` for p outputs; at ``test_noise``) and
    ``y_test_clean`` (noiseless); ``u_test (n_test, T, m)`` the test inputs (None: no input);
    ``w_train``, ``w_val`` (``kkl.input_mode=hyper``) each sample's recent input past
    (:func:`bench.data.inputs.windows`); ``kkl`` the filter the samples were made with (with ``kkl.input_mode=affine``, with the Psi
    learned from this data set: the observer's filter); under a label budget (``data.labels``)
    the training samples are the labelled ones and ``z_train_all`` is z at every training sample,
    labelled or not (without one it is ``z_train``); ``trajectories`` the training trajectories
    whole (:class:`Trajectories`);
    ``k_burn`` is the grid index where scoring starts and
    ``k_end`` where it ends (None: at the end; ``data.score_from``, ``data.score_for``). ``eps`` is the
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
    angle_states: tuple[int, ...] = ()
    k_end: int | None = None
    u_test: np.ndarray | None = None
    kkl: KKLFilter | None = None
    w_train: np.ndarray | None = None
    w_val: np.ndarray | None = None
    z_train_all: np.ndarray | None = None
    trajectories: Trajectories | None = None


_DATASETS: dict[str, Dataset] = {}


def make_dataset(
    system: System, kkl: KKLFilter, cfg: DataConfig, noise: float, test_noise: float, seed: int,
    inputs: Inputs = NO_INPUTS,
) -> Dataset:
    """Simulate, measure, filter and sample by the paper's protocol (memoized per process: the
    runs of a sweep that share system, filter, data settings, inputs, noise levels and seed share
    it). Keys left null in ``cfg`` take the system's defaults."""
    if None in (cfg.t_end, cfg.burn_in, cfg.n_train):
        cfg = cfg.for_system(system)
    key = repr((system, kkl.key(), cfg, float(noise), float(test_noise), int(seed), inputs))
    if key not in _DATASETS:
        if len(_DATASETS) >= 64:
            _DATASETS.clear()
        with stage("data"):
            _DATASETS[key] = _make_dataset(system, kkl, cfg, noise, test_noise, seed, inputs)
    return _DATASETS[key]


SIMULATED_PARTS = ("train", "test", "val")


def simulated_part(system: System, cfg: DataConfig, seed: int, part: str,
                   inputs: Inputs = NO_INPUTS) -> tuple[np.ndarray, np.ndarray | None]:
    """The states and inputs of one part (:data:`SIMULATED_PARTS`) of a data set's simulated
    trajectories (cached by :func:`bench.data.simulate.simulate`): ``train``, ``data.n_train``
    trajectories over ``t_end``; ``test``, ``n_test`` over ``t_test`` driven by the test input;
    ``val``, the filters' one validation trajectory over the test grid driven by the training
    input; each part from its own streams of initial states and inputs. Returns ``(x (k, T, n),
    u (k, T, m) or None)``."""
    if system.recorded:  # data.train_on=model: from where the hardware goes
        return model_trajectories(system, cfg, seed), None
    x0_stream, u_stream, count, horizon, family = {
        "train": (STREAM_TRAIN_X0, STREAM_TRAIN_INPUT, cfg.n_train, cfg.t_end, inputs.train),
        "test": (STREAM_TEST_X0, STREAM_TEST_INPUT, cfg.n_test, cfg.t_test, inputs.test),
        "val": (STREAM_VAL_X0, STREAM_VAL_INPUT, 1, cfg.t_test, inputs.train)}[part]
    t = time_grid(horizon, cfg.dt)
    signals = family.draw_many(stream(seed, u_stream), count, system.n_u, horizon)
    x = simulate(system, system.sample_x0(stream(seed, x0_stream), count), t, signals)
    return x, sampled(signals, t, count, system.n_u)


REGION_MARGIN = 0.05  # a model trajectory may leave the recordings' box by this share of each range
REGION_ROUNDS = 20  # rounds of candidates before giving up


def model_trajectories(system: RecordedSystem, cfg: DataConfig, seed: int) -> np.ndarray:
    """The identified model's training trajectories (``data.train_on=model``), ``(n_train, T, n)``
    over ``t_end``, each from the recorded state at an instant drawn uniformly from the training
    recordings, kept only if it stays in the box the training recordings cover (widened by
    :data:`REGION_MARGIN` of each state's range): candidates are drawn ``n_train`` at a time and
    kept in order. A box of initial states would pair states the hardware never combines (the
    largest angle with the largest rate), with more energy than any recording, and the model's
    own errors can carry a trajectory from a recorded state out of where the hardware goes."""
    rec = np.concatenate([r.x for r in recording_runs(system, cfg.train_files, 0)])
    lo, hi = rec.min(axis=0), rec.max(axis=0)
    lo, hi = lo - REGION_MARGIN * (hi - lo), hi + REGION_MARGIN * (hi - lo)
    rng, t = stream(seed, STREAM_TRAIN_X0), time_grid(cfg.t_end, cfg.dt)
    kept: list[np.ndarray] = []
    for _ in range(REGION_ROUNDS):
        x = simulate(system, rec[rng.choice(len(rec), size=cfg.n_train, replace=False)], t)
        inside = np.all((x >= lo) & (x <= hi), axis=(1, 2))
        kept += list(x[inside])
        if len(kept) >= cfg.n_train:
            return np.stack(kept[:cfg.n_train])
    raise ValueError(f"data.train_on=model: only {len(kept)} of {REGION_ROUNDS * cfg.n_train} model trajectories "
                     f"over data.t_end = {cfg.t_end} stay where the training recordings go (shorten data.t_end)")


def _wrap_like(x: np.ndarray, reference: np.ndarray, angles: tuple[int, ...]) -> np.ndarray:
    """``x`` with its angle states moved by whole turns into [ref - pi, ref + pi), ``ref`` the
    recordings' mean angle: model targets in the convention the recordings (and the wrapped
    scoring) use."""
    if not angles:
        return x
    x = x.copy()
    idx = list(angles)
    x[..., idx] = reference[idx] + np.mod(x[..., idx] - reference[idx] + np.pi, 2 * np.pi) - np.pi
    return x


def validation_trajectory(system: System, cfg: DataConfig, noise: float, seed: int, inputs: Inputs = NO_INPUTS,
                          ) -> tuple[np.ndarray, np.ndarray, int, np.ndarray, np.ndarray | None]:
    """For methods without validation samples (the model-based filters): one fresh trajectory of
    ``data.t_test`` (the test grid) from the seed's own validation stream, measured at the
    training noise level (the environment a model is selected in); its loss after the burn-in
    is their ``val_mse``, so that every method has one to tune on (e.g. by Optuna). On a
    recorded system the training recordings are the validation trajectories (cut to their
    common length). Returns ``(y (b, T), x (b, T, n), k_burn, t, u (b, T, m) or None)``, what
    :func:`bench.pipeline.metrics.evaluate` takes."""
    k_burn = int(round(cfg.burn_in / cfg.dt))
    if system.recorded:
        t, x = _recordings(system, cfg.train_files, k_burn)
        return measure(system, x, noise, stream(seed, STREAM_VAL_NOISE)), x, k_burn, t, None
    x, u = simulated_part(system, cfg, seed, "val", inputs)
    y = measure(system, x, noise, stream(seed, STREAM_VAL_NOISE))
    return y, x, k_burn, time_grid(cfg.t_test, cfg.dt), u


def _recordings(system: RecordedSystem, numbers: list[int], k_burn: int) -> tuple[np.ndarray, np.ndarray]:
    """The recordings' trajectories (:func:`recording_runs`) cut to the shortest one's length:
    ``t (b, T)`` (each from 0) and ``x (b, T, n)``."""
    loaded = [(r.t, r.x) for r in recording_runs(system, numbers, k_burn)]
    T = min(len(t) for t, _ in loaded)
    return np.stack([t[:T] for t, _ in loaded]), np.stack([x[:T] for _, x in loaded])


# The training part of a data set (what the test noise does not change), memoized per process:
# the runs of a sweep over test_noise build only their test part.
_TRAINING_PARTS: dict[str, dict[str, Any]] = {}


def _make_dataset(
    system: System, kkl: KKLFilter, cfg: DataConfig, noise: float, test_noise: float, seed: int,
    inputs: Inputs,
) -> Dataset:
    key = repr((system, kkl.key(), cfg, float(noise), int(seed), inputs.train))
    if key not in _TRAINING_PARTS:
        if len(_TRAINING_PARTS) >= 32:
            _TRAINING_PARTS.clear()
        _TRAINING_PARTS[key] = _training_part(system, kkl, cfg, noise, seed, inputs)
    train = _TRAINING_PARTS[key]
    u_test = None
    if system.recorded:
        t_test, x_test = _recordings(system, cfg.test_files, int(round(cfg.burn_in / cfg.dt)))
    else:
        t_test = time_grid(cfg.t_test, cfg.dt)
        x_test, u_test = simulated_part(system, cfg, seed, "test", inputs)
    y_test_clean = system.h(x_test)
    y_test = measure(system, x_test, test_noise, stream(seed, STREAM_TEST_NOISE))
    k0, k1 = cfg.scored()
    return Dataset(
        **train,
        t_test=t_test,
        x_test=x_test,
        y_test=y_test,
        y_test_clean=y_test_clean,
        k_burn=k0,
        k_end=k1,
        noise=float(noise),
        test_noise=float(test_noise),
        state_names=system.names(),
        angle_states=tuple(system.angle_states),
        u_test=u_test,
    )


def sample_split(cfg: DataConfig, seed: int, units: list[list[int]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The training and validation samples among the post-burn-in candidates (flat indices,
    trajectory-major; ``units`` as :func:`validation_mask` takes them), drawn from the seed's
    sample stream: ``(train, val, both)``. ``instants`` (the paper's): m instants, then a random
    fifth of them validates; ``blocks`` and ``trajectories``: each side drawn from its own
    candidates (:func:`validation_mask`)."""
    n_samples = sum(int(v) for u in units for v in u)
    if cfg.m > n_samples:
        raise ValueError(f"data.m: {cfg.m} exceeds the {n_samples} samples after burn-in")
    rng = stream(seed, STREAM_SAMPLE)
    n_val = cfg.n_val()
    if cfg.val_split == "instants":
        flat = rng.choice(n_samples, size=cfg.m, replace=False)
        perm = rng.permutation(cfg.m)
        return flat[perm[n_val:]], flat[perm[:n_val]], flat
    held = validation_mask(cfg, units)
    pool_train, pool_val = np.flatnonzero(~held), np.flatnonzero(held)
    train = pool_train[rng.choice(len(pool_train), size=cfg.m - n_val, replace=False)]
    val = pool_val[rng.choice(len(pool_val), size=n_val, replace=False)]
    return train, val, np.concatenate([train, val])


def held_out(cfg: DataConfig, units: list[list[int]], val: np.ndarray) -> np.ndarray:
    """Which post-burn-in candidates belong to validation (flat, as :func:`sample_split`'s):
    the validation instants themselves under ``instants``, the whole held-out blocks or
    trajectories otherwise. What a run learns besides its network (the input gain) stays off them."""
    if cfg.val_split == "instants":
        mask = np.zeros(sum(int(v) for u in units for v in u), dtype=bool)
        mask[val] = True
        return mask
    return validation_mask(cfg, units)


def _training_part(system: System, kkl: KKLFilter, cfg: DataConfig, noise: float, seed: int,
                   inputs: Inputs = NO_INPUTS) -> dict[str, Any]:
    """The training and validation samples of a data set, with z_train_clean, eps and x_mean
    (the constant predictor: the training states' mean; on a recorded system the training
    recordings', whatever the observer trains on, so every row scored on the recordings has one
    yardstick)."""
    k_burn = int(round(cfg.burn_in / cfg.dt))
    x_recorded, split = None, None
    if system.recorded:
        runs = recording_runs(system, cfg.train_files, k_burn)
        x_recorded = np.concatenate([r.x[k_burn:] for r in runs])
    if system.recorded and cfg.train_on == "recordings":
        # Each recording (each run of consecutive pieces) filtered on its own time stamps, then the
        # post-burn-in samples of all of them concatenated: a draw of m among them is the simulated
        # protocol's draw.
        rng_noise = stream(seed, STREAM_TRAIN_NOISE)
        parts, whole = [], []
        for r in runs:
            y_clean_i = system.h(r.x)
            y_i = measure(system, r.x, noise, rng_noise)
            whole.append((r.t, r.x, y_i, None))
            z_i = kkl.filter(y_i, t=r.t)
            zc_i = kkl.filter(y_clean_i, t=r.t) if noise > 0 else z_i
            za_i = kkl.filter(y_clean_i, z0=zc_i[-1], t=r.t)
            parts.append((r.x[k_burn:], z_i[k_burn:], zc_i[k_burn:], za_i[k_burn:]))
        x_s, z_s, zc_s, za_s = (np.concatenate([p[j] for p in parts]) for j in range(4))
        units = [r.units(k_burn) for r in runs]
    else:
        x, u = simulated_part(system, cfg, seed, "train", inputs)  # (k, T, n), (k, T, m) or None
        if x_recorded is not None:
            x = _wrap_like(x, x_recorded.mean(axis=0), tuple(system.angle_states))
        y_clean = system.h(x)
        y = measure(system, x, noise, stream(seed, STREAM_TRAIN_NOISE))
        units = [[x.shape[1] - k_burn]] * x.shape[0]
        if kkl.mode == "affine" and u is not None:  # Psi first (the observer's states depend on it),
            split, held = _split_and_held(cfg, seed, units)  # on the training side of the split only
            kkl = kkl.with_gain(_input_gain(system, kkl, cfg, seed, x, y, u, held))
        if noise > 0:  # the measured and the clean outputs in one batch (one time loop of Psi's filter)
            both = kkl.filter(np.concatenate([y, y_clean]), u=None if u is None else np.concatenate([u, u]))
            z, z_clean = both[:len(y)], both[len(y):]
        else:
            z = z_clean = kkl.filter(y, u=u)
        z_apart = kkl.filter(y_clean, z0=z_clean[:, -1], u=u)
        # The (trajectory, grid point) pairs after the burn-in, trajectory-major: with one
        # trajectory a draw among them is the paper's protocol, draw for draw.
        x_s, z_s, zc_s, za_s = (a[:, k_burn:].reshape(-1, a.shape[-1]) for a in (x, z, z_clean, z_apart))
        u_all = u if u is not None else np.zeros((*x.shape[:2], system.n_u))
        t_grid = time_grid(cfg.t_end, cfg.dt)
        whole = [(t_grid, x[i], y[i], None if u is None else u[i]) for i in range(len(x))]

    if split is None:
        split = sample_split(cfg, seed, units)
    train, val, flat = split
    trajectories = _whole(whole, k_burn, held_out(cfg, units, val), units)
    z_train_all = z_s[train]
    if cfg.labels is not None:  # a label budget: the states of only K training samples are kept
        train = train[np.sort(stream(seed, STREAM_LABELS).choice(len(train), size=cfg.labels, replace=False))]
    windows_of = {}
    if kkl.mode == "hyper":  # each sample's input past (trajectory-major samples of equal length)
        per = len(x_s) // len(units)
        h = kkl.hyper
        for name, idx in (("w_train", train), ("w_val", val)):
            windows_of[name] = windows(u_all, idx // per, k_burn + idx % per, h.points, h.stride)
    return dict(
        **windows_of,
        z_train=z_s[train],
        x_train=x_s[train],
        z_val=z_s[val],
        x_val=x_s[val],
        z_train_clean=zc_s[train],
        eps=float(np.linalg.norm(za_s[flat] - zc_s[flat], axis=1).max()),
        x_mean=(x_s if x_recorded is None else x_recorded).mean(axis=0),
        kkl=kkl,
        z_train_all=z_train_all,
        trajectories=trajectories,
    )


def _whole(whole: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]], k_burn: int,
           held: np.ndarray, units: list[list[int]]) -> Trajectories:
    """The training trajectories ``(t, x, y, u)`` with their instants on the validation side
    (``held``: flat over the post-burn-in samples, trajectory-major, as :func:`held_out`'s)."""
    marks, at = [], 0
    for (t, _, _, _), u in zip(whole, units):
        count = sum(int(v) for v in u)
        mark = np.zeros(len(t), dtype=bool)
        mark[k_burn:k_burn + count] = held[at:at + count]
        marks.append(mark)
        at += count
    return Trajectories(tuple(w[0] for w in whole), tuple(w[1] for w in whole), tuple(w[2] for w in whole),
                        None if whole[0][3] is None else tuple(w[3] for w in whole), tuple(marks))


def _split_and_held(cfg: DataConfig, seed: int, units: list[list[int]],
                    ) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """The data set's sample split of simulated trajectories (``units``: one per trajectory), and
    its validation side as ``(k, T - k_burn)`` (:func:`held_out`): what Psi is kept off."""
    split = sample_split(cfg, seed, units)
    return split, held_out(cfg, units, split[1]).reshape(len(units), -1)


def _cached_gain(system: System, kkl: KKLFilter, cfg: DataConfig, seed: int, y: np.ndarray,
                 ) -> tuple[str, InputGain | None]:
    """A run's Psi cache key (:func:`gain_key`) and the gain cached under it, checked (or None)."""
    key = gain_key(system, kkl, cfg, seed, y)
    return key, read_gain(simulate_module.CACHE_DIR, key, kkl.n_zy, system.n_u)


def _input_gain(system: System, kkl: KKLFilter, cfg: DataConfig, seed: int, x: np.ndarray, y: np.ndarray,
                u: np.ndarray, held: np.ndarray) -> InputGain:
    """Psi of ``kkl.input_mode=affine`` (:mod:`bench.data.input_gain`): from the cache if learned
    before (by :func:`learn_input_gains_of` in a sweep's stacks, or by an earlier run), else
    learned here, alone, as a stack of one."""
    key, cached = _cached_gain(system, kkl, cfg, seed, y)
    if cached is not None:
        return cached
    with stage("input gain"):
        gain = learn_input_gains([gain_problem(system, kkl, cfg, seed, x, y, u, held)], kkl.affine)[0]
    if isinstance(gain, Exception):
        raise gain
    write_gain(simulate_module.CACHE_DIR, key, gain)
    return gain


def gain_problem(system: System, kkl: KKLFilter, cfg: DataConfig, seed: int, x: np.ndarray, y: np.ndarray,
                 u: np.ndarray, held: np.ndarray) -> GainProblem:
    """What Psi is fitted to, from the training trajectories ``x, y, u`` and the same initial
    states run again with the input off (the autonomous data on which the linear filter's state
    after the burn-in is T(x)); each kind subsampled to ``kkl.affine_samples`` points after the
    burn-in, from the seed's own stream, among the instants the validation split leaves to
    training (``held (k, T - k_burn)``: the validation side, :func:`held_out`), so that the
    validation loss a run is selected by is of samples none of its parts was fitted to."""
    settings = kkl.affine
    k_burn = int(round(cfg.burn_in / cfg.dt))
    x_aut, _ = simulated_part(system, cfg, seed, "train")
    z_aut = kkl.filter(system.h(x_aut))  # noiseless: T is a property of the plant

    def samples(a: np.ndarray) -> np.ndarray:  # after the burn-in, the last point left out (x' one-sided)
        a = a if a.ndim == 3 else a[..., None]
        return a[:, k_burn:-1].reshape(-1, a.shape[-1])

    rng = stream(seed, STREAM_GAIN)
    kept = np.flatnonzero(~held[:, :-1].reshape(-1))  # the training side, in samples()'s order
    xa, za = samples(x_aut)[kept], samples(z_aut)[kept]
    xd, xdd, yd, ud = (samples(a)[kept] for a in (x, central_differences(x, cfg.dt), y, u))
    ia = rng.choice(len(xa), size=min(settings.samples, len(xa)), replace=False)
    idr = rng.choice(len(xd), size=min(settings.samples, len(xd)), replace=False)
    return GainProblem(xa[ia], za[ia], xd[idr], xdd[idr], yd[idr], ud[idr], kkl.A, kkl.B, int(rng.integers(2**62)))


def learn_input_gains_of(runs: list[tuple[System, KKLFilter, DataConfig, float, int, Inputs]]) -> int:
    """Learn, in stacks, the Psi of each affine run ``(system, kkl, data settings, noise, seed,
    inputs)`` not in the cache yet, into the cache, where :func:`make_dataset` reads them: a
    stack per set of problems of one shape and one ``kkl.affine_*``. A run whose trajectories or
    gain fail is left to its job, which records the failure. Returns how many were learned."""
    problems: dict[str, tuple[KKLFilter, GainProblem]] = {}
    for system, kkl, cfg, noise, seed, inputs in runs:
        try:
            if None in (cfg.t_end, cfg.burn_in, cfg.n_train):
                cfg = cfg.for_system(system)
            x, u = simulated_part(system, cfg, seed, "train", inputs)
            if kkl.mode != "affine" or u is None:
                continue
            y = measure(system, x, noise, stream(seed, STREAM_TRAIN_NOISE))  # as _training_part measures
            key, cached = _cached_gain(system, kkl, cfg, seed, y)
            if key not in problems and cached is None:
                _, held = _split_and_held(cfg, seed, [[x.shape[1] - int(round(cfg.burn_in / cfg.dt))]] * x.shape[0])
                problems[key] = (kkl, gain_problem(system, kkl, cfg, seed, x, y, u, held))
        except Exception:  # noqa: BLE001 - its job meets it again and records it
            continue
    stacks: dict[tuple, list[str]] = {}
    for key, (kkl, problem) in problems.items():
        stacks.setdefault((kkl.affine, problem.shape()), []).append(key)
    for (settings, _), keys in stacks.items():
        with stage("input gain"):
            gains = learn_input_gains([problems[k][1] for k in keys], settings)
        for key, gain in zip(keys, gains):
            if not isinstance(gain, Exception):
                write_gain(simulate_module.CACHE_DIR, key, gain)
    return len(problems)


def gain_key(system: System, kkl: KKLFilter, cfg: DataConfig, seed: int, y: np.ndarray) -> str:
    """What a learned Psi depends on: the system and its source, the filter and Psi's settings, the
    data settings, the seed and the measured outputs it is fitted to (their bytes: the training
    input and noise are in them), and the source of the learning itself and of the sampling
    that feeds it."""
    digest = hashlib.sha256(repr((system, system_source(system), kkl.key(), cfg, int(seed),
                                  source_hash(["bench.data.input_gain", "bench.data.datasets"]))).encode())
    digest.update(np.ascontiguousarray(y, dtype=np.float64).tobytes())
    return digest.hexdigest()[:24]
