"""Failures midway become rows; sweeps go on and report; a killed sweep reruns cleanly; tables
are typed and foreign tables refused; parallel appends never lose or interleave rows."""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

import bench.pipeline.execute
from bench.store.results import COLUMNS, ResultsFormatError, append_row, load
from tests.conftest import FAST, ROOT


@pytest.mark.slow
def test_simulation_blow_up_is_a_failed_row(run_cli, fast_overrides, tmp_path) -> None:
    assert run_cli(*fast_overrides, "system.params.beta=-5.0") == 1
    df = load(tmp_path / "res")
    assert len(df) == 1 and df.status[0] == "failed:data"


def test_nan_loss_is_a_failed_row(run_cli, fast_overrides, tmp_path) -> None:
    assert run_cli(*fast_overrides, "method=mlp", "train=paper", "train.lr=1e8", "train.epochs=3") == 1
    df = load(tmp_path / "res")
    assert df.status[0] == "failed:fit"


@pytest.mark.slow
def test_a_batched_stack_whose_every_network_diverges_gives_failed_rows(run_cli, fast_overrides, tmp_path) -> None:
    assert run_cli("-m", "hydra/launcher=batched", *fast_overrides, "method=mlp", "train=paper",
                   "train.lr=1e8", "train.epochs=3", "seed=0") == 1
    df = load(tmp_path / "res")
    assert len(df) == 1 and df.status[0] == "failed:fit"


def test_certificate_failure_is_a_failed_row(run_cli, fast_overrides, tmp_path, monkeypatch) -> None:
    def broken(*args, **kwargs):
        raise RuntimeError("no certificate")

    monkeypatch.setattr(bench.pipeline.execute, "certify_many", broken)
    assert run_cli(*fast_overrides) == 1
    df = load(tmp_path / "res")
    assert df.status[0] == "failed:certificate" and df.train_mse[0] > 0


@pytest.mark.slow
def test_sweep_goes_on_after_a_failure_and_reports_it(run_cli, fast_overrides, tmp_path, capsys) -> None:
    code = run_cli("-m", *fast_overrides, "system.params.beta=-5.0,2.6666666666666665")
    assert code == 1
    assert "1 run(s) of this sweep failed" in capsys.readouterr().err
    df = load(tmp_path / "res")
    assert sorted(df.status) == ["failed:data", "ok"]
    # Rerunning retries the failed run (still failing here) and skips the ok one.
    assert run_cli("-m", *fast_overrides, "system.params.beta=-5.0,2.6666666666666665") == 1
    again = load(tmp_path / "res")
    assert len(again) == 2 and again.run_id.is_unique


def _append_many(table: str, worker: int, count: int) -> None:
    for i in range(count):
        append_row(Path(table), {"run_id": f"w{worker}-{i}", "status": "ok", "system": "lorenz",
                                 "method": "mlp", "seed": i, "test_rmse": 0.1 * i})


def test_parallel_appends_keep_every_row(tmp_path: Path) -> None:
    table = tmp_path / "runs.csv"
    procs = [mp.Process(target=_append_many, args=(str(table), w, 40)) for w in range(4)]
    for p in procs:
        p.start()
    for p in procs:
        p.join()
    df = load(table)
    assert len(df) == 160 and df.run_id.is_unique and list(df.columns)[:len(COLUMNS)] == COLUMNS


def test_a_rerun_replaces_its_row_when_read_and_compact_rewrites_the_file(tmp_path: Path) -> None:
    from bench.store.results import compact

    table = tmp_path / "runs.csv"
    for status in ("failed:fit", "ok"):
        append_row(table, {"run_id": "a", "status": status, "seed": 1})
    append_row(table, {"run_id": "b", "status": "ok", "seed": 2})
    assert len(table.read_text().splitlines()) == 4  # appended, not rewritten
    df = load(table)
    assert list(df.run_id) == ["a", "b"] and df.status[0] == "ok"
    assert compact(table) == 1
    assert len(table.read_text().splitlines()) == 3 and load(table).equals(df)


