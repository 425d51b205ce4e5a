"""A composed run configuration, checked at the boundary and turned into records.

:func:`resolve` builds one record per config group (:mod:`bench.records`): the top-level keys
(:class:`RunConfig`), the system (the ``System`` subclass that ``system._target_`` names, its
``params`` its fields), the method (the ``MethodConfig`` that ``method._target_`` names), and the
fixed groups ``train`` (:class:`bench.training.train.TrainConfig`), ``data``
(:class:`bench.data.datasets.DataConfig`), ``kkl`` (:class:`bench.data.kkl.KKLConfig`) and ``lipschitz``
(:class:`bench.certificates.lipsdp.LipschitzConfig`), and the input signals ``input`` and
``test_input`` (the ``InputConfig`` their ``_target_`` names, :mod:`bench.data.inputs`; the test's
defaults to the training's). Each key has its
default in exactly one record; an unknown key, a wrong type or a value out of range raises
:class:`ConfigError` with one line naming the key. Nothing is simulated or written before this
passes.
"""

from __future__ import annotations

import importlib
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, ListConfig, OmegaConf
from omegaconf.errors import ConfigAttributeError, OmegaConfBaseException

from bench.certificates.config import LipschitzConfig
from bench.config.registry import load_target
from bench.data.datasets import DataConfig
from bench.data.inputs import InputConfig, ZeroInput
from bench.data.kkl import KKLConfig, KKLFilter
from bench.records import (
    ConfigError,
    Record,
    at_least,
    build,
    check_value,
    did_you_mean,
    nonneg,
    positive,
    setting,
    type_hints,
)
from bench.store.paths import ensure_writable_folder
from bench.store.results import TableNotWritable, check_writable
from bench.training.config import TrainConfig
from methods.base import BuildContext, MethodConfig, NeuralMethodConfig, Observer
from systems.base import System

__all__ = ["ConfigError", "RunConfig", "RunSpec", "resolve"]


@dataclass(frozen=True)
class RunConfig(Record):
    """The top-level keys (``python -m bench.run KEY=VALUE``)."""

    gamma: float = positive(10.0, "prior Lipschitz bound (methods whose YAML reads ${gamma})")
    noise: float = nonneg(0.0, "sigma of the training data's measurement noise, per sample at dt")
    test_noise: float | None = nonneg(None, "sigma of the test environment (null: = noise)")
    seed: int = setting(0, ge=0, le=2**32 - 1, doc="every random draw (an unsigned 32-bit integer)")
    results_dir: str = setting("outputs", doc="runs.csv, run directories and caches")
    experiment: str = setting("", doc="the experiment file's tag, written into the row (an experiment file, "
                              "+experiment=NAME, sets it; label runs of your own with tag)")
    tag: str = setting("", doc="a label of your own for the row, from the command line (tag=baseline): its own "
                       "column, and part of the run's identity when set")
    save_estimates: bool = setting(False, doc="keep the first test trajectory and its estimate")
    save_sample: bool = setting(False, doc="keep the training sample (z_i, x_i)")
    force: bool = setting(False, doc="redo a run that has an ok row")
    cache: bool = setting(True, doc="reuse trajectories, fits and certificates")
    alpha: float = setting(0.05, gt=0, lt=1, doc="confidence level of Theorem 1's bound")
    threads: int = at_least(1, 1, "torch threads per run (at most 4 per core)")


# The module of the observer ``kkl.input_mode=hyper`` builds (whatever the method record).
HYPER_OBSERVER = "methods.hyper"

MAX_THREADS_PER_CORE = 4  # threads beyond a few per core only slow a run down (or exhaust memory)

# Top-level keys that say how a run is done, not what it computes: not part of its identity.
BOOKKEEPING = ("results_dir", "force", "cache", "threads", "save_estimates", "save_sample")


