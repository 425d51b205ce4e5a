"""The keys that keep comparisons fair: the filters' told noise, the scoring window, the Bessel
filter of the peer protocol, wm's initialization variant and standardized inputs."""

from __future__ import annotations

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from scipy.signal import bessel

from bench.config.registry import CONF_DIR
from bench.config.spec import ConfigError, resolve
from bench.data.datasets import DataConfig
from bench.data.kkl import bessel_pair
from bench.pipeline.data import dataset_for
from bench.store.results import load
from methods.kalman_base import tuned_q


def spec_of(*overrides: str):  # noqa: ANN201
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return resolve(compose(config_name="config", overrides=list(overrides)))


@pytest.mark.parametrize("noise_from", ["test", "train"])
def test_a_filter_is_told_the_noise_it_names(noise_from) -> None:
    spec = spec_of("method=ekf", "noise=0.3", "test_noise=3", f"method.noise_from={noise_from}")
    observer = spec.build_observer()
    told = 3.0 if noise_from == "test" else 0.3
    assert observer.R == pytest.approx(max(told ** 2, spec.method.r_floor))
    assert spec.method.q == tuned_q("lorenz", "ekf", told)


def test_the_scoring_window_is_its_own_key() -> None:
    cfg = DataConfig(score_from=1.0, score_for=2.0).for_system(spec_of().system)
    assert cfg.scored() == (100, 301) and cfg.burn_in == 20.0  # the training burn-in stays the system's
    assert DataConfig().for_system(spec_of().system).scored() == (2000, None)
    with pytest.raises(ConfigError, match="data.score_from: must be shorter than the test trajectories"):
        spec_of("data.score_from=500")
    with pytest.raises(ConfigError, match="data.score_for: the window ends after"):
        spec_of("data.score_from=100", "data.score_for=100")


def test_a_run_scores_only_its_window(run_cli, tmp_path) -> None:
    from tests.conftest import FAST

    assert run_cli(*FAST, "method=mlp", "data.score_from=30", "data.score_for=10", f"results_dir={tmp_path}") == 0
    row = load(tmp_path).iloc[0]
    spec = spec_of(*FAST, "method=mlp", "data.score_from=30", "data.score_for=10", f"results_dir={tmp_path}")
    data = dataset_for(spec)
    assert (data.k_burn, data.k_end) == (3000, 4001) and row.status == "ok"


def test_the_bessel_pair_has_the_bessel_poles() -> None:
    A, B = bessel_pair(5, 2 * np.pi * 3)
    poles = bessel(5, 2 * np.pi * 3, analog=True, output="zpk")[1]
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A)), np.sort_complex(poles), rtol=1e-12)
    ctrb = np.column_stack([np.linalg.matrix_power(A, k) @ B for k in range(5)])
    assert np.linalg.matrix_rank(ctrb) == 5
    spec = spec_of("system=qube", "kkl.bessel_order=5", "kkl.bessel_cutoff=12.566370614359172")
    assert spec.kkl.n_z == 5
    with pytest.raises(ConfigError, match="kkl.bessel_order: sets A and B itself"):
        spec_of("kkl.bessel_order=3", "kkl.A=[[-1]]", "kkl.B=[1]")


def test_the_peer_protocol_composes_as_described() -> None:
    spec = spec_of("+experiment=qube_peer", "kkl.bessel_cutoff=6.283185307179586")
    assert spec.kkl.n_z == 5 and spec.method.hidden == [50] * 5 and spec.data.train_on == "model"
    assert spec.data.test_files == [4] and 4 not in spec.data.train_files
    assert spec.data.scored()[0] == 0 and spec.data.burn_in == 1.0


def test_unit_gain_keeps_the_initial_map_small_at_large_gamma() -> None:
    import torch

    from bench.training.relu_net import numpy_forward

    outputs = {}
    for init in ("glorot", "unit_gain"):
        spec = spec_of("method=wm", "gamma=1000", f"method.init={init}")
        observer = spec.build_observer()
        stack = type(observer).build_stack([observer])
        observer.init_member(stack, 0, observer.init_generator(), torch.zeros(3, dtype=torch.float64))
        with torch.no_grad():
            weights = [(W[0].numpy(), b[0].numpy()) for W, b in stack.explicit()]
        z = np.random.default_rng(0).standard_normal((200, 4)) * 0.3
        outputs[init] = np.abs(numpy_forward(z, weights)).max()
    assert outputs["glorot"] > 100 * outputs["unit_gain"] and outputs["unit_gain"] < 10


def test_standardized_inputs_make_the_fit_blind_to_an_offset_of_z() -> None:
    """With method.scale_inputs the network sees (z - mean) / std: moving every z by +100 (an
    output near a large constant, e.g. an angle near pi) trains the same network, and the saved
    first layer takes the offset back; without it, the fit changes."""
    from dataclasses import replace

    from bench.training.relu_net import numpy_forward
    from methods.base import fit_together

    estimates = {}
    for scaled in (True, False):
        for offset in (0.0, 100.0):
            spec = spec_of("method=mlp", f"method.scale_inputs={str(scaled).lower()}", "train.epochs=2", "data.m=400")
            data = dataset_for(spec)
            data = replace(data, z_train=data.z_train + offset, z_val=data.z_val + offset)
            observer = spec.build_observer()
            fit_together([observer], [data], progress=False)
            estimates[scaled, offset] = numpy_forward(data.z_val, observer.weights)
    np.testing.assert_allclose(estimates[True, 100.0], estimates[True, 0.0], rtol=1e-6, atol=1e-6)
    assert np.abs(estimates[False, 100.0] - estimates[False, 0.0]).max() > 1e-2
