"""The inputs study's judgements from a table: reductions against the static map with their paired
tests, wm's gamma chosen by validation, the mode best by validation, and the peer table's ordering."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bench.store.results import load
from bench.studies import inputs as S
from bench.studies.study import read_timings
from tests.conftest import ROOT


def _rows(rng: np.random.Generator) -> pd.DataFrame:
    """Two systems x two families x 5 seeds: filter 30 % below ignore (a little noise per seed),
    affine equal to ignore, hyper 10 % above; wm at gamma 10 better by validation than at 100."""
    rows = []
    for system in ("vanderpol", "lorenz"):
        for family in ("sinusoid", "steps"):
            for seed in range(5):
                base = 1.0 + 0.01 * seed
                for mode, factor in (("ignore", 1.0), ("filter", 0.7), ("affine", 1.0), ("hyper", 1.1)):
                    value = base * factor * (1 + 0.005 * rng.standard_normal())
                    rows.append(dict(experiment="inputs", system=system, input=family, method="mlp",
                                     gamma=np.nan, seed=seed, test_rmse=value, test_smape=50 * value,
                                     val_mse=value ** 2, **{"kkl.input_mode": mode, "input.amplitude": 1.0}))
                for gamma, val in ((10, 0.5), (100, 2.0)):
                    rows.append(dict(experiment="inputs", system=system, input=family, method="wm", gamma=gamma,
                                     seed=seed, test_rmse=base * (0.9 if gamma == 10 else 5.0), test_smape=40.0,
                                     val_mse=val, **{"kkl.input_mode": "ignore", "input.amplitude": 1.0}))
    return pd.DataFrame(rows).assign(status="ok", test_input=lambda d: d["input"])


def test_the_reductions_and_their_tests_say_what_the_table_holds() -> None:
    d = S.best_wm(S.with_labels(_rows(np.random.default_rng(0))))
    assert set(d[d.method == "wm"].gamma) == {10}  # the gamma of least validation loss, per cell
    lines, means, by_system = S.judge_conditioning(d, 1.0)
    assert abs(means["filter"] - 0.30) < 0.01 and abs(means["affine"]) < 0.01 and abs(means["hyper"] + 0.10) < 0.01
    row = {line.split("|")[1].strip(): line for line in lines}
    assert row["`filter`"].rstrip(" |").endswith("4 / 0 / 0")  # lower in all four cells
    assert row["`hyper`"].rstrip(" |").endswith("0 / 0 / 4")
    assert means["aware"] == means["filter"]  # the mode best by validation is filter in every cell
    per = {line.split("|")[1].strip(): line.split("|")[2:-1] for line in by_system[2:]}
    assert len(per) == len(set(d.system)) and all(abs(float(v[0].strip(" %")) - 30.0) < 1.0 for v in per.values())
    lip = S.lipschitz_lines(d, d.iloc[:0])
    assert len(lip) == 1 and lip[0].rstrip(" |").endswith("4 / 0 / 0")  # wm at gamma 10: 10 % below the mlp
    assert abs(float(lip[0].split("|")[2].strip().rstrip(" %")) - 10.0) < 1.0


def test_the_peer_table_is_set_beside_theirs_with_the_ordering() -> None:
    """The suite's SMAPE per regime for vanderpol in their ordering, over 5 seeds with a little
    spread (their closest pair is 0.3 % apart), is reported as agreeing in every cell; reversed,
    as contradicted; with the two conditioned designs equal up to the seeds' noise, as ties."""
    theirs = S.HYPERKKL_TABLE["vanderpol_hyperkkl"]
    rng = np.random.default_rng(0)

    def table(value_of) -> pd.DataFrame:
        rows = []
        for j, regime in enumerate(S.REGIMES):
            for key, mode in S.THEIRS_OURS.items():
                for seed in range(5):
                    rows.append(dict(experiment="hyperkkl", system="vanderpol_hyperkkl", seed=seed, status="ok",
                                     test_smape=value_of(key, j) * (1 + 0.0005 * rng.standard_normal()),
                                     input="zero" if mode == "ignore" else regime, test_input=regime,
                                     **{"kkl.input_mode": mode}))
        return pd.DataFrame(rows)

    last = S.hyperkkl_lines(table(lambda k, j: theirs[k][j]))[-1]
    assert "agrees in 4 of 4 cells, is contradicted by a paired test in 0, and is a tie" in last
    assert last.endswith("3 of 3 cells for obs / affine and in 3 of 3 for dyn / hyper.")
    last = S.hyperkkl_lines(table(lambda k, j: 300 - theirs[k][j]))[-1]
    assert "agrees in 0 of 4 cells, is contradicted by a paired test in 4," in last
    # obs and dyn equal, both below the static map: a tie wherever theirs has the static map
    # highest, contradicted in their constant regime (their static map 32.6, dyn 32.7)
    tied = S.hyperkkl_lines(table(lambda k, j: 50.0 if k != "autonomous" else 80.0))
    assert "contradicted by a paired test in 1, and is a tie (some pair not told apart over the seeds) in 3" in tied[-1]
    assert any("≈" in line for line in tied[2:-2])


