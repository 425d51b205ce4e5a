"""Validation of a composed run configuration at the boundary.

:func:`resolve` turns the Hydra config into a :class:`RunSpec` of plain, checked values, or
raises :class:`ConfigError` whose message is one line naming the key and what is allowed. Nothing
is simulated or written before this passes.
"""

from __future__ import annotations

import math
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, ListConfig, OmegaConf

from bench.data import DataConfig
from bench.kkl import KKLError, KKLFilter
from bench.train import TrainConfig
from systems import SYSTEMS, System, get_system

METHODS = ("mlp", "wm", "pon", "ekf", "ukf")
NEURAL_METHODS = ("mlp", "wm", "pon")


class ConfigError(ValueError):
    """A bad input, reported in one line: ``key: what is allowed, got what``."""


@dataclass(frozen=True)
class RunSpec:
    """Everything one run needs, checked."""

    system: System
    method: str
    gamma: float | None
    weight: float | None
    noise: float
    test_noise: float
    seed: int
    results_dir: Path
    data: DataConfig
    train: TrainConfig
    kkl: KKLFilter
    hidden: list[int]
    method_cfg: dict[str, Any] = field(default_factory=dict)
    force: bool = False
    alpha: float = 0.05
    cache: bool = True
    experiment: str = ""
    save_estimates: bool = False
    save_sample: bool = False

    @property
    def cache_dir(self) -> Path | None:
        """Where trajectories, fits and certificates are cached (``cache=false``: nowhere)."""
        return self.results_dir / ".cache" if self.cache else None


