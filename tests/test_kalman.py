"""The batched numpy EKF and UKF equal filterpy's filters (the reference) on the same inputs."""

from __future__ import annotations

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from bench.config.registry import CONF_DIR
from bench.config.spec import resolve
from bench.pipeline.data import dataset_for


@pytest.mark.slow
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


@pytest.mark.slow
@pytest.mark.parametrize("method", ["ekf", "ukf"])
def test_filters_in_lockstep_equal_each_run_alone(tmp_path, method: str) -> None:
    """estimate_together: the filters of runs with other seeds (x0, P0), test noises (R) and q,
    advanced as one batch, give each run's own estimate and covariance trace; the run's next
    estimate of the same inputs is then served from the lockstep."""
    from methods.kalman_base import _AHEAD, estimate_together, forget_ahead

    base = [f"method={method}", "data.t_end=40", "data.m=200", "data.burn_in=10", "data.n_test=2",
            "data.t_test=20", f"results_dir={tmp_path}"]
    runs = []
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        for seed, sigma, q in ((0, 0.5, 1e-4), (1, 3.0, 1e-2), (2, 0.1, 0.0)):
            spec = resolve(compose(config_name="config", overrides=[*base, f"seed={seed}",
                                                                     f"test_noise={sigma}", f"method.q={q}"]))
            data = dataset_for(spec)
            obs = spec.build_observer()
            obs.fit(data)
            runs.append((obs, data))
    alone = []
    for obs, data in runs:
        alone.append((obs.estimate(data.t_test, data.y_test), obs.max_trace))
    together = estimate_together([(obs, data.t_test, data.y_test) for obs, data in runs])
    for (x_alone, _), x in zip(alone, together, strict=True):
        np.testing.assert_allclose(x, x_alone, rtol=1e-12, atol=1e-12)
    assert len(_AHEAD) == 3
    for (obs, data), (x_alone, trace) in zip(runs, alone, strict=True):
        served = obs.estimate(data.t_test, data.y_test)
        np.testing.assert_allclose(served, x_alone, rtol=1e-12, atol=1e-12)
        assert obs.max_trace == pytest.approx(trace, rel=1e-12) and obs.ahead_seconds_per_step > 0
    assert not _AHEAD  # each served once
    assert runs[0][0].estimate(runs[0][1].t_test, runs[0][1].y_test) is not None and runs[0][0].ahead_seconds_per_step is None
    forget_ahead()


