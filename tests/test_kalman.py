"""The batched numpy EKF and UKF equal filterpy's filters (the reference) on the same inputs."""

from __future__ import annotations

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from bench.config import resolve
from bench.data import dataset_for
from bench.registry import CONF_DIR


@pytest.mark.parametrize("system", ["lorenz", "vanderpol", "rossler"])
@pytest.mark.parametrize("method", ["ekf", "ukf"])
def test_batched_filters_equal_filterpy(tmp_path, system: str, method: str) -> None:
    overrides = [f"system={system}", f"method={method}", "noise=0.5", "data.t_end=40", "data.m=200",
                 "data.burn_in=10", "data.n_test=3", "data.t_test=20", f"results_dir={tmp_path}"]
    if method == "ekf":
        overrides.append("method.n_sub=2")
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        spec = resolve(compose(config_name="config", overrides=overrides))
    data = dataset_for(spec)
    observer = spec.build_observer()
    observer.fit(data)
    batched = observer.estimate(data.t_test, data.y_test)
    reference = observer.estimate_filterpy(data.t_test, data.y_test)
    assert batched.shape == reference.shape == data.x_test.shape
    np.testing.assert_allclose(batched, reference, rtol=1e-10, atol=1e-10)
