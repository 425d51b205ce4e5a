"""The structured-config schema Hydra composes into (ConfigStore ``config_schema``), derived from
the records, so that a default is written once, in its record.

The top-level keys and the fixed groups (``train``, ``data``, ``kkl``) get their keys and
defaults from :class:`bench.config.spec.RunConfig`, :class:`bench.training.train.TrainConfig`,
:class:`bench.data.datasets.DataConfig` and :class:`bench.data.kkl.KKLConfig`. The ``system`` and ``method``
nodes are open mappings (not in struct mode): their keys are their record's, which Hydra does
not know before the YAML names it, so ``bench.config.spec.resolve`` checks them (an unknown key is
refused there, with or without ``+``). Every node is typed ``Any`` here: types and ranges are
checked by the records, with one-line messages. The ``input`` and ``test_input`` nodes are open
likewise (an input family names its record by ``_target_``).
"""

from __future__ import annotations

from dataclasses import field, make_dataclass

from hydra.core.config_store import ConfigStore
from omegaconf import OmegaConf

from bench.certificates.config import LipschitzConfig
from bench.config.spec import RunConfig
from bench.data.datasets import DataConfig
from bench.data.kkl import KKLConfig
from bench.records import schema_of
from bench.training.config import TrainConfig


def config_schema():  # noqa: ANN201 - an OmegaConf DictConfig
    top = schema_of(RunConfig, "RunSchema")
    fixed = {"train": schema_of(TrainConfig, "TrainSchema"), "data": schema_of(DataConfig, "DataSchema"),
             "kkl": schema_of(KKLConfig, "KKLSchema"), "lipschitz": schema_of(LipschitzConfig, "LipschitzSchema")}
    root = make_dataclass("ConfigSchema", [
        *[(name, cls, field(default_factory=cls)) for name, cls in fixed.items()],
        ("system", dict, field(default_factory=dict)),
        ("method", dict, field(default_factory=dict)),
        ("input", dict, field(default_factory=dict)),
        ("test_input", dict, field(default_factory=dict)),
    ], bases=(top,))
    node = OmegaConf.structured(root)
    for group in ("system", "method", "input", "test_input"):
        OmegaConf.set_struct(node[group], False)
    return node


def register() -> None:
    ConfigStore.instance().store(name="config_schema", node=config_schema())


register()
