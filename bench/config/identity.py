"""A run's identity (:func:`run_id`) and a training's (:func:`training_id`): the resolved config
less its bookkeeping keys, the hash of the sources that produce the result
(:func:`bench.store.identity.source_hash`) and the numeric libraries' versions."""

from __future__ import annotations

from typing import Any

from bench.config.spec import BOOKKEEPING, RunSpec
from bench.store.identity import (
    FIT_MODULES,
    RUN_MODULES,
    class_modules,
    library_versions,
    source_hash,
    stable_hash,
)


def config_identity(spec: RunSpec) -> dict[str, Any]:
    """The resolved config of a run that defines its result: every key but the bookkeeping ones
    (paths, threads, caching, ...), the top-level ``gamma`` (a method that uses it has it in its
    own record) and, for a method that does not train, ``train``."""
    ident = {k: v for k, v in spec.resolved().items() if k not in (*BOOKKEEPING, "gamma")}
    if not ident.get("tag"):  # no tag: the identity of a run before the key existed
        ident.pop("tag", None)
    if not spec.trains:
        ident["train"] = None
    if spec.system.recorded:  # the data are part of what defines the result
        ident["recordings"] = spec.system.recordings_digest()
    return ident


# Stages that some runs never execute: a method that trains no network (the model-based filters)
# neither trains nor certifies; only kkl.input_mode=affine learns an input gain.
NOT_TRAINED = ("bench.training", "bench.certificates")
NOT_AFFINE = ("bench.data.input_gain",)


def unexecuted(spec: RunSpec) -> tuple[str, ...]:
    """The stages (modules and packages) a run never executes: left out of its identity."""
    return (*(() if spec.trains else NOT_TRAINED), *(() if spec.kkl.mode == "affine" else NOT_AFFINE))


def _sources(spec: RunSpec, stages: tuple[str, ...]) -> str:
    return source_hash([*class_modules(type(spec.system)), *class_modules(type(spec.method)),
                        *spec.observer_modules(), *stages], skip=unexecuted(spec))


def run_source(spec: RunSpec) -> str:
    """The hash of the sources that produce a run's row."""
    return _sources(spec, RUN_MODULES)


def fit_source(spec: RunSpec) -> str:
    """The hash of the sources that produce a run's trained network."""
    return _sources(spec, FIT_MODULES)


def run_id(spec: RunSpec) -> str:
    """12 hex digits: the resolved config and the source of the code that produces the run."""
    return stable_hash({"config": config_identity(spec), "code": run_source(spec),
                  "libraries": library_versions()}, 12)


def training_id(spec: RunSpec) -> str:
    """What defines a training: the run's identity without its test environment and its
    certificate settings (``lipschitz.*``), with the sources of the system, the data pipeline and
    the method."""
    ident = config_identity(spec)
    for key in ("test_noise", "test_input", "experiment", "alpha", "lipschitz"):
        ident.pop(key)
    ident.pop("tag", None)  # a label: the same training
    ident["data"] = {k: v for k, v in ident["data"].items() if k not in ("n_test", "t_test", "test_files")}
    return stable_hash({"config": ident, "code": fit_source(spec), "libraries": library_versions()}, 20)