@pytest.mark.parametrize("method", ["ekf", "ukf"])
def test_calls_of_other_lengths_and_grids_in_one_lockstep_equal_each_alone(tmp_path, method: str) -> None:
    """A run's test and validation recordings differ in length and grid: estimate_together pads
    the shorter to the longer and drops the padding; each call's estimate and covariance trace
    are those it gets alone (a trace that blows up past a short call's end does not count)."""
    from methods.kalman_base import _AHEAD, estimate_together, forget_ahead

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        spec = resolve(compose(config_name="config", overrides=[
            f"method={method}", "system=vanderpol", "data.t_end=20", "data.m=100", "data.burn_in=5",
            "data.n_test=2", "data.t_test=6", f"results_dir={tmp_path}"]))
    data = dataset_for(spec)
    obs = spec.build_observer()
    obs.fit(data)
    T = data.y_test.shape[1]
    t_stamps = np.cumsum(np.full((2, T // 2), spec.data.dt * 1.5), axis=1) - spec.data.dt * 1.5  # off the grid
    calls = [(data.t_test, data.y_test), (data.t_test[: T // 3], data.y_test[:1, : T // 3]),
             (t_stamps, data.y_test[:, : T // 2])]
    alone = []
    for t, y in calls:
        alone.append((obs.estimate(t, y), obs.max_trace))
    together = estimate_together([(obs, t, y) for t, y in calls])
    for (x_alone, _), x in zip(alone, together, strict=True):
        assert x.shape == x_alone.shape
        np.testing.assert_allclose(x, x_alone, rtol=1e-12, atol=1e-12)
    for (t, y), (_, trace) in zip(calls, alone, strict=True):
        obs.estimate(t, y)
        assert obs.max_trace == pytest.approx(trace, rel=1e-12)
    assert not _AHEAD
    forget_ahead()
    obs.lengths = np.array([3, 1])  # the padding's traces (the steps past each filter's end) count as 0
    obs.set_traces(np.array([[1.0, 2.0], [5.0, 9.0], [4.0, np.inf], [7.0, 1.0]]))
    assert obs.trace_max.tolist() == [5.0, 2.0] and obs.max_trace == 5.0


def test_the_tuned_q_is_the_nearest_tabulated_sigmas(tmp_path, monkeypatch) -> None:
    import methods.kalman_base as kb

    table = tmp_path / "kalman.yaml"
    table.write_text("q:\n  lorenz:\n    ekf: {0.1: 1.0e-05, 1.0: 0.001, 10.0: 0.1}\n")
    monkeypatch.setattr(kb, "TUNING_FILE", table)
    assert kb.tuned_q("lorenz", "ekf", 1.0) == 1e-3
    assert kb.tuned_q("lorenz", "ekf", 0.25) == 1e-5  # nearer 0.1 than 1 in log sigma
    assert kb.tuned_q("lorenz", "ekf", 5.0) == 0.1
    assert kb.tuned_q("lorenz", "ekf", 0.0) == 1e-5  # sigma = 0: the smallest tabulated
    assert kb.tuned_q("lorenz", "ukf", 1.0) is None and kb.tuned_q("rossler", "ekf", 1.0) is None
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        spec = resolve(compose(config_name="config", overrides=["method=ekf", "noise=5", f"results_dir={tmp_path}"]))
        assert spec.method.q == 0.1  # the run's row and identity carry the number, not null
        spec = resolve(compose(config_name="config", overrides=["method=ukf", f"results_dir={tmp_path}"]))
        assert spec.method.q == 1e-4  # not in the table: the method's fallback
        spec = resolve(compose(config_name="config", overrides=["method=ekf", "method.q=0.5",
                                                                 f"results_dir={tmp_path}"]))
        assert spec.method.q == 0.5  # a q the run sets wins


def test_a_diverged_filter_says_so(tmp_path) -> None:
    """An estimate far outside the training spread is flagged, by the rule every observer shares;
    a tracking filter is not; an exploding covariance is a note, not a flag."""
    from bench.pipeline.metrics import divergence

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        spec = resolve(compose(config_name="config", overrides=[
            "method=ekf", "noise=1", "data.t_end=60", "data.n_test=1", "data.t_test=30", f"results_dir={tmp_path}"]))
    data = dataset_for(spec)
    obs = spec.build_observer()
    obs.fit(data)
    x_hat = obs.estimate(data.t_test, data.y_test)
    assert divergence(x_hat, data) == "" and obs.health_note() == ""
    far = x_hat.copy()
    far[0, -1] += 1e3
    assert "from the training mean" in divergence(far, data)
    obs.max_trace = 1e12
    assert "covariance trace" in obs.health_note() and divergence(x_hat, data) == ""


def test_a_transient_inside_the_burn_in_is_not_a_divergence(tmp_path) -> None:
    """The bioreactor under a sinusoid: the test trajectory starts far from the states the
    training visits after its burn-in, so the whole estimate leaves the ball of 20 training
    spreads; after the burn-in the filter tracks, and the row is not flagged."""
    from bench.pipeline.metrics import divergence, evaluate

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        spec = resolve(compose(config_name="config", overrides=[
            "+experiment=inputs_kalman", "system=bioreactor", "method=ekf", "input=sinusoid",
            "input.amplitude=0.5", "seed=2", "data.n_train=2", f"results_dir={tmp_path}"]))
    data = dataset_for(spec)
    obs = spec.build_observer()
    obs.fit(data)
    out = evaluate(obs, data, generalized=False)
    assert "from the training mean" in divergence(obs.estimate(data.t_test, data.y_test, data.u_test), data)
    assert out["diverged"] is False and out["test_rmse"] < 0.1 * out["trivial_rmse"]


def test_the_tuning_picks_the_lowest_mean_loss_among_q_that_never_diverged() -> None:
    import pandas as pd

    from bench.studies.tune_kalman import SEEDS, choose

    rows = []
    for q, losses, diverged in ((1e-4, (0.5, 0.7), False), (1e-3, (0.2, 0.3), False), (1e-2, (0.01, 0.01), True)):
        for seed, loss in zip(SEEDS, losses):
            rows.append({"system": "lorenz", "method": "ekf", "test_noise": 1.0, "seed": seed, "method.q": q,
                         "test_mse": loss, "status": "ok", "diverged": diverged and seed == SEEDS[0]})
    table, losses = choose(pd.DataFrame(rows))
    assert table == {"lorenz": {"ekf": {1.0: 1e-3}}} and losses["lorenz"]["ekf"][1.0] == 0.25
