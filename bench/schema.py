"""Structured-config schemas (Hydra ConfigStore): keys and types are checked when the config is
composed, before anything runs; value ranges are checked by :mod:`bench.config`.

Each YAML option of a group names its schema in its defaults list (``- /schema/method/wm``)."""

from __future__ import annotations

from dataclasses import dataclass, field, fields, make_dataclass
from typing import Any, get_type_hints

from hydra.core.config_store import ConfigStore

from bench.train import TrainConfig


@dataclass
class SystemSchema:
    name: str = "lorenz"
    params: dict[str, float] = field(default_factory=dict)


@dataclass
class NeuralMethodSchema:
    name: str = "wm"
    hidden: list[int] = field(default_factory=lambda: [8, 8])


@dataclass
class PONSchema(NeuralMethodSchema):
    name: str = "pon"
    weight: float = 1e-3


@dataclass
class KalmanSchema:
    name: str = "ekf"
    q: float = 1e-3
    p0: float = 1.0
    r_floor: float = 1e-6
    n_sub: int = 1
    model: dict[str, float] = field(default_factory=dict)


@dataclass
class UKFSchema(KalmanSchema):
    name: str = "ukf"
    q: float = 1e-4
    alpha: float = 0.5


def _mutable_schema(record: type, name: str) -> type:
    """A schema with the fields, types and defaults of a run-time record (OmegaConf would treat
    the frozen record itself as read-only, so that no override could change it)."""
    hints = get_type_hints(record)
    return make_dataclass(name, [(f.name, hints[f.name], field(default=f.default)) for f in fields(record)])


TrainSchema = _mutable_schema(TrainConfig, "TrainSchema")


@dataclass
class DataSchema:
    t_end: float | None = None
    dt: float = 0.01
    m: int = 2000
    burn_in: float | None = None
    val_fraction: float = 0.2
    n_test: int = 5
    t_test: float = 120.0


@dataclass
class KKLSchema:
    A: Any | None = None
    B: Any | None = None


@dataclass
class ConfigSchema:
    system: Any = None
    method: Any = None
    train: Any = None
    gamma: float = 10.0
    noise: float = 0.0
    test_noise: float | None = None
    seed: int = 0
    results_dir: str = "outputs"
    experiment: str = ""
    save_estimates: bool = False
    save_sample: bool = False
    force: bool = False
    cache: bool = True
    alpha: float = 0.05
    threads: int = 1
    data: DataSchema = field(default_factory=DataSchema)
    kkl: KKLSchema = field(default_factory=KKLSchema)


def register() -> None:
    cs = ConfigStore.instance()
    cs.store(name="config_schema", node=ConfigSchema)
    cs.store(group="schema/system", name="system", node=SystemSchema)
    for name, node in [("mlp", NeuralMethodSchema), ("wm", NeuralMethodSchema), ("pon", PONSchema),
                       ("ekf", KalmanSchema), ("ukf", UKFSchema)]:
        cs.store(group="schema/method", name=name, node=node)
    cs.store(group="schema/train", name="train", node=TrainSchema)


register()
