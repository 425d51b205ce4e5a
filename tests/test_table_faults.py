"""The results table under faults: no complete row is ever lost, a line that does not parse is
set aside (never silently deleted), a failed append leaves the table as it was, writes go
through symlinks, and an unwritable table is refused before any work."""

from __future__ import annotations

import os
import resource
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from bench.store.results import append_row, compact, load
from tests.conftest import ROOT

SMOKE = ["+experiment=smoke", "train.epochs=2", "lipschitz.exact=false"]


def _two_rows(table: Path) -> None:
    append_row(table, {"run_id": "a", "status": "ok", "val_mse": 0.5})
    append_row(table, {"run_id": "b", "status": "ok", "val_mse": 0.25})


def test_a_complete_last_row_without_its_newline_is_kept(tmp_path: Path) -> None:
    table = tmp_path / "runs.csv"
    _two_rows(table)
    table.write_bytes(table.read_bytes().rstrip(b"\n"))
    df = load(table)
    assert list(df.run_id) == ["a", "b"] and df.attrs["dropped_rows"] == 0
    append_row(table, {"run_id": "c", "status": "ok"})
    assert list(load(table).run_id) == ["a", "b", "c"]
    table.write_bytes(table.read_bytes().rstrip(b"\n"))
    assert compact(table) == 0 and list(load(table).run_id) == ["a", "b", "c"]
    assert not (tmp_path / "runs.csv.rejected").exists()


def test_a_torn_line_is_set_aside_with_its_line_number(tmp_path: Path, capsys) -> None:
    table = tmp_path / "runs.csv"
    _two_rows(table)
    with open(table, "a") as fh:
        fh.write("c,o")  # a killed append
    append_row(table, {"run_id": "d", "status": "ok"})
    assert list(load(table).run_id) == ["a", "b", "d"]
    side = (tmp_path / "runs.csv.rejected").read_text()
    assert "line 4" in side and "c,o" in side
    assert "set aside" in capsys.readouterr().err


def test_compact_sets_aside_a_bad_row_and_keeps_every_good_one(tmp_path: Path, capsys) -> None:
    table = tmp_path / "runs.csv"
    _two_rows(table)
    lines = table.read_text().splitlines(keepends=True)
    table.write_text("".join([lines[0], lines[1], "x,notastatus\n", lines[2]]))
    with pytest.raises(ValueError, match="row 3"):
        load(table)
    assert load(table, strict=False).attrs["dropped_rows"] == 1
    assert table.read_text().count("\n") == 4  # a reader changes nothing
    assert compact(table) == 0
    assert list(load(table).run_id) == ["a", "b"]
    assert "x,notastatus" in (tmp_path / "runs.csv.rejected").read_text()
    assert "set aside" in capsys.readouterr().err


def test_a_failed_append_leaves_the_table_as_it_was(tmp_path: Path) -> None:
    """A file-size limit just above the table's size (what a full disk does to a write): the
    append raises and the table keeps its bytes; no torn row."""
    table = tmp_path / "runs.csv"
    _two_rows(table)
    before = table.read_bytes()
    code = (f"import resource, signal; from pathlib import Path; from bench.store.results import append_row\n"
            f"signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
            f"resource.setrlimit(resource.RLIMIT_FSIZE, ({len(before) + 40}, resource.RLIM_INFINITY))\n"
            f"try:\n    append_row(Path({str(table)!r}), {{'run_id': 'c', 'status': 'ok', 'run_dir': 'x' * 500}})\n"
            f"except OSError as e:\n    print('raised', e.errno)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert "raised" in out.stdout, out.stderr
    assert table.read_bytes() == before


@pytest.mark.slow
def test_a_run_whose_row_cannot_be_written_keeps_its_results(tmp_path: Path) -> None:
    """The whole run under a file-size limit that only the table exceeds: exit 1 with one line,
    the table as it was, and the run's metrics.json holds the row with status failed:append."""
    import json

    res = tmp_path / "res"
    table = res / "runs.csv"
    for i in range(3000):  # a table larger than any file of a run
        append_row(table, {"run_id": f"r{i}", "status": "ok", "run_dir": "x" * 200})
    before = table.read_bytes()

    def limit() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (len(before) + 40, resource.RLIM_INFINITY))

    out = subprocess.run([sys.executable, "-m", "bench.run", *SMOKE, f"results_dir={res}",
                          f"hydra.run.dir={tmp_path / 'run'}"], capture_output=True, text=True, cwd=ROOT,
                         preexec_fn=limit, timeout=300)
    assert out.returncode == 1, out.stderr
    assert "was not written" in out.stderr.strip().splitlines()[-1]
    assert table.read_bytes() == before
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["status"].startswith("failed:append") and metrics["unwritten_row"]["status"] == "ok"


