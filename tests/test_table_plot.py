"""``python -m bench.plot`` on any table: a figure of a metric against the swept key."""

from __future__ import annotations

from pathlib import Path

import pytest

from bench.commands.plot import main
from bench.store.results import append_row
from bench.studies.table_plot import default_x, select


def _sweep(table: Path) -> None:
    for method in ("wm", "sn"):
        for gamma in (1.0, 10.0, 100.0):
            for seed in (0, 1):
                append_row(table, {"run_id": f"{method}{gamma}{seed}", "status": "ok", "system": "lorenz",
                                   "method": method, "gamma": gamma, "seed": seed, "noise": 1.0,
                                   "test_rmse": 1.0 / gamma + 0.01 * seed, "lip_sdp": 0.9 * gamma,
                                   "train.lr": 0.01})
    append_row(table, {"run_id": "bad", "status": "failed:fit", "system": "lorenz", "method": "wm", "gamma": 3.0})


def test_a_users_sweep_gets_its_figure(tmp_path: Path, capsys) -> None:
    _sweep(tmp_path / "runs.csv")
    assert main([str(tmp_path), "--out", str(tmp_path / "fig")]) == 0
    png = tmp_path / "fig" / "fig_test_rmse_vs_gamma.png"
    assert png.stat().st_size > 10_000 and png.with_suffix(".pdf").exists()
    assert main([str(tmp_path), "--metric", "lip_sdp", "--where", "method=wm", "--out", str(tmp_path / "fig")]) == 0
    assert (tmp_path / "fig" / "fig_lip_sdp_vs_gamma.png").exists()


def test_the_default_x_is_the_numeric_setting_that_takes_most_values(tmp_path: Path) -> None:
    from bench.store.results import load

    _sweep(tmp_path / "runs.csv")
    df = load(tmp_path)
    assert default_x(df[df.status == "ok"]) == "gamma"
    assert len(select(df, ["method=sn", "gamma=10"])) == 2


@pytest.mark.parametrize("args, message", [
    (["--metric", "test_rsme"], "did you mean test_rmse"),
    (["--x", "gama"], "did you mean gamma"),
    (["--where", "methd=wm"], "did you mean method"),
    (["--where", "method=nosuch"], "no ok rows"),
])
def test_an_unplottable_choice_is_one_line(tmp_path: Path, capsys, args, message) -> None:
    _sweep(tmp_path / "runs.csv")
    assert main([str(tmp_path), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


def test_an_empty_or_missing_table_is_one_line(tmp_path: Path, capsys) -> None:
    assert main([str(tmp_path)]) == 2
    assert capsys.readouterr().err.startswith("error:")
    append_row(tmp_path / "runs.csv", {"run_id": "a", "status": "failed:fit", "method": "wm"})
    assert main([str(tmp_path)]) == 2
    assert "no ok rows" in capsys.readouterr().err


def test_names_with_dollar_signs_are_drawn_as_written(tmp_path: Path, capsys) -> None:
    """A method or system named with ``$`` (``$\\foo{$``) is text, not a mathtext error."""
    table = tmp_path / "runs.csv"
    for gamma in (1.0, 10.0):
        append_row(table, {"run_id": f"m{gamma}", "status": "ok", "system": "my$sys", "method": "$\\foo{$",
                           "gamma": gamma, "seed": 0, "test_rmse": 1.0 / gamma})
        append_row(table, {"run_id": f"w{gamma}", "status": "ok", "system": "my$sys", "method": "wm",
                           "gamma": gamma, "seed": 0, "test_rmse": 2.0 / gamma})
    assert main([str(tmp_path), "--out", str(tmp_path / "fig")]) == 0
    assert (tmp_path / "fig" / "fig_test_rmse_vs_gamma.png").exists()
