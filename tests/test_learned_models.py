"""Filters that learn or are given a wrong model: ``method.model_error``, parameters identified
on the training data (``method.params=identified``), the SINDy filters; and what the data set
gives them (its training trajectories, a label budget)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from bench.data.datasets import DataConfig, Trajectories, make_dataset
from bench.data.kkl import KKLFilter
from bench.data.simulate import simulate, time_grid
from bench.store.results import COLUMNS, LATER_COLUMNS, append_row, load
from methods.kalman_base import wrong_model
from methods.param_fit import identify_params
from systems.lorenz import Lorenz
from systems.vanderpol import VanDerPol


def _vanderpol_data(**data: object):
    system = VanDerPol()
    kkl = KKLFilter.from_config(system.kkl_A, system.kkl_B, 0.01)
    cfg = DataConfig(t_end=40, burn_in=5, m=400, n_test=2, t_test=20, **data).for_system(system)
    return system, kkl, cfg


def test_a_wrong_model_scales_each_uncertain_parameter_by_its_seeded_sign() -> None:
    system = Lorenz()
    assert wrong_model(system, {}, 0.0, 3) == {}  # model_error = 0: the model as given
    assert wrong_model(system, {"rho": 20.0}, 0.0, 3) == {"rho": 20.0}
    wrong = wrong_model(system, {}, 0.1, 3)
    ratios = [wrong[n] / getattr(system, n) for n in system.uncertain_params()]
    assert all(r == pytest.approx(1.1) or r == pytest.approx(0.9) for r in ratios)
    assert wrong == wrong_model(system, {}, 0.1, 3)  # seeded
    signs = {tuple(np.sign(np.array(list(wrong_model(system, {}, 0.1, s).values())) -
                           np.array([getattr(system, n) for n in system.uncertain_params()]))) for s in range(12)}
    assert len(signs) > 1  # the signs depend on the seed


def test_known_parameters_keep_their_values_in_a_wrong_model() -> None:
    from systems.double_pendulum import DoublePendulum

    assert "g" not in DoublePendulum.uncertain_params() and "g" not in wrong_model(DoublePendulum(), {}, 0.2, 0)


def test_a_zero_model_error_is_the_filter_bit_for_bit(run_cli, fast_overrides, tmp_path) -> None:
    assert run_cli(*fast_overrides, "method=ekf", "system=vanderpol") == 0
    assert run_cli(*fast_overrides, "method=ekf", "system=vanderpol", "method.model_error=0.0", "tag=zero") == 0
    assert run_cli(*fast_overrides, "method=ekf", "system=vanderpol", "method.model_error=0.2", "tag=wrong") == 0
    rows = load(tmp_path / "res")
    by_tag = {str(t) if isinstance(t, str) else "": r for t, r in zip(rows.tag, rows.itertuples())}
    assert by_tag["zero"].test_rmse == by_tag[""].test_rmse
    assert by_tag["wrong"].test_rmse > 10 * by_tag[""].test_rmse


def test_parameters_identified_on_trajectories_recover_the_true_ones() -> None:
    true = Lorenz(rho=0.8 * Lorenz().rho, beta=1.15 * Lorenz().beta)
    t = time_grid(4.0, 0.01)
    x = simulate(true, np.array([[1.0, 1.0, 1.0], [-2.0, 0.5, 3.0]]), t)
    held = np.zeros(len(t), dtype=bool)
    held[150:170] = True
    traj = Trajectories((t, t), (x[0], x[1]), (x[0, :, 1], x[1, :, 1]), None, (held, held))
    fitted = identify_params(Lorenz(), traj, n_sub=1)
    for name in ("sigma", "rho", "beta"):
        assert fitted[name] == pytest.approx(getattr(true, name), rel=0.02), name


def test_a_label_budget_keeps_a_subset_of_the_training_samples_and_all_their_filter_states() -> None:
    system, kkl, cfg = _vanderpol_data()
    full = make_dataset(system, kkl, cfg, 0.0, 0.0, 0)
    budget = make_dataset(system, kkl, DataConfig(**{**cfg.__dict__, "labels": 25}), 0.0, 0.0, 0)
    assert budget.x_train.shape == (25, 2) and len(full.x_train) == 320
    rows = {tuple(r) for r in full.z_train}
    assert all(tuple(r) in rows for r in budget.z_train)
    np.testing.assert_array_equal(budget.z_train_all, full.z_train)
    np.testing.assert_array_equal(budget.z_val, full.z_val)  # the validation samples are every method's
    np.testing.assert_array_equal(budget.x_mean, full.x_mean)  # and so is the yardstick


def test_a_label_budget_beyond_the_training_samples_is_refused(run_cli, fast_overrides, capsys) -> None:
    assert run_cli(*fast_overrides, "data.labels=400") != 0
    assert "data.labels: at most the 320 training samples" in capsys.readouterr().err


def test_the_training_trajectories_mark_exactly_the_validation_instants() -> None:
    system, kkl, cfg = _vanderpol_data()
    data = make_dataset(system, kkl, cfg, 0.0, 0.0, 1)
    traj = data.trajectories
    assert traj is not None and len(traj.x) == cfg.n_train
    held = np.concatenate([x[h] for x, h in zip(traj.x, traj.held)])
    assert len(held) == len(data.x_val)
    assert {tuple(r) for r in held} == {tuple(r) for r in data.x_val}
    k_burn = int(round(cfg.burn_in / cfg.dt))
    assert not any(h[:k_burn].any() for h in traj.held)


def test_the_sindy_filter_identifies_its_model_and_saves_the_equations(run_cli, fast_overrides, tmp_path) -> None:
    assert run_cli(*fast_overrides, "method=sindy_ekf", "system=vanderpol", "method.degrees=[3]",
                   "method.thresholds=[0.05]") == 0
    row = load(tmp_path / "res").iloc[0]
    assert row.status == "ok" and row.test_rmse < 0.01 * row.trivial_rmse
    saved = json.loads(Path(row.run_dir, "sindy.json").read_text())
    assert len(saved["equations"]) == 2 and saved["degree"] == 3
    assert Path(row.run_dir, "sindy.npz").exists()


def test_a_table_written_before_a_later_column_is_widened_not_refused(tmp_path) -> None:
    table = tmp_path / "runs.csv"
    old = [c for c in COLUMNS if c not in LATER_COLUMNS]
    table.write_text(",".join(old) + "\n" + ",".join("ok" if c == "status" else "" for c in old) + "\n")
    append_row(table, {"run_id": "b", "status": "ok", "lip_rkhs": 2.5})
    rows = load(tmp_path)
    assert len(rows) == 2 and rows.lip_rkhs.iloc[1] == 2.5


def test_the_run_page_shows_the_identified_equations(tmp_path) -> None:
    import pandas as pd

    from bench.studies.browse import run_files

    run_dir = tmp_path / "by_id" / "abc"
    run_dir.mkdir(parents=True)
    (run_dir / "run.yaml").write_text("method: sindy_ekf\n")
    (run_dir / "sindy.json").write_text(json.dumps({"equations": ["(x1)' = 1.000 x1"]}))
    text, _ = run_files(pd.Series({"run_id": "abc", "run_dir": str(run_dir)}), tmp_path)
    assert text.startswith("method: sindy_ekf") and "(x1)' = 1.000 x1" in text
    (run_dir / "sindy.json").write_text("not json")
    assert "identified" not in run_files(pd.Series({"run_id": "abc", "run_dir": str(run_dir)}), tmp_path)[0]


def test_derivatives_take_each_recordings_own_time_stamps() -> None:
    from methods.sindy import derivatives

    t1, t2 = np.linspace(0, 1, 50), np.cumsum(np.full(80, 0.02))  # two recordings of their own lengths and steps
    x1, x2 = np.stack([t1, t1 ** 2], axis=1), np.stack([t2, t2 ** 2], axis=1)
    d1, d2 = derivatives((x1, x2), (t1, t2))
    np.testing.assert_allclose(d1[5:-5, 1], 2 * t1[5:-5], rtol=1e-6)
    np.testing.assert_allclose(d2[5:-5, 0], 1.0, rtol=1e-9)
