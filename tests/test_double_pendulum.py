"""The experimental double pendulum: its model against the recording, the pieces run as one
signal, held-out validation blocks, training on the model where the hardware goes, and
``bench.estimate`` on a recording file the training never saw."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy.integrate import odeint

from bench.commands.estimate import main as estimate_main
from bench.data.datasets import DataConfig, model_trajectories, recording_runs, validation_mask
from bench.store.results import load
from systems.checks import jacobian_error
from systems.double_pendulum import DoublePendulum
from tests.conftest import ROOT

QUICK = ["system=double_pendulum", "data.m=600", "train.epochs=3", "data.train_files=[1,2,3]",
         "data.test_files=[21]", "method.hidden=[8,8]"]


def test_the_identified_model_tracks_the_recording() -> None:
    """From a piece's first sample the model tracks both angles over 1 s (SOURCE.md: within
    0.014 rad); a model with the outer arm's mass halved does not."""
    system = DoublePendulum()
    wrong = system.with_params(m2=system.m2 / 2)
    assert jacobian_error(system) < 1e-6
    for piece in (1, 10, 21):
        t, x = system.load_recording(piece)
        k = 1001
        sim = odeint(lambda s, _: system.f(s), x[0], t[:k] - t[0], rtol=1e-10, atol=1e-10)
        err = np.abs(sim[:, :2] - x[:k, :2]).max(axis=0)
        sim_w = odeint(lambda s, _: wrong.f(s), x[0], t[:k] - t[0], rtol=1e-10, atol=1e-10)
        assert err.max() < 0.02 and np.abs(sim_w[:, :2] - x[:k, :2]).max() > 5 * err.max(), (piece, err)


def test_the_energy_decays_along_the_recording() -> None:
    system = DoublePendulum()
    energy = [system.energy(system.load_recording(i)[1]).mean() for i in system.recording_numbers()]
    assert all(b < a for a, b in zip(energy, energy[1:])) and energy[0] > 10 * energy[-1]


def test_consecutive_pieces_are_one_signal_warmed_up_on_the_one_before() -> None:
    system = DoublePendulum()
    run, = recording_runs(system, [23, 21, 22], 500)
    pieces = [system.load_recording(i) for i in (20, 21, 22, 23)]
    np.testing.assert_array_equal(run.x[:500], pieces[0][1][-500:])  # the last 0.5 s of piece 20
    np.testing.assert_array_equal(run.x[500:], np.concatenate([p[1] for p in pieces[1:]]))
    assert run.t[0] == 0 and np.allclose(np.diff(run.t), 0.001) and run.numbers == (21, 22, 23)
    assert run.units(500) == [2667, 2667, 2667]  # the burn-in is the prefix: the pieces are scored whole
    first, apart = recording_runs(system, [1, 2, 5], 500)
    assert first.numbers == (1, 2) and len(first.t) == 2 * 2667 and first.units(500) == [2167, 2667]
    assert apart.numbers == (5,) and len(apart.t) == 2667 + 500


@pytest.mark.parametrize("split", ["blocks", "trajectories"])
def test_validation_is_held_out_whole(split) -> None:
    cfg = DataConfig(val_split=split, val_fraction=0.2, val_blocks=10)
    units = [[100, 100, 100], [50]]
    mask = validation_mask(cfg, units)
    assert len(mask) == 350
    if split == "blocks":  # blocks 2 and 7 of each trajectory: contiguous, a fifth of each
        assert mask[:300].sum() == 60 and mask[300:].sum() == 10
        assert mask[60:90].all() and not mask[:60].any() and mask[210:240].all() and not mask[240:300].any()
    else:  # the last of the four units
        assert mask[300:].all() and not mask[:300].any()


def test_validation_splits_on_the_recording_are_disjoint_in_time() -> None:
    from bench.data.datasets import make_dataset
    from bench.data.kkl import KKLFilter

    system = DoublePendulum()
    kkl = KKLFilter.from_config(*system.kkl_pair(), 0.001)
    cfg = DataConfig(val_split="blocks", m=2000, train_files=[1, 2, 3, 4, 5], test_files=[21]).for_system(system)
    d = make_dataset(system, kkl, cfg, 0.0, 0.0, 0)
    rows = {tuple(r) for r in np.round(d.x_train, 12)}
    assert not rows & {tuple(r) for r in np.round(d.x_val, 12)} and len(d.x_val) == 400


def test_model_trajectories_stay_where_the_recording_goes() -> None:
    system = DoublePendulum()
    cfg = DataConfig(train_on="model").for_system(system)
    rec = np.concatenate([r.x for r in recording_runs(system, cfg.train_files, 0)])
    lo, hi = rec.min(0), rec.max(0)
    for seed in (0, 1):
        x = model_trajectories(system, cfg, seed)
        assert x.shape == (20, 3001, 4)
        assert (x.min((0, 1)) >= lo - 0.05 * (hi - lo)).all() and (x.max((0, 1)) <= hi + 0.05 * (hi - lo)).all()


