"""A user's own system and observer from their own folder, helpful failures, strict tables and
files that hold no code."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from bench.config.registry import options
from bench.store.results import ResultsFormatError, append_row, load
from tests.conftest import FAST, ROOT

EXAMPLES = ROOT / "examples"
BUILTIN_METHODS = sorted(options("method"))


@pytest.fixture(scope="module")
def user_folder(tmp_path_factory) -> Path:
    """The example folder copied outside the package: a module and a conf/ per plugin."""
    dst = tmp_path_factory.mktemp("user") / "myobservers"
    shutil.copytree(EXAMPLES, dst, ignore=shutil.ignore_patterns("__pycache__", "tutorial*"))
    return dst


def _cli(folder: Path, tmp: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(folder)}
    flags = [a for a in args if a == "-m"]
    cmd = [sys.executable, "-m", "bench.run", *flags, f"hydra.searchpath=[file://{folder / 'conf'}]",
           *[a for a in args if a != "-m"],
           f"hydra.run.dir={tmp / 'run'}", f"hydra.sweep.dir={tmp / 'sweep'}"]
    return subprocess.run(cmd, cwd=tmp, env=env, capture_output=True, text=True, timeout=600)


def test_the_example_plugins_are_short_and_checked(user_folder: Path) -> None:
    sys.path.insert(0, str(user_folder))
    try:
        from pendulum import Pendulum

        from systems.checks import assert_f_batches, assert_jacobian_matches

        assert_f_batches(Pendulum())
        assert_jacobian_matches(Pendulum())
    finally:
        sys.path.remove(str(user_folder))
    for name in ("pendulum.py", "linear_kkl.py"):
        assert len((user_folder / name).read_text().splitlines()) < 40, name


@pytest.mark.slow
def test_every_builtin_method_runs_on_the_users_system(user_folder: Path, tmp_path: Path) -> None:
    res = tmp_path / "res"
    out = _cli(user_folder, tmp_path, "-m", "hydra/launcher=batched", "system=pendulum",
               f"method={','.join(BUILTIN_METHODS)}", "noise=0.1", *FAST, f"results_dir={res}")
    assert out.returncode == 0, out.stderr
    df = load(res)
    assert sorted(df.method) == BUILTIN_METHODS and set(df.status) == {"ok"}
    assert set(df.system) == {"pendulum"} and df["system.params.g_over_l"].eq(9.81).all()
    assert (df.test_rmse < df.trivial_rmse).all(), df[["method", "test_rmse", "trivial_rmse"]]


@pytest.mark.slow
def test_the_users_observer_runs_on_a_builtin_system(user_folder: Path, tmp_path: Path) -> None:
    res = tmp_path / "res"
    out = _cli(user_folder, tmp_path, "system=vanderpol", "method=linear_kkl", "method.ridge=1e-4",
               *FAST, f"results_dir={res}")
    assert out.returncode == 0, out.stderr
    row = load(res).iloc[0]
    assert row.status == "ok" and row.method == "linear_kkl" and row["method.ridge"] == 1e-4
    # Its weights (a network without hidden layer) get the certificate columns.
    assert row.lip_sdp == pytest.approx(row.lip_pon) and row.lip_lower <= row.lip_sdp * (1 + 1e-9)


@pytest.mark.slow
def test_unknown_choices_name_the_users_options_too(user_folder: Path, tmp_path: Path) -> None:
    out = _cli(user_folder, tmp_path, "system=nosuch")
    assert out.returncode == 2
    line = out.stderr.strip()
    assert line.startswith("error: system: must be one of") and "pendulum" in line and "lorenz" in line
    out = _cli(user_folder, tmp_path, "method=nosuch")
    assert out.returncode == 2 and "linear_kkl" in out.stderr and "wm" in out.stderr


@pytest.mark.slow
def test_ekf_on_a_system_without_jacobian_says_so(user_folder: Path, tmp_path: Path) -> None:
    source = (user_folder / "pendulum.py").read_text()
    start, end = source.index("    def jacobian"), source.index("    def h(")
    folder = tmp_path / "nojac"
    shutil.copytree(user_folder, folder)
    (folder / "pendulum.py").write_text(source[:start] + source[end:])
    out = _cli(folder, tmp_path, "system=pendulum", "method=ekf", *FAST, f"results_dir={tmp_path / 'r'}")
    assert out.returncode == 2
    assert out.stderr.strip() == ("error: method: ekf needs the Jacobian of f, and system pendulum defines "
                                  "no jacobian (add one, or use method=ukf)")
    out = _cli(folder, tmp_path, "system=pendulum", "method=ukf", *FAST, f"results_dir={tmp_path / 'r'}")
    assert out.returncode == 0, out.stderr


@pytest.mark.slow
def test_a_module_that_is_not_importable_is_one_line(tmp_path: Path) -> None:
    conf = tmp_path / "conf" / "system"
    conf.mkdir(parents=True)
    (conf / "ghost.yaml").write_text("_target_: ghostmodule.Ghost\n")
    out = _cli(tmp_path, tmp_path, "system=ghost")
    assert out.returncode == 2
    assert out.stderr.strip().startswith("error: system._target_: cannot import 'ghostmodule'")


@pytest.mark.slow
def test_the_nz_warning_is_silenced_the_standard_way(tmp_path: Path) -> None:
    base = [sys.executable, "-m", "bench.run", *FAST, "method=mlp", "train.epochs=1",
            f"results_dir={tmp_path / 'r'}", f"hydra.run.dir={tmp_path / 'run'}"]
    loud = subprocess.run(base, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert "note: kkl.A: n_z = 4 is below 2n + 1 = 7" in loud.stderr and "warning" not in loud.stderr
    quiet = subprocess.run([*base, "force=true"], cwd=ROOT, capture_output=True, text=True, timeout=300,
                           env={**os.environ, "PYTHONWARNINGS": "ignore:kkl.A"})
    assert quiet.returncode == 0 and "kkl.A" not in quiet.stderr, quiet.stderr


def test_load_is_strict_about_rows_that_do_not_parse(tmp_path: Path) -> None:
    table = tmp_path / "runs.csv"
    for i in range(3):
        append_row(table, {"run_id": f"r{i}", "status": "ok", "seed": i})
    lines = table.read_text().splitlines()
    lines[2] = lines[2].replace(",ok,", ",weird,")
    lines.append("r9,ok,too,few")
    table.write_text("\n".join(lines) + "\n")
    with pytest.raises(ResultsFormatError, match="row 3 does not parse"):
        load(table)
    df = load(table, strict=False)
    assert list(df.run_id) == ["r0", "r2"] and df.attrs["dropped_rows"] == 2


def test_a_run_does_not_append_to_a_broken_table(run_cli, fast_overrides, tmp_path, capsys) -> None:
    table = tmp_path / "res" / "runs.csv"
    append_row(table, {"run_id": "r0", "status": "ok"})
    table.write_text(table.read_text() + "r1,ok,broken\n")
    before = table.read_text()
    assert run_cli(*fast_overrides, "method=mlp", "train.epochs=1") == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if not ln.startswith(("warning", "note"))]
    assert len(err) == 1 and "row 3 does not parse" in err[0]
    assert table.read_text() == before


class _Payload:
    def __reduce__(self):  # noqa: ANN204 - what a crafted pickle would run
        return (os.system, (f"touch {MARKER}",))


MARKER = Path("/tmp") / f"kkl-bench-pickle-ran-{os.getpid()}"


@pytest.mark.slow
def test_a_pickled_cache_entry_is_refused_and_recomputed(run_cli, fast_overrides, tmp_path) -> None:
    import json

    import torch

    assert run_cli(*fast_overrides, "method=mlp", "train.epochs=2") == 0
    fits = list((tmp_path / "res" / ".cache").glob("fit-*.pt"))
    assert len(fits) == 1
    torch.save({"weights": _Payload(), "state": {}, "report": {}}, fits[0], pickle_protocol=2)
    assert run_cli(*fast_overrides, "method=mlp", "train.epochs=2", "force=true") == 0
    assert not MARKER.exists(), "the cache entry's pickle was executed"
    row = load(tmp_path / "res").iloc[0]
    metrics = json.loads((Path(row.run_dir) / "metrics.json").read_text())
    assert row.status == "ok" and metrics["fit_cached"] is False  # trained again
    # model.pt and weights.npz load without pickle too.
    torch.load(Path(row.run_dir) / "model.pt", weights_only=True)


def test_a_cache_entry_declaring_a_huge_member_is_not_opened(tmp_path, monkeypatch) -> None:
    import zipfile

    import torch

    from bench.pipeline import fitcache

    entry = fitcache.fit_path(tmp_path, "k" * 16)
    with zipfile.ZipFile(entry, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("data.pkl", b"\0" * (fitcache.MAX_FIT_BYTES + 1))  # a few kilobytes packed
    assert entry.stat().st_size < 1 << 20
    monkeypatch.setattr(torch, "load", lambda *a, **k: pytest.fail("torch.load opened the entry"))
    assert fitcache.load_fit(tmp_path, "k" * 16, observer=None) is None  # (no observer needed: not read)


@pytest.mark.slow
def test_the_tutorial_runs(tmp_path: Path) -> None:
    import jupytext

    notebook = jupytext.read(EXAMPLES / "tutorial.py")
    assert sum(c.cell_type == "code" for c in notebook.cells) >= 6
    out = subprocess.run([sys.executable, str(EXAMPLES / "tutorial.py")], cwd=tmp_path, capture_output=True,
                         text=True, timeout=600, env={**os.environ, "KKL_TUTORIAL_DIR": str(tmp_path / "t")})
    assert out.returncode == 0, out.stderr[-3000:]
    assert (tmp_path / "t" / "val_loss_vs_gamma.png").stat().st_size > 1000
    df = load(tmp_path / "t")
    assert set(df.system) == {"lorenz", "pendulum"} and set(df.status) == {"ok"}
