"""The ``train.*`` config keys, apart from the training code (:mod:`bench.training.train`): a run's config
imports only this record, so that a sweep's configs are checked, and its simulations started,
before torch is imported."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from bench.records import Record, at_least, positive, setting


@dataclass(frozen=True)
class TrainConfig(Record):
    """The ``train.*`` keys (the defaults are the suite's ``train=adam``; ``train=paper`` is the
    paper's SGD). ``schedule`` is ``none`` or ``cosine`` (annealed from lr to lr * lr_final)."""

    optimizer: Literal["sgd", "adam"] = setting("adam", doc="torch's SGD or Adam (fused CPU kernels)")
    lr: float = positive(1e-2, "learning rate")
    epochs: int = at_least(1, 300, "passes over the training samples (the paper's 300)")
    batch_size: int = at_least(1, 64, "samples per step (the paper gives none)")
    schedule: Literal["none", "cosine"] = setting("cosine", doc="cosine: annealed from lr to lr * lr_final")
    lr_final: float = positive(0.01, "the cosine schedule's final factor")
    backprop: Literal["manual", "autograd"] = setting(
        "manual", doc="manual: the backward pass written out (fast); autograd: torch's, the reference")
    compile: Literal["off", "on"] = setting(
        "off", doc="on: the written-out step compiled by torch.compile (pays over long trainings; "
        "seconds to compile per shape)")