@pytest.mark.parametrize("args, message", [
    (["data.test_files=[27]"], "data.test_files: no recording 27 of double_pendulum; allowed: 1..26"),
    (["data.val_split=pieces"], "data.val_split"),
    (["system=lorenz", "data.val_split=trajectories"], "data.val_split: trajectories needs at least two"),
])
def test_bad_split_settings_stop_at_the_boundary(run_cli, tmp_path, capsys, args, message) -> None:
    assert run_cli("system=double_pendulum", *args, f"results_dir={tmp_path}") == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "runs.csv").exists()


def test_a_trained_observer_on_a_recording_it_never_saw(run_cli, tmp_path, capsys) -> None:
    """Train on pieces 1-3, then ``bench.estimate`` on a file of pieces 24-26 (the columns as
    shipped): it writes every state and scores them after the burn-in."""
    assert run_cli(*QUICK, "method=mlp", f"results_dir={tmp_path}") == 0
    row = load(tmp_path).iloc[0]
    assert row.status == "ok" and row["method.scale_inputs"] and row["data.val_split"] == "instants"
    data = ROOT / "systems" / "recordings" / "double_pendulum"
    joined = pd.concat([pd.read_csv(data / f"piece{i}.csv.gz") for i in (24, 25, 26)])
    path = tmp_path / "late.csv"
    joined.to_csv(path, index=False)
    capsys.readouterr()
    assert estimate_main([row.run_dir, str(path), "--burn-in", "1.0"]) == 0
    out = capsys.readouterr().out
    estimates = pd.read_csv(tmp_path / "late.estimate.csv")
    assert list(estimates.columns) == ["time", "phi1", "phi2", "dphi1", "dphi2"] and len(estimates) == len(joined)
    assert "after the burn-in of 1" in out and "rmse_dphi1=" in out


@pytest.mark.slow
def test_every_method_runs_on_the_recording(tmp_path) -> None:
    """Every network and both filters on two training pieces and one test piece: each state
    scored, every row on the training pieces' yardstick, the system's network defaults."""
    import subprocess
    import sys

    quick = [a for a in QUICK if not a.startswith("method.hidden")]  # the system's own 32-32
    res = subprocess.run([sys.executable, "-m", "bench.run", "-m", "hydra/launcher=batched", *quick,
                          "data.train_files=[1,2]", "method=wm,mlp,pon,sn,orth,aol,ekf,ukf", f"results_dir={tmp_path}",
                          f"hydra.sweep.dir={tmp_path}/s"], cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr[-2000:]
    df = load(tmp_path)
    assert sorted(df.method) == ["aol", "ekf", "mlp", "orth", "pon", "sn", "ukf", "wm"] and (df.status == "ok").all()
    for name in ("phi1", "phi2", "dphi1", "dphi2"):
        assert df[f"rmse_{name}"].notna().all() and df[f"trivial_rmse_{name}"].nunique() == 1
    nets = df[~df.method.isin(["ekf", "ukf"])]
    assert nets["method.scale_inputs"].all() and nets["method.scale_states"].all()
    assert (df[df.method == "ekf"].rmse_phi2 < 0.05).all()  # the identified model is excellent


def test_the_rotated_split_picks_gamma_by_validation_and_judges_each_fold() -> None:
    from bench.studies.pendulum import fold_table

    rows = []
    for fold, files in (("pendulum_folds", "[1, 2, 3, 4, 5]"), ("pendulum", None)):
        for seed in range(5):
            for method, gamma, val, err in (("mlp", np.nan, 1.0, 1.0), ("wm", 10.0, 2.0, 3.0),
                                            ("wm", 100.0, 1.5, 2.0 + 0.01 * seed)):
                row = {"experiment": fold, "data.train_on": "recordings", "data.test_files": files,
                       "method": method, "gamma": gamma, "seed": seed, "val_mse": val, "test_mse": err + 0.01 * seed}
                for s in ("phi1", "phi2", "dphi1", "dphi2"):
                    row[f"rmse_{s}"], row[f"trivial_rmse_{s}"] = err, 4.0
                rows.append(row)
    table, verdicts = fold_table(pd.DataFrame(rows))
    assert list(table.columns) == ["1-5", "21-26"]
    assert table.loc["wm", "1-5"] == pytest.approx(2.0 / 4.0, rel=0.05)  # gamma 100: its lower val_mse
    assert table.loc["mlp", "21-26"] == pytest.approx(0.25)
    assert verdicts["wm"] == ["higher", "higher"]


def test_the_study_collects_the_rows_of_every_experiment_it_runs() -> None:
    import yaml

    from bench.studies.pendulum import COLLECTED, EXPERIMENTS

    tags = {yaml.safe_load((ROOT / "conf" / "experiment" / f"{name}.yaml").read_text())["experiment"]
            for name in EXPERIMENTS}
    assert tags <= set(COLLECTED)