def test_rows_go_to_a_symlinked_tables_target(tmp_path: Path) -> None:
    target = tmp_path / "store" / "runs.csv"
    target.parent.mkdir()
    _two_rows(target)
    link = tmp_path / "res" / "runs.csv"
    link.parent.mkdir()
    link.symlink_to(target)
    append_row(link, {"run_id": "c", "status": "ok"})
    append_row(link, {"run_id": "d", "status": "ok", "train.lr": 0.1})  # a new column: a rewrite
    compact(link)
    assert link.is_symlink()
    assert list(load(target).run_id) == ["a", "b", "c", "d"]


@pytest.mark.parametrize("fault", ["table is a folder", "lock is a folder", "by_id is a file",
                                   "immutable table", "empty results_dir"])
def test_an_unwritable_table_is_refused_before_any_work(run_cli, tmp_path: Path, fault: str, capsys) -> None:
    res = tmp_path / "res"
    res.mkdir()
    table = res / "runs.csv"
    if fault == "table is a folder":
        table.mkdir()
    elif fault == "lock is a folder":
        (res / "runs.csv.lock").mkdir()
    elif fault == "by_id is a file":
        (res / "by_id").write_text("")
    elif fault == "immutable table":
        _two_rows(table)
        if os.geteuid() != 0:
            table.chmod(0o444)
        elif shutil.which("chattr") is None or subprocess.run(["chattr", "+i", str(table)]).returncode:
            pytest.skip("no way to make a file unwritable for root here")
    before = sorted(p.name for p in res.rglob("*"))
    try:
        results_dir = "" if fault == "empty results_dir" else str(res)
        assert run_cli(*SMOKE, f"results_dir={results_dir}") == 2
    finally:
        if fault == "immutable table" and os.geteuid() == 0:
            subprocess.run(["chattr", "-i", str(table)])
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: results_dir:"), err
    assert sorted(p.name for p in res.rglob("*")) == before  # nothing trained, nothing written
    assert not list(tmp_path.glob("hydra-run-*/metrics.json"))


@pytest.mark.parametrize("tail, message", [(b"zz\xff\xfe,ok\n", "not UTF-8 text"),
                                           (b"x" * 140_000 + b",ok\n", "field larger than field limit")])
def test_a_table_that_is_not_ours_is_one_error_for_readers_and_writers(tmp_path: Path, tail: bytes,
                                                                       message: str) -> None:
    """A byte that is not UTF-8 or a field past the csv module's limit: the run refuses to append
    (ResultsFormatError, one line at the command line), the readers say which file."""
    from bench.store.results import ResultsFormatError, ok_run_ids

    table = tmp_path / "runs.csv"
    _two_rows(table)
    with open(table, "ab") as fh:
        fh.write(tail)
    with pytest.raises(ResultsFormatError, match=message):
        ok_run_ids(table)
    with pytest.raises(ResultsFormatError, match="runs.csv"):
        load(table)
    header = table.read_bytes().split(b"\n", 1)
    table.write_bytes(header[0][:4] + b"\xff" + header[0][4:] + b"\n" + header[1])
    with pytest.raises(ResultsFormatError, match="not UTF-8 text"):
        load(table)


def test_a_failed_rerun_never_deletes_the_runs_complete_row(tmp_path: Path) -> None:
    """A forced rerun that fails after an ok row: the table reads the failed row (the last), and
    neither compaction nor a rewrite for a new column deletes the ok row before it; a later ok
    rerun supersedes both."""
    table = tmp_path / "runs.csv"
    _two_rows(table)
    append_row(table, {"run_id": "a", "status": "failed:data"})
    assert compact(table) == 0
    assert dict(zip(load(table).run_id, load(table).status)) == {"a": "failed:data", "b": "ok"}
    assert table.read_text().count("\na,ok,") == 1
    append_row(table, {"run_id": "c", "status": "ok", "method.q": 0.1})  # a new column: the table rewritten
    assert table.read_text().count("\na,ok,") == 1
    append_row(table, {"run_id": "a", "status": "ok", "val_mse": 0.125})
    assert compact(table) == 2 and list(load(table).status) == ["ok", "ok", "ok"]