@dataclass(frozen=True)
class RunSpec:
    """Everything one run needs, checked: the records of its groups and its filter."""

    run: RunConfig
    system: System
    method: MethodConfig
    train: TrainConfig
    data: DataConfig  # with the system's defaults filled in
    kkl: KKLFilter
    system_target: str
    method_target: str
    lipschitz: LipschitzConfig = LipschitzConfig()
    input: InputConfig = ZeroInput()
    test_input: InputConfig = ZeroInput()
    input_target: str = "bench.data.inputs.ZeroInput"
    test_input_target: str = "bench.data.inputs.ZeroInput"

    # The top-level keys, by name.
    @property
    def noise(self) -> float:
        return self.run.noise

    @property
    def test_noise(self) -> float:
        return self.run.noise if self.run.test_noise is None else self.run.test_noise

    @property
    def seed(self) -> int:
        return self.run.seed

    @property
    def alpha(self) -> float:
        return self.run.alpha

    @property
    def experiment(self) -> str:
        return self.run.experiment

    @property
    def force(self) -> bool:
        return self.run.force

    @property
    def cache(self) -> bool:
        return self.run.cache

    @property
    def results_dir(self) -> Path:
        return Path(self.run.results_dir)

    @property
    def cache_dir(self) -> Path | None:
        """Where trajectories, fits and certificates are cached (``cache=false``: nowhere)."""
        return self.results_dir / ".cache" if self.cache else None

    # The method's record.
    @property
    def method_name(self) -> str:
        return self.method.name

    @property
    def trains(self) -> bool:
        return self.method.trains

    @property
    def gamma(self) -> float | None:
        return getattr(self.method, "gamma", None)

    @property
    def weight(self) -> float | None:
        return getattr(self.method, "weight", None)

    def resolved(self) -> dict[str, Any]:
        """The run's whole resolved config, every record with its defaults (``run.yaml``); the
        row's setting columns and the run's identity are views of it."""
        return {**self.run.values(), "test_noise": self.test_noise,
                "system": {"_target_": self.system_target, **self.system.option_values(),
                           "params": self.system.params()},
                "method": {"_target_": self.method_target, **self.method.values()},
                "train": self.train.values(), "data": self.data.values(),
                "kkl": self._kkl_values(),
                "input": {"_target_": self.input_target, **self.input.values()},
                "test_input": {"_target_": self.test_input_target, **self.test_input.values()},
                "lipschitz": self.lipschitz.values()}

    def _kkl_values(self) -> dict[str, Any]:
        out: dict[str, Any] = {"A": self.kkl.A.tolist(), "B": self.kkl.B.tolist(), "input_mode": self.kkl.mode}
        if self.kkl.A_u is not None:
            out.update(A_u=self.kkl.A_u.tolist(), B_u=self.kkl.B_u.tolist())
        if self.kkl.hyper is not None:
            h = self.kkl.hyper
            out.update(hyper_window=h.stride * (h.points - 1) * self.kkl.dt, hyper_points=h.points,
                       hyper_hidden=h.hidden, hyper_rank=h.rank)
        if self.kkl.affine is not None:
            a = self.kkl.affine
            out.update(affine_hidden=list(a.hidden), affine_steps=a.steps, affine_lr=a.lr, affine_samples=a.samples,
                       affine_noise=a.noise)
        return out

    def observer_modules(self) -> list[str]:
        """The modules of the observer class :meth:`build_observer` makes beyond the method
        record's own (``kkl.input_mode=hyper``: HyperKKL's decoder): part of the run's identity."""
        return [HYPER_OBSERVER] if self.kkl.mode == "hyper" else []

    def build_observer(self) -> Observer:
        """The (unfitted) observer: the method record's factory (``kkl.input_mode=hyper``:
        HyperKKL's decoder with the mlp's widths, ``methods.hyper``)."""
        if self.kkl.mode == "hyper":
            HyperKKLObserver = importlib.import_module(HYPER_OBSERVER).HyperKKLObserver

            return HyperKKLObserver(self.system, self.kkl, self.seed, self.method.hidden, self.train)  # type: ignore[attr-defined]
        observer = self.method.build(BuildContext(self.system, self.kkl, self.seed, self.train,
                                                  self.test_noise, self.noise))
        if isinstance(self.method, NeuralMethodConfig):
            observer.scale_states = self.method.scale_states  # type: ignore[attr-defined]
            observer.scale_inputs = self.method.scale_inputs  # type: ignore[attr-defined]
        return observer


def plain(cfg: Any) -> Any:
    """The run's keys as plain Python values; Hydra's own ``hydra`` node (when the config has
    one, as a sweep job's does) is not part of a run and is left out, unresolved."""
    if isinstance(cfg, DictConfig):
        out = {}
        for key in cfg:
            if key == "hydra":
                continue
            value = cfg[key]
            out[key] = (OmegaConf.to_container(value, resolve=True)
                        if isinstance(value, (DictConfig, ListConfig)) else value)
        return out
    if isinstance(cfg, ListConfig):
        return OmegaConf.to_container(cfg, resolve=True)
    return cfg


GROUPS = ("system", "method", "train", "data", "kkl", "lipschitz", "input", "test_input")


def _group(c: dict[str, Any], key: str) -> dict[str, Any]:
    node = c.get(key)
    if node is None:
        return {}
    if not isinstance(node, dict):
        raise ConfigError(f"{key}: must be a config group (a mapping), got {node!r}")
    return dict(node)


