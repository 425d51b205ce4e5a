"""Batched training equals training each network alone; the batched launcher writes the rows."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from bench.data import DataConfig, make_dataset
from bench.kkl import KKLFilter
from bench.registry import get_system
from bench.results import load
from bench.train import TrainConfig
from methods.base import fit_together
from methods.mlp import MLPObserver
from methods.pon import PONObserver
from methods.sn import SNObserver
from methods.wm import WMObserver
from systems.vanderpol import VanDerPol
from tests.conftest import FAST, ROOT

CFG = DataConfig(t_end=50, burn_in=10, m=300, n_test=1, t_test=20).for_system(VanDerPol())
TRAIN = TrainConfig(epochs=6, batch_size=32)


@pytest.mark.parametrize("make", [
    lambda s, k, seed, i: WMObserver(s, k, seed, [8, 8], TRAIN, gamma=[1.0, 10.0, 100.0][i]),
    lambda s, k, seed, i: MLPObserver(s, k, seed, [8, 8], TRAIN),
    lambda s, k, seed, i: PONObserver(s, k, seed, [8, 8], TRAIN, weight=[0.0, 0.01, 0.1][i]),
])
def test_batched_training_equals_training_alone(make) -> None:
    system = get_system("lorenz")
    kkl = KKLFilter.from_config(system.kkl_A, system.kkl_B, CFG.dt)
    seeds = [0, 1, 2]
    datasets = [make_dataset(system, kkl, CFG, noise, 0.0, seed) for seed, noise in zip(seeds, [0, 1, 5])]
    alone = [make(system, kkl, seed, i) for i, seed in enumerate(seeds)]
    alone_reports = [obs.fit(d) for obs, d in zip(alone, datasets)]
    stacked = [make(system, kkl, seed, i) for i, seed in enumerate(seeds)]
    stacked_reports = fit_together(stacked, datasets, progress=False)
    for a, b, ra, rb in zip(alone, stacked, alone_reports, stacked_reports):
        for (Wa, ba), (Wb, bb) in zip(a.weights, b.weights):
            np.testing.assert_allclose(Wa, Wb, rtol=1e-7, atol=1e-9)
            np.testing.assert_allclose(ba, bb, rtol=1e-7, atol=1e-9)
        assert ra.train_mse == pytest.approx(rb.train_mse, rel=1e-7)
    # Different members really are different networks.
    assert not np.allclose(stacked[0].weights[0][0], stacked[1].weights[0][0])


@pytest.mark.parametrize("make", [
    lambda s, k, seed: MLPObserver(s, k, seed, [8, 8], TRAIN),
    lambda s, k, seed: WMObserver(s, k, seed, [8, 8], TRAIN, gamma=10.0),
    lambda s, k, seed: SNObserver(s, k, seed, [8, 8], TRAIN, gamma=10.0),
])
def test_a_diverging_member_fails_alone(make) -> None:
    """A network whose loss turns non-finite fails with its epoch; its stack-mates train on and
    end exactly as they would have alone."""
    import dataclasses

    system = get_system("lorenz")
    kkl = KKLFilter.from_config(system.kkl_A, system.kkl_B, CFG.dt)
    datasets = [make_dataset(system, kkl, CFG, 0.0, 0.0, seed) for seed in (0, 1)]
    blown = dataclasses.replace(datasets[1], x_train=datasets[1].x_train * 1e200)  # the loss overflows
    reports = fit_together([make(system, kkl, 0), make(system, kkl, 1)], [datasets[0], blown], progress=False)
    assert reports[0].error is None and reports[1].error == "non-finite training loss at epoch 0"
    alone = make(system, kkl, 0).fit(datasets[0])
    assert alone.train_mse == pytest.approx(reports[0].train_mse, rel=1e-9)
    with pytest.raises(FloatingPointError, match="non-finite training loss"):
        make(system, kkl, 1).fit(blown)  # alone, the failure is the fit's


def test_batched_launcher_rows_match_single_runs(tmp_path) -> None:
    res = tmp_path / "res"
    sweep = [sys.executable, "-m", "bench.run", "-m", "hydra/launcher=batched", "gamma=1,10",
             "seed=0,1", *FAST, f"results_dir={res}", f"hydra.sweep.dir={tmp_path / 'sweep'}"]
    out = subprocess.run(sweep, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert "[prefit] training 4 networks" in out.stderr
    batched = load(res).set_index(["gamma", "seed"]).sort_index()
    single_res = tmp_path / "single"
    one = [sys.executable, "-m", "bench.run", "gamma=10", "seed=1", *FAST, f"results_dir={single_res}",
           f"hydra.run.dir={tmp_path / 'one'}"]
    assert subprocess.run(one, cwd=ROOT, capture_output=True, timeout=300).returncode == 0
    single = load(single_res).iloc[0]
    assert len(batched) == 4 and set(batched.status) == {"ok"}
    assert batched.loc[(10.0, 1)].run_id == single.run_id
    assert batched.loc[(10.0, 1)].train_mse == pytest.approx(single.train_mse, rel=1e-7)