def _number(key: str, value: Any, *, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{key}: must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(f"{key}: must be finite, got {value!r}")
    if positive and v <= 0:
        raise ConfigError(f"{key}: must be > 0, got {value!r}")
    if nonneg and v < 0:
        raise ConfigError(f"{key}: must be >= 0, got {value!r}")
    return v


def _integer(key: str, value: Any, *, minimum: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (
        isinstance(value, float) and not value.is_integer()
    ):
        raise ConfigError(f"{key}: must be an integer, got {value!r}")
    v = int(value)
    if minimum is not None and v < minimum:
        raise ConfigError(f"{key}: must be an integer >= {minimum}, got {value!r}")
    return v


def _choice(key: str, value: Any, allowed: tuple[str, ...]) -> str:
    if value not in allowed:
        raise ConfigError(f"{key}: must be one of {', '.join(allowed)}; got {value!r}")
    return str(value)


def _matrix(key: str, value: Any) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{key}: must be a numeric matrix (nested lists), got {value!r}") from None
    return arr


def _plain(cfg: Any) -> Any:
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


def resolve(cfg: DictConfig) -> RunSpec:
    """Check every key of the composed config and return the run's :class:`RunSpec`."""
    c = _plain(cfg)
    system_cfg = c.get("system") or {}
    name = system_cfg.get("name") if isinstance(system_cfg, dict) else system_cfg
    if name not in SYSTEMS:
        raise ConfigError(f"system: must be one of {', '.join(SYSTEMS)}; got {name!r}")
    system = get_system(name)
    params = system_cfg.get("params") or {} if isinstance(system_cfg, dict) else {}
    for k, v in params.items():
        if not hasattr(system, k) or k in ("name", "n"):
            raise ConfigError(f"system.params.{k}: not a parameter of {name}")
        params[k] = _number(f"system.params.{k}", v)
    system = system.with_params(**params) if params else system

    method_cfg = c.get("method") or {}
    method = _choice("method", method_cfg.get("name"), METHODS)

    gamma = _number("gamma", c.get("gamma"), positive=True)
    noise = _number("noise", c.get("noise"), nonneg=True)
    test_noise_raw = c.get("test_noise")
    test_noise = noise if test_noise_raw is None else _number("test_noise", test_noise_raw, nonneg=True)
    seed = _integer("seed", c.get("seed"), minimum=0)
    alpha = _number("alpha", c.get("alpha", 0.05), positive=True)
    if alpha >= 1:
        raise ConfigError(f"alpha: must be in (0, 1), got {alpha!r}")

    d = c.get("data") or {}
    dflt = {"t_end": system.t_end, "burn_in": system.burn_in}
    dt = _number("data.dt", d.get("dt", 0.01), positive=True)
    t_end = _number("data.t_end", d.get("t_end") if d.get("t_end") is not None else dflt["t_end"], positive=True)
    burn_in = _number("data.burn_in", d.get("burn_in") if d.get("burn_in") is not None else dflt["burn_in"], nonneg=True)
    if burn_in >= t_end:
        raise ConfigError(f"data.burn_in: must be below data.t_end = {t_end}, got {burn_in}")
    m = _integer("data.m", d.get("m", 2000), minimum=2)
    n_grid = int(round((t_end - burn_in) / dt)) + 1
    if m > n_grid:
        raise ConfigError(f"data.m: at most {n_grid} grid points lie in [burn_in, t_end], got {m}")
    val_fraction = _number("data.val_fraction", d.get("val_fraction", 0.2))
    n_val = int(round(val_fraction * m))
    if not (0 < val_fraction < 1) or n_val < 1 or m - n_val < 1:
        raise ConfigError(
            f"data.val_fraction: must leave both splits non-empty (0 < f < 1 with data.m = {m}), "
            f"got {val_fraction}"
        )
    n_test = _integer("data.n_test", d.get("n_test", 5), minimum=1)
    t_test = _number("data.t_test", d.get("t_test", 120.0), positive=True)
    if t_test <= burn_in:
        raise ConfigError(f"data.t_test: must exceed data.burn_in = {burn_in}, got {t_test}")
    data = DataConfig(t_end=t_end, dt=dt, m=m, burn_in=burn_in, val_fraction=val_fraction,
                      n_test=n_test, t_test=t_test)

    k = c.get("kkl") or {}
    A = _matrix("kkl.A", k.get("A") if k.get("A") is not None else system.kkl_A)
    B = _matrix("kkl.B", k.get("B") if k.get("B") is not None else system.kkl_B)
    try:
        kkl = KKLFilter.from_config(A, B, dt)
    except KKLError as exc:
        raise ConfigError(str(exc)) from None
    if kkl.n_z < 2 * system.n + 1:
        warnings.warn(
            f"kkl.A: n_z = {kkl.n_z} is below 2n + 1 = {2 * system.n + 1} for real (A, B) "
            "(Brivadis et al. 2023); the KKL map may not be injective",
            stacklevel=2,
        )

    t = c.get("train") or {}
    train = TrainConfig(
        optimizer=_choice("train.optimizer", t.get("optimizer", "adam"), ("sgd", "adam")),
        lr=_number("train.lr", t.get("lr", 1e-2), positive=True),
        epochs=_integer("train.epochs", t.get("epochs", 300), minimum=1),
        batch_size=_integer("train.batch_size", t.get("batch_size", 64), minimum=1),
        schedule=_choice("train.schedule", t.get("schedule", "cosine"), ("none", "cosine")),
        lr_final=_number("train.lr_final", t.get("lr_final", 0.01), positive=True),
    )

    hidden: list[int] = []
    weight = None
    if method in NEURAL_METHODS:
        raw = method_cfg.get("hidden")
        if not isinstance(raw, list) or not raw:
            raise ConfigError(f"method.hidden: must be a non-empty list of widths, got {raw!r}")
        hidden = [_integer(f"method.hidden[{i}]", h, minimum=1) for i, h in enumerate(raw)]
    if method == "pon":
        weight = _number("method.weight", method_cfg.get("weight"), nonneg=True)
    if method in ("ekf", "ukf"):
        _number("method.q", method_cfg.get("q"), nonneg=True)
        _number("method.p0", method_cfg.get("p0"), positive=True)
        _number("method.r_floor", method_cfg.get("r_floor"), positive=True)
        _integer("method.n_sub", method_cfg.get("n_sub"), minimum=1)
        if method == "ukf":
            a = _number("method.alpha", method_cfg.get("alpha"), positive=True)
            if a > 1:
                raise ConfigError(f"method.alpha: must be in (0, 1], got {a}")
        model = method_cfg.get("model") or {}
        if not isinstance(model, dict):
            raise ConfigError(f"method.model: must be a mapping of model parameters, got {model!r}")
        for k, v in model.items():
            if not hasattr(system, k) or not isinstance(getattr(system, k), float) or k in (
                    "t_end", "burn_in"):
                raise ConfigError(f"method.model.{k}: not a model parameter of {name}")
            _number(f"method.model.{k}", v)

    results_dir = Path(str(c.get("results_dir", "outputs")))
    try:
        results_dir.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=results_dir, prefix=".write-probe-"):
            pass  # a unique name: parallel jobs must not remove each other's probe
    except OSError as exc:
        raise ConfigError(f"results_dir: must be a writable directory, got {str(results_dir)!r} "
                          f"({exc.strerror})") from None

    force = c.get("force", False)
    if not isinstance(force, bool):
        raise ConfigError(f"force: must be true or false, got {force!r}")
    cache = c.get("cache", True)
    if not isinstance(cache, bool):
        raise ConfigError(f"cache: must be true or false, got {cache!r}")
    return RunSpec(
        system=system, method=method, gamma=gamma if method == "wm" else None, weight=weight,
        noise=noise, test_noise=test_noise, seed=seed, results_dir=results_dir, data=data,
        train=train, kkl=kkl, hidden=hidden, method_cfg=method_cfg, force=force, alpha=alpha, cache=cache,
        experiment=str(c.get('experiment') or ''), save_estimates=bool(c.get('save_estimates')),
        save_sample=bool(c.get('save_sample')),
    )