def test_ok_run_ids_reads_only_new_rows_and_agrees_with_a_full_read(tmp_path: Path) -> None:
    """The jobs' "already done?" check keeps its reading and takes only the rows appended since,
    with the same answer as reading the table whole, through replaced runs, a torn tail, a new
    column and a compaction."""
    import bench.store.results as results
    from bench.store.results import compact, ok_run_ids

    table = tmp_path / "runs.csv"

    def full() -> dict[str, float]:
        results._OK_SEEN.clear()
        return ok_run_ids(table)

    assert ok_run_ids(table) == {}
    steps = [{"run_id": "a", "status": "ok", "val_mse": 0.5}, {"run_id": "b", "status": "failed:fit"},
             {"run_id": "a", "status": "failed:fit"}, {"run_id": "b", "status": "ok", "val_mse": 0.25},
             {"run_id": "c", "status": "ok", "val_mse": 1.0}]
    for row in steps:
        append_row(table, row)
        assert ok_run_ids(table) == (fresh := full()) and ok_run_ids(table) == fresh
    assert list(fresh) == ["b", "c"] and fresh["b"] == 0.25
    with open(table, "a") as fh:
        fh.write("d,o")  # an append being written
    assert ok_run_ids(table) == full() == fresh
    append_row(table, {"run_id": "d", "status": "ok", "val_mse": 2.0})  # cuts the torn line first
    assert ok_run_ids(table) == full() and "d" in ok_run_ids(table)
    seen = ok_run_ids(table)
    append_row(table, {"run_id": "e", "status": "ok", "val_mse": 3.0, "method.rho": 1.0})  # rewritten
    assert ok_run_ids(table) == {**seen, "e": 3.0} == full()
    append_row(table, {"run_id": "a", "status": "ok", "val_mse": 4.0})
    compact(table)
    assert ok_run_ids(table) == {**seen, "e": 3.0, "a": 4.0} == full()


def test_a_torn_last_line_is_cut_before_the_next_append(tmp_path: Path) -> None:
    table = tmp_path / "runs.csv"
    append_row(table, {"run_id": "a", "status": "ok"})
    table.write_text(table.read_text() + "b,o")  # a killed append
    assert list(load(table).run_id) == ["a"]
    append_row(table, {"run_id": "c", "status": "ok"})
    assert list(load(table).run_id) == ["a", "c"] and load(table).attrs["dropped_rows"] == 0


def test_load_types_columns_and_refuses_foreign_tables(tmp_path: Path) -> None:
    append_row(tmp_path / "runs.csv", {"run_id": "a", "status": "ok", "seed": 3, "gamma": 1.5})
    df = load(tmp_path)
    assert df.seed.dtype == "Int64" and df.gamma.dtype == "float64" and pd.isna(df.lip_sdp[0])
    (tmp_path / "other.csv").write_text("a,b\n1,2\n")
    with pytest.raises(ResultsFormatError, match="not a kkl-bench table"):
        load(tmp_path / "other.csv")


@pytest.mark.slow
def test_killed_multirun_reruns_to_each_run_exactly_once(tmp_path: Path) -> None:
    res = tmp_path / "res"
    cmd = [sys.executable, "-m", "bench.run", "-m", "seed=0,1,2,3,4,5", *FAST, f"results_dir={res}",
           f"hydra.sweep.dir={tmp_path / 'sweep'}"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    table = res / "runs.csv"
    deadline = time.time() + 240
    while time.time() < deadline:
        if table.exists() and len(table.read_text().splitlines()) >= 3:  # header + 2 rows
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    partial = load(table)
    assert 2 <= len(partial) < 6
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert out.stdout.count("[skip]") == len(partial)
    final = load(table)
    assert len(final) == 6 and final.run_id.is_unique and set(final.status) == {"ok"}
    assert sorted(final.seed) == [0, 1, 2, 3, 4, 5]