def build_system(node: dict[str, Any]) -> tuple[System, str]:
    """The system record: the class ``_target_`` names, its ``params`` checked against its
    model-parameter fields."""
    target = node.pop("_target_", None)
    cls = load_target(target, "system")
    if not (isinstance(cls, type) and issubclass(cls, System)):
        raise ConfigError(f"system._target_: {target!r} is not a System subclass (systems/base.py)")
    params = node.pop("params", None) or {}
    if not isinstance(params, dict):
        raise ConfigError(f"system.params: must be a mapping of model parameters, got {params!r}")
    hints = type_hints(cls)
    options = {}
    for k in list(node):
        if k in cls.options:
            options[k] = check_value(f"system.{k}", node.pop(k), hints[k])
    if node:
        raise ConfigError(f"system.{next(iter(node))}: unknown key; system allows "
                          f"{', '.join(('_target_', *cls.options, 'params'))}")
    allowed = cls.param_names()
    checked = {}
    for k, v in params.items():
        if k not in allowed:
            raise ConfigError(f"system.params.{k}: not a parameter of {cls.name}; "
                              f"allowed: {', '.join(allowed) or 'none'}")
        checked[k] = check_value(f"system.params.{k}", v, float)
    return cls(**checked, **options), str(target)


def build_input(node: dict[str, Any], key: str, system: System) -> tuple[InputConfig, str]:
    """An input family's record (``input`` or ``test_input``), checked against the system's
    inputs: a system without inputs takes only ``zero``."""
    target = node.pop("_target_", None)
    cls = load_target(target, key)
    if not (isinstance(cls, type) and issubclass(cls, InputConfig)):
        raise ConfigError(f"{key}._target_: {target!r} is not an InputConfig subclass (bench/data/inputs.py)")
    record = build(cls, key, node, owner=cls.name or target)
    if system.n_u == 0 and not isinstance(record, ZeroInput):
        raise ConfigError(f"{key}: {system.name} has no input; only {key}=zero (systems with inputs: "
                          "their class's inputs, e.g. system=vanderpol)")
    if system.recorded and not isinstance(record, ZeroInput):
        raise ConfigError(f"{key}: {system.name}'s recordings have no input ({', '.join(system.inputs)} = 0); "
                          f"only {key}=zero (a simulated twin driven by its input: e.g. system=qube_model)")
    return record, str(target)


def build_method(node: dict[str, Any], system: System) -> tuple[MethodConfig, str]:
    target = node.pop("_target_", None)
    cls = load_target(target, "method")
    if not (isinstance(cls, type) and issubclass(cls, MethodConfig)):
        raise ConfigError(f"method._target_: {target!r} is not a MethodConfig subclass (methods/base.py)")
    # The system's own defaults of this method's keys (e.g. wider networks for the recorded
    # pendulum); a key the run sets wins.
    node = {**system.method_defaults.get(cls.name, {}), **node}
    method = build(cls, "method", node, owner=cls.name or target)
    method.check_system(system, "method")
    return method, str(target)


