"""``python -m bench.estimate``: a run's observer on a recording reproduces the run's own test
RMSE; each bad input is one line and exit code 2."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bench.commands.estimate import main
from bench.store.results import load
from tests.conftest import FAST

METHODS = ("wm", "ekf", "kernel", "sindy_ekf", "ssm", "kkl_learned", "pf")


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict:
    """A wm, an EKF, a kernel, a SINDy-EKF, an ssm, a kkl_learned and a particle filter run, each with its first
    (here: only) test trajectory saved."""
    import subprocess
    import sys

    from tests.conftest import ROOT

    tmp = tmp_path_factory.mktemp("est")
    out = {}
    for method in METHODS:
        res = tmp / method
        extra = ["method.steps=100"] if method in ("ssm", "kkl_learned") else []
        cmd = [sys.executable, "-m", "bench.run", f"method={method}", *FAST, *extra, "data.n_test=1", "noise=0.5",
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
@pytest.mark.parametrize("method", METHODS)
def test_estimate_reproduces_the_runs_test_rmse(runs, method, capsys, tmp_path) -> None:
    row, run_dir, csv, e = runs[method]
    assert main([str(run_dir), str(csv), "--out", str(tmp_path / "out.csv")]) == 0
    printed = capsys.readouterr().out
    rmse = float(printed.split("test_rmse=")[1].split()[0])
    assert rmse == pytest.approx(row.test_rmse, rel=1e-5)
    out = pd.read_csv(tmp_path / "out.csv")
    assert list(out.columns) == ["time", "x1", "x2", "x3"]
    np.testing.assert_allclose(out[["x1", "x2", "x3"]].to_numpy(), e["x_hat"], rtol=1e-9, atol=1e-12)


@pytest.mark.slow
def test_the_runs_own_estimates_csv_is_a_recording_bench_estimate_reads(runs, capsys, tmp_path) -> None:
    """``save_estimates=true`` writes ``estimates.csv``: fed back as it is, the observer's estimates
    are its ``NAME_hat`` columns and the RMSE is the run's."""
    row, run_dir, _, _ = runs["wm"]
    recording = run_dir / "estimates.csv"
    assert main([str(run_dir), str(recording), "--out", str(tmp_path / "out.csv")]) == 0
    rmse = float(capsys.readouterr().out.split("test_rmse=")[1].split()[0])
    assert rmse == pytest.approx(row.test_rmse, rel=1e-5)
    saved, out = pd.read_csv(recording), pd.read_csv(tmp_path / "out.csv")
    assert list(saved.columns) == ["time", "y", "x1", "x2", "x3", "x1_hat", "x2_hat", "x3_hat"]
    np.testing.assert_allclose(out[["x1", "x2", "x3"]].to_numpy(), saved[["x1_hat", "x2_hat", "x3_hat"]].to_numpy(),
                               rtol=1e-9, atol=1e-12)


