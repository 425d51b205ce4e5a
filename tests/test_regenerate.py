"""The regenerating command's comparison: rows matched by their settings (not their run ids),
the largest relative change per metric, statuses and missing rows counted."""

from __future__ import annotations

import pandas as pd

from bench.studies.all import compare, main


def _table(**changes: object) -> pd.DataFrame:
    df = pd.DataFrame({"run_id": ["a", "b", "c"], "status": ["ok", "ok", "failed:fit"],
                       "system": ["lorenz"] * 3, "method": ["wm", "wm", "mlp"], "gamma": [1.0, 10.0, None],
                       "seed": [0, 0, 0], "train.lr": [1e-3] * 3, "test_rmse": [0.5, 0.25, None],
                       "lip_sdp": [1.0, 9.5, None], "fit_seconds": [1.0, 2.0, 3.0], "created": ["x", "y", "z"]})
    for k, v in changes.items():
        df[k] = v
    return df


def test_the_same_numbers_under_new_run_ids_and_times_are_no_change() -> None:
    new = _table(run_id=["d", "e", "f"], fit_seconds=[9.0, 9.0, 9.0], created=["p", "q", "r"]).iloc[::-1]
    cmp = compare(_table(), new)
    assert (cmp.rows, cmp.missing, cmp.new, cmp.changed, cmp.text_changed) == (3, 0, 0, {}, {})


def test_a_changed_metric_status_or_row_is_counted() -> None:
    new = _table(test_rmse=[0.5, 0.25 * (1 + 1e-6), None], status=["ok", "ok", "ok"])
    cmp = compare(_table(), new)
    assert set(cmp.changed) == {"test_rmse"} and abs(cmp.changed["test_rmse"] - 1e-6) < 1e-9
    assert cmp.text_changed == {"status": 1}
    cmp = compare(_table(), _table(seed=[0, 1, 0]))  # another setting: one row missing, one new
    assert (cmp.missing, cmp.new) == (1, 1)
    assert compare(_table(), _table(lip_sdp=[1.0, None, None])).changed == {"lip_sdp": float("inf")}


def test_a_bad_rtol_is_one_line(capsys) -> None:  # noqa: ANN001
    assert main(["--rtol", "-1", "--only", "qube"]) == 2
    assert capsys.readouterr().err.startswith("error: --rtol")
