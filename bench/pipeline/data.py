"""A run's data, from its spec: the data set and the model-based filters' validation trajectory,
their trajectories cached in the run's cache directory (none when the run's ``cache`` is off)."""

from __future__ import annotations

import numpy as np

import bench.data.simulate as simulate_module
from bench.config.spec import RunSpec
from bench.data.datasets import Dataset, Inputs, make_dataset
from bench.data.datasets import validation_trajectory as _validation_trajectory


def dataset_for(spec: RunSpec) -> Dataset:
    """The data set of one run (:func:`bench.data.datasets.make_dataset`)."""
    simulate_module.CACHE_DIR = spec.cache_dir
    return make_dataset(spec.system, spec.kkl, spec.data, spec.noise, spec.test_noise, spec.seed, inputs_of(spec))


def inputs_of(spec: RunSpec) -> Inputs:
    """The run's input families (training, test)."""
    return Inputs(spec.input, spec.test_input)


def validation_trajectory(spec: RunSpec) -> tuple[np.ndarray, np.ndarray, int, np.ndarray, np.ndarray | None]:
    """The validation trajectory of a run of a model-based filter
    (:func:`bench.data.datasets.validation_trajectory`)."""
    simulate_module.CACHE_DIR = spec.cache_dir
    return _validation_trajectory(spec.system, spec.data, spec.noise, spec.seed, inputs_of(spec))