SHIPPED = ROOT / "results" / "inputs"


def test_the_shipped_table_holds_the_whole_grid() -> None:
    """results/inputs/runs.csv as `python -m bench.inputs` (and `--only hyperkkl`) wrote it: every
    cell of the grid once per seed, every row ok, every wm network certified within its prior bound."""
    df = load(SHIPPED / "runs.csv")
    assert (df.status == "ok").all()
    main = df[df.experiment == "inputs"]
    nonzero = main[main.input != "zero"]
    cells = nonzero.groupby(["system", "input", "input.amplitude"]).size()
    assert len(cells) == 5 * 5 * 2 and (cells == 5 * (4 + 3 * 2 + 2)).all()  # mlp x 4 modes, wm x 3 x 2 gamma, 2 filters
    assert len(main[main.input == "zero"]) == 5 * (2 + 3) * 5 and main.seed.nunique() == 5  # mlp, wm; aware modes
    assert len(df[df.experiment == "inputs_unseen"]) == 5 * 2 * 4 * 5
    wm = df[df.method == "wm"]
    assert (wm.lip_sdp <= wm.gamma * (1 + 1e-6)).all()
    assert df[df["kkl.input_mode"] == "hyper"].lip_sdp.isna().all()
    peer = df[df.experiment == "hyperkkl"]
    assert len(peer) == 4 * 4 * 3 * 5 + 4 * 4 * 5


@pytest.mark.slow
def test_the_report_regenerates_byte_for_byte_from_the_shipped_table(tmp_path: Path) -> None:
    for name in ("runs.csv", "timings.csv"):
        shutil.copy(SHIPPED / name, tmp_path / name)
    S.report(tmp_path, load(tmp_path / "runs.csv"), read_timings(tmp_path))
    assert (tmp_path / "REPORT.md").read_bytes() == (SHIPPED / "REPORT.md").read_bytes()


def test_the_smape_that_reproduces_hyperkkls_scale_is_the_one_compared_on() -> None:
    """Rows whose per-component SMAPE is HyperKKL's number and whose norm-based SMAPE is a tenth
    of it: the REPORT says the per-component one reproduces their scale and compares on it."""
    from bench.studies.inputs import HYPERKKL_TABLE, REGIMES, THEIRS_OURS, smape_scale

    rows = []
    for system, table in HYPERKKL_TABLE.items():
        for theirs, values in table.items():
            mode = THEIRS_OURS[theirs]
            for j, regime in enumerate(REGIMES):
                for seed in range(3):
                    rows.append({"experiment": "hyperkkl", "system": system, "seed": seed, "status": "ok",
                                 "kkl.input_mode": None if mode == "ignore" else mode,
                                 "input": "zero" if mode == "ignore" else regime, "test_input": regime,
                                 "test_smape": values[j] / 10, "test_smape_component": values[j]})
    chosen, lines = smape_scale(pd.DataFrame(rows))
    assert chosen == "test_smape_component"
    assert "`test_smape` (norm-based, steady state (their scripts/evaluate.py)) 0.10" in lines[0] and "1.00" in lines[0]