@pytest.mark.slow
def test_an_ok_run_asked_to_save_its_estimates_is_redone(tmp_path) -> None:
    import subprocess
    import sys

    from tests.conftest import ROOT

    res = tmp_path / "res"
    cmd = [sys.executable, "-m", "bench.run", "method=mlp", *FAST, f"results_dir={res}"]
    assert subprocess.run(cmd, cwd=ROOT, capture_output=True, timeout=300).returncode == 0
    out = subprocess.run([*cmd, "save_estimates=true"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and "[redo]" in out.stdout and "no estimates.csv" in out.stdout
    rid = load(res).run_id.iloc[0]
    assert (res / "by_id" / rid / "estimates.csv").is_file()
    again = subprocess.run([*cmd, "save_estimates=true"], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert "[skip]" in again.stdout  # saved now: nothing to redo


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


def _copy_run(run_dir: Path, dest: Path) -> Path:
    import shutil

    shutil.copytree(run_dir, dest, symlinks=False)
    return dest


@pytest.mark.slow
def test_a_module_named_by_a_run_directory_is_never_imported(runs, tmp_path, capsys, monkeypatch) -> None:
    """A run directory that holds a module and names it as the system's target: refused before
    any import (the module's side effect, a file, is not there), one line, exit 2."""
    import sys

    _, run_dir, csv, _ = runs["wm"]
    hostile = _copy_run(run_dir, tmp_path / "hostile")
    marker = tmp_path / "pwned"
    (hostile / "pwnmod.py").write_text(f"open({str(marker)!r}, 'w').write('x')\nclass Lorenz: pass\n")
    text = (hostile / "run.yaml").read_text().replace("systems.lorenz.Lorenz", "pwnmod.Lorenz")
    assert "pwnmod.Lorenz" in text
    (hostile / "run.yaml").write_text(text)
    monkeypatch.syspath_prepend(str(hostile))
    monkeypatch.chdir(hostile)
    assert main([str(hostile), str(csv), "--out", str(tmp_path / "o.csv")]) == 2
    assert not marker.exists() and "pwnmod" not in sys.modules
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nothing was imported" in err[0], err


@pytest.mark.slow
@pytest.mark.parametrize("text, message", [
    ("a: &a [1, 1, 1]\nb: &b [*a, *a, *a]\nc: [*b, *b, *b]\n", "aliases"),
    ("system:\n  name: ${oc.env:HOME}\n", "interpolations"),
    ("- just\n- a list\n", "must be a mapping"),
    ("a: [unclosed\n", "not valid YAML"),
    (b"\xff\xfe\x00bad", "not UTF-8"),
])
def test_a_hostile_run_yaml_is_one_line(runs, tmp_path, capsys, text, message) -> None:
    import os

    _, run_dir, csv, _ = runs["wm"]
    hostile = _copy_run(run_dir, tmp_path / "hostile")
    if isinstance(text, bytes):
        (hostile / "run.yaml").write_bytes(text)
    else:
        (hostile / "run.yaml").write_text(text)
    assert main([str(hostile), str(csv), "--out", str(tmp_path / "o.csv")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert os.environ.get("HOME", "/nonexistent") not in err[0]
    assert not (tmp_path / "o.csv").exists()


@pytest.mark.slow
@pytest.mark.parametrize("fault, message", [
    ("4 outputs", "the network gives 4 outputs"),
    ("W0 inputs", "W0 takes"),
    ("nan x0", "not finite"),
    ("x0 shape", "x0 (4,)"),
])
def test_an_observer_that_does_not_fit_the_run_is_refused(runs, tmp_path, capsys, fault, message) -> None:
    method = "ekf" if "x0" in fault else "wm"
    _, run_dir, csv, _ = runs[method]
    bad = _copy_run(run_dir, tmp_path / "bad")
    if method == "wm":
        w = dict(np.load(bad / "weights.npz"))
        last = max(int(k[1:]) for k in w if k.startswith("W"))
        if fault == "4 outputs":
            w[f"W{last}"] = np.vstack([w[f"W{last}"], w[f"W{last}"][:1]])
            w[f"b{last}"] = np.append(w[f"b{last}"], 0.0)
        else:
            w["W0"] = np.hstack([w["W0"], w["W0"][:, :1]])
        np.savez(bad / "weights.npz", **w)
    else:
        k = dict(np.load(bad / "kalman.npz"))
        k["x0"] = np.full(3, np.nan) if fault == "nan x0" else np.zeros(4)
        np.savez(bad / "kalman.npz", **k)
    assert main([str(bad), str(csv), "--out", str(tmp_path / "o.csv")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not (tmp_path / "o.csv").exists()


@pytest.mark.slow
@pytest.mark.parametrize("edit, message", [
    (lambda df: df.to_csv(index=False).replace("other", "y", 1), "more than once"),
    (lambda df: df.assign(y=(df.y > 0)), "booleans"),
])
def test_duplicated_and_boolean_columns_are_refused(runs, tmp_path, capsys, edit, message) -> None:
    _, run_dir, csv, _ = runs["wm"]
    assert main([str(run_dir), str(_bad(tmp_path, csv, edit)), "--out", str(tmp_path / "o.csv")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


@pytest.mark.slow
def test_estimates_that_are_not_finite_stop_unless_allowed(runs, tmp_path, capsys) -> None:
    """One sample of 1e300: the estimates overflow or blow up (beyond 1e6); exit 1, nothing
    written; with --allow-nonfinite written, and the line says how many steps are not finite."""
    _, run_dir, csv, _ = runs["wm"]
    path = _bad(tmp_path, csv, lambda df: df.assign(y=df.y.where(df.index != 50, 1e300)))
    out = tmp_path / "o.csv"
    assert main([str(run_dir), str(path), "--out", str(out)]) == 1 and not out.exists()
    assert "not finite" in capsys.readouterr().err
    assert main([str(run_dir), str(path), "--out", str(out), "--allow-nonfinite"]) == 0
    assert "not finite" in capsys.readouterr().out and out.exists()


@pytest.mark.slow
@pytest.mark.parametrize("where, message", [("missing/o.csv", "does not exist"), (".", "a folder")])
def test_out_into_a_missing_folder_or_onto_a_folder(runs, tmp_path, capsys, where, message) -> None:
    _, run_dir, csv, _ = runs["wm"]
    assert main([str(run_dir), str(csv), "--out", str(tmp_path / where)]) == 2
    assert message in capsys.readouterr().err


def test_a_recordings_header_is_read_as_written(tmp_path: Path) -> None:
    """A byte-order mark does not hide a duplicated first column; a header of 300 000 columns is
    checked at once (the duplicate check counts once); a device is refused, not read forever."""
    from bench.pipeline.estimate import EstimateError, read_recording

    bom = tmp_path / "bom.csv"
    bom.write_bytes("\ufefftime,y,time\n0,1,0\n1,2,1\n".encode())
    with pytest.raises(EstimateError, match="'time' appear more than once"):
        read_recording(bom, ("y",))
    plain = tmp_path / "plain.csv"
    plain.write_bytes("\ufefftime,y\n0,1\n1,2\n".encode())
    assert list(read_recording(plain, ("y",)).columns) == ["time", "y"]
    wide = tmp_path / "wide.csv"
    wide.write_text(",".join(["time", "y", *(f"c{i}" for i in range(300_000))]) + "\n" + ",".join(["0"] * 300_002) + "\n")
    with pytest.raises(EstimateError, match="time must increase"):  # (a check per pair of columns would not end)
        read_recording(wide, ("y",))
    with pytest.raises(EstimateError, match="not a regular file"):
        read_recording(Path("/dev/zero"), ("y",))


def test_the_estimates_never_overwrite_the_recording(tmp_path: Path, capsys) -> None:
    rec = tmp_path / "rec.csv"
    rec.write_text("time,y\n0,1\n1,2\n")
    assert main([str(tmp_path / "no-run"), str(rec), "--out", str(tmp_path / "." / "rec.csv")]) == 2
    assert capsys.readouterr().err.strip().endswith("the recording itself; give another file name")
    assert rec.read_text() == "time,y\n0,1\n1,2\n"


def test_a_run_directorys_archives_are_checked_before_they_are_unpacked(tmp_path: Path) -> None:
    """An archive that unpacks to gigabytes (a small compressed file of zeros) is refused from its
    directory, without unpacking; a complex or object array is refused, not cast."""
    import zipfile

    from bench.pipeline.estimate import MAX_ARCHIVE, EstimateError, check_archives

    run = tmp_path / "run"
    run.mkdir()
    np.savez(run / "weights.npz", W0=np.ones((2, 3)), b0=np.zeros(2))
    check_archives(run)
    with zipfile.ZipFile(run / "kalman.npz", "w", compression=zipfile.ZIP_DEFLATED) as z:
        with z.open("x0.npy", "w", force_zip64=True) as member:
            chunk = bytes(1 << 20)
            for _ in range(MAX_ARCHIVE // len(chunk) + 1):
                member.write(chunk)
    assert (run / "kalman.npz").stat().st_size < MAX_ARCHIVE // 100
    with pytest.raises(EstimateError, match="kalman.npz: unpacks to"):
        check_archives(run)
    (run / "kalman.npz").unlink()
    np.savez(run / "input_gain.npz", W0=np.ones((2, 3)) * (1 + 1j))
    with pytest.raises(EstimateError, match="input_gain.npz: array\\(s\\) W0 are not real numbers"):
        check_archives(run)
    (run / "input_gain.npz").write_bytes(b"not a zip")
    with pytest.raises(EstimateError, match="not a readable archive"):
        check_archives(run)


@pytest.mark.parametrize("content", ["not a dict", "wrong shapes", "garbage"])
def test_a_tampered_hyperkkl_model_is_one_line(tmp_path: Path, content: str) -> None:
    """A HyperKKL run's model.pt that is not a dict, has tensors of the wrong shapes, or is not a
    torch file: one EstimateError naming the folder (no traceback from torch's loader)."""
    import torch
    from hydra import compose, initialize_config_module

    from bench.commands.run import write_yaml
    from bench.config.spec import resolve
    from bench.pipeline.estimate import EstimateError, load_run

    with initialize_config_module("conf", version_base=None):
        cfg = compose("config", overrides=["method=mlp", "system=vanderpol", "input=multisine",
                                           "kkl.input_mode=hyper", f"results_dir={tmp_path / 'res'}"])
    run = tmp_path / "run"
    run.mkdir()
    write_yaml(resolve(cfg).resolved(), run / "run.yaml")
    if content == "not a dict":
        torch.save([1, 2, 3], run / "model.pt")
    elif content == "wrong shapes":
        torch.save({"state": {"layers.0.weight": torch.zeros(2, 2)}, "scales": {}}, run / "model.pt")
    else:
        (run / "model.pt").write_bytes(b"\x00garbage" * 100)
    with pytest.raises(EstimateError, match="the trained observer does not load|model.pt: not a readable archive"):
        load_run(run)