def resolve(cfg: DictConfig | dict[str, Any]) -> RunSpec:
    """Check every key of the composed config and return the run's :class:`RunSpec`."""
    try:
        c = plain(cfg) if not isinstance(cfg, dict) else dict(cfg)
    except OmegaConfBaseException as exc:  # e.g. ~gamma: a key that others read is gone
        raise ConfigError(hydra_error_line(exc)) from None
    groups = {k: _group(c, k) for k in GROUPS}
    top = {k: v for k, v in c.items() if k not in GROUPS}
    run = build(RunConfig, "", top)
    system, system_target = build_system(groups["system"])
    method, method_target = build_method(groups["method"], system)
    method = method.for_run(system, run.noise if run.test_noise is None else run.test_noise, run.noise)
    train = build(TrainConfig, "train", groups["train"])
    data = build(DataConfig, "data", groups["data"]).for_system(system)
    kkl_config = build(KKLConfig, "kkl", groups["kkl"])
    try:
        kkl = kkl_config.filter_for(system, data.dt)
    except (RuntimeError, OverflowError, FloatingPointError, np.linalg.LinAlgError) as exc:
        bessel = kkl_config.bessel_order is not None
        keys = "kkl.bessel_order, kkl.bessel_cutoff" if bessel else "kkl.A, kkl.B"
        hint = ("; scipy's Bessel poles are found up to about order 80, at a cut-off far from overflow" if bessel
                else "; give finite entries of moderate size")
        raise ConfigError(f"{keys}: no filter can be computed from these values ({type(exc).__name__}: "
                          f"{' '.join(str(exc).split())[:120]}){hint}") from None
    if kkl.mode == "hyper" and method.name != "mlp":
        raise ConfigError(f"kkl.input_mode: hyper is HyperKKL's decoder, an mlp with input-dependent weights; "
                          f"use method=mlp (got method={method.name})")
    modes = getattr(type(method), "input_modes", None)  # a method that builds its own filter from kkl.*
    if modes is not None and kkl.mode not in modes:
        raise ConfigError(f"kkl.input_mode: method={method.name} learns a filter of mode {' or '.join(modes)}; "
                          f"got {kkl.mode}")
    if data.labels is not None and method.learns_from_trajectories:
        raise ConfigError(f"data.labels: method={method.name} learns from every state of the training trajectories "
                          "(a model identified from them); a label budget applies to the observers learned from "
                          "samples (or leave data.labels null)")
    if kkl.mode == "affine" and data.labels is not None:
        raise ConfigError("data.labels: kkl.input_mode=affine fits its input gain to the training states; a label "
                          "budget applies to the static, filter and hyper modes (or leave data.labels null)")
    lipschitz = build(LipschitzConfig, "lipschitz", groups["lipschitz"])
    same = not groups["test_input"]  # test_input=same: the training's family and keys
    if groups["test_input"] and "_target_" not in groups["test_input"]:
        key = next(iter(groups["test_input"]))
        raise ConfigError(f"test_input.{key}: test_input=same tests on the training's input, keys and all; choose "
                          f"a family to set its keys (test_input=sinusoid test_input.{key}=...)")
    inputs = {key: build_input(groups[key], key, system) if groups[key] else (ZeroInput(), "bench.data.inputs.ZeroInput")
              for key in ("input", "test_input")}
    if same:
        inputs["test_input"] = inputs["input"]

    cores = os.cpu_count() or 1
    if run.threads > MAX_THREADS_PER_CORE * cores:
        raise ConfigError(f"threads: at most {MAX_THREADS_PER_CORE} per core ({MAX_THREADS_PER_CORE * cores} "
                          f"on {cores} cores), got {run.threads}")
    if not str(run.results_dir).strip():
        raise ConfigError("results_dir: must name a folder (e.g. outputs), got ''")
    results_dir = Path(run.results_dir)
    try:
        ensure_writable_folder(results_dir)
    except OSError as exc:
        raise ConfigError(f"results_dir: must be a writable directory, got {str(results_dir)!r} "
                          f"({exc.strerror})") from None
    try:
        check_writable(results_dir)
    except TableNotWritable as exc:
        raise ConfigError(f"results_dir: {exc}") from None
    return RunSpec(run=run, system=system, method=method, train=train, data=data, kkl=kkl,
                   system_target=system_target, method_target=method_target, lipschitz=lipschitz,
                   input=inputs["input"][0], test_input=inputs["test_input"][0],
                   input_target=inputs["input"][1], test_input_target=inputs["test_input"][1])


def _known_keys() -> dict[str, list[str]]:
    """The keys of each level a command line may set: top level, and each group's record's
    (a method's and a system's keys depend on which: their own records say them)."""
    from dataclasses import fields

    records = {"": RunConfig, "train": TrainConfig, "data": DataConfig, "kkl": KKLConfig,
               "lipschitz": LipschitzConfig}
    known = {level: [f.name for f in fields(cls) if f.init] for level, cls in records.items()}
    known[""] += list(GROUPS)
    return known


def unknown_key(key: str) -> str:
    """One line for an unknown key: close matches at its level (and the nested keys of that
    name: ``hidden`` -> ``method.hidden``), and the keys allowed there."""
    known = _known_keys()
    level, _, leaf = key.rpartition(".")
    if level not in known:
        return f"{key}: unknown key"
    allowed = known[level]
    hint = did_you_mean(leaf, allowed, level)
    nested = [f"{lv}.{leaf}" for lv, names in known.items() if lv and leaf in names]
    if not level and leaf in ("hidden", "q", "weight", "scale_states", "scale_inputs"):  # a method's keys
        nested.append(f"method.{leaf}")
    if nested and not hint:
        hint = f" (did you mean {', '.join(nested)}?)"
    where = f"{level}.*" if level else "the top level"
    return f"{key}: unknown key{hint}; allowed at {where}: {', '.join(sorted(allowed))}"


def hydra_error_line(exc: BaseException) -> str:
    """One line from a Hydra/OmegaConf composition error, naming the key."""
    from hydra.errors import MissingConfigException

    cause = exc.__cause__ or exc
    if isinstance(exc, MissingConfigException) and exc.missing_cfg_file and exc.options is not None:
        group, _, choice = str(exc.missing_cfg_file).rpartition("/")
        return f"{group}: must be one of {', '.join(sorted(exc.options))}; got {choice!r}"
    key = getattr(cause, "full_key", None)
    first = str(cause).strip().splitlines()[0] if str(cause).strip() else type(cause).__name__
    if key:
        if isinstance(cause, ConfigAttributeError):
            return unknown_key(str(key))
        return f"{key}: {first}"
    text = " ".join(str(exc).split())
    if text.startswith("Could not override '"):
        key = text[len("Could not override '"):].split("'", 1)[0]
        return unknown_key(key)
    return text
