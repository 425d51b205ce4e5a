"""``python -m bench.estimate``: a run's observer on a recording reproduces the run's own test
RMSE; each bad input is one line and exit code 2."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bench.pipeline.estimate import main
from bench.store.results import load
from tests.conftest import FAST


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict:
    """A wm and an EKF run, each with its first (here: only) test trajectory saved."""
    import subprocess
    import sys

    from tests.conftest import ROOT

    tmp = tmp_path_factory.mktemp("est")
    out = {}
    for method in ("wm", "ekf"):
        res = tmp / method
        cmd = [sys.executable, "-m", "bench.run", f"method={method}", *FAST, "data.n_test=1", "noise=0.5",
               "save_estimates=true", f"results_dir={res}", f"hydra.run.dir={tmp / (method + '-run')}"]
        assert subprocess.run(cmd, cwd=ROOT, capture_output=True, timeout=300).returncode == 0
        row = load(res).iloc[0]
        run_dir = res / "by_id" / row.run_id
        e = np.load(run_dir / "estimates.npz")
        csv = tmp / f"{method}.csv"
        pd.DataFrame({"time": e["t"], "y": e["y"], "x1": e["x"][:, 0], "x2": e["x"][:, 1], "x3": e["x"][:, 2],
                      "other": 0.0}).to_csv(csv, index=False)
        out[method] = (row, run_dir, csv, e)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("method", ["wm", "ekf"])
def test_estimate_reproduces_the_runs_test_rmse(runs, method, capsys, tmp_path) -> None:
    row, run_dir, csv, e = runs[method]
    assert main([str(run_dir), str(csv), "--out", str(tmp_path / "out.csv")]) == 0
    printed = capsys.readouterr().out
    rmse = float(printed.split("test_rmse=")[1].split()[0])
    assert rmse == pytest.approx(row.test_rmse, rel=1e-5)
    out = pd.read_csv(tmp_path / "out.csv")
    assert list(out.columns) == ["time", "x1", "x2", "x3"]
    np.testing.assert_allclose(out[["x1", "x2", "x3"]].to_numpy(), e["x_hat"], rtol=1e-9, atol=1e-12)


def _bad(tmp: Path, csv: Path, edit) -> Path:  # noqa: ANN001
    df = pd.read_csv(csv)
    path = tmp / "bad.csv"
    edited = edit(df)
    if isinstance(edited, str):
        path.write_text(edited)
    else:
        edited.to_csv(path, index=False)
    return path


@pytest.mark.parametrize("edit, message", [
    (lambda df: df.drop(columns="y"), "no 'y' column"),
    (lambda df: df.drop(columns="time"), "no 'time' column"),
    (lambda df: df.iloc[::-1], "time must increase"),
    (lambda df: df.assign(y=df.y.where(df.index != 5, np.nan)), "not finite"),
    (lambda df: "", "cannot read a table"),
    (lambda df: "time,y\n", "no rows"),
])
@pytest.mark.slow
def test_bad_recordings_are_one_line(runs, tmp_path, capsys, edit, message) -> None:
    _, run_dir, csv, _ = runs["wm"]
    assert main([str(run_dir), str(_bad(tmp_path, csv, edit))]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and message in err[0], err


@pytest.mark.slow
def test_a_folder_that_is_not_a_run(runs, tmp_path, capsys) -> None:
    assert main([str(tmp_path), str(runs["wm"][2])]) == 2
    assert "not a run directory" in capsys.readouterr().err


@pytest.mark.slow
def test_time_steps_need_not_be_uniform(runs, tmp_path, capsys) -> None:
    """Every second row (steps of 2 dt) is filtered over its own steps, not refused."""
    _, run_dir, csv, _ = runs["wm"]
    assert main([str(run_dir), str(_bad(tmp_path, csv, lambda df: df.iloc[::2])), "--out",
                 str(tmp_path / "o.csv")]) == 0
    assert np.all(np.isfinite(pd.read_csv(tmp_path / "o.csv").to_numpy()))
