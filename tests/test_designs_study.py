"""The designs study: the shipped report and figures regenerate from the shipped table, its
rule says what it claims, every shipped design row respects its prior bound, and the command
runs end to end on a small sweep."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bench.store.results import load
from bench.studies.designs import DESIGNS, budget_front, write_report
from bench.studies.stats import paired
from bench.studies.study import read_timings
from tests.conftest import ROOT

SHIPPED = ROOT / "results" / "designs"


@pytest.mark.slow
def test_the_report_regenerates_byte_for_byte_from_the_shipped_tables(tmp_path: Path) -> None:
    for name in ("runs.csv", "timings.csv"):
        shutil.copy(SHIPPED / name, tmp_path / name)
    path = write_report(tmp_path, load(tmp_path / "runs.csv"), read_timings(tmp_path))
    assert path.read_bytes() == (SHIPPED / "REPORT.md").read_bytes()


def test_every_shipped_design_row_is_certified_within_its_prior_bound() -> None:
    df = load(SHIPPED / "runs.csv")
    assert (df.status == "ok").all() and set(df.method) == set(DESIGNS)
    fig2 = df[df.experiment == "designs"]
    assert len(fig2) == 4 * 7 * 3 * 5 and fig2.seed.nunique() == 5
    assert (df.lip_lower <= df.lip_sdp).all()
    assert (df.lip_sdp <= df.gamma * (1 + 1e-6)).all()


def test_the_paired_rule() -> None:
    seeds = pd.Index(range(5))
    a = pd.Series([1.0, 2.0, 3.0, 4.0, 5.0], index=seeds)
    assert paired(a - 0.5, a)[2] == "lower"  # the same shift on every seed: a clear difference
    assert paired(a + 0.5, a)[2] == "higher"
    noisy = a + pd.Series([0.5, -0.6, 0.4, -0.5, 0.3], index=seeds)
    assert paired(noisy, a)[2] == "no difference"
    mean, se, _ = paired(a - 0.5, a)
    assert mean == -0.5 and se == 0.0


def test_the_budget_front_takes_the_best_network_within_the_budget() -> None:
    d = pd.DataFrame({"method": "sn", "seed": 0, "gamma": [1.0, 10.0, 100.0],
                      "lip_sdp": [1.0, 8.0, 60.0], "val_mse": [3.0, 1.0, 2.0]})
    front = budget_front(d, "sn", [1.0, 10.0, 100.0])
    assert list(front[0]) == [3.0, 1.0, 1.0]
    assert np.isnan(budget_front(d, "sn", [0.5]).loc[0.5]).all()


@pytest.mark.slow
def test_the_command_runs_a_small_study(tmp_path: Path) -> None:
    small = ["gamma=1,100", "seed=0,1", "data.t_end=60", "data.m=300", "data.n_test=1", "data.t_test=30",
             "train.epochs=3"]  # these replace the experiments' own sweep lists of gamma and seed
    res = subprocess.run([sys.executable, "-m", "bench.designs", "--results-dir", str(tmp_path / "out"),
                          "--work-dir", str(tmp_path / "work"), *small],
                         cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr[-3000:]
    out = tmp_path / "out"
    for name in ("runs.csv", "REPORT.md", "timings.csv", "fig_val_vs_gamma.png", "fig_front.png",
                 "fig_tightness.png", "fig_noisy_environments.png"):
        assert (out / name).exists(), name
    df = load(out / "runs.csv")
    assert set(df.method) == set(DESIGNS) and (df.status == "ok").all()
    assert "## Best design per σ" in (out / "REPORT.md").read_text()
